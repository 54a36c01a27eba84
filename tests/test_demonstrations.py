import warnings

import numpy as np
import pytest

from drake_dmp.demonstrations.recordings import (
    Demonstration,
    DemonstrationSet,
    DemonstrationWarning,
    ProcessedDemonstrations,
)
from drake_dmp.demonstrations.synthetic import minimum_jerk, minimum_jerk_set, minimum_jerk_state

START = np.array([1.0, -2.0])
GOAL = np.array([0.0, 0.5])
DURATION = 2.0


def _times(n=20):
    return np.linspace(0.0, 1.0, n)


# --- Demonstration validation -------------------------------------------------------------


def test_demonstration_copies_and_freezes():
    t, q = _times(), np.zeros((20, 2))
    demo = Demonstration(t, q)
    q[0, 0] = 5.0
    assert demo.positions[0, 0] == 0.0
    assert not demo.positions.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        demo.times[0] = 1.0
    assert (demo.n_samples, demo.n_dofs, demo.duration) == (20, 2, 1.0)


def test_demonstration_accepts_1d_positions_as_one_dof():
    assert Demonstration(_times(), np.zeros(20)).positions.shape == (20, 1)


@pytest.mark.parametrize(
    ("times", "positions", "match"),
    [
        (np.zeros((2, 10)), np.zeros((10, 1)), r"times must be 1-D \(T,\); got shape \(2, 10\)"),
        (_times(3), np.zeros((3, 1)), "has 3 samples; expected at least 4"),
        (np.r_[0.0, np.nan, 2, 3], np.zeros((4, 1)), r"times\[1\] is nan; expected finite"),
        (np.r_[0.0, 1, 1, 2], np.zeros((4, 1)), r"strictly increasing; got times\[1\] = 1.0"),
        (np.r_[0.0, 2, 1, 3], np.zeros((4, 1)), "strictly increasing"),
        (_times(), np.zeros((19, 2)), r"shape \(T, F\) = \(20, F\) to match times; got shape \(19"),
        (_times(), np.zeros((20, 0)), "at least one DoF column"),
        (_times(), np.zeros((20, 2, 1)), "must have shape"),
    ],
)
def test_demonstration_rejects_bad_arrays(times, positions, match):
    with pytest.raises(ValueError, match=match):
        Demonstration(times, positions)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_demonstration_rejects_non_finite_positions(bad):
    q = np.zeros((20, 3))
    q[7, 2] = bad
    with pytest.raises(ValueError, match=rf"positions of DoF 2 is {bad} at sample 7"):
        Demonstration(_times(), q)


def test_demonstration_rejects_bad_derivatives():
    t, q = _times(), np.zeros((20, 2))
    with pytest.raises(ValueError, match=r"velocities must have the shape of positions \(20, 2\)"):
        Demonstration(t, q, np.zeros((20, 3)))
    acc = np.zeros((20, 2))
    acc[3, 1] = np.nan
    with pytest.raises(ValueError, match="accelerations of DoF 1 is nan at sample 3"):
        Demonstration(t, q, None, acc)


# --- DemonstrationSet ---------------------------------------------------------------------


def test_set_properties_and_indexing():
    demos = minimum_jerk_set([START, 2 * START, 3 * START], GOAL, duration=1.0)
    assert (demos.n_demos, demos.n_dofs, len(demos)) == (3, 2, 3)
    assert demos.dof_names == ("q0", "q1")
    assert isinstance(demos[1], Demonstration)
    sub = demos[1:]
    assert isinstance(sub, DemonstrationSet)
    assert sub.n_demos == 2
    assert [d.n_samples for d in demos] == [101, 101, 101]
    assert "n_demos=3" in repr(demos)


def test_set_rejects_empty_and_mismatched():
    with pytest.raises(ValueError, match="demonstrations is empty; expected at least one"):
        DemonstrationSet([])
    a = Demonstration(_times(), np.zeros((20, 2)))
    b = Demonstration(_times(), np.zeros((20, 3)))
    with pytest.raises(ValueError, match=r"demonstration 2 has 3 DoF; expected 2"):
        DemonstrationSet([a, a, b])
    with pytest.raises(TypeError, match="demonstration 1 must be a Demonstration; got ndarray"):
        DemonstrationSet([a, np.zeros(3)])


@pytest.mark.parametrize(
    ("names", "match"),
    [
        (["a"], "dof_names has 1 names; expected 2"),
        (["a", "a"], r"unique; got duplicates \['a'\]"),
        (["a", ""], "non-empty strings"),
        ("ab", "sequence of strings; got the string 'ab'"),
    ],
)
def test_set_rejects_bad_dof_names(names, match):
    with pytest.raises(ValueError, match=match):
        DemonstrationSet([Demonstration(_times(), np.zeros((20, 2)))], dof_names=names)


