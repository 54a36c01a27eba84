"""The arm at its edges: unreachable, singular and malformed commands, bad helper arguments.

The differential IK must hold its command and never output NaN whatever the pose input; the
constructors and helpers must raise TypeError/ValueError naming the argument (several of
these inputs aborted the whole process inside Drake before they were checked).
"""

import numpy as np
import pytest

from drake_dmp.arm.demonstrations import TOOL_ORIENTATION
from drake_dmp.arm.diff_ik import (
    FOLLOWING,
    INVALID_INPUT,
    LAGGING,
    NO_SOLUTION,
    STUCK,
    DifferentialIk,
)
from drake_dmp.arm.ik import solve_pose_ik
from drake_dmp.arm.plant import HOME_POSITIONS
from drake_dmp.arm.systems import JointFeedforward, PoseCommand, StatusCounter
from drake_dmp.demonstrations.synthetic import minimum_jerk_pose_set
from drake_dmp.diagrams.arm_reach import (
    ArmSettings,
    box_across_path,
    build_arm_diagram,
    moving_box,
)
from drake_dmp.diagrams.arm_runs import LinkClearance, StartPose, run_arm, start_poses
from drake_dmp.learning.poses import learn_poses
from drake_dmp.model.orientation import exp_map, multiply
from drake_dmp.online.obstacles import Polytope


@pytest.fixture(scope="module")
def home(arm):
    X = arm.end_effector_pose(HOME_POSITIONS)
    return X.translation(), X.rotation().ToQuaternion().wxyz()


def _run(arm, poses, q0=None):
    """Step the IK through a list of pose commands; the states and statuses after each."""
    ik = DifferentialIk(arm, dt=0.01, initial_positions=q0)
    context = ik.CreateDefaultContext()
    states, statuses = [], []
    for pose in poses:
        ik.GetInputPort("pose").FixValue(context, np.asarray(pose, dtype=float))
        context.SetDiscreteState(ik.EvalUniquePeriodicDiscreteUpdate(context))
        states.append(ik.GetOutputPort("desired_state").Eval(context).copy())
        statuses.append(ik.GetOutputPort("status").Eval(context).copy())
    return np.array(states), np.array(statuses)


def _within_limits(arm, states):
    lo, hi = arm.position_limits[:, 0], arm.position_limits[:, 1]
    assert np.all(np.isfinite(states))
    assert np.all(states[:, :7] >= lo)
    assert np.all(states[:, :7] <= hi)
    assert np.all(np.abs(states[:, 7:]) <= arm.velocity_limits + 1e-9)


@pytest.mark.parametrize("scale", [-1.0, 5.0, 1e-11, 1e200])
def test_any_nonzero_quaternion_length_and_sign_is_followed(arm, home, scale):
    p, q = home
    states, statuses = _run(arm, [np.r_[p, scale * q]] * 3)
    assert np.all(statuses[:, 0] == FOLLOWING)  # 1e200: Drake raised "not normalized" before
    np.testing.assert_allclose(states[-1, :7], HOME_POSITIONS, atol=1e-9)


@pytest.mark.parametrize(
    "bad",
    [
        [np.nan, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0],
        [np.inf, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0],
        [0.5, 0.0, 0.5, 1e-13, 0.0, 0.0, 0.0],  # a zero quaternion
        [0.5, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0],
        [1.7e308, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0],  # p / dt overflows
    ],
)
def test_invalid_commands_between_valid_ones_are_held(arm, home, bad):
    p, q = home
    target = np.r_[p + np.array([0.01, 0.0, 0.0]), q]
    states, statuses = _run(arm, [target] * 5 + [bad] * 3 + [target] * 5)
    _within_limits(arm, states)
    assert np.all(np.isfinite(statuses))
    assert np.all(statuses[5:8, 0] == INVALID_INPUT)
    np.testing.assert_array_equal(states[5:8, :7], np.repeat(states[4:5, :7], 3, axis=0))
    np.testing.assert_array_equal(states[5:8, 7:], 0.0)
    np.testing.assert_array_equal(statuses[5:8, 1:], np.repeat(statuses[4:5, 1:], 3, axis=0))
    assert statuses[-1, 0] in (FOLLOWING, LAGGING)  # it resumes


@pytest.mark.parametrize("distance", [1e6, 1e300])
def test_absurdly_far_targets_report_a_finite_error(arm, home, distance):
    _, q = home
    states, statuses = _run(arm, [np.r_[distance, 0.0, 0.5, q]] * 5)
    _within_limits(arm, states)
    assert np.all(np.isfinite(statuses))  # 1e300: the error was inf before
    assert np.all(statuses[:, 0] == NO_SOLUTION)
    assert statuses[-1, 1] == pytest.approx(distance, rel=1e-6)
    np.testing.assert_array_equal(states[:, :7], np.repeat([HOME_POSITIONS], 5, axis=0))


