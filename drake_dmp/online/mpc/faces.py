"""Which obstacle face constrains which predicted state: the ray cast (16) and its repairs.

The paper attaches, per obstacle, the face hit by the ray from the planned ``q[k+1+P]``
along its velocity (LP (16), :func:`~drake_dmp.online.obstacles.ray_cast`) to time
k+1+P. Three repairs (used by :class:`~drake_dmp.online.mpc.DmpMpc`):

- **Goal-aware choice** (:func:`choose_face`, ``face_choice="goal_aware"``): a hit face
  whose line cuts the goal off (the goal on the obstacle's side of it) is replaced by
  another separating face, one with both the predicted state and the goal on its free
  side, when there is one (the one with the most clearance at the state). Otherwise the
  robot can come to rest against the face's extension while a free path exists.
- **Silhouette lines** (2-D obstacles; ``face_choice="release"``, the default of
  :class:`~drake_dmp.online.mpc.DmpMpc`, or ``"silhouette"``): when no face has both the
  state and the goal on its free side (the obstacle stands between them), the row is not
  a face but the obstacle's supporting line through one of its two silhouette vertices
  seen from the state (:class:`Support`, :func:`silhouette`): the one with the shorter
  way state → vertex → goal and not shut by another obstacle, then kept (consecutive
  times take the side of the line before), turned about the vertex until the goal
  projects past it, by at most :data:`PUSH` more per time. A face line that cuts the goal
  off holds the state at rest where the goal projects onto it (246 of the 324 misses of
  the 10k campaign came to rest against a face); on the turned line the state is drawn
  around the obstacle instead. ``"silhouette"`` gives these lines from the first cast;
  ``"release"`` only where the face holds the state (q within :data:`HOLD` of it: the
  plan rests on a face that cuts the goal off, so sliding on along it cannot reach the
  goal) or once the controller has made no progress for its ``release_time`` (0.1 s);
  then they continue while consecutive. (Releasing also a state that creeps, closing in
  too slowly for ``pace_time``, brought 6 more of the 50 campaign misses replayed on
  9cf6cf6 to the goal and lost 1, but with the clusters it sent the state of
  tests/test_obstacle_clusters.py's vee into its notch: not done.) Runs that no such
  face holds keep the goal-aware faces. (Releasing on the stall alone came late: in 29
  of 30 sampled misses of the 10k campaign that were still arriving at t_end, the state
  slid along the face at a median 0.47 /s for 0.2-0.67 s, making progress, until the
  reference stopped at τ.) While lines
  are imposed, progress (BLOCKED) is measured along the way around (:func:`detour_distance`).
  In more dimensions the goal-aware face is kept.
- **Swept segments**: the face attached to time t is imposed on q[t-1] too (with the
  obstacle where it is at t-1), so both ends of the straight segment q[t-1]→q[t] are on
  the free side of one face line, and so is the whole segment (in the obstacle's frame,
  where a moving obstacle is still). Without it, segments clipped obstacle corners by up
  to 6 mm on the stress scenarios while every sample was outside.
- **Re-check after the solve** (:func:`segments_to_guard`): a plan can move a predicted
  state, or a segment, into an obstacle at a time that carries no face of it (the ray
  missed when that time entered the window). Such times get a face (:func:`guard_face`)
  and the step is solved again.
- **Inside keeps its side** (:func:`cast_faces`): a predicted state inside a 2-D obstacle
  (the end of a plan, continued by its last input, can cross a thin one) keeps the row of
  the time before instead of the ray cast's nearest face when the two lines' free sides
  meet only farther away than the obstacle's diameter. The nearest face of a thin
  obstacle can be the far one, almost parallel to the near one and facing the other way:
  with the swept rows both were imposed on one sample, and the only point on the free
  side of both lay where the lines cross, 2.7 units away (a 10k-campaign trial, 7311: a
  plan with |λ̃| 5.8e4 threw the state there at 1,000 units/s). Adjacent faces (meeting
  at their vertex) are left to the ray cast: keeping the row there lost 2 of 600 runs.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from drake_dmp.online.clusters import HullFace
from drake_dmp.online.obstacles import Polytope, ray_cast, segment_depths

#: Choices that give silhouette lines (``"release"``: only continuing a line of the time before).
_LINES = ("silhouette", "release")
#: The face choices of :func:`choose_face` (module docstring).
FACE_CHOICES = ("paper", "goal_aware", "silhouette", "release")


class Support(NamedTuple):
    """A supporting line ``nᵀq ≥ b`` of an obstacle used as its row instead of a face.

    ``normal`` (unit, outward) and ``offset`` b are those of the obstacle at t = 0 (as a
    face's; a moving obstacle's row at t is ``nᵀq ≥ b + nᵀv t``); ``side`` is +1 or -1,
    which silhouette vertex (counter-clockwise / clockwise of the obstacle seen from q);
    ``vertex`` is that vertex at t = 0 (the line passes through it).
    """

    normal: tuple[float, ...]
    offset: float
    side: int
    vertex: tuple[float, ...]


def choose_face(
    poly: Polytope,
    q: np.ndarray,
    qdot: np.ndarray,
    goal: np.ndarray | None,
    *,
    choice: str = "goal_aware",
    previous: Support | None = None,
    t: float = 0.0,
    others: Sequence[Polytope] = (),
) -> int | Support | None:
    """The row for a predicted state q moving at q̇ (``poly`` at time t), or None (ray misses).

    The ray cast (16) (``goal`` None or ``choice="paper"``: that face, unchanged);
    ``"goal_aware"``: when its face cuts the goal off and another face has q and the goal
    on its free side, that one instead (largest residual at q); ``"silhouette"``: when no
    face has both, the :func:`silhouette` line (on the side of ``previous``, the row of
    the time before if it is a line, and turned at most :data:`PUSH` beyond it; the
    other obstacles at t, ``others``, choose the side), a 2-D obstacle only.
    """
    hit = ray_cast(poly, q, qdot)
    if hit is None:
        return None
    if goal is None or choice == "paper":
        return hit.face
    face = _goal_aware(poly, q, goal, hit.face)
    return _silhouette_row(poly, q, goal, face, choice, previous, t, others=others)


def polygon_vertices(poly: Polytope, tol: float = 1e-9) -> np.ndarray:
    """The vertices (V, 2) of a 2-D polytope: the face lines' pairwise crossings inside it."""
    N, b = poly.normals, poly.offsets
    i, j = np.triu_indices(len(b), 1)
    det = N[i, 0] * N[j, 1] - N[i, 1] * N[j, 0]
    ok = np.abs(det) > 1e-12
    i, j, det = i[ok], j[ok], det[ok]
    x = (b[i] * N[j, 1] - b[j] * N[i, 1]) / det
    y = (N[i, 0] * b[j] - N[j, 0] * b[i]) / det
    V = np.column_stack([x, y])
    inside = np.all(V @ N.T - b <= tol * (1.0 + np.abs(b)), axis=1)
    return V[inside]


