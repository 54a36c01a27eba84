"""Tests for drake_dmp.online.obstacles: polytopes, signed distance and the ray cast (16)."""

import numpy as np
import pytest
import scipy.optimize as so

from drake_dmp.online.obstacles import Polytope, ray_cast


def lp16(poly, q, qdot):
    """LP (16) in the paper's (h, e) form, solved by HiGHS: min ξ s.t. hᵀ(q + ξ q̇) + e ≥ 0."""
    h, e = poly.paper_form()
    res = so.linprog(
        c=[1.0],
        A_ub=-(h @ qdot)[:, None],
        b_ub=h @ q + e,
        bounds=[(0, None)],
        method="highs",
    )
    return res.x[0] if res.status == 0 else None


def random_polytope(rng, dim):
    """Bounded random polytope: random unit normals around a random center."""
    H = rng.integers(dim + 2, 3 * dim + 5)
    N = rng.standard_normal((H, dim))
    N = np.vstack([N, -N.sum(axis=0, keepdims=True), np.eye(dim), -np.eye(dim)])
    center = rng.standard_normal(dim)
    return Polytope(N, N @ center + rng.uniform(0.3, 1.5, len(N)) * np.linalg.norm(N, axis=1))


def test_box_and_containment_and_paper_form():
    box = Polytope.box([0.0, -1.0, 2.0], [1.0, 1.0, 3.0])
    assert box.dim == 3
    assert box.n_faces == 6
    assert box.contains([0.5, 0.0, 2.5])
    assert not box.contains([1.5, 0.0, 2.5])
    np.testing.assert_array_equal(box.contains(np.array([[0.5, 0, 2.5], [0, 0, 0]])), [True, False])
    h, e = box.paper_form()
    q = np.array([0.5, 0.0, 2.5])
    assert np.all(h @ q + e >= 0)  # inside: every paper inequality hᵀq + e ≥ 0 holds


def test_normals_are_normalised():
    p = Polytope(np.array([[2.0, 0.0], [0.0, 3.0], [-1.0, -1.0]]), np.array([2.0, 3.0, 0.0]))
    np.testing.assert_allclose(np.linalg.norm(p.normals, axis=1), 1.0)
    np.testing.assert_allclose(p.offsets, [1.0, 1.0, 0.0])


def test_from_vertices_ccw_outward():
    sq = Polytope.from_vertices_2d([[1, 1], [0, 0], [1, 0], [0, 1], [0.5, 0.5]])
    assert sq.n_faces == 4  # interior point dropped
    centroid = np.array([0.5, 0.5])
    assert np.all(sq.face_residuals(centroid) < 0)  # outward normals
    tri = Polytope.regular_polygon([1.0, 2.0], 2.0, 6, rotation=0.1)
    assert tri.n_faces == 6
    # inradius of a regular hexagon = R cos(pi/6)
    assert tri.signed_distance([1.0, 2.0]) == pytest.approx(-2.0 * np.cos(np.pi / 6))


def test_signed_distance_box_analytic():
    box = Polytope.box([0.0, 0.0], [2.0, 1.0])
    assert box.signed_distance([3.0, 0.5]) == pytest.approx(1.0)  # face region
    assert box.signed_distance([3.0, 2.0]) == pytest.approx(np.sqrt(2.0))  # vertex region
    assert box.signed_distance([1.0, 0.25]) == pytest.approx(-0.25)  # inside
    assert box.signed_distance([2.0, 0.5]) == pytest.approx(0.0)  # on boundary
    np.testing.assert_allclose(
        box.signed_distance(np.array([[3.0, 0.5], [1.0, 0.25]])), [1.0, -0.25]
    )


@pytest.mark.parametrize("dim", [2, 3, 5])
def test_signed_distance_matches_qp_projection(dim):
    """Outside points against an independent projection (SLSQP); inside against face distances."""
    rng = np.random.default_rng(dim)
    for _ in range(20):
        poly = random_polytope(rng, dim)
        q = rng.standard_normal(dim) * 3.0
        sd = poly.signed_distance(q)
        if poly.contains(q):
            assert sd <= 0
            assert sd == pytest.approx(np.max(poly.face_residuals(q)))
            continue
        res = so.minimize(
            lambda x, q=q: 0.5 * np.sum((x - q) ** 2),
            q,
            jac=lambda x, q=q: x - q,
            constraints=[
                {
                    "type": "ineq",
                    "fun": lambda x, p=poly: p.offsets - p.normals @ x,
                    "jac": lambda x, p=poly: -p.normals,
                }
            ],
            method="SLSQP",
            options={"ftol": 1e-14, "maxiter": 500},
        )
        assert sd == pytest.approx(np.linalg.norm(res.x - q), abs=1e-6)
        x = poly.closest_point(q)
        assert np.max(poly.face_residuals(x)) <= 1e-9


def test_moving_obstacle():
    p = Polytope.box([0.0, 0.0], [1.0, 1.0], velocity=[1.0, -2.0])
    p2 = p.at_time(0.5)
    assert p2.contains([1.25, -0.75])
    assert not p2.contains([0.25, 0.25])
    np.testing.assert_allclose(p2.velocity, [1.0, -2.0])
    assert p2.signed_distance([1.0, -0.5]) == pytest.approx(-0.5)


