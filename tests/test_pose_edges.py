"""Pose demonstrations at their edges: half-turn motions, far goals, bad files and arguments."""

import warnings

import numpy as np
import pytest

from drake_dmp.demonstrations.poses import (
    CSV_COLUMNS,
    PoseDemonstration,
    PoseDemonstrationSet,
    load_pose_csv,
    pose_from_tangent,
    save_pose_csv,
)
from drake_dmp.demonstrations.recordings import DemonstrationWarning
from drake_dmp.demonstrations.synthetic import minimum_jerk_pose_set, minimum_jerk_slerp
from drake_dmp.learning.poses import PosePrimitives, learn_poses
from drake_dmp.model.orientation import angle_between, exp_map, mean_quaternion, multiply
from drake_dmp.online.mpc import DmpMpc
from drake_dmp.online.poses import generalize_pose, tangent_start

GOAL_Q = exp_map(np.array([0.0, 2.0, 0.3]))
GOAL_P = np.array([0.5, 0.0, 0.4])


@pytest.fixture(scope="module")
def demos():
    rng = np.random.default_rng(0)
    starts_q = multiply(GOAL_Q, exp_map(rng.normal(0.0, 0.5, (4, 3))))
    starts_p = GOAL_P + rng.normal(0.0, 0.1, (4, 3))
    return minimum_jerk_pose_set(starts_p, GOAL_P, starts_q, GOAL_Q, duration=2.0, rest_after=0.2)


@pytest.fixture(scope="module")
def poses(demos):
    return learn_poses(demos, 5, optimize_basis=False)


# -- a demonstration that turns through π relative to its goal --------------------------------
def _half_turn_demos():
    """Four demonstrations turning 3.6-3.9 rad about z into the goal (so they cross π)."""
    t = np.linspace(0.0, 2.0, 201)
    tau = np.clip(t / 1.8, 0.0, 1.0)
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    demos = []
    for total in (3.6, 3.7, 3.8, 3.9):
        to_go = total * (1.0 - s)
        q = multiply(GOAL_Q, exp_map(to_go[:, None] * np.array([0.0, 0.0, 1.0])))
        demos.append(PoseDemonstration(t, np.column_stack([s, 0 * s, 0 * s]), q))
    return PoseDemonstrationSet(demos)


def test_tangent_of_a_half_turn_crossing_is_continuous():
    demo = _half_turn_demos()[2]
    r = demo.tangent(GOAL_Q).positions[:, 3:]
    assert np.linalg.norm(r[0]) == pytest.approx(3.8, abs=1e-12)  # beyond π, not 3.8 - 2π
    assert np.max(np.linalg.norm(np.diff(r, axis=0), axis=1)) < 0.05  # no jump at π
    np.testing.assert_allclose(r[-1], 0.0, atol=1e-15)


def test_half_turn_demonstrations_are_reproduced():
    demos = _half_turn_demos()
    learned = learn_poses(demos, 5)  # 0.46 deg; shorter turns (2.6-2.9 rad) give 0.34 deg
    for d, demo in enumerate(demos):
        traj = learned.reproduce(d, times=demo.times)
        # before: 173-176 deg off (the tangent coordinates jumped from π to -π)
        assert np.degrees(np.max(angle_between(traj.quaternions, demo.quaternions))) < 1.0


# -- generalisation: far goals, q and -q, start at the goal ---------------------------------
@pytest.mark.parametrize("degrees", [170.0, 180.0])
def test_far_goal_orientation_is_reached_the_short_way(poses, demos, degrees):
    G = multiply(GOAL_Q, exp_map(np.radians(degrees) * np.array([1.0, 0.0, 0.0])))
    q0 = demos[0].quaternions[0]
    traj, _ = generalize_pose(poses, [0.2, 0.1, 0.5], q0, goal_orientation=G)
    assert np.all(np.isfinite(traj.quaternions))
    assert np.linalg.norm(traj.tangent[0, 3:]) <= np.pi
    assert angle_between(traj.quaternions[0], q0) < 1e-12
    assert np.degrees(angle_between(traj.quaternions[-1], G)) < 0.01
    flipped, _ = generalize_pose(poses, [0.2, 0.1, 0.5], -q0, goal_orientation=-G)
    assert np.max(angle_between(flipped.quaternions, traj.quaternions)) < 1e-12