#: How far past the silhouette vertex a way must be clear of the other obstacles.
PASS = 0.03
#: A state this deep inside is still on the face (the rows are met within 1e-6).
ON_FACE = 1e-6
#: At most this far (task units) beyond q is a turned silhouette line (one cast's push).
PUSH = 5e-3
#: A face whose obstacle moves toward its free side faster than this (per s) never holds.
RECEDE = 0.0
#: How far past the silhouette vertex a turned line puts the goal's foot (task units).
LEAD = 0.1
#: A state within this of a face that cuts the goal off is held by it (``"release"``: its line).
HOLD = 1e-3
#: Rotations (rad) tried about the silhouette vertex, 0..180 degrees by 0.25 degree.
_ROTATIONS = np.deg2rad(np.arange(721.0) / 4.0)


def silhouette(
    poly: Polytope,
    q: np.ndarray,
    goal: np.ndarray,
    previous: tuple[np.ndarray, float, int] | None = None,
    *,
    turn: bool = True,
    others: Sequence[Polytope] = (),
) -> tuple[np.ndarray, float, int, np.ndarray] | None:
    """A supporting line of a 2-D obstacle through a silhouette vertex a seen from q.

    The two silhouette vertices are those at the extreme angles seen from q (relative to
    the direction to the vertices' mean); ``previous`` ``(n, b, side)`` (the line of the
    time before, or None) gives the side, +1 / -1 the counter-clockwise / clockwise
    one; without it, the one with the shorter path ``|a - q| + |goal - a|`` (one whose
    tangent line has the goal on its free side first: no detour then). A way whose
    segment from q to :data:`PASS` past a enters another obstacle of ``others`` is shut
    (overlapping obstacles close it); with both shut, None (the face is kept). The line is the
    tangent from q through a, turned about a towards the obstacle (it stays a supporting
    line) by the least angle (steps of 0.25 degree) that puts the goal's projection onto
    it :data:`LEAD` past a, but no further beyond q than :data:`PUSH` more than
    ``previous`` is (so the push grows by PUSH per time while the goal needs it). The goal
    then projects past a, so a state drawn to the goal is drawn around the obstacle, and
    by LEAD past it, so the pull along the line does not fade at the vertex (with the
    foot just past a, 0 of 121 remaining misses of the campaign replays reached the goal;
    62 with LEAD); a turned line has q on
    its obstacle side, and the hard row moves the state out to it (the auxiliary input
    pays; a larger push needed λ̃ that the QP reported infeasible, and the softened
    fallback then cut the vertex).
    ``turn=False``: the tangent itself (q on the line).

    Returns ``(n, b, side, a)`` with unit n pointing away from the obstacle (``nᵀp ≥ b``
    free), or None when q is at a vertex. A q inside (deeper than :data:`ON_FACE`; the
    end of a plan continued by its last input can be) is first moved out through its
    nearest face.
    """
    r = poly.face_residuals(q)
    if r.max() <= -ON_FACE:  # from the point of its nearest face (a plan's end inside)
        h = int(np.argmax(r))
        q = q + (ON_FACE - r[h]) * poly.normals[h]
    V = polygon_vertices(poly)
    if len(V) < 2:
        return None
    d = V - q
    c = d.mean(axis=0)
    ang = np.arctan2(c[0] * d[:, 1] - c[1] * d[:, 0], d @ c)
    candidates = {}
    for sd, a in ((1, V[np.argmax(ang)]), (-1, V[np.argmin(ang)])):
        t = a - q
        length = float(np.linalg.norm(t))
        if length <= 1e-12:
            return None
        n = sd * np.array([-t[1], t[0]]) / length  # the obstacle on the -n side
        free = n @ (goal - a) >= 0.0
        past_a = np.array([q, a + PASS * t / length])
        shut = any(segment_depths(o, past_a, np.zeros(2))[0] > 0.0 for o in others)
        way = length + float(np.linalg.norm(goal - a))
        candidates[sd] = (a, t / length, n, (shut, not free, way))
    side = 0 if previous is None else previous[2]
    if all(c[3][0] for c in candidates.values()):
        return None  # both ways shut by other obstacles: the face
    sd = side if side in candidates else min(candidates, key=lambda s: candidates[s][3])
    push = PUSH
    if previous is not None:
        push += max(0.0, previous[1] - float(previous[0] @ q))
    a, t, n, _ = candidates[sd]
    cos, sin = np.cos(_ROTATIONS), -sd * np.sin(_ROTATIONS)  # towards the obstacle
    dirs = np.column_stack([cos * t[0] - sin * t[1], sin * t[0] + cos * t[1]])
    normals = np.column_stack([cos * n[0] - sin * n[1], sin * n[0] + cos * n[1]])
    reach = float(np.linalg.norm(a - q))
    allowed = np.all((V - a) @ normals.T <= 1e-9, axis=0)  # supporting
    allowed &= reach * np.sin(_ROTATIONS) <= push if turn else _ROTATIONS == 0.0
    allowed[0] = True
    past = allowed & (dirs @ (goal - a) > LEAD)
    i = int(np.argmax(past)) if past.any() else int(np.flatnonzero(allowed).max())
    normal = normals[i]
    return normal, float(normal @ a), sd, a


