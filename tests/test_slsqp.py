"""The direct SLSQP loop (drake_dmp.learning.slsqp) against scipy.optimize.minimize."""

import numpy as np
import pytest

from drake_dmp.demonstrations.lasa import load_lasa
from drake_dmp.learning.fit import _Problem, acceleration_targets
from drake_dmp.learning.slsqp import _direct_slsqp, minimize_linear
from drake_dmp.model.basis import fixed_basis, linear_constraints
from drake_dmp.model.config import DmpConfig

CFG = DmpConfig()


@pytest.mark.skipif(_direct_slsqp() is None, reason="this SciPy has no state-dict slsqp")
@pytest.mark.parametrize(("n", "maxiter"), [(5, 200), (7, 200), (7, 6)])
def test_direct_loop_reproduces_scipy_minimize_bit_for_bit(n, maxiter):
    demos = load_lasa("Angle").preprocess(n_samples=100)
    G, g = linear_constraints(n, CFG, 100)
    p0 = np.concatenate(fixed_basis(n, CFG, 100))
    for f in range(2):
        targets = acceleration_targets(
            demos.positions[f], demos.velocities[f], demos.accelerations[f], CFG
        )
        runs = []
        for direct in (True, False):
            problem = _Problem(demos.phase, targets, n, None)
            problem.set_ridge(p0, CFG.ridge)
            problem.scale = problem.value(p0)
            seen = []
            res = minimize_linear(
                problem, p0, G, g, maxiter=maxiter, ftol=1e-12, callback=seen.append,
                direct=direct,
            )  # fmt: skip
            runs.append((res, seen))
        (fast, fast_seen), (ref, ref_seen) = runs
        np.testing.assert_array_equal(fast.x, ref.x)
        assert (fast.nit, fast.status, fast.message, fast.success) == (
            ref.nit, ref.status, ref.message, ref.success,
        )  # fmt: skip
        assert fast.fun == ref.fun
        assert len(fast_seen) == len(ref_seen) >= fast.nit - 1  # (the last may not call back)
        for a, b in zip(fast_seen, ref_seen, strict=True):
            np.testing.assert_array_equal(a, b)
        if maxiter == 6:
            assert fast.status == 9
            assert "Iteration limit" in fast.message


def test_minimize_linear_solves_a_small_qp():
    """min ½‖x - (2, 2)‖² subject to x₁ + x₂ <= 1 and x₁ <= 0.2: x = (0.2, 0.8)."""
    G = np.array([[1.0, 1.0], [1.0, 0.0]])
    g = np.array([1.0, 0.2])
    target = np.array([2.0, 2.0])
    for direct in (True, False):
        res = minimize_linear(
            lambda x: (0.5 * float(np.sum((x - target) ** 2)), x - target),
            np.zeros(2), G, g, maxiter=50, ftol=1e-12, direct=direct,
        )  # fmt: skip
        assert res.success
        np.testing.assert_allclose(res.x, [0.2, 0.8], atol=1e-9)