def test_singular_postures_never_give_nan(arm):
    """The arm stretched straight up (shoulder/elbow/wrist singular) pushed in every direction."""
    lo, hi = arm.position_limits[:, 0], arm.position_limits[:, 1]
    q0 = np.clip(np.zeros(7), lo + 0.01, hi - 0.01)  # joint 4 cannot reach 0: nearly straight
    X = arm.end_effector_pose(q0)
    quat = X.rotation().ToQuaternion().wxyz()
    codes = set()
    for step in ([0, 0, 0.05], [0, 0, -0.3], [0.05, 0, 0], [0, 0.05, 0], [0, 0, 0]):
        poses = [np.r_[X.translation() + step, quat]] * 40
        states, statuses = _run(arm, poses, q0=q0)
        _within_limits(arm, states)
        assert np.all(np.isfinite(statuses))
        codes |= set(statuses[:, 0].astype(int).tolist())
    assert codes <= {FOLLOWING, LAGGING, STUCK, NO_SOLUTION}
    assert codes & {LAGGING, STUCK, NO_SOLUTION}  # the push along the stretched arm is reported


def test_a_half_turn_orientation_command_is_bounded(arm, home):
    p, q = home
    flipped = multiply(q, exp_map(np.array([np.pi, 0.0, 0.0])))
    states, statuses = _run(arm, [np.r_[p, flipped]] * 60)
    _within_limits(arm, states)
    assert np.all(np.isfinite(statuses))
    assert statuses[-1, 0] != FOLLOWING  # joint limits stop it before the half turn


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"dt": "0.01"}, TypeError, r"dt must be a finite number > 0 \(seconds\); got str"),
        ({"dt": None}, TypeError, "dt must be a finite number > 0"),
        ({"centering_gain": np.nan}, ValueError, "centering_gain must be a finite number >= 0"),
        ({"centering_gain": -1.0}, ValueError, "centering_gain must be a finite number >= 0"),
        ({"position_margin": -1e-3}, ValueError, "position_margin must be a finite number >= 0"),
        ({"position_margin": 5.0}, ValueError, "position_margin must be below half the narrowest"),
        ({"tolerance": 0.0}, ValueError, "tolerance must be a finite number > 0"),
        ({"initial_positions": "home"}, TypeError, "initial_positions must be an array of real"),
        ({"nominal_positions": np.zeros(6)}, ValueError, "nominal_positions must be 7 finite"),
    ],
)  # fmt: skip
def test_differential_ik_arguments(arm, kwargs, error, match):
    with pytest.raises(error, match=match):  # position_margin=5 aborted the process before
        DifferentialIk(arm, **({"dt": 0.01} | kwargs))


def test_differential_ik_wants_an_arm():
    with pytest.raises(TypeError, match="arm must be a PandaArm; got str"):
        DifferentialIk("panda", dt=0.01)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"seed": np.zeros(6)}, ValueError, r"seed must have shape \(7,\)"),  # aborted before
        ({"seed": "home"}, TypeError, "seed must be an array of real numbers"),
        ({"tolerance": -1.0}, ValueError, "tolerance must be a finite number > 0"),
        ({"position": "here"}, TypeError, "position must be an array of real numbers"),
        ({"quaternion": [[1.0, 0, 0, 0]]}, ValueError, r"quaternion must have shape \(4,\)"),
    ],
)
def test_pose_ik_arguments(arm, kwargs, error, match):
    args = {"position": [0.5, 0.0, 0.6], "quaternion": TOOL_ORIENTATION} | kwargs
    with pytest.raises(error, match=match):
        solve_pose_ik(arm, args.pop("position"), args.pop("quaternion"), **args)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"n_codes": 0}, ValueError, "n_codes must be an integer >= 1; got 0"),
        ({"n_codes": 2.5}, ValueError, "n_codes must be an integer >= 1; got 2.5"),
        ({"size": 0}, ValueError, "size must be an integer >= 1; got 0"),
        ({"dt": 0.0}, ValueError, r"dt must be a finite number > 0 \(seconds\); got 0.0"),
    ],
)
def test_status_counter_arguments(kwargs, error, match):
    with pytest.raises(error, match=match):
        StatusCounter(**({"n_codes": 3, "size": 2, "dt": 0.01} | kwargs))


def test_feedforward_and_pose_command_arguments(arm):
    with pytest.raises(TypeError, match="dt must be a finite number > 0"):
        JointFeedforward(arm, dt="fast")
    with pytest.raises(TypeError, match="arm must be a PandaArm"):
        JointFeedforward(None, dt=0.01)
    with pytest.raises(ValueError, match=r"goal_orientation must have shape \(4,\)"):
        PoseCommand(np.ones((2, 4)))
    command = PoseCommand(TOOL_ORIENTATION)
    context = command.CreateDefaultContext()
    command.set_goal_orientation(context, -3.0 * TOOL_ORIENTATION)
    np.testing.assert_allclose(command.goal_orientation(context), -TOOL_ORIENTATION, atol=1e-16)


