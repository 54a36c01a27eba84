"""The rows of clustered obstacles: the face choice made on the cluster's hull.

For obstacles grouped by :func:`~drake_dmp.online.clusters.obstacle_clusters` (they
overlap or nearly touch) the goal-aware face and the silhouette lines of
:mod:`drake_dmp.online.mpc.faces` are chosen on the cluster's convex hull, so the state
goes round the cluster as one instead of into the notch between its members. Used by
:class:`~drake_dmp.online.mpc.DmpMpc` after the per-obstacle choice, while the current
state is outside the hull (:func:`~drake_dmp.online.clusters.clusters_outside`):

- **At the cast** (:func:`attach_hull_rows`): a member whose own ray (16) hits it, and the
  cluster's first member when the ray hits the hull, get the hull's row instead of their
  own (a :class:`~drake_dmp.online.clusters.HullFace` or a
  :class:`~drake_dmp.online.mpc.faces.Support` line of the hull). A member the ray misses
  keeps no row, as before; a state inside a member keeps the members' own rows.
- **At the re-check** (:func:`recheck_hulls`): a plan segment that enters the hull (the
  notch included) at a time gets the hull's guard row (as
  :func:`~drake_dmp.online.mpc.faces.guard_face`, on the hull) on the first member.

Every such row is a supporting line of the hull, so each member is on its obstacle side:
it keeps the state out of the member as the member's own face did, and a member whose ray
hits still has a row at that time (none loses one).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from drake_dmp.online.clusters import Cluster, HullFace
from drake_dmp.online.mpc.faces import (
    _LINES,
    ON_FACE,
    Support,
    _goal_aware,
    _previous,
    _silhouette_row,
    guard_face,
    segments_to_guard,
)
from drake_dmp.online.obstacles import Polytope, ray_cast


def attach_hull_rows(
    obstacles: Sequence[Polytope],
    clusters: Sequence[Cluster],
    t_index: int,
    dt: float,
    x: np.ndarray,
    goal: np.ndarray,
    faces: Sequence[dict],
    choice: str,
) -> None:
    """Replace the rows at ``t_index`` of the clusters' members by the hull's (module doc).

    ``x`` the absolute state [q, q̇] (2, 2) predicted for ``t_index``, ``faces`` per
    obstacle ``{time index: row}`` as :func:`~drake_dmp.online.mpc.faces.cast_faces`
    left them (updated).
    """
    if choice == "paper":
        return
    t = t_index * dt
    placed = [ob.at_time(t) for ob in obstacles]
    q = x[:, 0]
    for c in clusters:
        if any(placed[j].contains(q, tol=-ON_FACE) for j in c.members):
            continue
        hull = c.hull.at_time(t)
        others = [p for j, p in enumerate(placed) if j not in c.members and choice in _LINES]
        for o in c.members:
            if t_index not in faces[o] and o != c.members[0]:
                continue  # its ray missed it: no row, as before
            previous = _previous(faces[o].get(t_index - 1), faces[o].get(t_index))
            row = _hull_row(hull, q, x[:, 1] - hull.velocity, goal, choice, previous, t, others)
            if row is not None:
                faces[o][t_index] = row


def recheck_hulls(
    clusters: Sequence[Cluster],
    goal: np.ndarray,
    dt: float,
    k: int,
    x: np.ndarray,
    X: np.ndarray,
    faces: Sequence[dict],
    choice: str,
) -> bool:
    """Attach the hull's guard row where a plan's segment enters a hull; whether any changed.

    Arguments as :func:`~drake_dmp.online.mpc.faces.recheck_faces` (``X`` the plan minus
    the goal); the row goes to the cluster's first member at the time the segment ends.
    """
    if choice == "paper":
        return False
    P = X.shape[1]
    Q = np.concatenate([x[None, :, 0], (X[..., 0] + goal[:, None]).T])
    times = (k + np.arange(P + 1)) * dt
    changed = False
    for c in clusters:
        hull, lead = c.hull, c.members[0]
        rel = Q - times[:, None] * hull.velocity
        for i in np.flatnonzero(segments_to_guard(hull, rel)):
            if hull.contains(rel[i], tol=-ON_FACE):
                continue  # a segment from inside the hull: the members' own rows
            previous = _previous(faces[lead].get(k + i), faces[lead].get(k + 1 + i))
            g = goal - times[i + 1] * hull.velocity
            row = guard_face(
                hull, rel[i], rel[i + 1], g, choice=choice, previous=previous, turn=i > 0
            )
            row = _as_row(hull, row, 0.0)
            if faces[lead].get(k + 1 + i) != row:
                faces[lead][k + 1 + i] = row
                changed = True
    return changed


def _hull_row(hull, q, qdot, goal, choice, previous, t, others) -> HullFace | Support | None:
    """A member's row chosen on the hull (at t) as for one obstacle (None: the ray misses)."""
    hit = ray_cast(hull, q, qdot)
    if hit is None:
        return None
    face = _goal_aware(hull, q, goal, hit.face)
    row = _silhouette_row(hull, q, goal, face, choice, previous, t, others=others)
    return _as_row(hull, row, t)


def _as_row(hull: Polytope, row, t: float) -> HullFace | Support:
    """A hull face index as a :class:`HullFace` (offset at t = 0; ``hull`` at t), or the line."""
    if isinstance(row, Support):
        return row
    n = hull.normals[row]
    return HullFace((float(n[0]), float(n[1])), float(hull.offsets[row] - n @ hull.velocity * t))