def test_from_arrays_names_demonstration_and_dof():
    t = _times()
    q = np.zeros((20, 2))
    bad = q.copy()
    bad[4, 1] = np.nan
    good = DemonstrationSet.from_arrays([t, t], [q, q], dof_names=["FFJ3", "FFJ2"])
    assert good.dof_names == ("FFJ3", "FFJ2")
    with pytest.raises(ValueError, match="demonstration 3: positions of DoF 'FFJ2' is nan"):
        DemonstrationSet.from_arrays([t] * 4, [q, q, q, bad], dof_names=["FFJ3", "FFJ2"])
    with pytest.raises(ValueError, match="demonstration 1: times must be strictly increasing"):
        DemonstrationSet.from_arrays([t, t[::-1]], [q, q])
    with pytest.raises(ValueError, match="times_list has 2 entries but positions_list has 1"):
        DemonstrationSet.from_arrays([t, t], [q])


# --- preprocess ---------------------------------------------------------------------------


def _analytic(processed, d, start, goal, duration, rest_before):
    """Analytic q - goal, q', q'' (normalised time) at the processed phases."""
    T = processed.durations[d]
    t = processed.start_times[d] + processed.phase * T - rest_before
    q, v, a = minimum_jerk_state(t, start, goal, duration=duration)
    return (q - goal).T, (v * T).T, (a * T**2).T


def test_preprocess_shapes_and_invariants():
    starts = np.array([START, [2.0, 1.0], [-1.0, 0.0]])
    demos = minimum_jerk_set(starts, GOAL, duration=[1.0, 1.5, 2.0], dof_names=["a", "b"])
    p = demos.preprocess(n_samples=50)
    assert isinstance(p, ProcessedDemonstrations)
    assert (p.n_dofs, p.n_demos, p.n_samples) == (2, 3, 50)
    assert p.positions.shape == p.velocities.shape == p.accelerations.shape == (2, 3, 50)
    np.testing.assert_array_equal(p.phase, np.linspace(0, 1, 50))
    np.testing.assert_array_equal(p.positions[..., -1], 0.0)
    # Smoothed end points: the edge cubic of Savitzky-Golay misses the quintic by ~1e-7.
    np.testing.assert_allclose(p.goals, np.tile(GOAL, (3, 1)), atol=1e-6)
    np.testing.assert_allclose(p.positions[..., 0], (starts - GOAL).T, atol=1e-6)
    np.testing.assert_allclose(p.durations, [1.0, 1.5, 2.0])
    assert p.initial_states.shape == (2, 3, 2)
    np.testing.assert_array_equal(p.initial_states[..., 1], p.velocities[..., 0])
    assert p.dof_names == ("a", "b")
    assert [len(t) for t in p.raw_times] == [101, 101, 101]
    assert all(t[0] == 0.0 for t in p.raw_times)
    np.testing.assert_array_equal(p.raw_positions[1], demos[1].positions)
    assert not p.positions.flags.writeable


@pytest.mark.parametrize(
    ("smoothing", "tol_v", "tol_a"),
    [
        # Cubic Savitzky-Golay over 5 samples (2.5 % of the motion): O(h^2 q^(5)) bias;
        # measured 1.4e-5 (velocity) and 2.5e-3 (acceleration, at the ends, where the edge
        # polynomial is fitted) of the peaks.
        ("savgol", 1e-4, 1e-2),
        # Smoothing spline, λ by cross-validation: slightly oversmoothed free ends; measured
        # 1.3e-3 and 2.4e-2.
        ("spline", 5e-3, 5e-2),
        # Finite differences: one-sided at the ends, applied twice for the acceleration;
        # measured 2.6e-4 and 3.9e-2.
        ("none", 1e-3, 1e-1),
    ],
)
def test_preprocess_recovers_minimum_jerk_derivatives(smoothing, tol_v, tol_a):
    demos = minimum_jerk_set([START], GOAL, duration=DURATION, n_samples=201)
    p = demos.preprocess(smoothing=smoothing)
    np.testing.assert_allclose(p.durations, DURATION)
    q, v, a = _analytic(p, 0, START, GOAL, DURATION, 0.0)
    peak_v = np.abs(v).max(axis=1, keepdims=True)
    peak_a = np.abs(a).max(axis=1, keepdims=True)
    assert np.all(np.abs(p.positions[:, 0] - q) <= 1e-4 * np.abs(START - GOAL)[:, None])
    assert np.all(np.abs(p.velocities[:, 0] - v) <= tol_v * peak_v)
    assert np.all(np.abs(p.accelerations[:, 0] - a) <= tol_a * peak_a)
    # Away from the ends every method is accurate to 1e-2 of the peak acceleration.
    inner = slice(3, -3)
    assert np.all(np.abs(p.accelerations[:, 0, inner] - a[:, inner]) <= 1e-2 * peak_a)