@pytest.mark.parametrize(
    ("q", "G"),
    [
        (multiply(GOAL_Q, exp_map([0.0, 0.42, 0.56])), GOAL_Q),
        (np.array([0.0, 0.0, 0.6, 0.8]), np.array([1.0, 0.0, 0.0, 0.0])),  # w = 0: a half turn
    ],
)
def test_mpc_sees_the_same_start_for_q_and_minus_q(poses, q, G):
    x0, goal = tangent_start([0.3, 0.1, 0.5], q, GOAL_P, G)
    for qq, GG in ((-q, G), (q, -G), (-q, -G), (2.5 * q, G)):
        x, _ = tangent_start([0.3, 0.1, 0.5], qq, GOAL_P, GG)
        np.testing.assert_allclose(x, x0, rtol=0, atol=1e-15)  # before: [0, ∓π·0.6, ∓π·0.8]
    x_minus = tangent_start([0.3, 0.1, 0.5], -q, GOAL_P, G)[0]
    mpc = DmpMpc(poses.primitives, dt=0.01, horizon=5, goal=goal)
    a = mpc.run(np.column_stack([x0, np.zeros(6)]), 20).trajectory.positions
    b = mpc.run(np.column_stack([x_minus, np.zeros(6)]), 20).trajectory.positions
    np.testing.assert_array_equal(a, b)
    assert np.all(np.isfinite(a))


def test_start_at_the_goal_stays_there(poses):
    traj, _ = generalize_pose(poses, GOAL_P, -GOAL_Q, goal_orientation=GOAL_Q)
    assert np.max(angle_between(traj.quaternions, GOAL_Q)) < 1e-5
    x0, goal = tangent_start(GOAL_P, 3 * GOAL_Q, GOAL_P, GOAL_Q)
    np.testing.assert_allclose(x0[3:], 0.0, atol=1e-15)
    np.testing.assert_array_equal(goal, np.r_[GOAL_P, 0.0, 0.0, 0.0])


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"position": "abc"}, TypeError, "position must be an array of real numbers; got str"),
        ({"position": [1j, 0, 0]}, TypeError, "position must be an array of real numbers"),
        ({"quaternion": [[1.0, 0, 0, 0]] * 2}, ValueError, r"quaternion must have shape \(4,\)"),
        ({"quaternion": "wxyz"}, TypeError, "quaternion must be an array of real numbers"),
        ({"goal_orientation": [[1.0, 0, 0, 0]]}, ValueError, r"goal_orientation must have shape"),
        ({"velocity": [np.nan, 0, 0]}, ValueError, r"velocity must be finite; got \[nan, 0.0, 0"),
        ({"tangent_velocity": [0, np.inf, 0]}, ValueError, "tangent_velocity must be finite"),
        ({"velocity": "abc"}, TypeError, "velocity must be an array of real numbers"),
        ({"goal_position": None}, None, None),  # None is the default: allowed
    ],
)  # fmt: skip
def test_generalize_pose_names_bad_arguments(poses, kwargs, error, match):
    args = {"position": [0.2, 0.1, 0.5], "quaternion": GOAL_Q} | kwargs
    position, quaternion = args.pop("position"), args.pop("quaternion")
    if error is None:
        generalize_pose(poses, position, quaternion, t_end=0.1, **args)
        return
    with pytest.raises(error, match=match):
        generalize_pose(poses, position, quaternion, **args)


@pytest.mark.parametrize(
    ("d", "error", "match"),
    [
        (1.5, ValueError, "d must be an integer >= 0; got 1.5"),
        (True, TypeError, "d must be an integer >= 0; got bool"),
        ("0", TypeError, "d must be an integer >= 0; got str"),
        (4, ValueError, r"demonstration index d=4 out of range \[0, 4\)"),
    ],
)
def test_demonstration_start_checks_d(poses, d, error, match):
    with pytest.raises(error, match=match):
        poses.demonstration_start(d)
    assert poses.demonstration_start(2.0)["goal_orientation"].shape == (4,)  # integral float


def test_learn_poses_checks_preprocess_options(demos):
    with pytest.raises(TypeError, match="preprocess_options must be a dict of keyword options"):
        learn_poses(demos, 5, preprocess_options=[("smoothing", "savgol")])
    with pytest.raises(TypeError, match="preprocess_options must not hold 'n_samples'"):
        learn_poses(demos, 5, preprocess_options={"n_samples": 50})


