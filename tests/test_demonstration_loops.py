"""Compiled preprocessing loops (drake_dmp.demonstrations.loops) against their numpy twins."""

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from drake_dmp.compiled import compiled, numba_enabled
from drake_dmp.demonstrations import preprocessing
from drake_dmp.demonstrations.loops import hermite_loops


@pytest.mark.parametrize("kernel", ["python", "compiled"])
def test_spline_values_match_scipy_cubic_spline(kernel, monkeypatch):
    if kernel == "compiled" and not numba_enabled():
        pytest.skip("numba not installed or DRAKE_DMP_NUMBA=0")
    python = kernel == "python"
    monkeypatch.setattr(preprocessing, "compiled", lambda fn, *a: fn if python else compiled(fn))
    rng = np.random.default_rng(0)
    for T in (4, 5, 7, 60, 1000):
        for uniform in (True, False):
            x = np.cumsum(np.ones(T) if uniform else rng.uniform(0.05, 1.0, T))
            y = np.cumsum(rng.standard_normal((T, 3)), axis=0) * rng.uniform(0.01, 100)
            query = np.sort(rng.uniform(x[0], x[-1], 100))
            query[0], query[-1] = x[0], x[-1]
            ref = CubicSpline(x, y, axis=0)(query)
            ours = preprocessing._spline_values(x, y, query)
            np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-13 * np.abs(ref).max())


def test_spline_values_of_short_records_use_scipy(monkeypatch):
    monkeypatch.setattr(preprocessing, "compiled", lambda *a, **k: pytest.fail("no kernel"))
    x = np.array([0.0, 0.5, 1.0])
    y = np.array([[0.0], [1.0], [0.0]])
    np.testing.assert_allclose(
        preprocessing._spline_values(x, y, np.array([0.25])), [[0.75]], atol=1e-15
    )  # the parabola through the three points


@pytest.mark.parametrize("kernel", ["python", "compiled"])
def test_hermite_loops_equal_the_numpy_interpolant(kernel):
    if kernel == "compiled" and not numba_enabled():
        pytest.skip("numba not installed or DRAKE_DMP_NUMBA=0")
    loops = hermite_loops if kernel == "python" else compiled(hermite_loops)
    rng = np.random.default_rng(1)
    for T in (2, 3, 50, 700):
        x = np.cumsum(rng.uniform(0.05, 1.0, T))
        y, dydx = rng.standard_normal((2, T, 4))
        query = np.sort(rng.uniform(x[0], x[-1], 100))
        query[0], query[-1] = x[0], x[-1]
        ref = preprocessing._hermite(x, y, dydx, query)
        np.testing.assert_array_equal(preprocessing._hermite(x, y, dydx, query, loops), ref)
