"""Polytope constructors and the ray cast at a boundary (survivors of mutation testing)."""

import numpy as np
import pytest

from drake_dmp.online.obstacles import Polytope, ray_cast


def test_regular_triangle_first_vertex_at_rotation():
    tri = Polytope.regular_polygon([1.0, 2.0], 0.5, 3)  # vertices at 0, 120, 240 degrees
    assert tri.contains([1.0 + 0.45, 2.0])  # near the first vertex (angle 0)
    assert not tri.contains([1.0 - 0.45, 2.0])  # the opposite side is an edge at -0.25
    assert tri.signed_distance([1.0 - 0.25, 2.0]) == pytest.approx(0.0, abs=1e-12)
    turned = Polytope.regular_polygon([1.0, 2.0], 0.5, 3, rotation=np.pi)
    assert turned.contains([1.0 - 0.45, 2.0])
    assert not turned.contains([1.0 + 0.45, 2.0])
    assert np.all(tri.face_residuals([1.0, 2.0]) < 0)  # outward normals (counter-clockwise)


def test_regular_polygon_velocity_and_limits():
    moving = Polytope.regular_polygon([0.0, 0.0], 1.0, 5, velocity=[0.5, -1.0])
    np.testing.assert_array_equal(moving.velocity, [0.5, -1.0])
    assert len(Polytope.regular_polygon([0.0, 0.0], 0.5, 3).offsets) == 3  # n = 3 and r < 1
    with pytest.raises(ValueError, match="n >= 3 and radius > 0; got n=2, radius=1"):
        Polytope.regular_polygon([0.0, 0.0], 1, 2)
    with pytest.raises(ValueError, match="n >= 3 and radius > 0; got n=4, radius=0"):
        Polytope.regular_polygon([0.0, 0.0], 0, 4)


def test_ray_from_a_face_leaving_hits_that_face_at_zero():
    """A start on the closed obstacle's boundary counts as inside: its own face, ξ = 0."""
    box = Polytope.box([0.0, 0.0], [1.0, 1.0])
    right = int(np.flatnonzero(np.all(np.isclose(box.normals, [1.0, 0.0]), axis=1))[0])
    top = int(np.flatnonzero(np.all(np.isclose(box.normals, [0.0, 1.0]), axis=1))[0])
    for point, face in (([1.0, 0.5], right), ([0.5, 1.0], top)):
        hit = ray_cast(box, point, [0.3, 0.4])  # moving out through that face
        assert hit is not None
        assert hit.start_inside
        assert hit.face == face
        assert hit.xi == 0.0


def _lp16(poly, q, qdot):
    """LP (16) by HiGHS (independent of ray_cast): min ξ ≥ 0 s.t. N(q + ξ q̇) ≤ b."""
    import scipy.optimize as so

    res = so.linprog(
        c=[1.0], A_ub=(poly.normals @ qdot)[:, None], b_ub=poly.offsets - poly.normals @ q,
        bounds=[(0, None)], method="highs",
    )  # fmt: skip
    return res.x[0] if res.status == 0 else None


def test_ray_cast_at_a_wall_a_single_half_plane():
    """An unbounded obstacle (a wall x ≥ 1): the ray never leaves it once inside."""
    wall = Polytope(np.array([[-1.0, 0.0]]), np.array([-1.0]))
    for q, qdot, xi in (
        ([0.0, 0.0], [2.0, 0.5], 0.5),  # towards the wall: enters at x = 1
        ([0.0, 3.0], [0.5, -1.0], 2.0),
        ([0.0, 0.0], [-1.0, 0.0], None),  # away from it
        ([0.0, 0.0], [0.0, 1.0], None),  # along it, outside
        ([2.0, 0.0], [1.0, 0.0], 0.0),  # inside, moving deeper
        ([2.0, 0.0], [-1.0, 0.0], 0.0),  # inside, moving out
    ):
        hit = ray_cast(wall, q, qdot)
        lp = _lp16(wall, np.array(q), np.array(qdot))
        assert lp == (None if xi is None else pytest.approx(xi))
        if xi is None:
            assert hit is None
        else:
            assert hit.xi == pytest.approx(xi)
            assert hit.face == 0
            assert hit.start_inside == (xi == 0.0)


def test_ray_touching_a_vertex_only_is_a_hit_as_in_lp16():
    """The ray from (-1, 0) along (1, 1) meets the unit box at its vertex (0, 1) only."""
    box = Polytope.box([0.0, 0.0], [1.0, 1.0])
    q, qdot = np.array([-1.0, 0.0]), np.array([1.0, 1.0])
    assert _lp16(box, q, qdot) == pytest.approx(1.0)
    hit = ray_cast(box, q, qdot)
    assert hit is not None
    assert hit.xi == pytest.approx(1.0)
    np.testing.assert_allclose(hit.point, [0.0, 1.0], atol=1e-12)
    above = q + np.array([0.0, 1e-6])  # (HiGHS is feasible to 1e-7)
    assert ray_cast(box, above, qdot) is None  # just above: a miss
    assert _lp16(box, above, qdot) is None


@pytest.mark.parametrize("scale", [1e-6, 1e-3, 1e3, 1e6])
def test_ray_cast_depends_on_the_direction_not_the_speed(scale):
    """ξ scales with 1/|q̇| and the face is the same: a slow and a fast ray see one obstacle."""
    rng = np.random.default_rng(7)
    poly = Polytope.regular_polygon([0.2, -0.1], 0.4, 6, rotation=0.2)
    hits = 0
    for _ in range(200):
        q = rng.uniform(-1.5, 1.5, 2)
        qdot = rng.standard_normal(2)
        base, scaled = ray_cast(poly, q, qdot), ray_cast(poly, q, scale * qdot)
        assert (base is None) == (scaled is None)
        if base is not None:
            hits += 1
            assert scaled.face == base.face
            assert scaled.xi * scale == pytest.approx(base.xi, rel=1e-9, abs=1e-12)
            np.testing.assert_allclose(scaled.point, base.point, atol=1e-9)
    assert hits >= 20
