"""The documented contract of ``learn`` and ``learn_poses``: defaults, fit info, errors.

The defaults are checked against the explicit calls they stand for (``learn(raw)`` is
``learn(raw.preprocess(n_samples=100), 5)``), the pose primitives' start and reproduction
against each other's definitions (a start is the reproduced motion's first sample), the
errors against the messages they promise (argument first, what was expected, what came).
"""

import json
import logging

import numpy as np
import pytest

from drake_dmp import learn
from drake_dmp.demonstrations.poses import POSE_DOF_NAMES, preprocess_poses
from drake_dmp.demonstrations.synthetic import minimum_jerk_pose_set, minimum_jerk_set
from drake_dmp.learning.fit import fit_dof
from drake_dmp.learning.poses import POSE_FORMAT_NAME, PosePrimitives, learn_poses
from drake_dmp.model.basis import fixed_basis
from drake_dmp.model.config import DmpConfig
from drake_dmp.model.orientation import exp_map, multiply
from drake_dmp.online.poses import generalize_pose, tangent_start

FIT_KEYS = {
    "dof", "method", "objective", "fixed_objective", "trajectory_objective",
    "fixed_trajectory_objective", "status", "success", "iterations", "seconds",
    "condition_number",
}  # fmt: skip


@pytest.fixture(scope="module")
def demos():
    return minimum_jerk_set([[1.0, 0.5], [0.6, 0.4]], [0.0, 0.0], duration=1.0, n_samples=120)


def test_defaults_are_five_basis_functions_and_100_samples(demos):
    fixed = learn(demos, optimize_basis=False, progress=False)
    explicit = learn(demos.preprocess(n_samples=100), 5, optimize_basis=False, progress=False)
    assert fixed.n_basis == 5
    np.testing.assert_array_equal(fixed.weights, explicit.weights)
    assert fixed.config == DmpConfig()


def test_fit_info_reports_each_dof(demos):
    processed = demos.preprocess(n_samples=30)
    prims = learn(processed, 3, optimize_basis=False, progress=False)
    assert [info["dof"] for info in prims.fit_info] == list(processed.dof_names)
    for info in prims.fit_info:
        assert set(info) == FIT_KEYS
        assert info["method"] == "fixed"
        assert info["status"] == "fixed basis"
        assert info["success"] is True
        assert info["iterations"] == 0
        assert 0.0 < info["seconds"] < 60.0
        assert info["objective"] == info["fixed_objective"] > 0
    nlp = learn(processed, 3, max_iter=1, progress=True)  # one iteration is a valid limit
    assert all(info["iterations"] <= 1 for info in nlp.fit_info)
    assert all(info["method"] != "fixed" for info in nlp.fit_info)


def test_a_dof_at_rest_keeps_the_fixed_basis_and_zero_weights():
    """Zero targets: nothing to optimise (no NLP, no iterations), zero weights."""
    zeros, phase = np.zeros((2, 30)), np.linspace(0.0, 1.0, 30)
    fit = fit_dof(zeros, zeros, zeros, phase, n_basis=4, config=DmpConfig(), refine=True)
    assert (fit.method, fit.iterations, fit.status) == ("fixed", 0, "fixed basis")
    np.testing.assert_array_equal(fit.weights, 0.0)
    centers, widths = fixed_basis(4, DmpConfig(), 30)
    np.testing.assert_array_equal(fit.centers, centers)
    np.testing.assert_array_equal(fit.widths, widths)


def test_as_many_basis_functions_as_samples_is_allowed(demos):
    processed = demos.preprocess(n_samples=10)
    assert learn(processed, 10, optimize_basis=False, progress=False).n_basis == 10
    match = r"^each demonstration has 10 samples; expected at least n_basis=11$"
    with pytest.raises(ValueError, match=match):
        learn(processed, 11, optimize_basis=False, progress=False)


def test_basis_limit_is_that_of_the_sample_count(demos):
    """The width floor 1/(M-1) shortens the centres' span: 16 basis functions at M = 20."""
    processed = demos.preprocess(n_samples=20)
    assert learn(processed, 16, optimize_basis=False, progress=False).n_basis == 16
    match = r"^n_basis=17 basis functions cannot be delta_c=0.05 apart on \[0, 0.774\]; "
    with pytest.raises(ValueError, match=match + r"use n_basis <= 16"):
        learn(processed, 17, optimize_basis=False, progress=False)


def test_the_config_is_used_and_kept(demos):
    config = DmpConfig(alpha=-100.0, beta=-20.0, delta_c=0.08)
    processed = demos.preprocess(n_samples=40)
    prims = learn(processed, 4, config=config, optimize_basis=False, progress=False)
    default = learn(processed, 4, optimize_basis=False, progress=False)
    assert prims.config == config
    assert np.abs(prims.weights - default.weights).max() > 1.0  # other gains, other weights


