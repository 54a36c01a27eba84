"""Polytope constructors at their edges: flat and thin point sets, improper rotations, embed.

References: SciPy's Delaunay triangulation for membership of a hull, and explicit boxes.
"""

import numpy as np
import pytest
from scipy.spatial import Delaunay
from scipy.spatial.transform import Rotation

from drake_dmp.online.obstacles import Polytope

CUBE = np.array(np.meshgrid([0.0, 1.0], [0.0, 1.0], [0.0, 1.0])).reshape(3, -1).T


def _slab(thickness: float, seed: int = 0) -> np.ndarray:
    """12 points on a randomly rotated and shifted plane, ``thickness`` off it."""
    rng = np.random.default_rng(seed)
    P = np.column_stack([rng.normal(size=(12, 2)), thickness * rng.normal(size=12)])
    return P @ np.linalg.qr(rng.normal(size=(3, 3)))[0] + 5.0


def _same_membership(P: Polytope, points: np.ndarray, n: int = 2000) -> None:
    rng = np.random.default_rng(1)
    lo, hi = points.min(axis=0), points.max(axis=0)
    Q = lo + rng.uniform(-0.2, 1.2, (n, points.shape[1])) * (hi - lo)
    np.testing.assert_array_equal(P.contains(Q), Delaunay(points).find_simplex(Q) >= 0)


@pytest.mark.parametrize(
    ("points", "match"),
    [
        (np.outer(np.linspace(0, 1, 5), [1.0, 2.0, 3.0]), "points must span 3 dimensions"),
        (np.c_[np.random.default_rng(0).random((9, 2)), np.zeros(9)], "must span 3 dimensions"),
        (_slab(1e-10), "must span 3 dimensions"),  # before: 2-3 faces, an unbounded set
        (_slab(1e-9), "must span 3 dimensions"),  # before: accepted, but vertices() failed
        (_slab(1e-14), "must span 3 dimensions"),
        (np.vstack([np.eye(3)] * 3), "must span 3 dimensions"),  # 9 rows, 3 distinct points
        (np.ones((5, 3)), "must span 3 dimensions"),
        (np.eye(3), r"points must have shape \(K >= F \+ 1, F >= 2\); got \(3, 3\)"),
        (np.array([[0.0], [1.0]]), r"F >= 2\); got \(2, 1\)"),
        (np.vstack([CUBE, [np.nan, 0, 0]]), r"must be finite; got \[nan, 0.0, 0.0\] at row 8"),
    ],
)  # fmt: skip
def test_from_points_rejects_flat_and_bad_sets(points, match):
    with pytest.raises(ValueError, match=match):
        Polytope.from_points(points)


def test_from_points_type_errors():
    with pytest.raises(TypeError, match="points must be an array of real numbers; got str"):
        Polytope.from_points("cube")
    with pytest.raises(TypeError, match="points must be an array of real numbers; got NoneType"):
        Polytope.from_points(None)


@pytest.mark.parametrize("thickness", [1e-7, 1e-6, 1e-3])
def test_thin_but_resolvable_sets_are_exact_hulls(thickness):
    points = _slab(thickness)
    P = Polytope.from_points(points)
    assert np.all(P.contains(points, tol=1e-12))
    _same_membership(P, points)


@pytest.mark.parametrize(
    "transform",
    [
        lambda X: X,
        lambda X: np.vstack([X, X, X[::-1]]),  # duplicates
        lambda X: 1e-9 * X,  # nm
        lambda X: 1e9 * X,
        lambda X: X + 1e6,  # a far origin
        lambda X: np.vstack([X, [[0.5, 0.5, 1.0 + 1e-12]]]),  # a point on a face, to rounding
    ],
)
def test_cube_hull_is_six_faces_whatever_the_units(transform):
    points = transform(CUBE)
    P = Polytope.from_points(points)
    assert P.n_faces == 6
    lo, hi = points.min(axis=0), points.max(axis=0)
    box = Polytope.box(lo, hi)
    np.testing.assert_allclose(np.sort(P.vertices(), axis=0), np.sort(box.vertices(), axis=0),
                               rtol=0, atol=1e-9 * float(np.max(hi - lo)))  # fmt: skip


