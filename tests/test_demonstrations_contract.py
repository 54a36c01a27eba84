"""The demonstrations layer's documented contract beyond its own test files.

LASA: names in the documented (case-insensitive) order, the "did you mean" hints pinned
for known inputs. Savitzky-Golay: the defaults and integer input against SciPy. Synthetic
pose demonstrations: the rotation angle from the start follows the quintic
10τ³ - 15τ⁴ + 6τ⁵ of the whole angle about one fixed axis (written out here with
``2 arccos |q₀·q|``), in step with the minimum-jerk positions.
"""

import logging
import re
import sys
import warnings

import numpy as np
import pytest
from scipy.interpolate import make_smoothing_spline
from scipy.signal import savgol_filter

from drake_dmp.demonstrations.io import NPZ_FORMAT, load_csv, load_npz, save_csv, save_npz
from drake_dmp.demonstrations.lasa import lasa_names, load_lasa
from drake_dmp.demonstrations.poses import (
    PoseDemonstration,
    PoseDemonstrationSet,
    load_pose_csv,
    preprocess_poses,
    save_pose_csv,
)
from drake_dmp.demonstrations.preprocessing import resample_segment, smooth_and_differentiate
from drake_dmp.demonstrations.recordings import (
    Demonstration,
    DemonstrationSet,
    DemonstrationWarning,
    ProcessedDemonstrations,
)
from drake_dmp.demonstrations.savgol import savgol_interp, savgol_smooth_many
from drake_dmp.demonstrations.synthetic import (
    minimum_jerk,
    minimum_jerk_pose_set,
    minimum_jerk_set,
    minimum_jerk_slerp,
    minimum_jerk_state,
    with_rest,
    with_white_noise,
)


def test_lasa_names_are_sorted_ignoring_case():
    names = lasa_names()
    assert names == sorted(names, key=str.lower)
    assert names.index("heee") < names.index("JShape")  # not plain sorting (upper first)


@pytest.mark.parametrize(
    ("name", "hint"),
    [
        ("sshape", " (did you mean 'Sshape', 'Zshape', 'WShape'?)"),  # same name first
        ("Shape", " (did you mean 'WShape', 'Sshape', 'RShape'?)"),  # the 3 closest
        ("xyz", ""),  # nothing close: no hint
    ],
)
def test_unknown_lasa_names_hint_at_the_closest(name, hint):
    expected = f"unknown LASA shape {name!r}{hint}; expected one of {lasa_names()}"
    with pytest.raises(ValueError, match=r"^unknown LASA shape") as info:
        load_lasa(name)
    assert str(info.value) == expected


def test_savgol_defaults_and_integer_samples_match_scipy():
    """deriv=0, delta=1 by default; integer samples are filtered as floats, like SciPy."""
    x = np.arange(40) ** 2 % 7  # integers
    ours = savgol_interp(x, 9, 2)
    assert ours.dtype == float
    np.testing.assert_allclose(ours, savgol_filter(x, 9, 2), rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        savgol_interp(x, 9, 2, deriv=1), savgol_filter(x, 9, 2, deriv=1), rtol=0, atol=1e-12
    )


def test_savgol_window_must_exceed_the_order():
    match = r"^window must be odd with polyorder \(3\) < window <= 9 samples; got 3$"
    with pytest.raises(ValueError, match=match):
        savgol_interp(np.zeros(9), 3, 3)
    with pytest.raises(ValueError, match=match):
        list(savgol_smooth_many(np.zeros((9, 1)), [3], 3))
    assert list(savgol_smooth_many(np.zeros((9, 1)), [], 3)) == []  # no window, nothing


def _angle(a, b):
    return 2.0 * np.arccos(np.clip(np.abs(np.sum(a * b, axis=-1)), 0.0, 1.0))


def _axis_angle(axis, angle):
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])


def _quintic(tau):
    tau = np.clip(tau, 0.0, 1.0)
    return 10 * tau**3 - 15 * tau**4 + 6 * tau**5


def test_minimum_jerk_slerp_follows_the_quintic_about_one_axis():
    q0 = _axis_angle([0.0, 0.0, 1.0], 0.3)
    g = _axis_angle([0.0, 0.0, 1.0], 0.3 + 2.0)  # 2 rad further about z
    times = np.linspace(-0.5, 3.0, 36)  # before, during (duration 2 s) and after
    q = minimum_jerk_slerp(times, q0, -g, duration=2.0)  # -g: the same rotation, shortest arc
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(_angle(q, q0), 2.0 * _quintic(times / 2.0), atol=1e-9)
    np.testing.assert_allclose(q[:, 1:3], 0.0, atol=1e-12)  # stays about the z axis
    np.testing.assert_allclose(np.abs(q[-1] @ g), 1.0, atol=1e-12)
    for duration in (0.0, -1.0, np.inf):
        with pytest.raises(ValueError, match=r"^duration must be a positive number of seconds"):
            minimum_jerk_slerp(times, q0, g, duration=duration)
    with pytest.raises(ValueError, match=r"^start must have shape"):
        minimum_jerk_slerp(times, q0[:3], g, duration=1.0)
    with pytest.raises(ValueError, match=r"^goal must have shape"):
        minimum_jerk_slerp(times, q0, g[:3], duration=1.0)