def test_learn_logs_what_it_learned(demos, caplog):
    with caplog.at_level(logging.INFO, logger="drake_dmp.learning.learn"):
        learn(demos.preprocess(n_samples=30), 3, optimize_basis=False, progress=False)
    assert "learned 2 DoF x 2 demonstrations, N=3" in caplog.messages


@pytest.mark.parametrize(
    ("options", "error", "match"),
    [
        ({"config": {"alpha": -1.0}}, TypeError, r"^config must be a DmpConfig; got dict"),
        (
            {"max_iter": 0},
            ValueError,
            r"^max_iter must be an integer >= 1 and <= 2147483647; got 0$",
        ),
        ({"optimize_basis": "yes"}, TypeError, r"^optimize_basis must be a bool"),
        ({"refine": 1}, TypeError, r"^refine must be a bool"),
        ({"progress": "no"}, TypeError, r"^progress must be a bool"),
    ],
)
def test_learn_errors_name_the_argument(demos, options, error, match):
    with pytest.raises(error, match=match):
        learn(demos, 3, **options)


def test_learn_rejects_what_is_not_demonstrations():
    match = r"^demos must be a DemonstrationSet or ProcessedDemonstrations; got list$"
    with pytest.raises(TypeError, match=match):
        learn([[0.0, 1.0]], 3)


# --- pose primitives ------------------------------------------------------------------

GOAL_Q = exp_map(np.array([0.0, 0.5, 0.1]))


@pytest.fixture(scope="module")
def pose_demos():
    rng = np.random.default_rng(1)
    starts_q = multiply(GOAL_Q, exp_map(rng.normal(0.0, 0.4, (3, 3))))
    starts_p = rng.normal(0.0, 0.1, (3, 3))
    return minimum_jerk_pose_set(
        starts_p, [0.4, 0.0, 0.3], starts_q, GOAL_Q, duration=[1.0, 1.5, 2.0], n_samples=80,
        rest_after=0.2,
    )  # fmt: skip


@pytest.fixture(scope="module")
def poses(pose_demos):
    return learn_poses(pose_demos, 4, n_samples=60, optimize_basis=False)


def test_learn_poses_is_learn_in_the_goal_charts(pose_demos, poses):
    """learn_poses = preprocess_poses, then learn with the same options."""
    processed = preprocess_poses(pose_demos, n_samples=60)
    explicit = learn(processed.demonstrations, 4, optimize_basis=False, progress=False)
    np.testing.assert_array_equal(poses.primitives.weights, explicit.weights)
    np.testing.assert_array_equal(poses.goal_orientations, processed.goal_orientations)
    default = learn_poses(pose_demos, optimize_basis=False)
    explicit = learn(preprocess_poses(pose_demos, n_samples=100).demonstrations, 5,
                     optimize_basis=False, progress=False)  # fmt: skip
    np.testing.assert_array_equal(default.primitives.weights, explicit.weights)
    options = {"smoothing": "savgol", "window_length": 9}
    smoothed = learn_poses(pose_demos, 4, n_samples=60, preprocess_options=options,
                           optimize_basis=False)  # fmt: skip
    processed = preprocess_poses(pose_demos, n_samples=60, **options)
    explicit = learn(processed.demonstrations, 4, optimize_basis=False, progress=False)
    np.testing.assert_array_equal(smoothed.primitives.weights, explicit.weights)


def test_demonstration_start_is_the_reproduction_start(poses):
    for d in range(poses.n_demos):
        start = poses.demonstration_start(d)
        traj = poses.reproduce(d)
        assert traj.times.shape == (200,)
        np.testing.assert_allclose(start["position"], traj.positions[0], atol=1e-12)
        np.testing.assert_allclose(np.abs(start["quaternion"] @ traj.quaternions[0]), 1.0)
        np.testing.assert_allclose(start["velocity"], traj.tangent_velocities[0, :3], atol=1e-9)
        np.testing.assert_allclose(
            start["tangent_velocity"], traj.tangent_velocities[0, 3:], atol=1e-9
        )
        np.testing.assert_allclose(start["goal_orientation"], poses.goal_orientations[d])
    with pytest.raises(ValueError, match=r"^demonstration index d=3 out of range \[0, 3\)$"):
        poses.demonstration_start(3)


def test_pose_reproduce_returns_the_tangent_motion(poses):
    times = np.linspace(0.0, 1.2, 7)
    traj = poses.reproduce(1, times=times)
    plain = poses.primitives.reproduce(1, times=times)
    np.testing.assert_array_equal(traj.times, times)
    np.testing.assert_array_equal(traj.tangent, plain.positions)
    np.testing.assert_array_equal(traj.tangent_velocities, plain.velocities)
    np.testing.assert_allclose(traj.positions, plain.positions[:, :3])
    assert poses.reproduce(1, n_samples=7).times.shape == (7,)