def cast_faces(
    obstacles: Sequence[Polytope],
    t_index: int,
    dt: float,
    x: np.ndarray,
    goal: np.ndarray | None,
    faces: Sequence[dict[int, int | Support]],
    choice: str = "goal_aware",
) -> None:
    """Attach to time ``t_index`` the face of each obstacle for the state x (F, 2) there.

    ``x`` is absolute ``[q, q̇]``; each obstacle is taken where it is at ``t_index dt``
    and the ray runs along ``q̇ - v`` (its frame). ``faces[o]`` (``{time index: face}``)
    gets :func:`choose_face`'s face (or :class:`Support` line, on the side of the
    previous time's line if it has one), or loses ``t_index`` when the ray misses; a
    state inside the obstacle keeps the row of ``t_index - 1`` when the nearest face is
    opposite it (module docstring).
    """
    t = t_index * dt
    placed = [ob.at_time(t) for ob in obstacles]
    for o, ob in enumerate(obstacles):
        before = faces[o].get(t_index - 1)
        if before is not None and _opposite(placed[o], x[:, 0], before, t):
            faces[o][t_index] = before  # inside: the side it came from (module docstring)
            continue
        previous = _previous(before, faces[o].get(t_index))
        others = placed[:o] + placed[o + 1 :] if choice in _LINES else ()
        face = choose_face(
            placed[o], x[:, 0], x[:, 1] - ob.velocity, goal, choice=choice,
            previous=previous, t=t, others=others,
        )  # fmt: skip
        if face is None:
            faces[o].pop(t_index, None)
        else:
            faces[o][t_index] = face


