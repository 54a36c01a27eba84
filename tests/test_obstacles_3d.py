"""Obstacles beyond 2-D: hulls of points, oriented boxes, the extractor and the MPC in 3-D."""

import numpy as np
import pytest
import scipy.optimize as so
from scipy.spatial import Delaunay
from scipy.spatial.transform import Rotation

from drake_dmp import learn
from drake_dmp.demonstrations.synthetic import minimum_jerk_set
from drake_dmp.online.mpc import DmpMpc, MpcStatus
from drake_dmp.online.obstacles import Polytope, ray_cast


def test_from_points_cube_merges_coplanar_facets():
    corners = np.array(np.meshgrid([0, 1], [0, 2], [0, 3])).reshape(3, -1).T.astype(float)
    inner = np.random.default_rng(0).uniform(0.1, 0.9, (20, 3)) * [1, 2, 3]
    poly = Polytope.from_points(np.vstack([corners, inner]))
    assert poly.n_faces == 6  # Qhull gives 12 triangles
    box = Polytope.box([0, 0, 0], [1, 2, 3])
    q = np.random.default_rng(1).uniform(-1, 4, (500, 3))
    np.testing.assert_array_equal(poly.contains(q), box.contains(q))
    np.testing.assert_allclose(
        poly.signed_distance(q[:50]), box.signed_distance(q[:50]), atol=1e-12
    )


@pytest.mark.parametrize("dim", [2, 3, 4])
def test_from_points_membership_matches_delaunay(dim):
    rng = np.random.default_rng(dim)
    pts = rng.standard_normal((30, dim))
    poly = Polytope.from_points(pts)
    q = rng.standard_normal((400, dim)) * 1.2
    inside_ref = Delaunay(pts).find_simplex(q) >= 0
    margin = np.abs(np.max(poly.face_residuals(q), axis=1)) > 1e-9  # skip boundary points
    np.testing.assert_array_equal(poly.contains(q)[margin], inside_ref[margin])
    # every input point is in the hull, the hull vertices are input points
    assert np.all(poly.contains(pts, tol=1e-9))
    V = poly.vertices()
    dist = np.min(np.linalg.norm(V[:, None] - pts[None], axis=2), axis=1)
    np.testing.assert_allclose(dist, 0.0, atol=1e-9)


def test_oriented_box_matches_its_vertices_hull():
    R = Rotation.from_euler("xyz", [0.3, -0.5, 0.9]).as_matrix()
    c, a = np.array([0.5, -0.2, 0.3]), np.array([0.1, 0.2, 0.05])
    box = Polytope.oriented_box(c, a, R)
    corners = c + (np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T * a) @ R.T
    hull = Polytope.from_points(corners)
    q = c + np.random.default_rng(2).normal(0, 0.2, (300, 3))
    np.testing.assert_array_equal(box.contains(q), hull.contains(q))
    assert len(box.vertices()) == 8
    # the distance to a face along its own normal
    assert box.signed_distance(c + (a[0] + 0.07) * R[:, 0]) == pytest.approx(0.07)


def test_ray_cast_3d_box_against_highs():
    box = Polytope.oriented_box([0.4, 0.0, 0.3], [0.05, 0.2, 0.05])
    rng = np.random.default_rng(3)
    hits = 0
    for _ in range(200):
        q = rng.uniform(-0.2, 1.0, 3)
        d = box.closest_point(rng.uniform(-0.2, 1.0, 3)) - q + 0.1 * rng.standard_normal(3)
        res = so.linprog(
            [1.0], A_ub=(box.normals @ d)[:, None], b_ub=box.offsets - box.normals @ q,
            bounds=[(0, None)], method="highs",
        )  # fmt: skip
        hit = ray_cast(box, q, d)
        assert (hit is None) == (res.status == 2)
        if hit is not None:
            hits += 1
            assert hit.xi == pytest.approx(res.x[0], abs=1e-9)
    assert hits > 50