def test_random_hulls_match_delaunay_in_four_dimensions():
    points = np.random.default_rng(3).normal(size=(25, 4))
    _same_membership(Polytope.from_points(points), points, n=80)


def test_vertices_of_a_too_thin_polytope_is_a_value_error():
    """A wedge 1e-10 thick: the Chebyshev LP finds an interior, Qhull cannot use it."""
    N = np.array([[0, 1e-9, 1], [0, 1e-9, -1], [0, -1e-9, 1], [0, -1e-9, -1], *np.eye(3)[:2],
                  *-np.eye(3)[:2]])  # fmt: skip
    wedge = Polytope(N, np.r_[np.full(4, 1e-10), np.ones(4)])
    with pytest.raises(
        ValueError,
        match="vertices need a bounded polytope with an interior Qhull can resolve; this one is un",
    ):
        wedge.vertices()  # before: scipy's QhullError


# -- oriented_box --------------------------------------------------------------------------------
def test_improper_rotation_gives_the_same_box():
    R = Rotation.from_rotvec([0.3, -1.1, 0.4]).as_matrix()
    M = R @ np.diag([1.0, 1.0, -1.0])  # det -1
    assert np.linalg.det(M) == pytest.approx(-1.0)
    c, a = np.array([0.1, 0.2, 0.3]), np.array([0.5, 0.2, 0.1])
    proper = Polytope.oriented_box(c, a, R)
    mirrored = Polytope.oriented_box(c, a, M)
    rng = np.random.default_rng(0)
    Q = c + rng.uniform(-0.7, 0.7, (5000, 3))
    np.testing.assert_array_equal(proper.contains(Q), mirrored.contains(Q))
    np.testing.assert_allclose(mirrored.normals[2], M[:, 2])  # face order follows R
    corners = (
        c + np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * a @ R.T
    )
    np.testing.assert_allclose(np.sort(mirrored.vertices(), axis=0), np.sort(corners, axis=0),
                               atol=1e-12)  # fmt: skip


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"rotation": 1.01 * np.eye(3)}, ValueError, r"max \|RᵀR - I\| = 0.0201"),
        ({"rotation": np.eye(3) + 1e-8}, ValueError, r"orthonormal \(3, 3\) matrix"),
        ({"rotation": np.eye(2)}, ValueError, r"rotation must have shape \(3, 3\)"),
        ({"rotation": np.full((3, 3), np.nan)}, ValueError, "rotation must be finite"),
        ({"rotation": "identity"}, TypeError, "rotation must be an array of real numbers"),
        ({"center": [np.nan, 0.0, 0.0]}, ValueError, "center must be finite"),
        ({"center": 0.0}, ValueError, r"center must have 1 dimension\(s\)"),
        ({"half_extents": [np.inf, 1, 1]}, ValueError, r"must be 3 positive numbers \(finite\)"),
        ({"half_extents": [1.0, 0.0, 1.0]}, ValueError, "half_extents must be 3 positive numbers"),
        ({"half_extents": [[1, 1, 1]]}, ValueError, "half_extents must be 3 positive numbers"),
    ],
)  # fmt: skip
def test_oriented_box_errors(kwargs, error, match):
    args = {"center": np.zeros(3), "half_extents": np.ones(3)} | kwargs
    with pytest.raises(error, match=match):
        Polytope.oriented_box(args.pop("center"), args.pop("half_extents"), **args)


# -- embed ---------------------------------------------------------------------------------------
BOX = Polytope.oriented_box([0.0, 0.0, 0.0], [1.0, 2.0, 3.0])


