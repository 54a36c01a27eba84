"""Clusters of touching obstacles, gone round as one: their convex hull (2-D).

Two convex obstacles that overlap, or leave between them a gap narrower than
:data:`GAP` (after both are inflated by the controller's margin), close the way between
them: the notch where they meet is a trap for a controller that goes round each one
separately (a silhouette line of one obstacle, or a face of it with the goal on its free
side, leads into the notch, where the other obstacle's face stops the state). Such
obstacles are grouped (transitively: a chain of touching obstacles is one cluster) and
the face choice of :mod:`drake_dmp.online.mpc.faces` (the goal-aware face and the
silhouette lines) is made on the cluster's convex hull instead of on the obstacle alone.

Safety is that of the obstacles themselves: an obstacle of a cluster still gets a row at
exactly the times its own ray cast (16) hits it, and that row is a face of the hull
(:class:`HullFace`) or a supporting line of the hull; every member lies in the hull, so on
that line's obstacle side, and the row keeps the state out of it as the member's own face
would. The hull is only used for predicted states outside it; for a state in the notch
(inside the hull, outside every member) each member's own choice is kept.

Moving obstacles: only obstacles with the same velocity (both static, or translating
together) are grouped: their gap never changes and their hull translates with them, so
its rows are those of a moving obstacle (``nᵀq ≥ b + nᵀv t``). Obstacles with different
velocities are never grouped (their gap changes with time; a hull fixed in one frame
would not contain the other); each keeps its own choice, as before clusters existed.
Obstacles of other dimensions than 2, or unbounded ones, are not grouped either.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from drake_dmp.model import checks
from drake_dmp.online.obstacles import Polytope, checked_obstacles

#: Obstacles closer than this (task units; the planar scenarios' starts are on the unit
#: circle) after inflation by the margin are one cluster: touching up to rounding. A wider
#: slit stays open: without clusters the state passed slits of 2-10 mm at the apex of a V
#: of two bars on its path, and of 5-15 mm with the V turned by 17-34 degrees
#: (tests/test_obstacle_clusters.py runs the 2 mm one); with 0.02 instead, 2 of the 38
#: replayed campaign trials with a 1-20 mm gap that had reached the goal stopped
#: (``obstacle_2d_10k`` trials 1871 and 2929, BLOCKED) and none gained.
GAP = 1e-3
#: Velocities equal within this (per s) count as the same (obstacles moving together).
SAME_VELOCITY = 1e-12


class HullFace(NamedTuple):
    """A face ``nᵀq ≥ b`` of a cluster's hull used as a member's row (obstacle at t = 0).

    ``normal`` (unit, outward) and ``offset`` b as a face's; a moving cluster's row at t
    is ``nᵀq ≥ b + nᵀv t``. Unlike a :class:`~drake_dmp.online.mpc.faces.Support` it is
    no silhouette line (it is not turned and no detour is measured along it).
    """

    normal: tuple[float, ...]
    offset: float


@dataclass(frozen=True)
class Cluster:
    """Obstacles gone round as one.

    Attributes:
        members: Indices (sorted, at least two) of the obstacles in the cluster.
        hull: Their convex hull at t = 0, with their common velocity.
    """

    members: tuple[int, ...]
    hull: Polytope


#: A state deeper inside a hull than this is in it (rows are met within 1e-6: on a face).
INSIDE = 1e-6


def obstacle_gap(a: Polytope, b: Polytope) -> float:
    """The distance between two bounded obstacles at t = 0 (≤ 0: they overlap or touch).

    The signed distance of the origin to the Minkowski difference ``a - b`` (the hull of
    the vertices' pairwise differences): outside, the distance between the sets; inside,
    minus the depth of their overlap along its shallowest direction.
    """
    D = a.vertices()[:, None, :] - b.vertices()[None, :, :]
    return float(Polytope.from_points(D.reshape(-1, a.dim)).signed_distance(np.zeros(a.dim)))


def obstacle_clusters(
    obstacles: Sequence[Polytope], *, margin: float = 0.0, gap: float = GAP
) -> tuple[Cluster, ...]:
    """The clusters of ``obstacles`` (module docstring): pairs closer than ``gap + 2 margin``.

    Only 2-D, bounded obstacles with the same velocity are grouped; a cluster is a
    connected group of such pairs. Obstacles alone are in no cluster.

    Raises:
        TypeError: For obstacles that are not a sequence of Polytope, or a non-real
            ``margin`` or ``gap``.
        ValueError: For obstacles of mixed dimensions, or a negative ``margin`` or ``gap``.
    """
    obstacles = checked_obstacles(obstacles)
    margin = checks.real_number("margin", margin, minimum=0.0)
    gap = checks.real_number("gap", gap, minimum=0.0)
    n = len(obstacles)
    vertices = [_vertices(ob) for ob in obstacles]
    parent = list(range(n))

    def root(i: int) -> int:
        while parent[i] != i:
            i = parent[i]
        return i

    for i in range(n):
        for j in range(i + 1, n):
            if vertices[i] is None or vertices[j] is None:
                continue
            dv = obstacles[i].velocity - obstacles[j].velocity
            if np.max(np.abs(dv)) > SAME_VELOCITY:
                continue
            if obstacle_gap(obstacles[i], obstacles[j]) < gap + 2.0 * margin:
                parent[root(j)] = root(i)
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(root(i), []).append(i)
    clusters = []
    for members in groups.values():
        if len(members) > 1:
            points = np.vstack([vertices[i] for i in members])
            hull = Polytope.from_vertices_2d(points, velocity=obstacles[members[0]].velocity)
            clusters.append(Cluster(tuple(members), hull))
    return tuple(sorted(clusters, key=lambda c: c.members))


def clusters_outside(clusters: Sequence[Cluster], q: np.ndarray, t: float) -> tuple[Cluster, ...]:
    """The clusters whose hull (at time t) does not contain q (F,) deeper than :data:`INSIDE`.

    A state already in the notch (inside the hull, outside every member: a start there,
    or a fallback step's) keeps each member's own rows: the hull's would have to move it
    out of the notch at once.
    """
    return tuple(c for c in clusters if not c.hull.at_time(t).contains(q, tol=-INSIDE))


def _vertices(ob: Polytope) -> np.ndarray | None:
    """The vertices of a 2-D bounded obstacle, None for any other."""
    if ob.dim != 2:
        return None
    try:
        return ob.vertices()
    except ValueError:  # unbounded or flat
        return None