def test_errors():
    with pytest.raises(ValueError, match=r"points must have shape \(K >= F \+ 1, F >= 2\)"):
        Polytope.from_points(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="points must span 3 dimensions"):
        Polytope.from_points(np.c_[np.random.default_rng(0).random((10, 2)), np.zeros(10)])
    with pytest.raises(ValueError, match="half_extents must be 3 positive numbers"):
        Polytope.oriented_box(np.zeros(3), [1.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="rotation must be an orthonormal"):
        Polytope.oriented_box(np.zeros(3), np.ones(3), np.ones((3, 3)))
    half_space = Polytope(np.array([[1.0, 0.0, 0.0]]), np.array([0.0]))
    with pytest.raises(ValueError, match="vertices need a bounded polytope"):
        half_space.vertices()


# -- the MPC with a 3-D obstacle ------------------------------------------------------------------
STARTS = np.array(
    [[0.0, 0.2, 0.0], [0.0, 0.22, 0.03], [0.03, 0.18, 0.0], [0.0, 0.2, -0.03], [-0.03, 0.21, 0.02]]
)
GOAL = np.array([0.6, 0.0, 0.0])


@pytest.fixture(scope="module")
def primitives():
    return learn(minimum_jerk_set(STARTS, GOAL, duration=1.0, rest_after=0.2), 5)


@pytest.mark.parametrize("velocity", [None, [-0.05, 0.02, 0.0]])
def test_mpc_keeps_a_3d_point_out_of_a_box(primitives, velocity):
    # across the straight path, which enters it through its top face y = 0.1
    box = Polytope.oriented_box([0.3, 0.0, 0.0], [0.05, 0.1, 0.1], velocity=velocity)
    X0 = np.array([[0.0, 0.0], [0.2, 0.0], [0.01, 0.0]])
    mpc = DmpMpc(primitives, dt=0.01, horizon=10, goal=GOAL, obstacles=(box,))
    rollout = mpc.run(X0, 150)
    q = rollout.trajectory.positions
    t = rollout.trajectory.times
    sd = np.array([box.at_time(tk).signed_distance(qk) for tk, qk in zip(t, q, strict=True)])
    assert sd.min() >= -1e-9
    np.testing.assert_allclose(q[-1], GOAL, atol=1e-2)
    assert np.all(np.isfinite(q))
    assert all(s in (MpcStatus.SOLVED, MpcStatus.FALLBACK_SOFT) for s in rollout.statuses)
    # without the obstacle the same start goes through the box
    free = DmpMpc(primitives, dt=0.01, horizon=10, goal=GOAL).run(X0, 150)
    crossed = [
        box.at_time(tk).contains(qk)
        for tk, qk in zip(free.trajectory.times, free.trajectory.positions, strict=True)
    ]
    assert any(crossed)


def test_extractor_picks_the_3d_face_hit_by_the_ray():
    from drake_dmp.systems import ObstacleConstraintExtractor

    P, dt = 3, 0.01
    R = Rotation.from_euler("z", 0.4).as_matrix()
    box = Polytope.oriented_box([0.5, 0.0, 0.2], [0.05, 0.1, 0.1], R)
    ext = ObstacleConstraintExtractor((box,), dt=dt, horizon=P)
    ctx = ext.CreateDefaultContext()
    X = np.zeros((P + 1, 3, 2))
    X[:, :, 0] = [0.2, 0.0, 0.2]
    X[:, :, 1] = [1.0, 0.0, 0.0]  # towards the box along +x
    ext.GetInputPort("predicted_states").FixValue(ctx, X.ravel())
    ctx.SetDiscreteState(ext.EvalUniquePeriodicDiscreteUpdate(ctx))
    ctx.SetTime(dt)
    c = ext.GetOutputPort("constraints").Eval(ctx)
    H, E = c[: P * 3].reshape(P, 1, 3), c[P * 3 :].reshape(P, 1)
    hit = ray_cast(box, X[-1, :, 0], X[-1, :, 1])
    np.testing.assert_allclose(H[2, 0], hit.h)
    assert E[2, 0] == pytest.approx(hit.e)
    np.testing.assert_allclose(hit.h, R[:, 0])  # h = -n of the box's -x face (rotated)


def test_embed_lifts_a_3d_box_onto_six_dof():
    box = Polytope.oriented_box([0.5, 0.1, 0.4], [0.05, 0.1, 0.1], velocity=[0.0, 0.1, 0.0])
    lifted = box.embed(6, [0, 1, 2])
    rng = np.random.default_rng(4)
    Q = np.column_stack([rng.uniform(0.3, 0.7, (50, 3)), rng.normal(0, 1.0, (50, 3))])
    np.testing.assert_array_equal(lifted.contains(Q), box.contains(Q[:, :3]))
    np.testing.assert_allclose(lifted.signed_distance(Q), box.signed_distance(Q[:, :3]), atol=1e-9)
    d = np.r_[1.0, 0.0, 0.0, 0.3, -0.2, 0.5]
    hit6, hit3 = (
        ray_cast(lifted, [0.2, 0.1, 0.4, 1, 2, 3], d),
        ray_cast(box, [0.2, 0.1, 0.4], d[:3]),
    )
    assert hit6.xi == pytest.approx(hit3.xi)
    np.testing.assert_allclose(hit6.h[:3], hit3.h)
    np.testing.assert_array_equal(hit6.h[3:], 0.0)
    np.testing.assert_allclose(lifted.velocity, [0, 0.1, 0, 0, 0, 0])
    with pytest.raises(ValueError, match=r"indices must be 3 distinct coordinates in \[0, 6\)"):
        box.embed(6, [0, 0, 1])


def test_inflated_keeps_points_at_the_clearance():
    box = Polytope.oriented_box([0.0, 0.0, 0.0], [0.1, 0.2, 0.3])
    grown = box.inflated(0.05)
    q = np.random.default_rng(5).uniform(-0.6, 0.6, (2000, 3))
    outside = ~grown.contains(q)
    assert np.all(box.signed_distance(q[outside]) >= 0.05 - 1e-12)
    # and it is the box grown by 0.05 on every side
    np.testing.assert_array_equal(grown.contains(q), np.all(np.abs(q) <= [0.15, 0.25, 0.35], 1))
    with pytest.raises(ValueError, match="distance must be a finite number >= 0"):
        box.inflated(-0.1)