def test_minimum_jerk_pose_set_orientations_move_with_the_positions():
    starts_p = np.array([[0.1, 0.0, 0.0], [0.0, 0.2, 0.1]])
    starts_q = np.array([_axis_angle([1.0, 0.0, 0.0], 1.0), _axis_angle([0.0, 1.0, 1.0], 0.5)])
    goal_q = _axis_angle([1.0, 0.0, 0.0], -0.2)
    durations = [1.0, 2.0]
    poses = minimum_jerk_pose_set(
        starts_p, [0.0, 0.0, 0.3], starts_q, goal_q, duration=durations, n_samples=51,
        rest_before=0.2, rest_after=0.1,
    )  # fmt: skip
    plain = minimum_jerk_set(
        starts_p, [0.0, 0.0, 0.3], duration=durations, n_samples=51, rest_before=0.2,
        rest_after=0.1,
    )  # fmt: skip
    for d, (pose, demo) in enumerate(zip(poses, plain, strict=True)):
        np.testing.assert_array_equal(pose.times, demo.times)
        np.testing.assert_array_equal(pose.positions, demo.positions)
        total = _angle(starts_q[d], goal_q)
        dt = durations[d] / 50
        tau = (pose.times - round(0.2 / dt) * dt) / durations[d]
        np.testing.assert_allclose(_angle(pose.quaternions, starts_q[d]), total * _quintic(tau),
                                   atol=1e-9)  # fmt: skip
    goals = np.array([goal_q, starts_q[0]])  # one goal per demonstration
    per_demo = minimum_jerk_pose_set(starts_p, [0, 0, 0], starts_q, goals, duration=1.0)
    assert per_demo[0].n_samples == 101  # the default sample count
    np.testing.assert_allclose(np.abs(per_demo[1].quaternions[-1] @ starts_q[0]), 1.0)
    match = r"^start_orientations must have shape \(2, 4\); got \(1, 4\)$"
    with pytest.raises(ValueError, match=match):
        minimum_jerk_pose_set(starts_p, [0, 0, 0], starts_q[:1], goal_q, duration=1.0)
    match = r"^goal_orientation must have shape \(4,\) or \(2, 4\); got \(3, 4\)$"
    with pytest.raises(ValueError, match=match):
        minimum_jerk_pose_set(starts_p, [0, 0, 0], starts_q, np.ones((3, 4)), duration=1.0)
    with pytest.raises(ValueError, match=r"^start_orientations must have shape \(\.\.\., 4\)"):
        minimum_jerk_pose_set(starts_p, [0, 0, 0], starts_q[:, :3], goal_q, duration=1.0)
    with pytest.raises(ValueError, match=r"^goal_orientation must have shape \(\.\.\., 4\)"):
        minimum_jerk_pose_set(starts_p, [0, 0, 0], starts_q, goal_q[:3], duration=1.0)


def test_minimum_jerk_after_rest_is_the_closed_form():
    """q(t) = q0 + (g - q0)(10τ³ - 15τ⁴ + 6τ⁵), τ = (t - rest) / duration, 4 samples minimum."""
    demo = minimum_jerk([0.5, -1.0], [1.5, 1.0], duration=2.0, n_samples=21, rest_before=0.3)
    assert demo.velocities is None  # derivatives only on request
    tau = (demo.times - 0.3) / 2.0
    expected = np.array([0.5, -1.0]) + np.outer(_quintic(tau), [1.0, 2.0])
    np.testing.assert_allclose(demo.positions, expected, atol=1e-12)
    assert minimum_jerk([0.0], [1.0], duration=1.0, n_samples=4).n_samples == 4
    for n in (3, 5.0, True):
        with pytest.raises(ValueError, match=rf"^n_samples must be an integer >= 4; got {n!r}$"):
            minimum_jerk([0.0], [1.0], duration=1.0, n_samples=n)
    with pytest.raises(ValueError, match=r"^rest_after must be >= 0 seconds; got -1$"):
        minimum_jerk([0.0], [1.0], duration=1.0, rest_after=-1)


