"""Tests for pose demonstrations, pose primitives and their generalization (orientation DMPs)."""

import numpy as np
import pytest

from drake_dmp.demonstrations.poses import (
    PoseDemonstration,
    PoseDemonstrationSet,
    load_pose_csv,
    preprocess_poses,
    save_pose_csv,
)
from drake_dmp.demonstrations.synthetic import minimum_jerk_pose_set
from drake_dmp.learning.poses import PosePrimitives, learn_poses
from drake_dmp.model.orientation import angle_between, exp_map, from_tangent, multiply
from drake_dmp.model.primitives import PrimitiveSet
from drake_dmp.online.poses import generalize_pose
from drake_dmp.online.references import ReferenceTable

D = 6
GOAL_Q = exp_map(np.array([0.0, 0.9 * np.pi, 0.1]))
GOAL_P = np.array([0.4, 0.0, 0.3])


def _demos(seed: int = 0) -> PoseDemonstrationSet:
    """Minimum-jerk slerp demonstrations, start orientations up to ~100 deg from the goal."""
    rng = np.random.default_rng(seed)
    starts_q = multiply(GOAL_Q, exp_map(rng.normal(0.0, 0.6, (D, 3))))
    starts_p = GOAL_P + rng.normal(0.0, 0.1, (D, 3))
    return minimum_jerk_pose_set(
        starts_p,
        GOAL_P,
        starts_q,
        GOAL_Q,
        duration=rng.uniform(1.5, 2.5, D),
        n_samples=201,
        rest_before=0.2,
        rest_after=0.3,
    )


@pytest.fixture(scope="module")
def demos():
    return _demos()


@pytest.fixture(scope="module")
def learned(demos):
    return learn_poses(demos, 5)


def test_tangent_goals_are_zero_and_goals_are_the_segment_ends(demos, learned):
    np.testing.assert_allclose(learned.primitives.goals[:, 3:], 0.0, atol=1e-12)
    # the demonstrations end (at rest) at GOAL_Q
    np.testing.assert_allclose(angle_between(learned.goal_orientations, GOAL_Q), 0.0, atol=1e-6)
    start_angles = [angle_between(demo.quaternions[0], GOAL_Q) for demo in demos]
    assert max(start_angles) > np.radians(60)  # large rotations, not a small-angle test


def test_reproduction_error_below_one_degree_rms(demos, learned):
    processed = preprocess_poses(demos, n_samples=100).demonstrations
    for d, demo in enumerate(demos):
        t0, T = processed.start_times[d], processed.durations[d]
        m = (demo.times >= t0 - 1e-12) & (demo.times <= t0 + T + 1e-12)
        out = learned.reproduce(d, times=demo.times[m] - t0)
        err = angle_between(out.quaternions, demo.quaternions[m])
        assert np.degrees(np.sqrt(np.mean(err**2))) <= 1.0
        assert np.abs(out.positions - demo.positions[m]).max() < 5e-3


@pytest.mark.parametrize("d", range(D))
def test_proposition_1_from_a_demonstrations_own_start(learned, d):
    P = learned.primitives
    table = ReferenceTable(P, dt=0.01, duration=P.durations[d])
    start = learned.demonstration_start(d)
    traj, result = generalize_pose(learned, **start, references=table)
    K = len(traj.times) - 1
    ref = table.reference_trajectory(d, K, goal=np.r_[P.goals[d, :3], 0, 0, 0])
    g = learned.goal_orientations[d]
    assert angle_between(traj.quaternions, from_tangent(ref.positions[:, 3:], g)).max() < 1e-6
    np.testing.assert_allclose(traj.positions, ref.positions[:, :3], atol=1e-9)
    np.testing.assert_allclose(result.weights[:, :, d], 1.0, atol=1e-6)
    with pytest.raises(ValueError, match=r"demonstration index d=9 out of range \[0, 6\)"):
        learned.demonstration_start(9)


def _messy(demos, *, flip: bool, rescale: bool) -> PoseDemonstrationSet:
    rng = np.random.default_rng(7)
    out = []
    for d, demo in enumerate(demos):
        signs = np.where(rng.random(demo.n_samples) < 0.3, -1.0, 1.0) if flip else 1.0
        if flip and d % 2:
            signs = -signs  # the whole recording in the other hemisphere
        scale = rng.uniform(0.5, 2.0, demo.n_samples) if rescale else 1.0
        q = demo.quaternions * (signs * scale * np.ones(demo.n_samples))[:, None]
        out.append(PoseDemonstration(demo.times, demo.positions, q))
    return PoseDemonstrationSet(out)


def test_sign_flipped_recordings_give_identical_primitives(demos, learned):
    """Negation is exact in floating point, so the primitives are bitwise the same."""
    plain = learn_poses(_messy(demos, flip=False, rescale=False), 5)  # same normalisations
    other = learn_poses(_messy(demos, flip=True, rescale=False), 5)
    for name in ("centers", "widths", "weights", "initial_states", "goals"):
        np.testing.assert_array_equal(
            getattr(other.primitives, name), getattr(plain.primitives, name)
        )
    np.testing.assert_allclose(
        angle_between(other.goal_orientations, plain.goal_orientations), 0.0, atol=1e-15
    )


def test_unnormalised_flipped_recordings_reproduce_the_same_motion(demos, learned):
    """Normalising rounds (1e-16), which the basis NLP may amplify to ~1e-7 in the centres."""
    other = learn_poses(_messy(demos, flip=True, rescale=True), 5)
    for d in range(D):
        a, b = other.reproduce(d), learned.reproduce(d)
        assert angle_between(a.quaternions, b.quaternions).max() < 1e-5
        np.testing.assert_allclose(a.positions, b.positions, atol=1e-7)


