import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from drake_dmp.demonstrations.synthetic import minimum_jerk, minimum_jerk_set, minimum_jerk_state

START, GOAL = np.array([1.0, -2.0]), np.array([0.0, 0.5])


def test_closed_form_boundary_conditions_and_derivatives():
    t = np.linspace(0, 2.0, 2001)
    q, v, a = minimum_jerk_state(t, START, GOAL, duration=2.0)
    np.testing.assert_allclose(q[0], START)
    np.testing.assert_allclose(q[-1], GOAL)
    np.testing.assert_allclose([v[0], v[-1], a[0], a[-1]], 0.0, atol=1e-12)
    # Independent: the derivatives match a spline fitted to the positions.
    spline = CubicSpline(t, q)
    np.testing.assert_allclose(spline(t, 1)[5:-5], v[5:-5], atol=1e-6)
    np.testing.assert_allclose(spline(t, 2)[5:-5], a[5:-5], atol=1e-4)
    np.testing.assert_allclose(v[1000], 15 / 8 * (GOAL - START) / 2.0)  # peak at mid-time


def test_rest_outside_motion():
    q, v, a = minimum_jerk_state(np.array([-1.0, 3.0]), START, GOAL, duration=2.0)
    np.testing.assert_allclose(q, [START, GOAL])
    np.testing.assert_array_equal(v, 0.0)
    np.testing.assert_array_equal(a, 0.0)


def test_via_point_on_straight_path_reproduces_closed_form():
    tv = np.array([0.6])
    qv, _, _ = minimum_jerk_state(tv, START, GOAL, duration=2.0)
    t = np.linspace(0, 2.0, 57)
    for x, y in zip(
        minimum_jerk_state(t, START, GOAL, duration=2.0),
        minimum_jerk_state(t, START, GOAL, duration=2.0, via_points=qv, via_times=tv),
        strict=True,
    ):
        np.testing.assert_allclose(x, y, atol=1e-12)


def test_via_points_are_met_and_minimise_jerk():
    via, tv = np.array([[2.0], [-1.0]]), np.array([0.4, 1.2])
    t = np.linspace(0, 2.0, 4001)
    _, _, a = minimum_jerk_state(t, [0.0], [1.0], duration=2.0, via_points=via, via_times=tv)
    qv, _, _ = minimum_jerk_state(tv, [0.0], [1.0], duration=2.0, via_points=via, via_times=tv)
    np.testing.assert_allclose(qv, via, atol=1e-12)
    # C2 (even C4) through the via points: no jumps in velocity/acceleration.
    assert np.max(np.abs(np.diff(a[:, 0]))) < 1e-2 * np.max(np.abs(a))

    # Independent check of optimality: for every admissible variation b (zero at the via
    # points, zero with two derivatives at the ends) the first variation of the jerk cost
    # vanishes, <q''', b'''> = 0. A path that stops at every via point (also admissible)
    # fails the same test, which shows the test can tell.
    t = np.linspace(0, 2.0, 20001)

    def correlation(acc, bump):
        jq = np.gradient(acc, t)
        jb = np.gradient(np.gradient(np.gradient(bump, t), t), t)
        s = slice(5, -5)
        inner = np.trapezoid(jq[s] * jb[s], t[s])
        return inner / np.sqrt(np.trapezoid(jq[s] ** 2, t[s]) * np.trapezoid(jb[s] ** 2, t[s]))

    _, _, a = minimum_jerk_state(t, [0.0], [1.0], duration=2.0, via_points=via, via_times=tv)
    stops = np.zeros_like(t)
    for t0, t1, q0, q1 in [(0, 0.4, 0.0, 2.0), (0.4, 1.2, 2.0, -1.0), (1.2, 2.0, -1.0, 1.0)]:
        stops += minimum_jerk_state(t - t0, [q0], [q1], duration=t1 - t0)[2][:, 0]
    bumps = [
        (t * (t - 0.4) * (t - 1.2) * (t - 2)) ** 3,
        (t * (t - 2)) ** 3 * np.sin(3 * t) * (t - 0.4) * (t - 1.2),
    ]
    for bump in bumps:
        assert abs(correlation(a[:, 0], bump)) < 1e-2  # measured 2e-3 and 3e-4
    assert max(abs(correlation(stops, bump)) for bump in bumps) > 0.1


def test_default_via_times_are_equally_spaced():
    via = np.array([[0.5, 0.0]])
    q, _, _ = minimum_jerk_state(np.array([1.0]), START, GOAL, duration=2.0, via_points=via)
    np.testing.assert_allclose(q[0], via[0], atol=1e-12)