@pytest.mark.parametrize("dim", [2, 3, 4])
def test_ray_cast_matches_highs_lp(dim):
    rng = np.random.default_rng(100 + dim)
    counts = {"hit": 0, "miss": 0, "inside": 0}
    for _ in range(300):
        poly = random_polytope(rng, dim)
        q = rng.standard_normal(dim) * 3.0
        if rng.random() < 0.1:  # start inside: mean of boundary points, nudged inward
            q = np.mean([poly.closest_point(10 * rng.standard_normal(dim)) for _ in range(5)], 0)
            # (5 points on one face average to a point on it that rounding can put 1e-15
            # outside, where a ray along the face is a miss but HiGHS's 1e-7 says ξ = 0)
            q = 0.999 * q + 0.001 * poly.vertices().mean(axis=0)
        qdot = rng.standard_normal(dim)
        if rng.random() < 0.4:  # aim roughly at the obstacle so that many rays hit
            qdot = poly.closest_point(rng.standard_normal(dim)) - q + 0.2 * qdot
        hit = ray_cast(poly, q, qdot)
        xi_lp = lp16(poly, q, qdot)
        if xi_lp is None:
            assert hit is None
            counts["miss"] += 1
            continue
        assert hit is not None
        assert hit.xi == pytest.approx(xi_lp, abs=1e-7, rel=1e-7)
        np.testing.assert_allclose(hit.point, q + hit.xi * qdot)
        assert poly.contains(hit.point, tol=1e-9)
        np.testing.assert_allclose(hit.h, -poly.normals[hit.face])
        if hit.start_inside:
            counts["inside"] += 1
            assert hit.xi == 0.0
            # nearest face: hᵀq + e = -max residual = distance to the boundary
            assert hit.h @ q + hit.e == pytest.approx(-poly.signed_distance(q))
        else:
            counts["hit"] += 1
            assert hit.h @ hit.point + hit.e == pytest.approx(0.0, abs=1e-9)  # on that face
            assert hit.h @ q + hit.e <= 1e-12  # the constraint holds at the ray origin
    assert min(counts.values()) >= 10, counts  # every branch exercised


def test_ray_cast_parallel_and_special_cases():
    box = Polytope.box([0.0, 0.0], [1.0, 1.0])
    # parallel to the faces y = 0 / y = 1, inside the slab: hits the face x = 0 (index 2 = -e_x)
    hit = ray_cast(box, [-2.0, 0.5], [1.0, 0.0])
    assert hit.xi == pytest.approx(2.0)
    assert hit.face == 2
    np.testing.assert_allclose(hit.h, [1.0, 0.0])
    assert hit.e == pytest.approx(0.0)  # constraint x <= 0 in the paper's form hᵀq + e ≤ 0
    # parallel, outside the slab: miss
    assert ray_cast(box, [-2.0, 1.5], [1.0, 0.0]) is None
    # pointing away: miss
    assert ray_cast(box, [-2.0, 0.5], [-1.0, 0.0]) is None
    # zero velocity outside: miss; inside: hit at xi = 0 on the nearest face
    assert ray_cast(box, [-2.0, 0.5], [0.0, 0.0]) is None
    hit = ray_cast(box, [0.9, 0.5], [0.0, 0.0])
    assert hit.start_inside
    assert hit.xi == 0.0
    assert hit.face == 0
    # through a vertex
    hit = ray_cast(box, [-1.0, -1.0], [1.0, 1.0])
    assert hit.xi == pytest.approx(1.0)
    np.testing.assert_allclose(hit.point, [0.0, 0.0], atol=1e-12)
    # slope misses the box
    assert ray_cast(box, [-1.0, 0.5], [1.0, 2.0]) is None
    assert lp16(box, np.array([-1.0, 0.5]), np.array([1.0, 2.0])) is None


def test_invalid_inputs():
    with pytest.raises(ValueError, match="normals must have shape"):
        Polytope(np.ones((3, 2)), np.ones(2))
    with pytest.raises(ValueError, match="normals must be non-zero"):
        Polytope(np.array([[1.0, 0.0], [0.0, 0.0]]), np.ones(2))
    with pytest.raises(ValueError, match="empty set"):
        Polytope(np.array([[1.0, 0.0], [-1.0, 0.0]]), np.array([-1.0, -1.0]))
    with pytest.raises(ValueError, match="velocity must have shape"):
        Polytope.box([0, 0], [1, 1], velocity=[1.0])
    with pytest.raises(ValueError, match="box needs lower < upper"):
        Polytope.box([0, 0], [1, 0])
    with pytest.raises(ValueError, match="vertices must span a 2-D area"):
        Polytope.from_vertices_2d([[0, 0], [1, 1], [2, 2]])
    with pytest.raises(ValueError, match="vertices must have shape"):
        Polytope.from_vertices_2d([[0, 0], [1, 1]])
    with pytest.raises(ValueError, match="regular_polygon needs"):
        Polytope.regular_polygon([0, 0], 1.0, 2)
    box = Polytope.box([0, 0], [1, 1])
    with pytest.raises(ValueError, match=r"q must have shape \(2,\)"):
        box.signed_distance([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match=r"qdot must have shape \(2,\)"):
        ray_cast(box, [0.0, 0.0], [1.0])