def test_generalizes_to_a_new_goal_pose_and_start(learned):
    goal_q = multiply(GOAL_Q, exp_map(np.array([0.3, -0.2, 0.4])))
    start_q = -multiply(GOAL_Q, exp_map(np.array([-0.8, 0.5, 0.2])))  # sign must not matter
    traj, _result = generalize_pose(
        learned, [0.2, 0.2, 0.5], start_q, goal_position=[0.5, -0.1, 0.2], goal_orientation=goal_q
    )
    assert np.all(np.isfinite(traj.quaternions))
    assert angle_between(traj.quaternions[0], start_q) < 1e-9
    assert np.degrees(angle_between(traj.quaternions[-1], goal_q)) < 0.1
    np.testing.assert_allclose(traj.positions[-1], [0.5, -0.1, 0.2], atol=1e-3)
    np.testing.assert_allclose(np.linalg.norm(traj.quaternions, axis=1), 1.0, atol=1e-12)


def test_save_load_roundtrip(tmp_path, learned):
    path = tmp_path / "poses.npz"
    learned.save(path)
    back = PosePrimitives.load(path)
    np.testing.assert_array_equal(back.goal_orientations, learned.goal_orientations)
    np.testing.assert_array_equal(back.primitives.weights, learned.primitives.weights)
    # a primitives file holds nothing else: the pose file is not one
    with pytest.raises(ValueError, match=r"unknown arrays \['goal_orientations', 'pose_meta'\]"):
        PrimitiveSet.load(path)
    learned.primitives.save(tmp_path / "plain.npz")
    with pytest.raises(ValueError, match="no 'pose_meta' entry; not a drake-dmp-pose-primitives"):
        PosePrimitives.load(tmp_path / "plain.npz")


def test_csv_roundtrip_and_column_order(tmp_path, demos):
    paths = save_pose_csv(demos, tmp_path)
    back = load_pose_csv(tmp_path)
    assert len(back) == D
    assert paths[0].read_text().startswith("t,x,y,z,qw,qx,qy,qz\n")
    np.testing.assert_allclose(back[2].quaternions, demos[2].quaternions, rtol=0, atol=1e-15)
    # any column order, by name
    data = np.column_stack([demos[0].quaternions, demos[0].times, demos[0].positions])
    np.savetxt(tmp_path / "x.csv", data, delimiter=",", header="qw,qx,qy,qz,t,x,y,z", comments="")
    np.testing.assert_array_equal(
        load_pose_csv(tmp_path / "x.csv")[0].positions, demos[0].positions
    )


def test_csv_errors(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x,y,z,qw,qx,qy\n0,0,0,0,1,0,0\n")
    with pytest.raises(ValueError, match=r"bad.csv: header .* lacks columns \['qz'\]"):
        load_pose_csv(bad)
    rows = "\n".join(f"{k},0,0,{k},{1 if k != 2 else 0},0,0,0" for k in range(5))
    bad.write_text("t,x,y,z,qw,qx,qy,qz\n" + rows + "\n")
    with pytest.raises(ValueError, match=r"bad.csv: quaternions\[2\] .*non-zero quaternion"):
        load_pose_csv(bad)
    bad.write_text("t,x,y,z,qw,qx,qy,qz\n0,0,0,0,1,0,0,a\n")
    with pytest.raises(ValueError, match="non-numeric"):
        load_pose_csv(bad)


def test_demonstration_errors():
    t = np.linspace(0, 1, 5)
    with pytest.raises(ValueError, match=r"positions must have shape \(T, 3\)"):
        PoseDemonstration(t, np.zeros((5, 2)), np.tile([1.0, 0, 0, 0], (5, 1)))
    with pytest.raises(ValueError, match=r"quaternions must have shape \(T, 4\) = \(5, 4\)"):
        PoseDemonstration(t, np.zeros((5, 3)), np.tile([1.0, 0, 0, 0], (4, 1)))
    q = np.tile([1.0, 0, 0, 0], (5, 1))
    q[3, 1] = np.nan
    with pytest.raises(ValueError, match=r"demonstration 0: quaternions\[3\] .*finite"):
        PoseDemonstrationSet.from_arrays([t], [np.zeros((5, 3))], [q])
    with pytest.raises(TypeError, match="demonstration 0 must be a PoseDemonstration"):
        PoseDemonstrationSet([object()])
    with pytest.raises(TypeError, match="demos must be a PoseDemonstrationSet"):
        preprocess_poses([])


def test_generalize_pose_argument_errors(learned):
    with pytest.raises(ValueError, match=r"goal_orientation is \[0.0, 0.0, 0.0, 0.0\]"):
        generalize_pose(learned, GOAL_P, GOAL_Q, goal_orientation=np.zeros(4))
    with pytest.raises(ValueError, match=r"position must be a finite array of shape \(3,\)"):
        generalize_pose(learned, [0.0, 0.0], GOAL_Q)
    with pytest.raises(ValueError, match=r"tangent_velocity must have shape \(3,\)"):
        generalize_pose(learned, GOAL_P, GOAL_Q, tangent_velocity=np.zeros(2))
    with pytest.raises(TypeError, match="primitives must be PosePrimitives"):
        generalize_pose(learned.primitives, GOAL_P, GOAL_Q)


def test_ends_at_rest_flag(demos):
    with pytest.raises(TypeError, match="ends_at_rest must be a bool; got str"):
        PoseDemonstrationSet(list(demos), ends_at_rest="no")
    assert (
        not PoseDemonstrationSet(list(demos), ends_at_rest=False)
        .tangent_set([d.quaternions[-1] for d in demos])
        .ends_at_rest
    )
