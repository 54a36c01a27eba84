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


def test_segment_depth_at_the_crossing_of_adjacent_faces():
    """From (-0.1, 0.8) to (0.3, 1.2) across the unit box's top-left corner: the depth
    min(x, 1 - y) = min(-0.1 + 0.4 s, 0.2 - 0.4 s) peaks at s = 3/8 with 0.05, where the
    left and top faces (adjacent) cross; the samples themselves are outside."""
    from drake_dmp.online.obstacles import sample_depths, segment_depths

    box = Polytope.box([0.0, 0.0], [1.0, 1.0])
    positions = np.array([[-0.1, 0.8], [0.3, 1.2]])
    assert np.all(sample_depths(box, positions, np.zeros(2)) < 0)
    np.testing.assert_allclose(segment_depths(box, positions, np.zeros(2)), [0.05], atol=1e-15)
    # the same in a moving box's frame: the box moves up by 0.4 over the segment, so the
    # relative motion is along x only (y stays 0.8, depth min(x, 0.2) with x to 0.3: 0.2)
    moving = Polytope.box([0.0, 0.0], [1.0, 1.0], velocity=[0.0, 0.4])
    np.testing.assert_allclose(segment_depths(moving, positions, np.array([0.0, 1.0])), [0.2])
    # an asymmetric polygon (a box's opposite faces mirror each other's crossings): every
    # corner crossed, against dense sampling of the segment (error <= slope x 1e-6)
    ob = Polytope.from_vertices_2d([[0.0, 0.0], [1.0, 0.1], [0.8, 0.9], [0.1, 0.7]])
    s = np.linspace(0.0, 1.0, 1_000_001)
    corners = (([-0.2, 0.5], [0.5, -0.2]), ([0.9, -0.1], [1.1, 0.6]), ([0.6, 1.1], [1.0, 0.5]))
    for start, end in corners:
        seg = np.array([start, end])
        dense = sample_depths(ob, (1 - s)[:, None] * seg[0] + s[:, None] * seg[1], np.zeros(s.size))
        exact = segment_depths(ob, seg, np.zeros(2))[0]
        assert dense.max() > 0  # the segment cuts the corner
        assert exact == pytest.approx(dense.max(), abs=1e-5)
        assert exact >= dense.max() - 1e-15


def test_ray_along_a_face_line_touches_the_edge_as_in_lp16():
    """Along the top edge's line y = 1 from (-1, 1): LP (16) is feasible at ξ = 1 (the edge)."""
    box = Polytope.box([0.0, 0.0], [1.0, 1.0])
    q, qdot = np.array([-1.0, 1.0]), np.array([1.0, 0.0])
    assert _lp16(box, q, qdot) == pytest.approx(1.0)
    hit = ray_cast(box, q, qdot)
    assert hit is not None
    assert hit.xi == pytest.approx(1.0)
    assert not hit.start_inside


def test_points_on_the_boundary_and_inside():
    box = Polytope.box([0.0, 0.0], [1.0, 1.0])
    assert box.contains([1.0, 0.5])  # closed set, tol = 0
    assert not box.contains([1.0 + 1e-12, 0.5])
    for q in ([0.3, 0.6], [1.0, 0.5], [0.0, 0.0]):  # inside or on it: the point itself
        np.testing.assert_array_equal(box.closest_point(q), q)
    np.testing.assert_allclose(box.closest_point([2.0, 3.0]), [1.0, 1.0], atol=1e-12)


def test_polytope_arrays_are_read_only():
    box = Polytope.box([0.0, 0.0], [1.0, 1.0], velocity=[0.1, 0.0])
    for ob in (box, box.at_time(0.5)):
        for a in (ob.normals, ob.offsets, ob.velocity):
            with pytest.raises(ValueError, match="read-only"):
                a[0] = 7.0


def test_polytope_construction_boundaries():
    with pytest.raises(ValueError, match="normals and offsets must be finite"):
        Polytope(np.eye(2), [1.0, np.nan])  # only an offset is NaN
    with pytest.raises(ValueError, match=r"normals must be non-zero; got zero rows \[1\]"):
        Polytope(np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]]), np.ones(3))
    with pytest.raises(ValueError, match=r"normals must have shape \(H, F\)"):
        Polytope(np.zeros((0, 2)), np.zeros(0))
    tri = Polytope.from_points(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]))  # F + 1 points
    assert tri.contains([0.2, 0.2])
    tet = Polytope.from_points(np.vstack([np.zeros(3), np.eye(3)]))
    assert tet.contains([0.1, 0.1, 0.1])
    assert not tet.contains([0.5, 0.5, 0.5])
    with pytest.raises(ValueError, match=r"points must have shape \(K >= F \+ 1, F >= 2\)"):
        Polytope.from_points(np.eye(3))  # F points only
    with pytest.raises(ValueError, match="points must be finite"):
        Polytope.from_points(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, np.inf]]))


@pytest.mark.parametrize("indices", [[-1, 1], [0, 3], [1, 1], [0, 1, 2]])
def test_embed_rejects_bad_indices(indices):
    box = Polytope.box([0.0, 0.0], [1.0, 1.0])
    with pytest.raises(ValueError, match=r"indices must be 2 distinct coordinates in \[0, 3\)"):
        box.embed(3, indices)
    lifted = box.embed(3, [2, 0])  # q[2] is the box's x, q[0] its y
    assert lifted.contains([0.9, 100.0, 0.1])
    assert not lifted.contains([0.1, 0.0, 1.5])