# -- diagram helpers -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def small_primitives():
    """Three short reaches on the drawing plane (cheap to learn)."""
    rng = np.random.default_rng(0)
    starts_q = multiply(TOOL_ORIENTATION, exp_map(rng.normal(0.0, 0.2, (3, 3))))
    starts_p = np.array([0.5, 0.1, 0.5]) + rng.normal(0.0, 0.03, (3, 3))
    demos = minimum_jerk_pose_set(starts_p, [0.5, -0.05, 0.6], starts_q, TOOL_ORIENTATION,
                                  duration=1.0, rest_after=0.2)  # fmt: skip
    return learn_poses(demos, 4, optimize_basis=False)


BOX = Polytope.oriented_box([0.6, 0.0, 0.55], [0.02, 0.02, 0.02])


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"obstacles": BOX}, TypeError, r"got one Polytope \(use \[it\]\)"),
        ({"obstacles": (Polytope.box([0, 0], [1, 1]),)}, ValueError, "dimension 3; got 2"),
        ({"obstacles": (Polytope(np.array([[1.0, 0, 0]]), np.array([0.0])),)}, ValueError,
         r"obstacles\[0\] must be a bounded 3-D polytope"),
        ({"goal_position": [0.5, 0.0]}, ValueError, r"goal_position must have shape \(3,\)"),
        ({"goal_position": [0.5, 0.0, np.nan]}, ValueError, "goal_position must be finite"),
        ({"goal_orientation": np.zeros(4)}, ValueError, "goal_orientation is .* non-zero"),
        ({"settings": {"horizon": 5}}, TypeError, "settings must be a ArmSettings; got dict"),
        ({"meshcat": "localhost"}, TypeError, "meshcat must be a Meshcat; got str"),
    ],
)  # fmt: skip
def test_build_arm_diagram_arguments(small_primitives, kwargs, error, match):
    with pytest.raises(error, match=match):
        build_arm_diagram(small_primitives, **kwargs)
    with pytest.raises(TypeError, match="primitives must be a PosePrimitives; got PrimitiveSet"):
        build_arm_diagram(small_primitives.primitives)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"horizon": 0}, ValueError, "horizon must be an integer >= 1; got 0"),
        ({"n_basis": 1.5}, ValueError, "n_basis must be an integer >= 1"),
        ({"time_step": 0.0}, ValueError, r"time_step must be a finite number > 0 \(s\)"),
        ({"clearance": -0.01}, ValueError, "clearance must be a finite number >= 0"),
        ({"margin": np.nan}, ValueError, "margin must be a finite number >= 0"),
        ({"settle": np.inf}, ValueError, "settle must be a finite number >= 0"),
        ({"workspace": np.zeros(3)}, TypeError, r"workspace must be a pair \(lower"),
        ({"workspace": (np.ones(3), np.zeros(3))}, ValueError, "workspace must have lower < upper"),
        ({"workspace": (np.zeros(2), np.ones(2))}, ValueError, r"workspace lower must have shape"),
    ],
)  # fmt: skip
def test_arm_settings_fields(kwargs, error, match):
    with pytest.raises(error, match=match):
        ArmSettings(**kwargs)


def test_scenario_helpers_arguments(small_primitives):
    with pytest.raises(ValueError, match="fraction must be a finite number >= 0 and <= 1; got 2"):
        box_across_path(small_primitives, fraction=2.0)
    with pytest.raises(ValueError, match=r"size must be a finite number > 0 \(m\)"):
        box_across_path(small_primitives, size=0.0)
    with pytest.raises(TypeError, match="primitives must be a PosePrimitives"):
        box_across_path(small_primitives.primitives)
    with pytest.raises(ValueError, match=r"speed must be a finite number \(m/s\); got nan"):
        moving_box(small_primitives, speed=np.nan)
    with pytest.raises(ValueError, match=r"at least 7 demonstrations .*; got 3"):
        start_poses(small_primitives)
    with pytest.raises(TypeError, match=r"got one Polytope \(use \[it\]\)"):
        LinkClearance(BOX)
    with pytest.raises(ValueError, match=r"position must have shape \(3,\)"):
        StartPose("s", [0.5, 0.0], TOOL_ORIENTATION, True)
    with pytest.raises(ValueError, match=r"quaternion is .* non-zero"):
        StartPose("s", [0.5, 0.0, 0.5], np.zeros(4), True)


def test_run_arm_arguments(small_primitives):
    ad = build_arm_diagram(small_primitives)
    start = small_primitives.demonstration_start(0)
    pose = StartPose("demo0", start["position"], start["quaternion"], True)
    for t_end in (-1.0, 0.0, np.nan):  # -1 aborted the process in Simulator.AdvanceTo
        with pytest.raises(ValueError, match=r"t_end must be a finite number > 0 \(s\)"):
            run_arm(ad, pose, t_end=t_end)
    with pytest.raises(TypeError, match="start must be a StartPose; got tuple"):
        run_arm(ad, (start["position"], start["quaternion"]))
    with pytest.raises(TypeError, match="ad must be a ArmDiagram"):
        run_arm(ad.diagram, pose)
    result = run_arm(ad, pose, t_end=0.05)  # and a valid call still runs
    assert not result.has_nan