def test_noise_is_drawn_from_the_seed():
    clean = minimum_jerk([0.0, 1.0], [1.0, 0.0], duration=1.0, n_samples=11)
    noisy = minimum_jerk([0.0, 1.0], [1.0, 0.0], duration=1.0, n_samples=11, noise_std=0.1,
                         seed=3)  # fmt: skip
    expected = np.random.default_rng(3).normal(0.0, 0.1, size=(11, 2))
    np.testing.assert_allclose(noisy.positions - clean.positions, expected, atol=1e-12)


def test_minimum_jerk_set_passes_every_option_on():
    starts, goal = [[0.0, 0.0], [1.0, 2.0]], [3.0, 1.0]
    options = {
        "via_points": [[2.0, 2.0]], "via_times": [0.25], "rest_before": 0.1, "rest_after": 0.2,
        "include_derivatives": True,
    }  # fmt: skip
    demos = minimum_jerk_set(starts, goal, duration=[1.0, 2.0], n_samples=41, **options)
    for d, duration in enumerate([1.0, 2.0]):
        single = minimum_jerk(starts[d], goal, duration=duration, n_samples=41, **options)
        np.testing.assert_array_equal(demos[d].times, single.times)
        np.testing.assert_array_equal(demos[d].positions, single.positions)
        np.testing.assert_array_equal(demos[d].velocities, single.velocities)
    assert demos[0].n_samples == 41 + 4 + 8  # the rest at the sample period 1/40 s
    default = minimum_jerk_set(starts, goal, duration=1.0)[0]
    assert default.n_samples == 101
    assert default.velocities is None  # derivatives only on request
    noisy = minimum_jerk_set(starts, goal, duration=1.0, noise_std=0.01, seed=0)
    clean = minimum_jerk_set(starts, goal, duration=1.0)
    assert 0.005 < np.std(noisy[1].positions - clean[1].positions) < 0.02


def _recorded(ends_at_rest=False):
    t = np.linspace(0.0, 1.0, 21)
    demos = [Demonstration(t, np.column_stack([t**2, np.sin(t) + d])) for d in range(2)]
    return DemonstrationSet(demos, dof_names=("u", "v"), ends_at_rest=ends_at_rest)


def test_with_rest_pads_at_the_sample_period_from_time_zero():
    padded = with_rest(_recorded(), 0.1, 0.25)
    assert padded.dof_names == ("u", "v")
    assert padded.ends_at_rest is True
    demo = padded[1]
    assert demo.n_samples == 21 + 2 + 5
    np.testing.assert_allclose(demo.times, 0.05 * np.arange(28), atol=1e-12)
    np.testing.assert_allclose(demo.positions[:3], [[0.0, 1.0]] * 3)
    for name, before, after in (("before", -1.0, 0.0), ("after", 0.0, np.inf)):
        value = before if name == "before" else after
        with pytest.raises(ValueError, match=rf"^{name} must be >= 0 seconds; got {value}$"):
            with_rest(_recorded(), before, after)


def test_with_white_noise_is_seeded_scaled_by_the_range_and_keeps_the_set():
    demos = _recorded()
    noisy = with_white_noise(demos, 0.01)  # seed 0 by default
    assert noisy.dof_names == ("u", "v")
    assert noisy.ends_at_rest is False
    rng = np.random.default_rng(0)
    for demo, out in zip(demos, noisy, strict=True):
        sigma = 0.01 * np.ptp(demo.positions, axis=0)
        np.testing.assert_allclose(out.positions - demo.positions,
                                   sigma * rng.standard_normal((21, 2)), atol=1e-12)  # fmt: skip


def test_minimum_jerk_through_unequally_spaced_via_points_is_c2_and_ends_at_rest():
    """Three via points at unequal times: met from both sides, q, v, a continuous there."""
    via, tv = np.array([[2.0, 0.0], [-1.0, 1.0], [0.5, 3.0]]), np.array([0.3, 0.9, 1.7])
    kwargs = {"duration": 2.0, "via_points": via, "via_times": tv}
    eps = 1e-7
    for side in (-eps, eps):
        q, v, a = minimum_jerk_state(tv + side, [0.0, 0.0], [1.0, 2.0], **kwargs)
        np.testing.assert_allclose(q, via, atol=1e-5)
        _q2, v2, a2 = minimum_jerk_state(tv - side, [0.0, 0.0], [1.0, 2.0], **kwargs)
        np.testing.assert_allclose(v, v2, atol=1e-4 * np.abs(v).max())
        np.testing.assert_allclose(a, a2, atol=1e-4 * np.abs(a).max())
    q, v, a = minimum_jerk_state(np.array([0.0, 2.0 - eps, 2.0]), [0.0, 0.0], [1.0, 2.0], **kwargs)
    np.testing.assert_allclose(q[[0, 2]], [[0.0, 0.0], [1.0, 2.0]], atol=1e-9)
    np.testing.assert_allclose(v[1], 0.0, atol=1e-4)  # at rest when it arrives
    np.testing.assert_allclose(a[1], 0.0, atol=1e-2)


