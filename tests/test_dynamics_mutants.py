"""model.dynamics against closed forms: the cases test_dynamics.py leaves open.

Non-uniform grids and out-of-range queries of the Hermite resampling, the homogeneous and
constant-input solutions of the DMP system (matrix exponentials), a step that does not
divide the horizon, several inputs in the zero-order hold.
"""

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from drake_dmp.model.config import DmpConfig
from drake_dmp.model.dynamics import hermite_resample, simulate, system_matrices, zoh, zoh_step

CFG = DmpConfig()


def _cubic(t):
    return np.stack([2 * t**3 - t**2 + 0.5 * t - 1, 6 * t**2 - 2 * t + 0.5], axis=-1)


def test_hermite_resample_is_exact_for_cubics_on_a_non_uniform_grid():
    t = np.array([0.0, 0.05, 0.3, 0.31, 0.7, 1.4])
    x = np.stack([_cubic(t), -_cubic(t)], axis=1)  # (S, 2, 2): two signals
    tq = np.array([0.0, 0.02, 0.05, 0.2, 0.305, 0.31, 0.5, 1.1, 1.4])
    out = hermite_resample(t, x, tq)
    assert out.shape == (len(tq), 2, 2)
    np.testing.assert_allclose(out[:, 0], _cubic(tq), atol=1e-12)
    np.testing.assert_allclose(out[:, 1], -_cubic(tq), atol=1e-12)


def test_hermite_resample_holds_the_end_states_outside_the_grid():
    t = np.linspace(0.0, 1.0, 5)
    x = _cubic(t)[:, None, :]
    out = hermite_resample(t, x, np.array([-0.5, 1.0, 2.0]))[:, 0]
    np.testing.assert_allclose(out, [x[0, 0], x[-1, 0], x[-1, 0]], atol=1e-12)


@pytest.mark.parametrize("step", [0.3, 1e-3])
def test_simulate_without_forcing_is_the_matrix_exponential(step):
    """u = 0: x(t) = e^{A t} x0 exactly on the grid (a step that does not divide t_end)."""
    x0 = np.array([0.7, -2.0])  # one system, given as (2,)
    t, x = simulate(lambda s: np.zeros((len(s), 1)), x0, 1.0, config=CFG, step=step)
    assert t[0] == 0.0
    assert t[-1] == 1.0
    assert np.all(np.diff(t) <= step + 1e-15)
    np.testing.assert_allclose(np.diff(t), np.diff(t)[0], rtol=1e-12)  # uniform
    A, _B = system_matrices(CFG)
    want = np.array([scipy.linalg.expm(A * ti) @ x0 for ti in t])
    assert x.shape == (len(t), 1, 2)
    np.testing.assert_allclose(x[:, 0], want, atol=1e-12)


def test_simulate_with_constant_forcing_matches_the_closed_form():
    """u = c for two systems: x(t) = e^{At} x0 + A⁻¹ (e^{At} - I) B c."""
    c = np.array([40.0, -15.0])
    x0 = np.array([[1.0, 0.0], [-0.5, 3.0]])
    t, x = simulate(lambda s: np.tile(c, (len(s), 1)), x0, 0.8, config=CFG, step=0.01)
    A, B = system_matrices(CFG)
    for ti, xi in zip(t[::10], x[::10], strict=True):
        E = scipy.linalg.expm(A * ti)
        want = x0 @ E.T + np.outer(c, np.linalg.solve(A, (E - np.eye(2)) @ B))
        np.testing.assert_allclose(xi, want, atol=1e-9)


def test_zoh_with_several_inputs_matches_integration():
    A = np.array([[0.0, 1.0], [-4.0, -0.4]])
    B = np.array([[0.0, 1.0], [1.0, -0.5]])
    u, x0, dt = np.array([0.3, -1.1]), np.array([0.2, 0.1]), 0.05
    Ad, Bd = zoh(A, B, dt)
    assert Bd.shape == (2, 2)
    sol = scipy.integrate.solve_ivp(
        lambda _t, x: A @ x + B @ u, (0, dt), x0, method="DOP853", rtol=1e-12, atol=1e-14
    )
    np.testing.assert_allclose(Ad @ x0 + Bd @ u, sol.y[:, -1], rtol=1e-10, atol=1e-13)
    with pytest.raises(ValueError, match="dt must be positive; got 0"):
        zoh(A, B, 0.0)


def test_zoh_step_advances_each_dof_with_its_own_drive():
    A, B = system_matrices(CFG, tau=1.3)
    Ad, Bd = zoh(A, B, 0.01)
    x = np.array([[0.1, -0.2], [1.0, 0.5], [-0.3, 0.0]])
    drive = np.array([2.0, -7.0, 0.0])
    out = zoh_step(x, drive, Ad, Bd)
    for f in range(3):
        np.testing.assert_allclose(out[f], Ad @ x[f] + Bd * drive[f], atol=1e-15)


def test_hermite_resample_returns_the_samples_at_their_times():
    """Arbitrary (non-polynomial) samples on a non-uniform grid: each query at a sample's
    time gives that sample, and between samples a smooth signal to O(h⁴)."""
    rng = np.random.default_rng(5)
    t = np.cumsum(rng.uniform(0.02, 0.08, 30))
    x = rng.standard_normal((30, 3, 2))
    np.testing.assert_allclose(hermite_resample(t, x, t), x, atol=1e-12)
    smooth = np.stack([np.sin(3 * t), 3 * np.cos(3 * t)], axis=-1)[:, None, :]
    tq = np.linspace(t[0], t[-1], 301)
    out = hermite_resample(t, smooth, tq)[:, 0]
    np.testing.assert_allclose(out[:, 0], np.sin(3 * tq), atol=2e-5)
