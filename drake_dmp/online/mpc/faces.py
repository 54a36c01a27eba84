"""Which obstacle face constrains which predicted state: the ray cast (16) and its repairs.

The paper attaches, per obstacle, the face hit by the ray from the planned ``q[k+1+P]``
along its velocity (LP (16), :func:`~drake_dmp.online.obstacles.ray_cast`) to time
k+1+P. Three repairs (used by :class:`~drake_dmp.online.mpc.DmpMpc`):

- **Goal-aware choice** (:func:`choose_face`): a hit face whose line cuts the goal off
  (the goal on the obstacle's side of it) is replaced by another separating face, one
  with both the predicted state and the goal on its free side, when there is one (the
  one with the most clearance at the state). Otherwise the robot can come to rest
  against the face's extension while a free path exists.
- **Swept segments**: the face attached to time t is imposed on q[t-1] too (with the
  obstacle where it is at t-1), so both ends of the straight segment q[t-1]→q[t] are on
  the free side of one face line, and so is the whole segment (in the obstacle's frame,
  where a moving obstacle is still). Without it, segments clipped obstacle corners by up
  to 6 mm on the stress scenarios while every sample was outside.
- **Re-check after the solve** (:func:`segments_to_guard`): a plan can move a predicted
  state, or a segment, into an obstacle at a time that carries no face of it (the ray
  missed when that time entered the window). Such times get a face (:func:`guard_face`)
  and the step is solved again.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from drake_dmp.online.obstacles import Polytope, ray_cast, segment_depths


def choose_face(
    poly: Polytope, q: np.ndarray, qdot: np.ndarray, goal: np.ndarray | None
) -> int | None:
    """The face for a predicted state q moving at q̇ (obstacle frame), or None (ray misses).

    The ray cast (16); when its face cuts the goal off and another face has q and the
    goal on its free side, that one instead (largest residual at q). ``goal`` None: the
    paper's face, unchanged.
    """
    hit = ray_cast(poly, q, qdot)
    if hit is None:
        return None
    return hit.face if goal is None else _goal_aware(poly, q, goal, hit.face)


def cast_faces(
    obstacles: Sequence[Polytope],
    t_index: int,
    dt: float,
    x: np.ndarray,
    goal: np.ndarray | None,
    faces: Sequence[dict[int, int]],
) -> None:
    """Attach to time ``t_index`` the face of each obstacle for the state x (F, 2) there.

    ``x`` is absolute ``[q, q̇]``; each obstacle is taken where it is at ``t_index dt``
    and the ray runs along ``q̇ - v`` (its frame). ``faces[o]`` (``{time index: face}``)
    gets :func:`choose_face`'s face, or loses ``t_index`` when the ray misses.
    """
    for o, ob in enumerate(obstacles):
        face = choose_face(ob.at_time(t_index * dt), x[:, 0], x[:, 1] - ob.velocity, goal)
        if face is None:
            faces[o].pop(t_index, None)
        else:
            faces[o][t_index] = face


def face_rows(
    obstacles: Sequence[Polytope],
    faces: Sequence[dict[int, int]],
    k: int,
    horizon: int,
    dt: float,
    *,
    swept: bool,
    margin: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The obstacle rows ``hᵀq + e ≤ 0`` (absolute positions) on q[k+1..k+P].

    Per obstacle one slot (the face attached to the sample's own time) or, ``swept``, two
    (also the face attached to the next time, with the obstacle where it is at the
    sample's time), each ``h = -n_face``, ``e = b_face(t) + margin``.

    Returns:
        ``H (P, S, F)``, ``E (P, S)``, ``active (P, S)`` with S = (1 or 2) x obstacles;
        inactive slots are zero.
    """
    per = 2 if swept else 1
    F = obstacles[0].dim if obstacles else 0
    H = np.zeros((horizon, per * len(obstacles), F))
    E = np.zeros((horizon, per * len(obstacles)))
    act = np.zeros((horizon, per * len(obstacles)), dtype=bool)
    for o, ob in enumerate(obstacles):
        for p in range(horizon):
            t = (k + 1 + p) * dt
            for j in range(per):
                face = faces[o].get(k + 1 + p + j)
                if face is not None:
                    n = ob.normals[face]
                    s = per * o + j
                    H[p, s] = -n
                    E[p, s] = ob.offsets[face] + n @ ob.velocity * t + margin
                    act[p, s] = True
    return H, E, act


def _goal_aware(poly: Polytope, q: np.ndarray, goal: np.ndarray, face: int) -> int:
    rg = poly.face_residuals(goal)
    if rg[face] >= 0.0:
        return face
    rq = poly.face_residuals(q)
    ok = (rq > 0.0) & (rg > 0.0)
    if not ok.any():
        return face
    return int(np.argmax(np.where(ok, rq, -np.inf)))


def segments_to_guard(poly: Polytope, Q: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Which straight segments Q[i]→Q[i+1] (obstacle frame, Q (n, F)) enter the obstacle.

    The exact largest depth along each segment (:func:`~drake_dmp.online.obstacles.segment_depths`)
    against ``tol``. Returns a mask (n-1,).
    """
    return segment_depths(poly, Q, np.zeros(len(Q))) > tol


def guard_face(poly: Polytope, a: np.ndarray, b: np.ndarray, goal: np.ndarray) -> int:
    """A face that keeps the segment a→b clear if b moves onto its free side (a outside it).

    Among the faces with a on their free side (a is outside the obstacle), the one the
    segment enters through (the ray from a along b - a), goal-aware as in
    :func:`choose_face`; if a is inside, its nearest face.
    """
    ra = poly.face_residuals(a)
    if ra.max() <= 0.0:
        return int(np.argmax(ra))
    hit = ray_cast(poly, a, b - a)
    face = int(np.argmax(ra)) if hit is None else hit.face
    return _goal_aware(poly, a, goal, face)


def recheck_faces(obstacles, goal, dt, k, x, X, faces) -> bool:
    """Attach faces where a plan's segments enter an obstacle; whether any changed.

    ``x`` the absolute state x[k] (F, 2), ``X`` the shifted plan (F, P, 2) (positions
    minus ``goal``), ``faces`` per obstacle ``{time index: face}`` (updated). In each
    obstacle's frame (``q - v t``) the segments x[k]→q[k+1]→…→q[k+P] are tested
    (:func:`segments_to_guard`); a segment ending at time t gets :func:`guard_face`.
    """
    P = X.shape[1]
    Q = np.concatenate([x[None, :, 0], (X[..., 0] + goal[:, None]).T])  # (P+1, F)
    times = (k + np.arange(P + 1)) * dt
    changed = False
    for o, ob in enumerate(obstacles):
        rel = Q - times[:, None] * ob.velocity
        for i in np.flatnonzero(segments_to_guard(ob, rel)):
            face = guard_face(ob, rel[i], rel[i + 1], goal - times[i + 1] * ob.velocity)
            if faces[o].get(k + 1 + i) != face:
                faces[o][k + 1 + i] = face
                changed = True
    return changed