def test_default_via_times_divide_the_motion_equally():
    via = np.array([[3.0], [-2.0]])
    q, _, _ = minimum_jerk_state(np.array([2 / 3, 4 / 3]), [0.0], [1.0], duration=2.0,
                                 via_points=via)  # fmt: skip
    np.testing.assert_allclose(q, via, atol=1e-12)
    # one DoF: via points may be given as a flat sequence
    q, _, _ = minimum_jerk_state(np.array([2 / 3, 4 / 3]), [0.0], [1.0], duration=2.0,
                                 via_points=[3.0, -2.0])  # fmt: skip
    np.testing.assert_allclose(q, via, atol=1e-12)


VIA_SHAPE = r"^via_points must be finite with shape \(K, 2\); got \(2,\)$"
INSIDE = r"^via_times must be strictly increasing inside \(0, duration=2.0\)"


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"duration": 0.0}, r"^duration must be a positive number of seconds; got 0.0$"),
        ({"duration": np.inf}, r"^duration must be a positive number of seconds; got inf$"),
        ({"start": [[0.0, 1.0]]}, r"^start must have shape \(F,\); got \(1, 2\)$"),
        ({"start": [np.nan, 0.0]}, r"^start must be finite; got \[nan  0\.\]$"),
        ({"goal": [1.0, 2.0, 3.0]}, r"^goal must have shape \(2,\); got \(3,\)$"),
        ({"via_times": [0.5]}, r"^via_times given without via_points; expected both or neither$"),
        ({"via_points": [1.0, 2.0]}, VIA_SHAPE),
        ({"via_points": [[1.0, 2.0]], "via_times": [0.0]}, INSIDE + r"; got \[0\.\]$"),
        ({"via_points": [[1.0, 2.0]], "via_times": [2.0]}, INSIDE + r"; got \[2\.\]$"),
        ({"via_points": [[1.0, 2.0]] * 2, "via_times": [0.5, 0.5]}, INSIDE),
    ],
)  # fmt: skip
def test_minimum_jerk_state_errors(kwargs, match):
    args = {"start": [0.0, 0.0], "goal": [1.0, 1.0], "duration": 2.0} | kwargs
    with pytest.raises(ValueError, match=match):
        minimum_jerk_state(np.array([0.5]), args.pop("start"), args.pop("goal"), **args)


def test_csv_blank_lines_anywhere_are_skipped(tmp_path):
    path = tmp_path / "d.csv"
    path.write_text("t,x\n0,1\n\n,\n0.5,2\n1,3\n,\n1.5,4\n")
    demo = load_csv(path)[0]
    np.testing.assert_array_equal(demo.times, [0.0, 0.5, 1.0, 1.5])
    np.testing.assert_array_equal(demo.positions[:, 0], [1.0, 2.0, 3.0, 4.0])


def test_csv_argument_errors(tmp_path):
    match = r"^path_or_paths is empty; expected at least one CSV file$"
    with pytest.raises(ValueError, match=match):
        load_csv([])
    with pytest.raises(TypeError, match=r"^time_column must be a non-empty string; got ''$"):
        load_csv(tmp_path / "d.csv", time_column="")


def test_save_csv_creates_nested_directories_and_overwrites(tmp_path):
    demos = minimum_jerk_set([[0.0, 1.0]], [1.0, 0.0], duration=1.0, n_samples=11)
    out = tmp_path / "a" / "b"
    save_csv(demos, out)
    paths = save_csv(demos, out)  # again, into the existing directory
    back = load_csv(paths)
    np.testing.assert_array_equal(back[0].positions, demos[0].positions)


def _npz(path, **arrays):
    base = {"format": np.array(NPZ_FORMAT), "version": np.array(1),
            "dof_names": np.array(["a"]), "n_demos": np.array(1),
            "times_0": np.arange(4.0), "positions_0": np.zeros((4, 1))}  # fmt: skip
    np.savez(path, **{k: v for k, v in (base | arrays).items() if v is not None})
    return path


