"""learning.fit_loops against independent references (sampled mutation run)."""

import numpy as np
import pytest

from drake_dmp.learning.fit import NORMAL_EQUATIONS_MIN_RIDGE
from drake_dmp.learning.fit_loops import feasibility_loops, reduced_objective_loops
from drake_dmp.model.basis import fixed_basis, gaussian_basis, linear_constraints
from drake_dmp.model.config import DmpConfig

CFG = DmpConfig()


@pytest.mark.parametrize("n", [2, 3, 6])
def test_feasibility_sees_the_last_pair_of_centres_too_close(kernel_run, n):
    """Only the last two centres are closer than Δc (by 0.01): the violation is 0.01, as
    the rows of (5) say, and the repair moves the last centre to Δc after the one before."""
    loops = kernel_run(feasibility_loops)
    c, sig = fixed_basis(n, CFG, 100)
    c = c * 0.9
    c[-1] = c[-2] + CFG.delta_c - 0.01
    sig = 0.5 * CFG.sigma_hat * (1.0 - c)
    p = np.concatenate([c, sig])
    G, g = linear_constraints(n, CFG, 100)
    assert float(np.max(G @ p - g)) == pytest.approx(0.01, abs=1e-12)
    repaired = np.empty(2 * n)
    floor = CFG.width_floor(100)
    violation, fixed_violation, moved = loops(p, CFG.sigma_hat, CFG.delta_c, floor, repaired)
    assert violation == pytest.approx(0.01, abs=1e-12)
    assert fixed_violation <= 1e-12
    assert repaired[n - 1] == pytest.approx(c[-2] + CFG.delta_c, abs=1e-15)
    assert moved == pytest.approx(0.01, abs=1e-12)


def test_reduced_objective_of_small_targets_includes_no_offset(kernel_run):
    """Targets of order 1e-3 with a ridge term of the same order as the residual: the
    kernel's value is ½ (‖Φ W - Y‖² + λ ‖W‖²) at the ridge solution, stated afresh, and
    its gradient the central differences of that value."""
    loops = kernel_run(reduced_objective_loops)
    rng = np.random.default_rng(7)
    n, M, D = 4, 50, 2
    s = np.linspace(0.0, 1.0, M)
    targets = 1e-3 * rng.standard_normal((M, D))
    c, sig = fixed_basis(n, CFG, M)
    p = np.concatenate([c + 0.01, 0.8 * sig])
    ridge = 1e-4 * np.sum(gaussian_basis(s, c, sig) ** 2) / n

    def reference(x):
        phi = gaussian_basis(s, x[:n], x[n:])
        w = np.linalg.solve(phi.T @ phi + ridge * np.eye(n), phi.T @ targets)
        r = phi @ w - targets
        return 0.5 * (np.sum(r * r) + ridge * np.sum(w * w))

    grad = np.empty(2 * n)
    value, ok = loops(
        s, p, np.ascontiguousarray(targets.T), ridge, NORMAL_EQUATIONS_MIN_RIDGE, grad, True
    )
    assert ok
    assert value == pytest.approx(reference(p), rel=1e-10)
    h = 1e-6
    num = np.array([(reference(p + h * e) - reference(p - h * e)) / (2 * h) for e in np.eye(2 * n)])
    np.testing.assert_allclose(grad, num, rtol=1e-5, atol=1e-6 * np.abs(num).max())
