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
