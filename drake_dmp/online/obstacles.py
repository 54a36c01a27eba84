"""Convex polytope obstacles (H-representation) in any dimension, and the ray cast (16).

Notation (F = dimension, H = number of faces):

- Here an obstacle is ``O = {q ∈ R^F : n_hᵀ q ≤ b_h, h = 1..H}`` with unit *outward* normals
  ``normals`` (H, F) and ``offsets`` b (H,). The face residual ``r_h(q) = n_hᵀ q - b_h`` is
  positive on the free side of face h.
- The paper (Sec. 5.3, eqs. 15/16) writes the same obstacle with *inward* normals ``h_h`` and
  offsets ``e_h`` as ``O = {q : h_hᵀ q + e_h ≥ 0}``, and a state constraint as
  ``hᵀ q + e ≤ 0`` (the allowed side). The mapping is ``h_h = -n_h``, ``e_h = b_h``
  (:meth:`Polytope.paper_form`), so the constraint ``hᵀq + e ≤ 0`` from face h reads
  ``n_hᵀ q ≥ b_h``: q stays on the outer side of that face's hyperplane.
- A moving obstacle translates with constant velocity v: ``O(t) = O + v t``. In its frame
  (``p = q - v t``) it is fixed and the straight segment between two samples stays
  straight; the depth of a point is ``min_h (b_h - n_hᵀ p)``: positive inside (the distance
  to the boundary), ≤ 0 outside (:func:`sample_depths`, :func:`segment_depths`).
"""

from __future__ import annotations

import logging
import math
import numbers
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize as so
from scipy.spatial import ConvexHull, HalfspaceIntersection

from drake_dmp.model import checks

logger = logging.getLogger(__name__)

_PARALLEL_TOL = 1e-12  # |n·d| / |d| below this is treated as a ray parallel to the face


