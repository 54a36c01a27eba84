"""demonstrations.resampling on exact polynomials (sampled mutation run).

A cubic position has a quadratic velocity and a linear acceleration: the Hermite
interpolants of q (slopes q̇) and q̇ (slopes q̈) and the cubic spline of q̈ reproduce them
exactly, so the resampled segment is known in closed form for any duration T, origin and
(non-uniform) sample times: ``q(t̄) = q(t₀ + t̄ T)``, ``q' = q̇ T``, ``q'' = q̈ T²``.
"""

import numpy as np
import pytest

from drake_dmp.demonstrations import resampling
from drake_dmp.demonstrations.resampling import resample_segment


def _cubic(t, t0):
    u = t - t0
    coef = np.array([[0.4, -1.0, 2.0, -0.3], [-2.0, 0.5, 0.1, 1.0]])  # (F, 4): c0 + c1 u + ...
    q = coef[:, 0] + coef[:, 1] * u[:, None] + coef[:, 2] * u[:, None] ** 2
    q = q + coef[:, 3] * u[:, None] ** 3
    v = coef[:, 1] + 2 * coef[:, 2] * u[:, None] + 3 * coef[:, 3] * u[:, None] ** 2
    a = 2 * coef[:, 2] + 6 * coef[:, 3] * u[:, None]
    return q, v, a


@pytest.mark.parametrize("numba", [True, False])
@pytest.mark.parametrize(("t0", "duration", "n_times"), [(0.5, 3.0, 13), (-1.0, 0.4, 4)])
def test_resampled_derivatives_scale_with_the_duration(monkeypatch, numba, t0, duration, n_times):
    """Durations other than 2 s (where T·2 = T²), a negative origin, 4 samples (the
    smallest the spline kernel takes): each output is the polynomial in normalised time."""
    if not numba:
        monkeypatch.setattr(resampling, "compiled", lambda *a, **k: None)
    rng = np.random.default_rng(n_times)
    inner = np.sort(rng.uniform(0.05, 0.95, n_times - 2))
    t = t0 + duration * np.r_[0.0, inner, 1.0]
    q, v, a = _cubic(t, t0)
    n_samples = 9
    qm, vm, am = resample_segment(t, q, v, a, n_samples)
    tq = t0 + duration * np.linspace(0.0, 1.0, n_samples)
    q_ref, v_ref, a_ref = _cubic(tq, t0)
    np.testing.assert_allclose(qm, q_ref, atol=1e-10)
    np.testing.assert_allclose(vm, v_ref * duration, atol=1e-10)
    np.testing.assert_allclose(am, a_ref * duration**2, atol=1e-9)
    np.testing.assert_array_equal(qm[-1], q[-1])  # the end point is the recorded one
