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


def test_window_choice_residual_sums_match_the_numpy_path(kernel_run, monkeypatch):
    """masked_rss_loops (edges from the factored fit) against savgol_smooth_many's sums."""
    from drake_dmp.demonstrations import window_choice
    from drake_dmp.demonstrations.loops import masked_rss_loops

    choice = kernel_run(masked_rss_loops)
    rng = np.random.default_rng(5)
    for trial in range(12 if kernel_run.python else 60):
        n = int(rng.integers(30, 700))
        widths = [int(rng.integers(1, 4)) for _ in range(int(rng.integers(1, 4)))]
        values = np.cumsum(rng.standard_normal((n, sum(widths))), axis=0) * rng.uniform(0.01, 100)
        first = rng.integers(0, n // 3, len(widths))
        last = n - 1 - rng.integers(0, n // 3, len(widths))
        if trial % 3 == 0:
            first[:], last[:] = 0, n - 1  # both edges scored
        windows = sorted({int(w) | 1 for w in rng.integers(5, max(6, n // 3), 4)})
        args = (values, windows, 3, first, last, widths)
        monkeypatch.setattr(window_choice, "compiled", lambda *a, **k: choice)
        fast = [(w, r.copy()) for w, r in window_choice._residual_sums(*args)]
        monkeypatch.setattr(window_choice, "compiled", lambda *a, **k: None)
        ref = list(window_choice._residual_sums(*args))
        for (w, a), (w_ref, b) in zip(fast, ref, strict=True):
            assert w == w_ref
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=0)