def test_minimum_jerk_padding_noise_and_seed():
    demo = minimum_jerk(START, GOAL, duration=1.0, n_samples=11, rest_before=0.2, rest_after=0.3)
    assert demo.n_samples == 11 + 2 + 3
    np.testing.assert_allclose(demo.times, np.arange(16) * 0.1, atol=1e-12)
    np.testing.assert_allclose(demo.positions[:3], [START] * 3)
    np.testing.assert_allclose(demo.positions[-4:], [GOAL] * 4)
    a = minimum_jerk(START, GOAL, duration=1.0, noise_std=0.01, seed=5)
    b = minimum_jerk(START, GOAL, duration=1.0, noise_std=0.01, seed=5)
    np.testing.assert_array_equal(a.positions, b.positions)
    clean = minimum_jerk(START, GOAL, duration=1.0)
    assert 0.005 < np.std(a.positions - clean.positions) < 0.02
    with_d = minimum_jerk(START, GOAL, duration=1.0, include_derivatives=True)
    assert with_d.velocities.shape == with_d.accelerations.shape == (101, 2)


def test_minimum_jerk_set():
    demos = minimum_jerk_set(
        [START, 2 * START], GOAL, duration=[1.0, 2.0], noise_std=1e-3, seed=0, dof_names=["a", "b"]
    )
    assert (demos.n_demos, demos.n_dofs, demos.dof_names) == (2, 2, ("a", "b"))
    assert [d.duration for d in demos] == [1.0, 2.0]
    again = minimum_jerk_set([START, 2 * START], GOAL, duration=[1.0, 2.0], noise_std=1e-3, seed=0)
    np.testing.assert_array_equal(demos[1].positions, again[1].positions)
    per_demo_goals = minimum_jerk_set([START, START], [GOAL, 2 * GOAL], duration=1.0)
    np.testing.assert_allclose(per_demo_goals[1].positions[-1], 2 * GOAL)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"duration": 0.0}, "duration must be a positive number of seconds; got 0.0"),
        ({"duration": 1.0, "n_samples": 3}, "n_samples must be an integer >= 4; got 3"),
        ({"duration": 1.0, "rest_before": -1.0}, "rest_before must be >= 0 seconds"),
        ({"duration": 1.0, "noise_std": -1.0}, "noise_std must be >= 0"),
        ({"duration": 1.0, "via_times": [0.5]}, "via_times given without via_points"),
        (
            {"duration": 1.0, "via_points": [[1.0, 2.0, 3.0]]},
            r"via_points must be finite with shape \(K, 2\)",
        ),
        (
            {"duration": 1.0, "via_points": [[1.0, 2.0]], "via_times": [1.5]},
            r"inside \(0, duration=1.0\)",
        ),
        (
            {"duration": 1.0, "via_points": [[1.0, 2.0]], "via_times": [0.2, 0.4]},
            r"via_times must have shape \(1,\)",
        ),
    ],
)
def test_minimum_jerk_rejects_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        minimum_jerk(START, GOAL, **kwargs)


def test_minimum_jerk_rejects_mismatched_points():
    with pytest.raises(ValueError, match=r"goal must have shape \(2,\); got \(3,\)"):
        minimum_jerk(START, [0.0, 0.0, 0.0], duration=1.0)
    with pytest.raises(ValueError, match=r"starts must have shape \(D, F\); got \(2,\)"):
        minimum_jerk_set(START, GOAL, duration=1.0)
    with pytest.raises(ValueError, match=r"goal must have shape \(2,\) or \(1, 2\); got \(3,\)"):
        minimum_jerk_set([START], [0.0, 0.0, 0.0], duration=1.0)


def test_with_white_noise_and_with_rest():
    from drake_dmp.demonstrations.synthetic import with_rest, with_white_noise

    demos = minimum_jerk_set([[0.0, 1.0], [0.5, 2.0]], [1.0, 0.0], duration=1.0, n_samples=201)
    noisy = with_white_noise(demos, 0.01, seed=4)
    for n, d in zip(noisy, demos, strict=True):
        # 1 % of each DoF's range in that demonstration as the standard deviation (201
        # samples: the sample standard deviation is within 15 % of it).
        sigma = (n.positions - d.positions).std(axis=0)
        np.testing.assert_allclose(sigma, 0.01 * np.ptp(d.positions, axis=0), rtol=0.15)
    assert noisy.dof_names == demos.dof_names
    assert with_white_noise(demos, 0.0)[1].positions.tolist() == demos[1].positions.tolist()
    padded = with_rest(demos, 0.5, 0.25)
    assert padded[0].n_samples == 201 + 100 + 50
    np.testing.assert_allclose(np.diff(padded[0].times), 1.0 / 200)
    q, q_pad = demos[0].positions, padded[0].positions
    np.testing.assert_array_equal(q_pad[:101], np.tile(q[0], (101, 1)))
    np.testing.assert_array_equal(q_pad[-51:], np.tile(q[-1], (51, 1)))
    with pytest.raises(ValueError, match=r"level must be a fraction of the range >= 0; got -0\.1"):
        with_white_noise(demos, -0.1)
    with pytest.raises(ValueError, match="after must be >= 0 seconds; got nan"):
        with_rest(demos, 0.0, float("nan"))