@pytest.mark.parametrize(
    ("arrays", "match"),
    [
        ({"format": np.array("other")}, r": format is 'other'; expected 'drake-dmp-demo"),
        ({"version": None}, r": version None is not supported; expected 1 or 2$"),
        ({"version": np.array("abc")}, r": version 'abc' is not supported; expected 1 or 2$"),
        ({"n_demos": None}, r": missing array 'n_demos'$"),
        ({"n_demos": np.array("two")}, r": corrupt n_demos or dof_names \("),
        ({"positions_0": None}, r": missing array 'positions_0'$"),
        ({"positions_0": np.zeros((3, 1))}, r" \(demonstration 0\): "),
        ({"dof_names": np.array(["a", "b"])}, r": dof_names has 2 names; expected 1 "),
    ],
)  # fmt: skip
def test_npz_errors_start_with_the_file_name(tmp_path, arrays, match):
    path = _npz(tmp_path / "d.npz", **arrays)
    with pytest.raises(ValueError, match=rf"^{path}{match}"):
        load_npz(path)
    save_npz(load_npz(_npz(tmp_path / "ok.npz")), tmp_path / "again.npz")  # the base is valid


def test_a_slice_of_a_set_keeps_its_names_and_rest_flag():
    demos = _recorded(ends_at_rest=False)
    part = demos[1:]
    assert part.n_demos == 1
    assert part.dof_names == ("u", "v")
    assert part.ends_at_rest is False
    np.testing.assert_array_equal(part[0].positions, demos[1].positions)


def _processed(**changes):
    F, D, M = 2, 3, 5
    arrays = {
        "phase": np.linspace(0.0, 1.0, M), "positions": np.zeros((F, D, M)),
        "velocities": np.zeros((F, D, M)), "accelerations": np.zeros((F, D, M)),
        "durations": np.ones(D), "goals": np.zeros((D, F)), "dof_names": ["a", "b"],
        "raw_times": [np.arange(4.0)] * D, "raw_positions": [np.zeros((4, F))] * D,
    }  # fmt: skip
    return ProcessedDemonstrations(**(arrays | changes))


def test_processed_demonstrations_defaults_and_immutability():
    p = _processed()
    assert p.dof_names == ("a", "b")
    np.testing.assert_array_equal(p.start_times, np.zeros(3))
    for array in (p.start_times, p.positions, p.durations, p.raw_times[0]):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 1.0
    given = _processed(start_times=[0.1, 0.2, 0.3])
    np.testing.assert_array_equal(given.start_times, [0.1, 0.2, 0.3])


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"positions": np.zeros((2, 3))}, r"^positions must have shape \(F, D, M\); got \(2, 3\)$"),
        ({"goals": np.zeros((2, 2))}, r"^goals must have shape \(3, 2\); got \(2, 2\)$"),
        ({"start_times": np.zeros(2)}, r"^start_times must have shape \(3,\); got \(2,\)$"),
        ({"raw_times": [np.arange(4.0)]}, r"^raw_times must hold 3 arrays \(one per "
                                          r"demonstration\); got 1$"),
        ({"dof_names": ["a"]}, r"^dof_names has 1 names; expected 2 \(one per DoF\)$"),
    ],
)  # fmt: skip
def test_processed_demonstrations_errors(changes, match):
    with pytest.raises(ValueError, match=match):
        _processed(**changes)


def _cut_motion():
    """A minimum-jerk motion cut at 3/4 of its duration: it ends at 56.25 % of its peak speed.

    The speed profile is 30τ² - 60τ³ + 30τ⁴ (peak 1.875 at τ = 1/2, 1.0546875 at 3/4).
    """
    demo = minimum_jerk([0.0, 1.0], [1.0, 0.0], duration=1.0, n_samples=201)
    return Demonstration(demo.times[:151], demo.positions[:151])


def _percent(text):
    return float(re.search(r"demonstration 0 \(([0-9.]+) %\)", text).group(1))


def test_a_record_that_ends_in_motion_warns_at_the_callers_line():
    demos = DemonstrationSet([_cut_motion()])
    with pytest.warns(DemonstrationWarning) as record:
        demos.preprocess()
    (warning,) = record
    # points at the user's call (under mutation testing mutmut's trampoline is that caller)
    trampoline = sys.modules.get("mutmut.mutation.trampoline")
    callers = {__file__} | ({trampoline.__file__} if trampoline else set())
    assert warning.filename in callers
    text = str(warning.message)
    start = "1 demonstration(s) do not come to rest at the end; speed at the last sample as a "
    assert text.startswith(start + "fraction of the peak speed: demonstration 0 (")
    # printed to 0.1 %; the smoothed edge speed: measured 56.2 (SciPy's interp edge fit)
    assert _percent(text) == pytest.approx(56.25, abs=0.2)
    end = "end in motion by design, build the set with ends_at_rest=False"
    assert text.endswith("%); expected at most 2 % (velocity_threshold). If your recordings " + end)


