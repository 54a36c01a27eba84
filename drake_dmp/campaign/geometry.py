"""What a 2-D run did to its obstacles: depth at samples and between them, distances, a free path.

Obstacles are :class:`~drake_dmp.online.obstacles.Polytope` s (``N q ≤ b``, unit outward
normals) translating with constant velocity v, so in the obstacle's frame (``p = q - v t``)
it is fixed and the straight segment between two samples stays straight. Depth is
``min_h (b_h - n_hᵀ p)``: positive inside (the distance to the boundary), ≤ 0 outside.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from drake_dmp.online.obstacles import Polytope, sample_depths, segment_depths

#: A sample or segment penetrates when it is deeper than this inside an obstacle (the
#: project's row tolerance).
PENETRATION_TOL = 1e-6

__all__ = [
    "PENETRATION_TOL",
    "free_path",
    "polygon_signed_distance",
    "sample_depths",
    "segment_depths",
]


def polygon_signed_distance(vertices: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Euclidean signed distance (K,) of points (K, 2) to a convex polygon (V, 2), ccw.

    Outside: the distance to the nearest edge; inside: minus it.
    """
    a = vertices
    b = np.roll(vertices, -1, axis=0)
    ab = b - a  # (V, 2)
    ap = points[:, None, :] - a[None]  # (K, V, 2)
    t = np.clip(np.einsum("kvi,vi->kv", ap, ab) / np.einsum("vi,vi->v", ab, ab), 0.0, 1.0)
    d = np.linalg.norm(ap - t[..., None] * ab[None], axis=-1).min(axis=1)
    cross = ab[None, :, 0] * ap[..., 1] - ab[None, :, 1] * ap[..., 0]  # > 0: left of edge
    inside = np.all(cross >= 0, axis=1)
    return np.where(inside, -d, d)


def free_path(
    start: np.ndarray,
    goal: np.ndarray,
    polygons: list[tuple[np.ndarray, np.ndarray]],
    t: float,
    *,
    cell: float,
) -> bool:
    """Whether start and goal are connected around the polygons placed at time ``t``.

    Args:
        start: (2,) start position.
        goal: (2,) goal position.
        polygons: ``(vertices (V, 2) at t = 0, velocity (2,))`` per obstacle.
        t: Time at which the obstacles are placed.
        cell: Cell size of the occupancy grid over the box around everything; a cell is
            blocked when its centre is within half a cell diagonal inside an obstacle's
            faces; 4-connected components. Gaps narrower than about a cell count as closed.
    """
    placed = [np.asarray(v, float) + t * np.asarray(vel, float) for v, vel in polygons]
    pts = np.array([start, goal], dtype=float)
    every = np.vstack([pts, *placed])
    lo, hi = every.min(axis=0) - 0.1, every.max(axis=0) + 0.1
    nx, ny = np.ceil((hi - lo) / cell).astype(int) + 1
    xs = lo[0] + cell * np.arange(nx)
    ys = lo[1] + cell * np.arange(ny)
    grid = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
    blocked = np.zeros(len(grid), dtype=bool)
    grow = cell * np.sqrt(0.5)
    for vertices in placed:
        ob = Polytope.from_vertices_2d(vertices)
        blocked |= np.min(ob.offsets + grow - grid @ ob.normals.T, axis=1) > 0
    labels, _ = ndimage.label(~blocked.reshape(nx, ny))
    a, b = (tuple(np.round((p - lo) / cell).astype(int)) for p in pts)
    return bool(labels[a] != 0 and labels[a] == labels[b])
