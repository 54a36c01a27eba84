import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from drake_dmp.model.basis import gaussian_basis
from drake_dmp.model.config import DmpConfig
from drake_dmp.model.dynamics import hermite_resample, simulate, system_matrices, zoh

CFG = DmpConfig()


def test_system_matrices_scale_with_tau():
    A, B = system_matrices(CFG, tau=2.0)
    np.testing.assert_allclose(A, [[0, 1], [-132.5 / 4, -23 / 2]])
    np.testing.assert_allclose(B, [0, 0.25])
    with pytest.raises(ValueError, match="tau must be positive"):
        system_matrices(CFG, tau=0.0)


def test_zoh_matches_integration_with_constant_input():
    A, B = system_matrices(CFG, tau=1.5)
    dt, u, x0 = 0.01, 3.7, np.array([0.4, -1.2])
    Ad, Bd = zoh(A, B, dt)
    sol = scipy.integrate.solve_ivp(
        lambda t, x: A @ x + B * u, (0, dt), x0, method="DOP853", rtol=1e-12, atol=1e-14
    )
    np.testing.assert_allclose(Ad @ x0 + Bd * u, sol.y[:, -1], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(Ad, scipy.linalg.expm(A * dt))


def test_simulate_matches_solve_ivp_with_narrow_basis():
    centers = np.array([0.1, 0.4, 0.9])
    widths = np.array([0.05, 0.1, 0.0101])
    weights = np.array([[300.0, -800.0, 2000.0], [-50.0, 400.0, 100.0]])

    def forcing(s):
        return gaussian_basis(s, centers, widths) @ weights.T

    x0 = np.array([[1.0, 0.5], [-2.0, 0.0]])
    t, x = simulate(forcing, x0, 1.2, config=CFG, step=widths.min() / 4)
    A, B = system_matrices(CFG)

    def rhs(s, y):
        u = forcing(np.array([s]))[0]
        return (y.reshape(2, 2) @ A.T + np.outer(u, B)).ravel()

    sol = scipy.integrate.solve_ivp(
        rhs, (0, 1.2), x0.ravel(), method="DOP853", rtol=1e-11, atol=1e-12, dense_output=True
    )
    ref = sol.sol(t).T.reshape(len(t), 2, 2)
    scale = np.abs(ref).max()
    assert np.abs(x - ref).max() < 1e-7 * scale


def test_hermite_resample_is_exact_for_cubics():
    t = np.linspace(0, 1, 11)
    q = t**3 - 2 * t
    v = 3 * t**2 - 2
    x = np.stack([q, v], axis=-1)[:, None, :]
    tq = np.array([0.0, 0.123, 0.5, 0.999, 1.0])
    out = hermite_resample(t, x, tq)[:, 0]
    np.testing.assert_allclose(out[:, 0], tq**3 - 2 * tq, atol=1e-12)
    np.testing.assert_allclose(out[:, 1], 3 * tq**2 - 2, atol=1e-12)