def test_preprocess_velocity_peak_matches_closed_form():
    # Independent check: the normalised minimum-jerk speed peaks at 15/8 (g - q0) at t̄ = 0.5.
    p = minimum_jerk_set([START], GOAL, duration=3.7, n_samples=301).preprocess(n_samples=101)
    np.testing.assert_allclose(p.velocities[:, 0, 50], 15 / 8 * (GOAL - START), rtol=1e-4)


def test_segmentation_removes_rest_padding():
    rest_before, rest_after = 0.5, 0.8
    demos = minimum_jerk_set(
        [START, 2 * START],
        GOAL,
        duration=DURATION,
        n_samples=201,
        rest_before=rest_before,
        rest_after=rest_after,
    )
    assert demos[0].duration == pytest.approx(DURATION + rest_before + rest_after)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        p = demos.preprocess()
    dt = DURATION / 200
    np.testing.assert_allclose(p.durations, DURATION, atol=2 * dt)
    np.testing.assert_allclose(p.start_times, rest_before, atol=2 * dt)
    assert all(len(t) <= 203 for t in p.raw_times)
    # The smoother spreads the jerk step at the rest boundary: goal off by ~6e-6.
    np.testing.assert_allclose(p.goals, np.tile(GOAL, (2, 1)), atol=2e-5)
    # Velocities stay accurate; accelerations too away from the rest boundaries, where the
    # smoother spreads the jerk discontinuity of the padded motion over half a window.
    _, v, a = _analytic(p, 0, START, GOAL, DURATION, rest_before)
    assert np.all(np.abs(p.velocities[:, 0] - v) <= 1e-3 * np.abs(v).max())
    inner = slice(5, -5)
    assert np.all(np.abs(p.accelerations[:, 0, inner] - a[:, inner]) <= 1e-2 * np.abs(a).max())
    unsegmented = demos.preprocess(segment=False)
    np.testing.assert_allclose(unsegmented.durations, demos[0].duration)


def test_segmentation_with_noise_finds_motion():
    demos = minimum_jerk_set(
        [START],
        GOAL,
        duration=DURATION,
        n_samples=201,
        rest_before=0.5,
        rest_after=0.5,
        noise_std=1e-4,
        seed=3,
    )
    p = demos.preprocess(window_length=15)
    np.testing.assert_allclose(p.durations, DURATION, rtol=0.05)
    _, v, _ = _analytic(p, 0, START, GOAL, DURATION, 0.5)
    assert np.all(np.abs(p.velocities[:, 0] - v) <= 0.02 * np.abs(v).max())


def test_one_dof_without_motion_is_allowed():
    demos = minimum_jerk_set([[1.0, 0.5]], [0.0, 0.5], duration=1.0)
    p = demos.preprocess()
    np.testing.assert_allclose(p.positions[1], 0.0, atol=1e-12)
    np.testing.assert_allclose(p.velocities[1], 0.0, atol=1e-12)


def test_demonstration_without_motion_is_an_error():
    still = Demonstration(_times(), np.ones((20, 2)))
    moving = minimum_jerk(START, GOAL, duration=1.0, n_samples=20)
    demos = DemonstrationSet([moving, still], dof_names=["FFJ3", "FFJ2"])
    with pytest.raises(ValueError, match=r"demonstration 1 does not move: .*'FFJ3', 'FFJ2'"):
        demos.preprocess(smoothing="none")
    # Smoothing leaves round-off velocities: still "does not move".
    with pytest.raises(ValueError, match="demonstration 1 does not move"):
        demos.preprocess()


def test_start_equal_goal_in_every_dof_is_an_error():
    t = np.linspace(0, 1, 50)
    loop = np.column_stack([np.sin(np.pi * t) ** 2, np.sin(2 * np.pi * t) ** 2])
    with pytest.raises(ValueError, match="demonstration 0: start equals goal in every DoF"):
        DemonstrationSet([Demonstration(t, loop)]).preprocess()