def test_pose_primitives_validation(poses):
    prims, goals = poses.primitives, poses.goal_orientations
    with pytest.raises(TypeError, match=r"^primitives must be a PrimitiveSet; got str$"):
        PosePrimitives("p", goals)
    renamed = prims.select([0, 1, 2, 3, 4, 5])
    renamed = type(prims)(**{**renamed.__dict__, "dof_names": tuple("abcdef")})
    expected = r"^primitives must have the DoF \['x', 'y', 'z', 'rx', 'ry', 'rz'\]; "
    with pytest.raises(ValueError, match=expected + r"got \['a', 'b', 'c', 'd', 'e', 'f'\]$"):
        PosePrimitives(renamed, goals)
    with pytest.raises(ValueError, match=r"^goal_orientations must have shape \(\.\.\., 4\)"):
        PosePrimitives(prims, goals[:, :3])
    match = r"^goal_orientations must have shape \(3, 4\); got \(2, 4\)$"
    with pytest.raises(ValueError, match=match):
        PosePrimitives(prims, goals[:2])
    made = PosePrimitives(prims, goals.tolist())
    assert isinstance(made.goal_orientations, np.ndarray)
    with pytest.raises(ValueError, match="read-only"):
        made.goal_orientations[0, 0] = 1.0
    assert prims.dof_names == POSE_DOF_NAMES


def test_pose_file_errors_start_with_the_file_name(tmp_path, poses):
    path = tmp_path / "p.npz"
    poses.save(path)
    with np.load(path, allow_pickle=False) as data:
        contents = {k: data[k] for k in data.files}
    cases = {
        "v2.npz": (
            {"pose_meta": np.array(json.dumps({"format": POSE_FORMAT_NAME, "version": 2}))},
            r": file format version 2 is not supported; expected 1$",
        ),
        "no_goals.npz": ({"goal_orientations": None}, r": missing entry 'goal_orientations'$"),
        "bad_goals.npz": (
            {"goal_orientations": np.ones((2, 4))},
            r": inconsistent pose primitives file \(goal_orientations must have shape \(3, 4\)",
        ),
        "extra.npz": ({"notes": np.zeros(1)}, r": unknown arrays \['notes'\]"),
    }  # fmt: skip
    for name, (change, match) in cases.items():
        changed = {k: v for k, v in (contents | change).items() if v is not None}
        np.savez(tmp_path / name, **changed)
        with pytest.raises(ValueError, match=rf"^{tmp_path / name}{match}"):
            PosePrimitives.load(tmp_path / name)


def test_generalize_pose_starts_with_the_given_velocities(poses):
    """The start velocities reach the DS (8); the pose trajectory carries the tangent motion."""
    start = poses.demonstration_start(0)
    v, w = np.array([0.3, -0.2, 0.1]), np.array([0.0, 0.5, -0.4])
    traj, result = generalize_pose(
        poses, start["position"], start["quaternion"], velocity=v, tangent_velocity=w,
        goal_position=start["goal_position"], goal_orientation=start["goal_orientation"],
    )  # fmt: skip
    np.testing.assert_allclose(traj.tangent_velocities[0], np.r_[v, w], atol=1e-9)
    np.testing.assert_array_equal(traj.tangent, result.trajectory.positions)
    np.testing.assert_array_equal(traj.tangent_velocities, result.trajectory.velocities)


FINITE3 = r" must be a finite array of shape \(3,\)"
ANY4 = r" must have shape \(\.\.\., 4\)"


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"position": [0.0, 0.0]}, ValueError, r"^position" + FINITE3 + r"; got \(2,\)$"),
        ({"goal_position": [0.0, np.nan, 0.0]}, ValueError, r"^goal_position" + FINITE3),
        ({"quaternion": [1.0, 0.0, 0.0]}, ValueError, r"^quaternion" + ANY4),
        ({"goal_orientation": [1.0, 0.0]}, ValueError, r"^goal_orientation" + ANY4),
        ({"velocity": [0.0, 1.0]}, ValueError, r"^velocity must have shape \(3,\); got \(2,\)$"),
        ({"tangent_velocity": np.zeros(4)}, ValueError, r"^tangent_velocity must have shape"),
        ({"primitives": "p"}, TypeError, r"^primitives must be PosePrimitives; got str$"),
    ],
)  # fmt: skip
def test_generalize_pose_errors_name_the_argument(poses, kwargs, error, match):
    start = poses.demonstration_start(0)
    args = {"primitives": poses, "position": start["position"], "quaternion": start["quaternion"]}
    args |= kwargs
    with pytest.raises(error, match=match):
        generalize_pose(
            args.pop("primitives"), args.pop("position"), args.pop("quaternion"), **args
        )


def test_tangent_start_names_its_goal_orientation():
    with pytest.raises(ValueError, match=r"^goal_orientation" + ANY4):
        tangent_start(np.zeros(3), [1.0, 0.0, 0.0, 0.0], np.zeros(3), [1.0, 0.0])
    x0, goal = tangent_start([1, 2, 3], [2.0, 0.0, 0.0, 0.0], [0, 0, 0], [1.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(x0, [1.0, 2.0, 3.0, 0.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_array_equal(goal, np.zeros(6))