def test_save_load_is_exact(tmp_path, poses, demos):
    path = tmp_path / "poses.npz"
    poses.save(path)
    back = PosePrimitives.load(path)
    np.testing.assert_array_equal(back.goal_orientations, poses.goal_orientations)
    np.testing.assert_array_equal(back.primitives.weights, poses.primitives.weights)
    q0 = demos[1].quaternions[0]
    a, _ = generalize_pose(poses, [0.2, 0.1, 0.5], q0, t_end=0.5)
    b, _ = generalize_pose(back, [0.2, 0.1, 0.5], q0, t_end=0.5)
    np.testing.assert_array_equal(a.quaternions, b.quaternions)
    np.testing.assert_array_equal(a.positions, b.positions)


# -- CSV files --------------------------------------------------------------------------------
HEADER = ",".join(CSV_COLUMNS)
ROWS = [f"{0.1 * i:.1f},{0.01 * i},0,0,1,0,0,0" for i in range(6)]


def _write(tmp_path, lines, name="demo.csv", **kwargs):
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n", **kwargs)
    return path


@pytest.mark.parametrize(
    ("lines", "match"),
    [
        (["time,x,y,z,qw,qx,qy,qz", *ROWS], r"no time column 't'; header is \['time'"),
        (["t,x,y,z,qw,qx,qy", *[r[: r.rindex(",")] for r in ROWS]], r"lacks columns \['qz'\]"),
        ([HEADER + ",x", *[r + ",5" for r in ROWS]], r"duplicate column names \['x'\]"),
        ([HEADER, *ROWS, "0.6,nan,0,0,1,0,0,0"], "is nan at sample 6"),
        ([HEADER, *ROWS[:3], "0.3,0,0,0,1,0,0"], r"demo.csv, line 5: 7 values; expected 8"),
        ([HEADER, *ROWS[:3], "0.3,0,0,0,1,0,0,0,1"], r"line 5: 9 values; expected 8"),
        ([HEADER, *ROWS[:3], "0.3,abc,0,0,1,0,0,0"], r"line 5: non-numeric value"),
        ([HEADER, *ROWS[:3], "0.3,,0,0,1,0,0,0"], r"line 5: non-numeric value"),
        ([HEADER, ROWS[0], ROWS[2], ROWS[1], *ROWS[3:]], r"increasing; got times\[1\] = 0.2"),
        ([HEADER, *ROWS[:3], ROWS[2], *ROWS[3:]], r"times\[2\] = 0.2 and times\[3\] = 0.2"),
        ([HEADER, *ROWS, "0.6,0,0,0,0,0,0,0"], r"quaternions\[6\] is \[0.0, 0.0, 0.0, 0.0\]"),
        ([HEADER], "has 0 samples"),
    ],
)  # fmt: skip
def test_bad_csv_files_name_file_and_cause(tmp_path, lines, match):
    path = _write(tmp_path, lines)
    with pytest.raises(ValueError, match=match) as info:
        load_pose_csv(path)
    assert str(path) in str(info.value)


def test_csv_reader_accepts_a_byte_order_mark_and_names_binary_files(tmp_path):
    plain = load_pose_csv(_write(tmp_path, [HEADER, *ROWS], name="a.csv"))
    bom = load_pose_csv(_write(tmp_path, [HEADER, *ROWS], name="b.csv", encoding="utf-8-sig"))
    np.testing.assert_array_equal(bom[0].positions, plain[0].positions)
    binary = tmp_path / "c.csv"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ValueError, match=r"c.csv: not a text CSV file"):
        load_pose_csv(binary)


@pytest.mark.parametrize(
    ("value", "match"),
    [
        (None, "path_or_paths must be a path .* or a sequence of paths; got NoneType"),
        (5, "got int"),
        ([5], r"path_or_paths\[0\] must be a path \(str or os.PathLike\); got int"),
    ],
)
def test_csv_paths_type_errors(value, match):
    with pytest.raises(TypeError, match=match):
        load_pose_csv(value)


def test_scalar_last_columns_read_by_name(tmp_path, demos):
    """A scalar-last file is read right when its header says so (the order cannot be guessed)."""
    (path,) = save_pose_csv(PoseDemonstrationSet([demos[0]]), tmp_path)
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    order = [0, 1, 2, 3, 5, 6, 7, 4]  # t, x, y, z, qx, qy, qz, qw
    other = tmp_path / "xyzw.csv"
    np.savetxt(other, data[:, order], delimiter=",", header="t,x,y,z,qx,qy,qz,qw", comments="",
               fmt="%.17g")  # fmt: skip
    back = load_pose_csv(other)[0].quaternions  # re-normalised: equal to rounding
    np.testing.assert_allclose(back, demos[0].quaternions, rtol=0, atol=1e-15)
    # the same columns labelled qw-first load as other rotations: documented, not detectable
    mislabelled = tmp_path / "mislabelled.csv"
    np.savetxt(mislabelled, data[:, order], delimiter=",", header=HEADER, comments="",
               fmt="%.17g")  # fmt: skip
    wrong = load_pose_csv(mislabelled)[0].quaternions
    assert np.max(angle_between(wrong, demos[0].quaternions)) > 0.5