def test_warns_when_demonstration_does_not_come_to_rest():
    demos = minimum_jerk_set([START, 2 * START], GOAL, duration=1.0)
    cut = Demonstration(demos[1].times[:80], demos[1].positions[:80])
    with pytest.warns(
        DemonstrationWarning,
        match=r"1 demonstration\(s\) do not come to rest.*"
        r"demonstration 1 \(",
    ):
        p = DemonstrationSet([demos[0], cut]).preprocess()
    np.testing.assert_array_equal(p.positions[..., -1], 0.0)
    # A set that ends in motion by design does not warn.
    by_design = DemonstrationSet([demos[0], cut], ends_at_rest=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        by_design.preprocess()
    with pytest.raises(TypeError, match="ends_at_rest must be a bool; got str"):
        DemonstrationSet([cut], ends_at_rest="no")


def test_from_arrays_takes_ends_at_rest():
    """The arrays constructor (the README's first way in) says ends_at_rest as the class does."""
    demos = minimum_jerk_set([START, 2 * START], GOAL, duration=1.0)
    times = [demos[0].times, demos[1].times[:80]]
    positions = [demos[0].positions, demos[1].positions[:80]]
    with pytest.warns(DemonstrationWarning, match=r"demonstration 1 \("):
        DemonstrationSet.from_arrays(times, positions).preprocess()
    by_design = DemonstrationSet.from_arrays(times, positions, ends_at_rest=False)
    assert by_design.ends_at_rest is False
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        kept = by_design.preprocess()
    assert kept.positions.shape[0] == 2
    with pytest.raises(TypeError, match="ends_at_rest must be a bool; got int"):
        DemonstrationSet.from_arrays(times, positions, ends_at_rest=0)


def test_given_velocities_are_used():
    demo = minimum_jerk(START, GOAL, duration=1.0, n_samples=41, include_derivatives=True)
    scaled = Demonstration(demo.times, demo.positions, 2 * demo.velocities, 2 * demo.accelerations)
    p_given = DemonstrationSet([scaled]).preprocess(smoothing="none")
    p_true = DemonstrationSet([demo]).preprocess(smoothing="none")
    np.testing.assert_allclose(p_given.velocities, 2 * p_true.velocities, atol=1e-12)
    np.testing.assert_allclose(p_given.accelerations, 2 * p_true.accelerations, atol=1e-12)
    np.testing.assert_allclose(p_given.positions[..., 0], p_true.positions[..., 0], atol=1e-12)


def test_nonuniform_times_savgol():
    rng = np.random.default_rng(0)
    t = np.sort(np.r_[0.0, rng.uniform(0, DURATION, 199), DURATION])
    q, _, _ = minimum_jerk_state(t, START, GOAL, duration=DURATION)
    p = DemonstrationSet([Demonstration(t, q)]).preprocess()
    _, v, _ = _analytic(p, 0, START, GOAL, DURATION, 0.0)
    assert np.all(np.abs(p.velocities[:, 0] - v) <= 1e-2 * np.abs(v).max())


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"n_samples": 1}, "n_samples must be an integer >= 2; got 1"),
        ({"n_samples": 10.0}, "n_samples must be an integer >= 2; got 10.0"),
        (
            {"velocity_threshold": 0.0},
            r"velocity_threshold must be a fraction .* in \(0, 1\); got 0",
        ),
        ({"velocity_threshold": 1.5}, "velocity_threshold must be"),
        ({"smoothing": "kalman"}, r"demonstration 0: smoothing must be one of .*; got 'kalman'"),
        ({"window_length": 4}, r"window_length must be odd, > polyorder \(3\).*got 4"),
        ({"window_length": 999}, r"<= the number of samples \(101\); got 999"),
        ({"polyorder": 1}, "polyorder must be >= 2"),
    ],
)
def test_preprocess_rejects_bad_options(options, match):
    demos = minimum_jerk_set([START], GOAL, duration=1.0)
    with pytest.raises(ValueError, match=match):
        demos.preprocess(**options)


def test_segment_too_short_is_an_error():
    t = np.linspace(0, 1, 40)
    q = np.zeros((40, 1))
    q[20:] = 1.0  # a step, with a velocity spike at one sample
    v = np.zeros((40, 1))
    v[20] = 39.0
    demo = Demonstration(t, q, v, np.zeros((40, 1)))
    with pytest.raises(ValueError, match="demonstration 0: the segmented motion spans 3 samples"):
        DemonstrationSet([demo]).preprocess(smoothing="none")


def test_processed_rejects_inconsistent_shapes():
    z = np.zeros((2, 3, 10))
    with pytest.raises(ValueError, match=r"goals must have shape \(3, 2\); got \(2, 3\)"):
        ProcessedDemonstrations(
            phase=np.linspace(0, 1, 10),
            positions=z,
            velocities=z,
            accelerations=z,
            durations=np.ones(3),
            goals=np.zeros((2, 3)),
            dof_names=("a", "b"),
            raw_times=(),
            raw_positions=(),
        )