def test_a_set_that_ends_in_motion_by_design_logs_instead(caplog):
    demos = DemonstrationSet([_cut_motion()], ends_at_rest=False)
    with warnings.catch_warnings(), caplog.at_level(logging.INFO, "drake_dmp.demonstrations"):
        warnings.simplefilter("error")
        demos.preprocess(velocity_threshold=0.1)
    (message,) = caplog.messages
    assert message.startswith("1 demonstration(s) do not come to rest at the end")
    assert message.endswith("expected at most 10 % (velocity_threshold) (expected: the set ends "
                            "in motion by design)")  # fmt: skip


def test_preprocess_outputs_end_exactly_at_the_goal_and_start_the_clock_at_zero():
    demo = minimum_jerk([0.0, 1.0], [1.0, 0.0], duration=1.0, n_samples=101, rest_before=0.3,
                        rest_after=0.2)  # fmt: skip
    p = DemonstrationSet([demo]).preprocess()
    assert p.n_samples == 100  # the default
    np.testing.assert_array_equal(p.positions[..., -1], 0.0)
    assert np.all(np.abs(p.positions[..., -2]) > 0)  # only the last sample is pinned
    raw = p.raw_times[0]
    assert raw[0] == 0.0
    assert raw[-1] == pytest.approx(p.durations[0], abs=1e-12)
    assert 0.2 < p.start_times[0] < 0.31  # the motion starts after 0.3 s of rest
    assert DemonstrationSet([demo]).preprocess(n_samples=2).n_samples == 2


def test_preprocess_passes_its_options_on():
    rng = np.random.default_rng(4)
    exact = minimum_jerk([0.0], [1.0], duration=1.0, n_samples=201, include_derivatives=True)
    noisy = Demonstration(exact.times, exact.positions + rng.normal(0, 1e-3, (201, 1)),
                          exact.velocities, exact.accelerations)  # fmt: skip
    p = DemonstrationSet([noisy]).preprocess(segment=False)
    tau = p.phase
    analytic = 60 * tau - 180 * tau**2 + 120 * tau**3  # q̈ T² of the quintic, T = 1 s
    np.testing.assert_allclose(p.accelerations[0, 0], analytic, atol=1e-6)  # the given ones
    plain = DemonstrationSet([Demonstration(noisy.times, noisy.positions)], ends_at_rest=False)
    stiff = plain.preprocess(smoothing="spline", spline_lambda=1e-2, segment=False)
    loose = plain.preprocess(smoothing="spline", spline_lambda=1e-9, segment=False)
    assert np.abs(stiff.accelerations - loose.accelerations).max() > 1.0
    wide = plain.preprocess(velocity_threshold=0.3)
    narrow = plain.preprocess()
    assert wide.durations[0] < narrow.durations[0] - 0.1


def test_a_four_sample_segment_is_the_shortest_accepted():
    t = np.linspace(0, 1, 40)
    q = np.zeros((40, 1))
    q[20], q[21:] = 0.5, 1.0
    v = np.zeros((40, 1))
    v[20:22] = 19.5
    p = DemonstrationSet([Demonstration(t, q, v, np.zeros((40, 1)))]).preprocess(smoothing="none")
    assert p.raw_times[0].size == 4
    v[21] = 0.0
    q[21] = 1.0
    short = DemonstrationSet([Demonstration(t, q, v, np.zeros((40, 1)))])
    match = r"^demonstration 0: the segmented motion spans 3 samples \(samples 19 to 21\); "
    with pytest.raises(ValueError, match=match + r"expected at least 4$"):
        short.preprocess(smoothing="none")


def test_motion_below_round_off_of_the_position_scale_is_no_motion():
    demo = minimum_jerk([1000.0, 0.0], [1000.0 + 1e-7, 0.0], duration=1.0, n_samples=101)
    match = r"^demonstration 0: start equals goal in every DoF \('q0', 'q1'\) within 1e-9"
    with pytest.raises(ValueError, match=match):
        DemonstrationSet([demo]).preprocess(smoothing="none")


THRESHOLD = r"^velocity_threshold must be a fraction of the peak speed in \(0, 1\)"


@pytest.mark.parametrize(
    ("options", "error", "match"),
    [
        ({"velocity_threshold": "x"}, TypeError, THRESHOLD + r"; got str 'x'$"),
        ({"window_length": 0}, ValueError, r"^window_length must be an integer >= 1; got 0$"),
        ({"window_length": 1}, ValueError, r"window_length must be odd, > polyorder \(3\)"),
        ({"polyorder": -1}, ValueError, r"^polyorder must be an integer >= 0; got -1$"),
        ({"polyorder": 0}, ValueError, r"polyorder must be >= 2"),
    ],
)  # fmt: skip
def test_preprocess_option_errors(options, error, match):
    demos = minimum_jerk_set([[0.0]], [1.0], duration=1.0)
    with pytest.raises(error, match=match):
        demos.preprocess(**options)


