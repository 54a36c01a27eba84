"""Loops of the preprocessing for numba (:func:`~drake_dmp.compiled.compiled`).

Each kernel has a numpy twin that the tests compare with it and that runs when numba is
off; the profile of issue 11 (LASA: 7 demonstrations x 1000 samples x 2 DoF) showed
these steps dominated by numpy's per-call cost on small arrays, not by arithmetic.

- :func:`masked_rss_loops`: the residual sums of squares of one candidate window of the
  GCV window choice (:func:`~drake_dmp.demonstrations.window_choice.select_window_lengths`;
  twin: its numpy path through
  :func:`~drake_dmp.demonstrations.savgol.savgol_smooth_many`).
"""

from __future__ import annotations

import numpy as np


def masked_rss_loops(
    interior: np.ndarray,
    values: np.ndarray,
    fit: np.ndarray,
    left: np.ndarray,
    right: np.ndarray,
    first: np.ndarray,
    last: np.ndarray,
    rss: np.ndarray,
) -> None:
    """``rss[c] = Σ_{first[c] <= i <= last[c]} (q̂[c, i] - q[c, i])²`` of a Savitzky-Golay smoothing.

    Args:
        interior: The circular smoothing of every column (C, T): right away from the edges.
        values: The samples q, transposed (C, T).
        fit: Polynomial least squares of a window, (p + 1, w): coefficients = fit @ q[:w].
        left: The polynomial's basis at the first ``w // 2`` samples (w // 2, p + 1).
        right: The same at the last ``w // 2`` samples of the last window.
        first: First scored sample per column (C,).
        last: Last scored sample per column (C,).
        rss: Output (C,).
    """
    C, T = values.shape
    order, w = fit.shape
    half = left.shape[0]
    coef = np.empty(order)
    for c in range(C):
        acc = 0.0
        i0, i1 = first[c], last[c]
        if i0 < half:
            for j in range(order):
                s = 0.0
                for k in range(w):
                    s += fit[j, k] * values[c, k]
                coef[j] = s
            for i in range(i0, min(half, i1 + 1)):
                s = 0.0
                for j in range(order):
                    s += left[i, j] * coef[j]
                r = s - values[c, i]
                acc += r * r
        for i in range(max(i0, half), min(i1 + 1, T - half)):
            r = interior[c, i] - values[c, i]
            acc += r * r
        if i1 >= T - half:
            for j in range(order):
                s = 0.0
                for k in range(w):
                    s += fit[j, k] * values[c, T - w + k]
                coef[j] = s
            for i in range(max(i0, T - half), i1 + 1):
                s = 0.0
                for j in range(order):
                    s += right[i - (T - half), j] * coef[j]
                r = s - values[c, i]
                acc += r * r
        rss[c] = acc