def test_undersampled_rotation_warns():
    t = np.linspace(0.0, 1.0, 5)
    fast = exp_map(np.outer(np.linspace(0.0, 7.0, 5), [0.0, 0.0, 1.0]))  # 100 deg per sample
    with pytest.warns(DemonstrationWarning, match=r"quaternions\[0\] and quaternions\[1\] are 100"):
        PoseDemonstration(t, np.zeros((5, 3)), fast)
    with warnings.catch_warnings():
        warnings.simplefilter("error", DemonstrationWarning)
        slow = exp_map(np.outer(np.linspace(0.0, 5.0, 5), [0.0, 0.0, 1.0]))  # 72 deg: fine
        PoseDemonstration(t, np.zeros((5, 3)), slow)


T10 = np.linspace(0.0, 1.0, 10)
Q10 = np.tile([1.0, 0.0, 0.0, 0.0], (10, 1))


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (lambda: PoseDemonstration(T10, np.zeros((10, 3)), "abc"), TypeError,
         "quaternions must be an array of real numbers; got str"),
        (lambda: PoseDemonstration(T10, np.zeros((10, 3)), Q10 + 1e-3j), TypeError,
         "quaternions must be an array of real numbers; got complex"),  # was: imaginary dropped
        (lambda: PoseDemonstration(T10, "abc", Q10), TypeError, "positions must be an array"),
        (lambda: PoseDemonstrationSet.from_arrays([T10], [np.zeros((10, 3))], [None]), TypeError,
         "demonstration 0: quaternions must be an array of real numbers; got NoneType"),
        (lambda: PoseDemonstrationSet(5), TypeError,
         "demonstrations must be a sequence of PoseDemonstration; got int"),
        (lambda: pose_from_tangent(np.zeros(6), np.zeros(4)), ValueError,
         "goal_orientation is .* expected a non-zero quaternion"),  # was: zero quaternions out
        (lambda: pose_from_tangent(np.zeros(5), GOAL_Q), ValueError,
         r"values must have shape \(\.\.\., 6\)"),
        (lambda: save_pose_csv([], "out"), TypeError, "demos must be a PoseDemonstrationSet"),
        (lambda: minimum_jerk_slerp(T10, np.ones((2, 4)), GOAL_Q, duration=1.0), ValueError,
         r"start must have shape \(4,\)"),
        (lambda: minimum_jerk_slerp("abc", GOAL_Q, GOAL_Q, duration=1.0), TypeError,
         "times must be an array of real numbers"),
        (lambda: mean_quaternion(np.zeros((0, 4))), ValueError, "quaternions is empty"),
    ],
)  # fmt: skip
def test_pose_constructors_name_bad_arguments(call, error, match):
    with pytest.raises(error, match=match):
        call()


def test_very_slow_rotations_are_learned_like_large_ones():
    """Turns of 1e-9 rad: no 0/0, and the relative reproduction error is that of 1e-3 rad turns."""
    relative = []
    for total in (1e-9, 1e-3):
        starts_q = multiply(GOAL_Q, exp_map(total * np.eye(3)))
        demos = minimum_jerk_pose_set(np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]]), np.ones(3),
                                      starts_q, GOAL_Q, duration=1.0, rest_after=0.2)  # fmt: skip
        learned = learn_poses(demos, 5)
        errors = [
            np.max(angle_between(learned.reproduce(d, times=x.times).quaternions, x.quaternions))
            for d, x in enumerate(demos)
        ]
        relative.append(max(errors) / total)
    assert relative[1] < 0.01  # 0.2 % measured
    assert relative[0] == pytest.approx(relative[1], rel=1e-3)


def test_constant_orientation_learns_zero_tangent_motion():
    """Every demonstration starts at its goal orientation: the tangent DoF stay at zero."""
    demos = minimum_jerk_pose_set(np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]]), np.ones(3),
                                  np.tile(-GOAL_Q, (3, 1)), GOAL_Q, duration=1.0)  # fmt: skip
    learned = learn_poses(demos, 5)
    np.testing.assert_array_equal(learned.primitives.weights[3:], 0.0)
    traj = learned.reproduce(1)
    assert np.max(angle_between(traj.quaternions, GOAL_Q)) < 1e-15
