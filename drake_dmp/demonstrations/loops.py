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


def spline_loops(x: np.ndarray, y: np.ndarray, query: np.ndarray, out: np.ndarray) -> bool:
    """``CubicSpline(x, y, axis=0)(query)`` (not-a-knot, T >= 4) into ``out`` (Q, F), bit for bit.

    SciPy's steps in SciPy's order: the slopes' tridiagonal system solved as LAPACK's
    ``dgtsv`` does (which ``solve_banded`` calls) while it needs no row interchange, the
    Hermite coefficients of ``CubicHermiteSpline`` and ``PPoly``'s evaluation by powers of
    the offset. Returns False, with ``out`` unset, when ``dgtsv`` would interchange rows
    (a spacing that varies strongly at the ends) or meets a zero pivot: the caller then
    calls ``CubicSpline``, the twin.
    """
    T, F = y.shape
    dx = np.empty(T - 1)
    for i in range(T - 1):
        dx[i] = x[i + 1] - x[i]
    d = np.empty(T)  # diagonal, eliminated in place
    du = np.empty(T - 1)  # upper: row i, column i + 1
    dl = np.empty(T - 1)  # lower: row i + 1, column i
    d[0], du[0] = dx[1], x[2] - x[0]
    for i in range(1, T - 1):
        d[i] = 2 * (dx[i - 1] + dx[i])
        du[i] = dx[i - 1]
    for i in range(T - 2):
        dl[i] = dx[i + 1]
    dl[T - 2] = x[T - 1] - x[T - 3]
    d[T - 1] = dx[T - 3]
    b = np.empty((T, F))
    d0 = x[2] - x[0]
    d1 = x[T - 1] - x[T - 3]
    for f in range(F):
        for i in range(1, T - 1):
            left = (y[i, f] - y[i - 1, f]) / dx[i - 1]
            right = (y[i + 1, f] - y[i, f]) / dx[i]
            b[i, f] = 3 * (dx[i] * left + dx[i - 1] * right)
        s0 = (y[1, f] - y[0, f]) / dx[0]
        s1 = (y[2, f] - y[1, f]) / dx[1]
        b[0, f] = ((dx[0] + 2 * d0) * dx[1] * s0 + dx[0] ** 2 * s1) / d0
        s0 = (y[T - 2, f] - y[T - 3, f]) / dx[T - 3]
        s1 = (y[T - 1, f] - y[T - 2, f]) / dx[T - 2]
        b[T - 1, f] = (dx[T - 2] ** 2 * s0 + (2 * d1 + dx[T - 2]) * dx[T - 3] * s1) / d1
    for i in range(T - 1):  # dgtsv's elimination without interchanges
        if not (abs(d[i]) >= abs(dl[i]) and d[i] != 0.0):
            return False
        fact = dl[i] / d[i]
        d[i + 1] = d[i + 1] - fact * du[i]
        for f in range(F):
            b[i + 1, f] = b[i + 1, f] - fact * b[i, f]
    if d[T - 1] == 0.0:
        return False
    for f in range(F):  # dgtsv's back substitution (its fill-in DL is zero here)
        b[T - 1, f] = b[T - 1, f] / d[T - 1]
        b[T - 2, f] = (b[T - 2, f] - du[T - 2] * b[T - 1, f]) / d[T - 2]
        for i in range(T - 3, -1, -1):
            b[i, f] = (b[i, f] - du[i] * b[i + 1, f] - 0.0 * b[i + 2, f]) / d[i]
    k = 0
    for iq in range(len(query)):
        t = query[iq]
        if t == x[T - 1]:
            k = T - 2
        else:
            while k < T - 2 and x[k + 1] <= t:
                k += 1
            while k > 0 and x[k] > t:
                k -= 1
        h = dx[k]
        s = t - x[k]
        for f in range(F):
            slope = (y[k + 1, f] - y[k, f]) / h
            tk = (b[k, f] + b[k + 1, f] - 2 * slope) / h
            c0 = tk / h
            c1 = (slope - b[k, f]) / h - tk
            z = s
            res = 0.0 + y[k, f]
            res = res + b[k, f] * z
            z = z * s
            res = res + c1 * z
            z = z * s
            out[iq, f] = res + c0 * z
    return True


def hermite_loops(
    x: np.ndarray, y: np.ndarray, dydx: np.ndarray, query: np.ndarray, out: np.ndarray
) -> None:
    """Cubic Hermite interpolant through ``y`` with slopes ``dydx`` (T, F) at sorted ``query``.

    ``out`` (Q, F); the arithmetic of ``resampling._hermite`` (its twin) term by term.
    """
    T, F = y.shape
    k = 0
    for iq in range(len(query)):
        t = query[iq]
        while k < T - 2 and x[k + 1] <= t:  # searchsorted(side="right") - 1, clipped
            k += 1
        while k > 0 and x[k] > t:
            k -= 1
        h = x[k + 1] - x[k]
        s = (t - x[k]) / h
        s2 = s * s
        s3 = s * s * s
        b0 = 2 * s3 - 3 * s2 + 1
        b1 = (s3 - 2 * s2 + s) * h
        b2 = 3 * s2 - 2 * s3
        b3 = (s3 - s2) * h
        for f in range(F):
            out[iq, f] = b0 * y[k, f] + b1 * dydx[k, f] + b2 * y[k + 1, f] + b3 * dydx[k + 1, f]


def is_uniform_loops(times: np.ndarray) -> bool:
    """Whether the sample spacing varies by at most 1e-6 of its mean (twin: ``_is_uniform``)."""
    lo = np.inf
    hi = -np.inf
    total = 0.0
    for i in range(len(times) - 1):
        dt = times[i + 1] - times[i]
        lo = min(lo, dt)
        hi = max(hi, dt)
        total += dt
    return hi - lo <= 1e-6 * (total / (len(times) - 1))


def noise_level_loops(q: np.ndarray, out: np.ndarray) -> None:
    """``1.4826 median|Δ²q| / √6`` per column of ``q`` (T, F) away from held samples.

    Twin: :func:`~drake_dmp.demonstrations.preprocessing.estimate_noise` (uniform grid):
    a second difference counts unless both steps around it are exactly zero in every DoF;
    ``out`` (F,) is zero when none counts.
    """
    T, F = q.shape
    keep = np.zeros(T - 2, dtype=np.bool_)
    count = 0
    for i in range(T - 2):
        for f in range(F):
            if q[i + 1, f] != q[i, f] or q[i + 2, f] != q[i + 1, f]:
                keep[i] = True
        count += keep[i]
    buffer = np.empty(count)
    for f in range(F):
        if count == 0:
            out[f] = 0.0
            continue
        j = 0
        for i in range(T - 2):
            if keep[i]:
                buffer[j] = abs((q[i + 2, f] - q[i + 1, f]) - (q[i + 1, f] - q[i, f]))
                j += 1
        out[f] = 1.4826 * np.median(buffer) / np.sqrt(6.0)