@dataclass(frozen=True)
class Polytope:
    """Convex polytope ``{q : normals @ q <= offsets}`` (optionally moving).

    Normals are normalised on construction (offsets scaled with them), so any positive
    multiple of a face's inequality is accepted.

    Attributes:
        normals: (H, F) unit outward normals.
        offsets: (H,) offsets b: face h is the hyperplane ``n_hᵀ q = b_h``.
        velocity: (F,) constant velocity of the obstacle; the polytope as given is its
            position at t = 0 (see :meth:`at_time`). Zeros for a static obstacle.
    """

    normals: np.ndarray
    offsets: np.ndarray
    velocity: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        """Validate shapes, normalise the normals and check that the set is not empty."""
        N = np.atleast_2d(checks.floats("normals", self.normals))
        b = checks.floats("offsets", self.offsets).reshape(-1)
        if N.ndim != 2 or N.shape[0] == 0 or N.shape[0] != b.shape[0]:
            raise ValueError(
                f"normals must have shape (H, F) and offsets (H,); got {N.shape} and {b.shape}"
            )
        if not (np.all(np.isfinite(N)) and np.all(np.isfinite(b))):
            raise ValueError("normals and offsets must be finite")
        norms = np.linalg.norm(N, axis=1)
        if np.any(norms < 1e-12):
            raise ValueError(
                f"normals must be non-zero; got zero rows {np.flatnonzero(norms < 1e-12)}"
            )
        v = self.velocity
        v = np.zeros(N.shape[1]) if v is None else checks.floats("velocity", v)
        if v.shape != (N.shape[1],):
            raise ValueError(f"velocity must have shape ({N.shape[1]},); got {v.shape}")
        if not np.all(np.isfinite(v)):
            raise ValueError(f"velocity must be finite; got {v.tolist()}")
        object.__setattr__(self, "normals", N / norms[:, None])
        object.__setattr__(self, "offsets", b / norms)
        object.__setattr__(self, "velocity", v.copy())
        for arr in (self.normals, self.offsets, self.velocity):
            arr.setflags(write=False)
        if _least_distance(self.normals, self.offsets, np.zeros(self.dim)) is None:
            raise ValueError("normals/offsets describe an empty set")

    # -- constructors ---------------------------------------------------------------------
    @classmethod
    def from_vertices_2d(
        cls, vertices: np.ndarray, *, velocity: np.ndarray | None = None
    ) -> Polytope:
        """Convex hull of 2-D points; faces ordered counter-clockwise (face i: v_i → v_i+1).

        Args:
            vertices: (K, 2) points, K ≥ 3, not all collinear. Interior points are dropped.
            velocity: Optional (2,) constant velocity.
        """
        V = checks.floats("vertices", vertices)
        if V.ndim != 2 or V.shape[1] != 2 or V.shape[0] < 3:
            raise ValueError(f"vertices must have shape (K >= 3, 2); got {V.shape}")
        try:
            hull = ConvexHull(V)
        except Exception as exc:  # QhullError: collinear or degenerate
            raise ValueError(f"vertices must span a 2-D area; got {V.tolist()}") from exc
        P = V[hull.vertices]  # counter-clockwise
        edges = np.roll(P, -1, axis=0) - P
        normals = np.column_stack([edges[:, 1], -edges[:, 0]])  # outward for ccw
        offsets = np.einsum("ij,ij->i", normals, P)
        return cls(normals, offsets, velocity)

    @classmethod
    def from_points(cls, points: np.ndarray, *, velocity: np.ndarray | None = None) -> Polytope:
        """Convex hull of points in any dimension F ≥ 2 (Qhull); coplanar facets are merged.

        Qhull triangulates the hull's facets (a cube's 6 faces come out as 12 triangles);
        facets with the same plane become one face, so every face of the result is a
        distinct plane. The hull is computed on the points centred and scaled to unit size
        (so the result does not depend on the units or on a far-away origin). Facets merge
        when their normals agree within 1e-9 and every vertex of one lies within 1e-9 (of
        the point cloud's size) of the other's plane. Duplicate and interior points are
        dropped.

        A set flatter than that (its largest inscribed ball at most 1e-9 of its size, e.g.
        points on a plane in 3-D up to 1e-9 of their size) has no reliable hull: merging
        its nearly parallel facets would change its shape by far more than the tolerance,
        and Qhull cannot find its vertices. So the result is checked (:meth:`vertices` must
        succeed, they must lie on the hull and every point in the result, within 1e-7 of
        the size) and such a set is an error.

        Args:
            points: (K, F) points spanning F dimensions (K ≥ F + 1 distinct points, not all
                on one hyperplane); interior points are dropped.
            velocity: Optional (F,) constant velocity.

        Raises:
            TypeError: For non-numeric points.
            ValueError: For a wrong shape, non-finite points, or points on (or numerically
                on) a lower-dimensional subspace.
        """
        V = checks.floats("points", points)
        if V.ndim != 2 or V.shape[1] < 2 or V.shape[0] < V.shape[1] + 1:
            raise ValueError(f"points must have shape (K >= F + 1, F >= 2); got {V.shape}")
        if not np.all(np.isfinite(V)):
            bad = np.argwhere(~np.isfinite(V))[0]
            raise ValueError(f"points must be finite; got {V[bad[0]].tolist()} at row {bad[0]}")
        flat = ValueError(
            f"points must span {V.shape[1]} dimensions; got {len(V)} points on (or too close "
            "to resolve to) a lower-dimensional subspace"
        )
        center = 0.5 * (V.min(axis=0) + V.max(axis=0))
        size = float(np.max(V.max(axis=0) - V.min(axis=0)))
        if size == 0.0:
            raise flat
        X = (V - center) / size
        try:
            hull = ConvexHull(X)
        except Exception as exc:  # QhullError: flat or degenerate point set
            raise flat from exc
        E = _merged_facets(hull)
        ball = _chebyshev_ball(E[:, :-1], -E[:, -1])  # in the unit-size coordinates
        if ball is None or ball[1] <= 1e-9:  # flatter than the merge tolerance
            raise flat
        # n·x + c ≤ 0 with x = (v - center) / size  ⇔  n·v ≤ n·center - c·size
        result = cls(E[:, :-1], E[:, :-1] @ center - E[:, -1] * size, velocity)
        try:  # the merged faces must still describe the hull, with vertices Qhull resolves
            corners = (result.vertices() - center) / size
        except ValueError as exc:  # the merge left an unbounded or flat set, or too thin
            raise flat from exc
        outside = max(
            float(np.max(corners @ hull.equations[:, :-1].T + hull.equations[:, -1])),
            float(np.max(X @ E[:, :-1].T + E[:, -1])),
        )
        if outside > 1e-7:
            raise flat
        return result

    @classmethod
    def oriented_box(
        cls,
        center: np.ndarray,
        half_extents: np.ndarray,
        rotation: np.ndarray | None = None,
        *,
        velocity: np.ndarray | None = None,
    ) -> Polytope:
        """Box ``{c + R y : |y_i| ≤ a_i}`` in any dimension; faces ``[+R e_i..., -R e_i...]``.

        R may be any orthonormal matrix: an improper one (det R = -1, a reflection) gives
        the same box as the rotation with one column negated, since the box is symmetric
        in every axis; only the order of the faces (``+R e_i`` first) follows R.

        Args:
            center: (F,) centre c.
            half_extents: (F,) finite positive half side lengths a.
            rotation: (F, F) orthonormal R whose columns are the box axes (default
                identity); ``max |RᵀR - I| ≤ 1e-9``.
            velocity: Optional (F,) constant velocity.

        Raises:
            TypeError: For non-numeric arguments.
            ValueError: For non-finite or mismatched centre and half extents, non-positive
                half extents, or a rotation of another shape or not orthonormal.
        """
        c = checks.real_array("center", center, ndim=1)
        a = checks.real_array("half_extents", half_extents, finite=False)
        if a.shape != c.shape or not np.all(np.isfinite(a) & (a > 0)):
            raise ValueError(
                f"half_extents must be {c.shape[0]} positive numbers (finite); got {a.tolist()}"
            )
        if rotation is None:
            R = np.eye(c.size)
        else:
            R = checks.real_array("rotation", rotation, shape=(c.size, c.size))
            error = float(np.max(np.abs(R.T @ R - np.eye(c.size))))
            if error > 1e-9:
                raise ValueError(
                    f"rotation must be an orthonormal ({c.size}, {c.size}) matrix "
                    f"(max |RᵀR - I| <= 1e-9); got max |RᵀR - I| = {error:.3g}"
                )
        N = np.vstack([R.T, -R.T])
        return cls(N, N @ c + np.r_[a, a], velocity)

    @classmethod
    def box(
        cls, lower: np.ndarray, upper: np.ndarray, *, velocity: np.ndarray | None = None
    ) -> Polytope:
        """Axis-aligned box ``lower ≤ q ≤ upper`` in any dimension; faces ``[+e_i..., -e_i...]``."""
        lo = checks.floats("lower", lower).reshape(-1)
        hi = checks.floats("upper", upper).reshape(-1)
        if lo.shape != hi.shape or np.any(lo >= hi):
            raise ValueError(f"box needs lower < upper elementwise; got lower={lo}, upper={hi}")
        eye = np.eye(lo.size)
        return cls(np.vstack([eye, -eye]), np.r_[hi, -lo], velocity)

    @classmethod
    def regular_polygon(
        cls,
        center: np.ndarray,
        radius: float,
        n: int,
        *,
        rotation: float = 0.0,
        velocity: np.ndarray | None = None,
    ) -> Polytope:
        """Regular n-gon with circumradius ``radius``; first vertex at angle ``rotation``."""
        if n < 3 or radius <= 0:
            raise ValueError(
                f"regular_polygon needs n >= 3 and radius > 0; got n={n}, radius={radius}"
            )
        c = checks.floats("center", center).reshape(2)
        th = rotation + 2 * np.pi * np.arange(n) / n
        return cls.from_vertices_2d(
            c + radius * np.column_stack([np.cos(th), np.sin(th)]), velocity=velocity
        )

    # -- queries --------------------------------------------------------------------------
    @property
    def dim(self) -> int:
        """Dimension F."""
        return self.normals.shape[1]

    @property
    def n_faces(self) -> int:
        """Number of faces H."""
        return self.normals.shape[0]

    def at_time(self, t: float) -> Polytope:
        """The obstacle translated to time ``t`` (offsets ``b + N v t``), same velocity.

        A static obstacle returns itself. A translate of a valid polytope is valid, so the
        copy skips the construction checks (the extractor calls this every step and face).
        """
        if not isinstance(t, numbers.Real) or isinstance(t, bool) or not math.isfinite(t):
            raise _bad_time(t)
        if not np.any(self.velocity):
            return self
        moved = object.__new__(Polytope)
        offsets = self.offsets + self.normals @ self.velocity * t
        offsets.setflags(write=False)
        for name, value in (("normals", self.normals), ("offsets", offsets)):
            object.__setattr__(moved, name, value)
        object.__setattr__(moved, "velocity", self.velocity)
        return moved

    def vertices(self) -> np.ndarray:
        """The vertices (V, F) of a bounded polytope (scipy's half-space intersection).

        Raises:
            ValueError: If the polytope is unbounded or has no interior.
        """
        ball = _chebyshev_ball(self.normals, self.offsets)
        if ball is None:
            raise ValueError("vertices need a bounded polytope with an interior")
        x0, radius = ball
        try:  # about the centre x0, where Qhull's "clearly inside" test is best conditioned
            shifted = np.column_stack([self.normals, self.normals @ x0 - self.offsets])
            hs = HalfspaceIntersection(shifted, np.zeros(self.dim))
        except Exception as exc:  # QhullError: unbounded, or an interior too thin for Qhull
            raise ValueError(
                "vertices need a bounded polytope with an interior Qhull can resolve; this one "
                "is unbounded or too thin (its largest inscribed ball at the LP's tolerance)"
            ) from exc
        V = hs.intersections  # about x0: rounding relative to the polytope's size
        keep = np.ones(len(V), dtype=bool)
        for i in range(len(V)):  # a vertex where more than F faces meet appears repeatedly
            if keep[i]:
                keep[i + 1 :] &= np.linalg.norm(V[i + 1 :] - V[i], axis=1) > 1e-9 * radius
        return V[keep] + x0

    def inflated(self, distance: float) -> Polytope:
        """Every face moved out by ``distance`` ≥ 0 (offsets ``b + distance``).

        The result contains every point within ``distance`` of the obstacle (the Minkowski
        sum with a ball, whose rounded edges it replaces by sharp ones), so keeping a point
        outside it keeps the point at least ``distance`` from the obstacle: a clearance for
        a robot body around the controlled point, for every face the ray cast (16) picks.
        """
        distance = checks.real_number("distance", distance, minimum=0.0)
        return Polytope(self.normals, self.offsets + distance, self.velocity)

    def embed(self, dim: int, indices) -> Polytope:
        """This obstacle on the coordinates ``indices`` of a ``dim``-dimensional space.

        The lifted set is ``{q ∈ R^dim : q[indices] ∈ self}`` (unbounded along the other
        coordinates): e.g. a 3-D box on the position DoF x, y, z of a six-DoF pose
        ``[x, y, z, r1, r2, r3]``. Distances, ray casts (16) and constraints are those of the
        original obstacle; the constraint normals are zero on the other coordinates.

        Args:
            dim: Dimension of the new space (an integer ≥ F).
            indices: F distinct integer coordinates in ``range(dim)``, in the obstacle's
                order (a sequence of shape (F,); floats such as 0.5 are not rounded).

        Raises:
            TypeError: For a non-integer ``dim`` or non-integer entries of ``indices``.
            ValueError: For ``dim < F``, or indices of another count, repeated or out of
                range.
        """
        dim = checks.integer("dim", dim, minimum=self.dim)
        expected = f"indices must be {self.dim} distinct coordinates in [0, {dim}) (integers)"
        raw = np.asarray(indices, dtype=object if indices is None else None)
        if raw.dtype.kind not in "iuf":  # bools, strings, None, objects
            raise TypeError(f"{expected}; got {raw.tolist()!r}")
        if (
            raw.shape != (self.dim,)
            or not np.all(np.isfinite(raw) & (raw == np.round(raw)))
            or len(set(raw.tolist())) != self.dim
            or np.any(raw < 0)
            or np.any(raw >= dim)
        ):
            raise ValueError(f"{expected}; got {raw.tolist()}")
        idx = raw.astype(int)
        N = np.zeros((self.n_faces, dim))
        N[:, idx] = self.normals
        v = np.zeros(dim)
        v[idx] = self.velocity
        return Polytope(N, self.offsets, v)

    def paper_form(self) -> tuple[np.ndarray, np.ndarray]:
        """The paper's ``(h, e)`` = ``(-normals, offsets)``: obstacle ``{q : h_hᵀq + e_h ≥ 0}``."""
        return -self.normals, self.offsets.copy()

    def face_residuals(self, q: np.ndarray) -> np.ndarray:
        """``n_hᵀ q - b_h`` for (F,) or (K, F) points; > 0 on the free side of face h."""
        q = checks.floats("q", q)
        if q.ndim not in (1, 2) or q.shape[-1] != self.dim:
            raise ValueError(f"q must have shape ({self.dim},) or (K, {self.dim}); got {q.shape}")
        return q @ self.normals.T - self.offsets

    def contains(self, q: np.ndarray, *, tol: float = 0.0) -> bool | np.ndarray:
        """Whether q (F,) or each row of (K, F) lies in the closed obstacle (up to ``tol``)."""
        return np.max(self.face_residuals(q), axis=-1) <= tol

    def closest_point(self, q: np.ndarray) -> np.ndarray:
        """Euclidean projection of a point (F,) onto the obstacle."""
        q = self._point(q)
        y = _least_distance(self.normals, self.offsets, q)
        assert y is not None  # non-empty by construction
        return q + y

    def signed_distance(self, q: np.ndarray) -> float | np.ndarray:
        """Exact Euclidean signed distance of q (F,) or each row of (K, F).

        Outside: the distance to the set (projection by least-distance programming, exact
        active-set NNLS). Inside: ``-(distance to the boundary) = max_h r_h(q) ≤ 0``.
        """
        Q = checks.floats("q", q)
        if Q.ndim == 2:
            return np.array([self.signed_distance(row) for row in Q])
        q = self._point(Q)
        r = self.face_residuals(q)
        if np.max(r) <= 0.0:
            return float(np.max(r))
        return float(np.linalg.norm(self.closest_point(q) - q))

    def _point(self, q) -> np.ndarray:
        q = checks.floats("q", q).reshape(-1)
        if q.shape != (self.dim,):
            raise ValueError(f"q must have shape ({self.dim},); got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise ValueError(f"q must be finite; got {q}")
        return q


def _bad_time(t) -> Exception:
    if isinstance(t, numbers.Real) and not isinstance(t, bool):
        return ValueError(f"t must be a finite time (s); got {t}")
    return TypeError(f"t must be a real number (s); got {type(t).__name__}")


def _least_distance(N: np.ndarray, b: np.ndarray, q: np.ndarray) -> np.ndarray | None:
    """Shortest y with ``N (q + y) ≤ b``, or None if infeasible (Lawson & Hanson, LDP via NNLS).

    LDP: min ‖y‖ s.t. G y ≥ h with G = -N, h = N q - b. Solve NNLS
    min ‖E u - f‖, u ≥ 0, E = [Gᵀ; hᵀ / s], f = e_{F+1}; then r = E u - f and
    y = -s r[:F] / r[F]. Solving for h / s, s = max |h|, makes the infeasibility test
    (‖r‖ < 1e-12) independent of the units and of how far q is (y scales with h).
    """
    G = -N
    h = N @ q - b
    if np.all(h <= 0):
        return np.zeros_like(q)  # already inside
    scale = float(np.abs(h).max())  # y scales with h: solved for h / scale (unit-free)
    E = np.vstack([G.T, h[None, :] / scale])
    f = np.zeros(E.shape[0])
    f[-1] = 1.0
    u, _ = so.nnls(E, f, maxiter=50 * E.shape[1])
    r = E @ u - f
    if np.linalg.norm(r) < 1e-12 or r[-1] == 0.0:
        return None
    return -r[:-1] / r[-1] * scale


def _chebyshev_ball(N: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, float] | None:
    """``(centre, radius)`` of the largest ball in ``{N q ≤ b}`` (an LP), None if unbounded or flat.

    The LP is solved in units of the faces' largest distance from the current centre
    (first the origin, then the centre found, until that distance stops shrinking), so
    its tolerance is relative to the polytope's own size wherever it lies. Flat: a radius
    at most 1e-12 of that distance.
    """
    F = N.shape[1]
    norms = np.linalg.norm(N, axis=1)
    Nn, bn = N / norms[:, None], b / norms
    A = np.column_stack([Nn, np.ones(len(bn))])
    centre, radius, last = np.zeros(F), 0.0, np.inf
    for _ in range(4):
        c = bn - Nn @ centre
        scale = float(np.max(np.abs(c)))
        if not 0.0 < scale < 0.1 * last:
            break
        res = so.linprog(
            np.r_[np.zeros(F), -1.0], A_ub=A, b_ub=c / scale,
            bounds=[(None, None)] * F + [(0.0, None)], method="highs",
        )  # fmt: skip
        if res.status != 0:
            return None
        centre, radius, last = centre + scale * res.x[:F], scale * float(res.x[-1]), scale
    if not radius > 1e-12 * last:
        return None
    return centre, radius


def _merged_facets(hull: ConvexHull, tol: float = 1e-9) -> np.ndarray:
    """Qhull's facet equations ``[n, c]`` (n·x + c ≤ 0 inside) with coplanar facets merged."""
    faces: list[int] = []
    for i, eq in enumerate(hull.equations):
        if not any(
            np.abs(hull.equations[f, :-1] - eq[:-1]).max() < tol
            and np.abs(hull.points[hull.simplices[i]] @ hull.equations[f, :-1]
                       + hull.equations[f, -1]).max() < tol
            for f in faces
        ):  # fmt: skip
            faces.append(i)
    return hull.equations[faces]


@dataclass(frozen=True)
class RayHit:
    """Result of :func:`ray_cast`.

    Attributes:
        xi: Smallest ξ ≥ 0 with ``q + ξ q̇`` in the obstacle (LP 16).
        point: (F,) entry point ``q + ξ q̇``.
        face: Index of the face containing the entry point (for a start inside or on the
            boundary, ξ = 0 and this is the face nearest to q, i.e. of maximal residual).
        h: (F,) the paper's constraint normal, ``h = -n_face`` (unit).
        e: The paper's offset, ``e = b_face``: ``hᵀq + e ≤ 0`` keeps q outside that face.
        start_inside: Whether q itself lies in the closed obstacle (then ξ = 0).
    """

    xi: float
    point: np.ndarray
    face: int
    h: np.ndarray
    e: float
    start_inside: bool


def checked_obstacles(obstacles, dim: int | None = None) -> tuple[Polytope, ...]:
    """``obstacles`` as a tuple of :class:`Polytope` of one dimension (``dim`` if given).

    Raises:
        TypeError: For a single Polytope or a non-iterable, or an entry that is not a
            Polytope (the message names ``obstacles[i]``).
        ValueError: For an entry of another dimension.
    """
    if isinstance(obstacles, Polytope):
        raise TypeError("obstacles must be a sequence of Polytope; got one Polytope (use [it])")
    if isinstance(obstacles, str) or not isinstance(obstacles, Iterable):
        raise TypeError(f"obstacles must be a sequence of Polytope; got {type(obstacles).__name__}")
    obstacles = tuple(obstacles)
    for i, ob in enumerate(obstacles):
        if not isinstance(ob, Polytope):
            raise TypeError(f"obstacles[{i}] must be a Polytope; got {type(ob).__name__}")
        dim = ob.dim if dim is None else dim
        if ob.dim != dim:
            raise ValueError(f"obstacles[{i}] must be a Polytope of dimension {dim}; got {ob.dim}")
    return tuple(obstacles)


def ray_cast(polytope: Polytope, q: np.ndarray, qdot: np.ndarray) -> RayHit | None:
    """Cast the ray ``q + ξ q̇, ξ ≥ 0`` at the obstacle: LP (16) in closed form (slab method).

    For face h with residual r_h = n_hᵀq - b_h and rate s_h = n_hᵀq̇, the ray is inside the
    half-space for ξ ≥ -r_h/s_h (s_h < 0, entering), ξ ≤ -r_h/s_h (s_h > 0, leaving), and
    never or always when s_h ≈ 0 (parallel: needs r_h ≤ 0). ξ* = max(0, entering bounds),
    feasible iff ξ* ≤ min leaving bounds.

    Args:
        polytope: The obstacle (use ``polytope.at_time(t)`` for a moving one; for a ray in the
            obstacle's frame pass the relative velocity ``q̇ - v``).
        q: (F,) ray origin, e.g. the predicted position q[k+P].
        qdot: (F,) ray direction, e.g. the predicted velocity q̇[k+P].

    Returns:
        The hit, or None when the ray misses (the LP is infeasible).
    """
    q = polytope._point(q)
    d = checks.floats("qdot", qdot).reshape(-1)
    if d.shape != q.shape:
        raise ValueError(f"qdot must have shape {q.shape}; got {d.shape}")
    if not np.all(np.isfinite(d)):
        raise ValueError(f"qdot must be finite; got {d}")
    r = polytope.face_residuals(q)
    s = polytope.normals @ d
    dn = np.linalg.norm(d)
    parallel = np.abs(s) <= _PARALLEL_TOL * max(dn, 1e-300)
    r_max = float(np.max(r))
    if r_max <= 0.0:  # start in the closed obstacle
        face = int(np.argmax(r))
        xi = 0.0
    else:
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -r / s
        enter = (s < 0) & ~parallel
        leave = (s > 0) & ~parallel
        if np.any((r > 0) & ~enter):  # outside a face, parallel to it or moving away
            return None
        t_enter = np.where(enter, t, -np.inf)
        face = int(np.argmax(t_enter))
        xi = max(0.0, float(t_enter[face]))
        t_leave = float(np.min(t[leave])) if np.any(leave) else np.inf
        if xi > t_leave:
            return None
    n = polytope.normals[face]
    return RayHit(
        xi=xi,
        point=q + xi * d,
        face=face,
        h=-n.copy(),
        e=float(polytope.offsets[face]),
        start_inside=r_max <= 0.0,
    )


# -- depth of a motion in a moving obstacle (its frame: p = q - v t) --------------------
def sample_depths(polytope: Polytope, positions: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Depth (K,) of each sample ``positions[k]`` (K, F) in the obstacle at ``times[k]``."""
    p = positions - times[:, None] * polytope.velocity
    return np.min(polytope.offsets - p @ polytope.normals.T, axis=1)


def segment_depths(polytope: Polytope, positions: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Largest depth (K-1,) along each straight segment between consecutive samples.

    ``max_{s∈[0,1]} min_h (a_h - c_h s)`` is a concave piecewise-linear maximum; it is
    attained at s = 0, s = 1 or where two faces' lines cross, so all those are evaluated.
    """
    p = positions - times[:, None] * polytope.velocity
    a = polytope.offsets - p[:-1] @ polytope.normals.T  # (K-1, H)
    c = (p[1:] - p[:-1]) @ polytope.normals.T
    i, j = np.triu_indices(a.shape[1], k=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (a[:, i] - a[:, j]) / (c[:, i] - c[:, j])
    s = np.where(np.isfinite(s) & (s > 0) & (s < 1), s, 0.0)
    s = np.concatenate([np.zeros((len(a), 1)), np.ones((len(a), 1)), s], axis=1)  # (K-1, S)
    g = np.min(a[:, None, :] - c[:, None, :] * s[:, :, None], axis=2)
    return np.max(g, axis=1)
