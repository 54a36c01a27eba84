"""drake_dmp.demonstrations.savgol against scipy.signal.savgol_filter(mode="interp")."""

import numpy as np
import pytest
from scipy.signal import savgol_filter

from drake_dmp.demonstrations.savgol import savgol_interp, savgol_smooth_many


def _cases(seed, n_cases):
    rng = np.random.default_rng(seed)
    for _ in range(n_cases):
        n = int(rng.integers(8, 1200))
        p = int(rng.integers(2, 5))
        w = min(int(rng.integers(p + 1, 400)) | 1, n if n % 2 else n - 1)
        if w <= p:
            continue
        x = np.cumsum(rng.standard_normal((n, int(rng.integers(1, 4)))), axis=0)
        yield x * rng.uniform(0.01, 100), w, p, rng.uniform(1e-3, 1.0)


def test_matches_scipy():
    for x, w, p, delta in _cases(0, 150):
        for deriv in range(3):
            ours = savgol_interp(x, w, p, deriv=deriv, delta=delta)
            ref = savgol_filter(x, w, p, deriv=deriv, delta=delta, axis=0)
            np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-10 * np.abs(ref).max())


def test_smooth_many_matches_one_by_one():
    for x, w, p, _ in _cases(1, 40):
        windows = sorted({w, max(p + 1, 3) | 1})
        for win, smoothed in savgol_smooth_many(x, windows, p):
            ref = savgol_filter(x, win, p, axis=0)
            # FFT rounding: ~1e-12 of the largest value (measured 1.1e-12)
            np.testing.assert_allclose(smoothed, ref, rtol=0, atol=1e-11 * np.abs(ref).max())


@pytest.mark.parametrize("window", [4, 2, 11])
def test_window_errors(window):
    with pytest.raises(ValueError, match="window must be odd with polyorder"):
        savgol_interp(np.zeros((9, 1)), window, 2)
    with pytest.raises(ValueError, match="window must be odd with polyorder"):
        list(savgol_smooth_many(np.zeros((9, 1)), [window], 2))