@pytest.mark.parametrize(
    ("demonstrations", "error", "match"),
    [
        ("ab", TypeError, r"^demonstrations must be a sequence of Demonstration; got str$"),
        (None, TypeError, r"^demonstrations must be a sequence of Demonstration; got NoneType$"),
        ([], ValueError, r"^demonstrations is empty; expected at least one Demonstration$"),
    ],
)
def test_set_construction_errors(demonstrations, error, match):
    with pytest.raises(error, match=match):
        DemonstrationSet(demonstrations)


def test_mixed_dof_counts_are_named():
    a = minimum_jerk([0.0, 1.0], [1.0, 0.0], duration=1.0, n_samples=11)
    b = minimum_jerk([0.0], [1.0], duration=1.0, n_samples=11)
    match = r"^demonstration 1 has 1 DoF; expected 2 \(the DoF count of demonstration 0\)$"
    with pytest.raises(ValueError, match=match):
        DemonstrationSet([a, b])


def test_processed_arrays_are_float_copies():
    positions = np.zeros((2, 3, 5))
    p = _processed(positions=positions, durations=[1, 2, 3])
    positions[0, 0, 0] = 7.0  # the caller's array stays the caller's
    assert p.positions[0, 0, 0] == 0.0
    assert p.durations.dtype == float


def _pose_arrays(n=6):
    t = np.linspace(0.0, 1.0, n)
    q = np.column_stack([np.cos(t / 2), np.sin(t / 2), np.zeros(n), np.zeros(n)])
    return t, np.column_stack([t, 2 * t, 0 * t]), q


def test_pose_set_from_arrays_defaults_and_errors():
    t, p, q = _pose_arrays()
    demos = PoseDemonstrationSet.from_arrays([t], [p], [q])
    assert demos.ends_at_rest is True
    assert demos.n_demos == 1
    np.testing.assert_array_equal(demos[0].positions, p)
    by_design = PoseDemonstrationSet.from_arrays([t, t], [p, p], [q, q], ends_at_rest=False)
    assert by_design.ends_at_rest is False
    assert by_design.n_demos == 2
    match = (r"^times_list, positions_list and quaternions_list have \[1, 1, 2\] entries; "
             r"expected one of each per demonstration$")  # fmt: skip
    with pytest.raises(ValueError, match=match):
        PoseDemonstrationSet.from_arrays([t], [p], [q, q])


def test_pose_csv_round_trip_into_new_directories_and_blank_lines(tmp_path):
    t, p, q = _pose_arrays()
    demos = PoseDemonstrationSet([PoseDemonstration(t, p, q)])
    (path,) = save_pose_csv(demos, tmp_path / "a" / "b")
    text = path.read_text().splitlines()
    path.write_text("\n".join([text[0], ",,,,,,,", *text[1:4], "", *text[4:]]) + "\n")
    back = load_pose_csv(path)
    np.testing.assert_array_equal(back[0].times, t)
    np.testing.assert_array_equal(back[0].quaternions, demos[0].quaternions)


def test_pose_csv_errors_name_the_file(tmp_path):
    header = "t,x,y,z,qw,qx,qy,qz"
    cases = {
        "missing.csv": (None, r": no such file$"),
        "empty.csv": ("", r": file is empty; expected a header row$"),
        "columns.csv": ("t,x,y,z,qw\n", r": header \['t', 'x', 'y', 'z', 'qw'\] lacks columns "
                        r"\['qx', 'qy', 'qz'\]; expected t,x,y,z,qw,qx,qy,qz$"),
        "no_rows.csv": (header + "\n", r": has 0 samples; expected at least 4$"),
    }  # fmt: skip
    for name, (text, match) in cases.items():
        path = tmp_path / name
        if text is not None:
            path.write_text(text)
        with pytest.raises(ValueError, match=rf"^{path}{match}"):
            load_pose_csv([path])


def test_pose_demonstration_stores_validated_read_only_arrays():
    t, p, q = _pose_arrays()
    demo = PoseDemonstration(list(t), p.astype(int).tolist(), (3.0 * q).tolist())
    assert isinstance(demo.times, np.ndarray)
    assert demo.positions.dtype == float
    np.testing.assert_allclose(demo.quaternions, q, atol=1e-12)  # normalised
    for array in (demo.times, demo.positions, demo.quaternions):
        with pytest.raises(ValueError, match="read-only"):
            array[0, ...] = 0.0
    assert PoseDemonstrationSet([demo]).ends_at_rest is True