def face_rows(
    obstacles: Sequence[Polytope],
    faces: Sequence[dict[int, int | Support]],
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
                    if isinstance(face, (Support, HullFace)):  # lines, clusters' hull faces
                        n, b = np.array(face.normal), face.offset
                    else:
                        n, b = ob.normals[face], ob.offsets[face]
                    s = per * o + j
                    H[p, s] = -n
                    E[p, s] = b + n @ ob.velocity * t + margin
                    act[p, s] = True
    return H, E, act


def _opposite(poly: Polytope, q: np.ndarray, before, t: float) -> bool:
    """Whether q is inside the 2-D ``poly`` (at t) with its nearest face opposite ``before``.

    Opposite: the free sides of the two lines meet only farther from q than the
    obstacle's diameter (parallel lines facing away from each other never), as the two
    long faces of a thin obstacle; adjacent faces meet at their shared vertex.
    """
    r = poly.face_residuals(q)
    if poly.dim != 2 or r.max() > 0.0:
        return False
    h = int(np.argmax(r))
    if isinstance(before, (Support, HullFace)):  # lines and hull faces: offsets at t = 0
        n1 = np.array(before.normal)
        b1 = before.offset + float(n1 @ poly.velocity) * t
    else:
        n1, b1 = poly.normals[before], poly.offsets[before]
    n2, b2 = poly.normals[h], poly.offsets[h]
    det = n1[0] * n2[1] - n1[1] * n2[0]
    if abs(det) <= 1e-12:
        return bool(n1 @ n2 < 0.0)
    apex = np.array([b1 * n2[1] - b2 * n1[1], n1[0] * b2 - n2[0] * b1]) / det
    V = polygon_vertices(poly)
    diameter = float(np.max(np.linalg.norm(V[:, None] - V[None], axis=-1)))
    return bool(np.linalg.norm(apex - q) > diameter)


def _previous(*rows) -> Support | None:
    """The first :class:`Support` among rows (None: none)."""
    for row in rows:
        if isinstance(row, Support):
            return row
    return None


def _goal_aware(poly: Polytope, q: np.ndarray, goal: np.ndarray, face: int) -> int:
    rg = poly.face_residuals(goal)
    if rg[face] >= 0.0:
        return face
    rq = poly.face_residuals(q)
    ok = (rq > 0.0) & (rg > 0.0)
    if not ok.any():
        return face
    return int(np.argmax(np.where(ok, rq, -np.inf)))


def _holds(poly: Polytope, q: np.ndarray, goal: np.ndarray, face: int) -> bool:
    """Whether q rests on ``face`` (within :data:`HOLD`) where sliding cannot pass it.

    The face's pull toward the goal ends where the goal projects onto its line; when that
    point lies on the face itself (every other face's residual ≤ 0 there), the state comes
    to rest against the face; when it lies past a vertex, sliding takes the state round.
    A face that moves toward its free side (the obstacle pushes the state) never holds:
    it holds the state only while it passes, and lines around it lost runs.
    """
    if poly.normals[face] @ poly.velocity > RECEDE or poly.face_residuals(q)[face] > HOLD:
        return False
    n = poly.normals[face]
    foot = goal - (float(n @ goal) - poly.offsets[face]) * n
    others = np.delete(poly.face_residuals(foot), face)
    return bool(np.all(others <= 0.0))


def segments_to_guard(poly: Polytope, Q: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Which straight segments Q[i]→Q[i+1] (obstacle frame, Q (n, F)) enter the obstacle.

    The exact largest depth along each segment (:func:`~drake_dmp.online.obstacles.segment_depths`)
    against ``tol``. Returns a mask (n-1,).
    """
    return segment_depths(poly, Q, np.zeros(len(Q))) > tol


def guard_face(
    poly: Polytope,
    a: np.ndarray,
    b: np.ndarray,
    goal: np.ndarray,
    *,
    choice: str = "goal_aware",
    previous: Support | None = None,
    t: float = 0.0,
    turn: bool = False,
) -> int | Support:
    """A row that keeps the segment a→b clear if b moves onto its free side (a outside it).

    Among the faces with a on their free side (a is outside the obstacle), the one the
    segment enters through (the ray from a along b - a), goal-aware as in
    :func:`choose_face` (and, ``choice="silhouette"``, the silhouette line from a when
    that face cuts the goal off, turned only with ``turn``: a turned line has a on its
    obstacle side, so a fixed a, the current state, could cut the vertex); if a is
    inside, its nearest face.
    """
    ra = poly.face_residuals(a)
    if ra.max() <= 0.0:
        return int(np.argmax(ra))
    hit = ray_cast(poly, a, b - a)
    face = int(np.argmax(ra)) if hit is None else hit.face
    face = _goal_aware(poly, a, goal, face)
    return _silhouette_row(poly, a, goal, face, choice, previous, t, turn=turn)


def _silhouette_row(
    poly, q, goal, face, choice, previous, t, turn=True, others=()
) -> int | Support:
    """``face``, or its :func:`silhouette` line when the choice says so and it cuts the goal off."""
    if choice not in _LINES or poly.dim != 2 or poly.face_residuals(goal)[face] >= 0.0:
        return face
    if choice == "release" and previous is None and not _holds(poly, q, goal, face):
        return face  # lines only where they continue, or where the face holds q
    if previous is not None:  # to the obstacle at t
        n = np.array(previous.normal)
        previous = (n, previous.offset + float(n @ poly.velocity) * t, previous.side)
    line = silhouette(poly, q, goal, previous, turn=turn, others=others)
    if line is None:
        return face
    normal, offset, chosen, vertex = line
    offset -= float(normal @ poly.velocity) * t  # to the obstacle at t = 0
    vertex = vertex - poly.velocity * t
    return Support(
        (float(normal[0]), float(normal[1])), offset, chosen, (float(vertex[0]), float(vertex[1]))
    )


def detour_distance(obstacles, faces, t_index: int, dt: float, q, goal) -> tuple[float, tuple]:
    """The length of the way to the goal and which detours it takes: ``(length, key)``.

    ``|q - goal|`` when no obstacle has a :class:`Support` line at ``t_index``; else the
    longest ``|q - a| + |a - goal|`` over those lines' vertices a (where the obstacle is
    at ``t_index dt``). ``key`` the ``(obstacle, side)`` of the lines, so progress is only
    compared along one way.
    """
    length = float(np.linalg.norm(q - goal))
    key = []
    for o, ob in enumerate(obstacles):
        row = faces[o].get(t_index)
        if isinstance(row, Support):
            a = np.array(row.vertex) + ob.velocity * (t_index * dt)
            way = float(np.linalg.norm(q - a) + np.linalg.norm(a - goal))
            length = max(length, way) if key else way
            key.append((o, row.side))
    return length, tuple(key)


def recheck_faces(obstacles, goal, dt, k, x, X, faces, choice="goal_aware") -> bool:
    """Attach faces where a plan's segments enter an obstacle; whether any changed.

    ``x`` the absolute state x[k] (F, 2), ``X`` the shifted plan (F, P, 2) (positions
    minus ``goal``), ``faces`` per obstacle ``{time index: face}`` (updated). In each
    obstacle's frame (``q - v t``) the segments x[k]→q[k+1]→…→q[k+P] are tested
    (:func:`segments_to_guard`); a segment ending at time t gets :func:`guard_face`
    (``choice`` as in :func:`choose_face`, a silhouette line on the side of the rows
    of t - 1 or t if they are lines; turned except from x[k], which no row moves: the
    swept rows keep both ends of a later segment on the free side of its line).
    """
    P = X.shape[1]
    Q = np.concatenate([x[None, :, 0], (X[..., 0] + goal[:, None]).T])  # (P+1, F)
    times = (k + np.arange(P + 1)) * dt
    changed = False
    for o, ob in enumerate(obstacles):
        rel = Q - times[:, None] * ob.velocity
        for i in np.flatnonzero(segments_to_guard(ob, rel)):
            previous = _previous(faces[o].get(k + i), faces[o].get(k + 1 + i))
            g = goal - times[i + 1] * ob.velocity
            face = guard_face(
                ob, rel[i], rel[i + 1], g, choice=choice, previous=previous, turn=i > 0
            )
            if faces[o].get(k + 1 + i) != face:
                faces[o][k + 1 + i] = face
                changed = True
    return changed
