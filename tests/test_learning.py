import numpy as np
import pytest

import drake_dmp
from drake_dmp.demonstrations.synthetic import minimum_jerk_set
from drake_dmp.learning.fit import acceleration_targets
from drake_dmp.model.basis import constraint_violation


@pytest.fixture(scope="module")
def demos():
    starts = [[1.0, -0.5], [0.6, 0.4], [1.4, 0.1]]
    return minimum_jerk_set(starts, [0.2, 0.3], duration=1.5, n_samples=300)


def test_learn_shapes_and_constraints(demos):
    prims = drake_dmp.learn(demos, n_basis=5)
    assert prims.centers.shape == (2, 5)
    assert prims.weights.shape == (2, 3, 5)
    assert prims.dof_names == demos.dof_names
    np.testing.assert_allclose(prims.goals, [[0.2, 0.3]] * 3, atol=1e-9)
    np.testing.assert_allclose(prims.durations, 1.5, rtol=0.05)
    for f in range(2):
        assert constraint_violation(prims.centers[f], prims.widths[f], prims.config, 100) <= 1e-9
        info = prims.fit_info[f]
        assert info["objective"] <= info["fixed_objective"]


def test_learned_primitives_reproduce_the_demonstrations(demos):
    processed = demos.preprocess()
    prims = drake_dmp.learn(processed, n_basis=7, refine=True)
    extent = np.ptp(np.concatenate(processed.raw_positions), axis=0)
    for d in range(processed.n_demos):
        traj = prims.reproduce(d, times=processed.raw_times[d])
        err = np.abs(traj.positions - processed.raw_positions[d]).max(axis=0)
        assert np.all(err < 0.01 * extent), err


def test_optimized_beats_fixed_on_lasa():
    from drake_dmp.demonstrations.lasa import load_lasa

    processed = load_lasa("Sshape").preprocess()

    def position_mse(prims):
        errs = []
        for d in range(processed.n_demos):
            traj = prims.reproduce(d, times=processed.raw_times[d])
            errs.append(np.mean((traj.positions - processed.raw_positions[d]) ** 2))
        return np.mean(errs)

    fixed = drake_dmp.learn(processed, 5, optimize_basis=False)
    opt = drake_dmp.learn(processed, 5)
    refined = drake_dmp.learn(processed, 5, refine=True)
    assert position_mse(opt) < position_mse(fixed)
    assert position_mse(refined) < position_mse(opt)
    # Well conditioned (issue 9): weights within 100x of the largest forcing target.
    for f in range(2):
        target = acceleration_targets(
            processed.positions[f], processed.velocities[f], processed.accelerations[f], opt.config
        )
        assert np.abs(opt.weights[f]).max() <= 100 * np.abs(target).max()
        assert opt.fit_info[f]["condition_number"] < 1e3


@pytest.mark.parametrize("n_basis", [0, -2, 1.5])
def test_learn_rejects_bad_n_basis(demos, n_basis):
    with pytest.raises(ValueError, match="n_basis must be an integer >= 1"):
        drake_dmp.learn(demos, n_basis=n_basis)


def test_learn_rejects_fewer_samples_than_basis_functions(demos):
    with pytest.raises(ValueError, match="has 8 samples; expected at least n_basis=9"):
        drake_dmp.learn(demos, n_basis=9, n_samples=8)


def test_learn_rejects_other_inputs():
    with pytest.raises(TypeError, match="DemonstrationSet or ProcessedDemonstrations"):
        drake_dmp.learn(np.zeros((3, 100)), 5)


def test_learned_file_round_trip(demos, tmp_path):
    prims = drake_dmp.learn(demos, n_basis=4)
    prims.save(tmp_path / "p.npz")
    loaded = drake_dmp.PrimitiveSet.load(tmp_path / "p.npz")
    np.testing.assert_array_equal(loaded.weights, prims.weights)
    a, b = loaded.reproduce(1), prims.reproduce(1)
    np.testing.assert_array_equal(a.positions, b.positions)


def test_generalize_runs_the_implicit_ds(demos):
    from drake_dmp.online.generalization import generalize

    prims = drake_dmp.learn(demos, n_basis=5)
    start = np.array([1.1, 0.0])
    a = generalize(prims, start, dt=0.01)
    b = generalize(prims, start, dt=0.01)
    np.testing.assert_array_equal(a.trajectory.positions, b.trajectory.positions)
    # The blend starts where asked and settles at the goal.
    np.testing.assert_allclose(a.trajectory.positions[0], start)
    np.testing.assert_allclose(a.trajectory.positions[-1], prims.goal, atol=1e-2)