@pytest.mark.parametrize(
    ("demonstrations", "error", "match"),
    [
        ([], ValueError, r"^demonstrations is empty; expected at least one PoseDemonstration$"),
        ([1], TypeError, r"^demonstration 0 must be a PoseDemonstration; got int$"),
    ],
)
def test_pose_set_construction_errors(demonstrations, error, match):
    with pytest.raises(error, match=match):
        PoseDemonstrationSet(demonstrations)


def test_preprocess_poses_warns_once_and_returns_unit_read_only_charts():
    """A record cut in motion: the chart is refined over several rounds, warned once."""
    t = np.linspace(0.0, 1.0, 101)
    angle = 1.2 * (10 * t**3 - 15 * t**4 + 6 * t**5)
    q = np.column_stack([np.cos(angle / 2), np.zeros(101), np.sin(angle / 2), np.zeros(101)])
    p = np.column_stack([t, 0 * t, 0 * t])
    demos = PoseDemonstrationSet([PoseDemonstration(t[:70], p[:70], q[:70])] * 2)
    with pytest.warns(DemonstrationWarning) as record:
        processed = preprocess_poses(demos, n_samples=30)
    assert len(record) == 1
    g = processed.goal_orientations
    np.testing.assert_allclose(np.linalg.norm(g, axis=1), 1.0, atol=1e-12)
    with pytest.raises(ValueError, match="read-only"):
        g[0, 0] = 1.0
    np.testing.assert_allclose(processed.demonstrations.goals[:, 3:], 0.0, atol=1e-9)
    with pytest.raises(TypeError, match=r"^demos must be a PoseDemonstrationSet; got list$"):
        preprocess_poses([demos[0]])


def test_resample_segment_scales_derivatives_by_the_duration():
    """A cubic on [1, 4] s (T = 3): q' = q̇ T, q'' = q̈ T², exact for cubics."""
    t = np.linspace(1.0, 4.0, 13)
    q, v, a = ((t - 1) ** 3)[:, None], (3 * (t - 1) ** 2)[:, None], (6 * (t - 1))[:, None]
    qm, vm, am = resample_segment(t, q, v, a, 7)
    s = 3.0 * np.linspace(0.0, 1.0, 7)  # t - 1 at the resampled points
    np.testing.assert_allclose(qm[:, 0], s**3, atol=1e-10)
    np.testing.assert_allclose(vm[:, 0], 3 * s**2 * 3, atol=1e-10)
    np.testing.assert_allclose(am[:, 0], 6 * s * 9, atol=1e-10)


def test_spline_smoothing_uses_the_given_lambda():
    """Against SciPy's make_smoothing_spline with the same λ, per DoF."""
    rng = np.random.default_rng(2)
    t = np.linspace(0.0, 1.0, 60)
    q = np.column_stack([np.sin(3 * t), t**2]) + rng.normal(0, 0.01, (60, 2))
    smoothed, velocity, _ = smooth_and_differentiate(t, q, smoothing="spline", spline_lambda=1e-4)
    for f in range(2):
        spline = make_smoothing_spline(t, q[:, f], lam=1e-4)
        np.testing.assert_allclose(smoothed[:, f], spline(t), atol=1e-12)
        np.testing.assert_allclose(velocity[:, f], spline.derivative()(t), atol=1e-9)


def test_csv_files_with_other_columns_are_named(tmp_path):
    (tmp_path / "a.csv").write_text("t,x,y\n0,0,0\n1,1,1\n2,2,2\n3,3,3\n")
    (tmp_path / "b.csv").write_text("t,y,x\n0,0,0\n1,1,1\n2,2,2\n3,3,3\n")
    match = (rf"^{tmp_path / 'b.csv'}: DoF columns \['y', 'x'\] differ from \['x', 'y'\] in "
             rf"{tmp_path / 'a.csv'}; expected the same columns in the same order in every "
             r"file$")  # fmt: skip
    with pytest.raises(ValueError, match=match):
        load_csv(tmp_path)


def test_tangent_set_checks_one_chart_per_demonstration():
    t, p, q = _pose_arrays()
    demos = PoseDemonstrationSet([PoseDemonstration(t, p, q)] * 2)
    with pytest.raises(ValueError, match=r"^centers must have shape \(2, 4\); got \(1, 4\)$"):
        demos.tangent_set(q[-1:])
    with pytest.raises(ValueError, match=r"^centers must have shape \(\.\.\., 4\)"):
        demos.tangent_set(q[-2:, :3])
    tangent = demos.tangent_set(q[[-1, 0]])
    np.testing.assert_allclose(tangent[0].positions[-1, 3:], 0.0, atol=1e-12)  # own chart
    np.testing.assert_allclose(tangent[1].positions[0, 3:], 0.0, atol=1e-12)