def test_embed_places_the_coordinates_it_is_given():
    lifted = BOX.embed(3, [2, 0, 1])  # q[2] is the box's first axis, q[0] its second, ...
    rng = np.random.default_rng(0)
    Q = rng.uniform(-4, 4, (3000, 3))
    np.testing.assert_array_equal(lifted.contains(Q), BOX.contains(Q[:, [2, 0, 1]]))
    six = BOX.embed(6.0, np.array([3.0, 4.0, 5.0]))  # integral floats are integers
    P = rng.uniform(-4, 4, (3000, 6))
    np.testing.assert_array_equal(six.contains(P), BOX.contains(P[:, 3:]))


@pytest.mark.parametrize(
    ("dim", "indices", "error", "match"),
    [
        (6, [0.5, 1, 2], ValueError, r"got \[0.5, 1.0, 2.0\]"),  # before: read as [0, 1, 2]
        (6, [0, 1, np.nan], ValueError, "distinct coordinates in \\[0, 6\\) \\(integers\\)"),
        (6, [[0, 1, 2]], ValueError, r"got \[\[0, 1, 2\]\]"),
        (6, [0, 0, 1], ValueError, r"got \[0, 0, 1\]"),
        (6, [0, 1, 6], ValueError, r"got \[0, 1, 6\]"),
        (6, [True, False, True], TypeError, "indices must be 3 distinct coordinates"),
        (6, "abc", TypeError, "indices must be 3 distinct coordinates"),
        (6, None, TypeError, "got None"),
        (6.5, [0, 1, 2], ValueError, "dim must be an integer >= 3; got 6.5"),
        ("6", [0, 1, 2], TypeError, "dim must be an integer >= 3; got str"),
        (2, [0, 1, 2], ValueError, "dim must be an integer >= 3; got 2"),
    ],
)
def test_embed_errors(dim, indices, error, match):
    with pytest.raises(error, match=match):
        BOX.embed(dim, indices)


@pytest.mark.parametrize(
    ("distance", "error"), [("a", TypeError), (None, TypeError), (True, TypeError),
                            ([1.0, 2.0], TypeError), (np.nan, ValueError), (-1.0, ValueError)]
)  # fmt: skip
def test_inflated_checks_its_distance(distance, error):
    with pytest.raises(error, match="distance must be a finite number >= 0"):
        BOX.inflated(distance)


# -- units: the same square at any size and distance from the origin ----------------------------
UNIT_SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


@pytest.mark.parametrize("size", [1e-30, 1e-10, 1e-3, 1.0, 1e6, 1e100])
@pytest.mark.parametrize("shift", [0.0, 3.0, -1e9])
def test_vertices_do_not_depend_on_the_units(size, shift):
    """Before: a 1e-10 square had 1 vertex (duplicates merged within 1e-9 absolute) and a
    1e-14 one was 'flat' (the Chebyshev LP's 1e-7 tolerance at the origin's scale)."""
    corners = size * (UNIT_SQUARE + shift)
    V = Polytope.from_points(corners).vertices()
    assert len(V) == 4
    np.testing.assert_allclose(
        np.sort(V, axis=0), np.sort(corners, axis=0), rtol=0, atol=1e-12 * size * (1 + abs(shift))
    )


@pytest.mark.parametrize("far", [1e3, 1e12, 1e15])
def test_a_polytope_far_from_the_origin_is_not_empty(far):
    """Before: faces 1e12 from the origin were 'normals/offsets describe an empty set' (the
    least-distance NNLS residual fell below its 1e-12 test as 1 / distance)."""
    box = Polytope.box([far, far], [far + 0.25 * far, far + 0.5 * far])
    np.testing.assert_allclose(box.signed_distance(np.zeros(2)), far * np.sqrt(2.0), rtol=1e-12)
    np.testing.assert_allclose(box.closest_point(np.zeros(2)), [far, far], rtol=1e-12)


def test_signed_distance_of_a_far_point_scales_with_it():
    sq = Polytope.from_points(UNIT_SQUARE)
    for d in (1e-3, 1.0, 1e8, 1e14):
        np.testing.assert_allclose(sq.signed_distance(np.array([1.0 + d, 0.5])), d, rtol=1e-9)
