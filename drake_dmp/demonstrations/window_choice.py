"""The Savitzky-Golay window of the default smoothing: generalized cross-validation (GCV).

For a linear smoother ``q̂ = S q`` the score ``GCV(w) = m⁻¹ ‖q̂ - q‖² / (1 - tr(S)/m)²``
over the m samples of a segment estimates the prediction error without knowing the noise
level (Craven & Wahba 1979); :func:`select_window_length` minimises it over a geometric
grid of odd windows from 2 % of the segment's samples (:data:`DEFAULT_WINDOW_FRACTION`) up
to a third of it, and :func:`select_window_lengths` does the same for many records at
once (one FFT per candidate window for all records of a length; the same windows).
Positions are (T, F) arrays sampled at times (T,); non-uniform records are scored on a
uniform grid of the same length, as the filter smooths them.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import numpy as np
from scipy.interpolate import CubicSpline

from drake_dmp.compiled import compiled
from drake_dmp.demonstrations.loops import is_uniform_loops, masked_rss_loops
from drake_dmp.demonstrations.savgol import _circular_response, edge_factors, savgol_smooth_many

#: Savitzky-Golay polynomial order: cubic, the lowest order whose second derivative is not
#: a constant over the window.
DEFAULT_POLYORDER = 3
#: Default Savitzky-Golay window (and floor of the GCV choice) as a fraction of the number
#: of samples of the motion segment.
DEFAULT_WINDOW_FRACTION = 0.02
#: Largest window the GCV choice considers, as a fraction of the motion's samples.
MAX_WINDOW_FRACTION = 1.0 / 3.0
#: Number of candidate windows of the GCV choice (geometric grid, rounded to odd).
N_WINDOW_CANDIDATES = 40


def default_window_length(n_samples: int, polyorder: int = DEFAULT_POLYORDER) -> int:
    """Default Savitzky-Golay window: the odd number nearest to 2 % of the samples.

    At least ``polyorder + 2`` (rounded up to odd) so the filter smooths at all, at most the
    largest odd number ``<= n_samples``.

    Args:
        n_samples: Number of samples T of the record.
        polyorder: Polynomial order of the filter.

    Returns:
        An odd window length.
    """
    window = round(DEFAULT_WINDOW_FRACTION * n_samples)
    window = max(window, polyorder + 2)
    if window % 2 == 0:
        window += 1
    largest = n_samples if n_samples % 2 == 1 else n_samples - 1
    return min(window, largest)


def _is_uniform(times: np.ndarray) -> bool:
    kernel = compiled(is_uniform_loops)
    if kernel is not None and len(times) >= 2:
        return bool(kernel(np.ascontiguousarray(times, dtype=float)))
    dt = np.diff(times)
    return bool(np.ptp(dt) <= 1e-6 * np.mean(dt))


def _on_uniform_grid(times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """The values on a uniform grid of the same length (cubic spline when non-uniform)."""
    if _is_uniform(times):
        return values
    return CubicSpline(times, values, axis=0)(np.linspace(times[0], times[-1], len(times)))


@lru_cache(maxsize=512)
def _savgol_leverages(n_samples: int, window_length: int, polyorder: int) -> np.ndarray:
    """Diagonal of the Savitzky-Golay smoothing matrix (``mode="interp"``), shape (T,).

    Interior samples get the centre coefficient of the filter; the first and last
    ``window_length // 2`` samples are values of the polynomial fitted to the first/last
    window, whose leverages are the diagonal of that least-squares fit's hat matrix.
    """
    half = window_length // 2
    x = np.vander(np.arange(window_length) - half, polyorder + 1, increasing=True)
    hat = np.diag(x @ np.linalg.pinv(x))
    leverages = np.full(n_samples, hat[half])
    leverages[:half] = hat[:half]
    leverages[n_samples - half :] = hat[window_length - half :]
    leverages.setflags(write=False)  # cached
    return leverages


def select_window_length(
    times: np.ndarray,
    positions: np.ndarray,
    *,
    polyorder: int = DEFAULT_POLYORDER,
    segment: tuple[int, int] | None = None,
    min_window: int | None = None,
) -> int:
    """Savitzky-Golay window that minimises generalized cross-validation on a segment.

    ``GCV(w) = m⁻¹ Σ_k ‖q̂_k(w) - q_k‖² / (1 - m⁻¹ Σ_k S_kk(w))²`` over the m samples
    ``k`` of ``segment`` (all DoF share the window), for odd windows ``w`` on a geometric
    grid from ``min_window`` to a third of the segment (:data:`MAX_WINDOW_FRACTION`). Only
    the segment's samples are scored, so rest outside it does not change the choice.

    Args:
        times: Sample times (T,), strictly increasing (non-uniform times are interpolated
            onto a uniform grid first, as the filter does).
        positions: Positions (T, F).
        polyorder: Polynomial order of the filter.
        segment: Inclusive sample indices ``(start, stop)`` to score; None: all samples.
        min_window: Smallest window; None: 2 % of the segment's samples
            (:func:`default_window_length`).

    Returns:
        An odd window length, at least ``min_window`` and at most the number of samples.
    """
    n = len(times)
    segment = (0, n - 1) if segment is None else segment
    return select_window_lengths(
        [(times, positions, segment)], polyorder=polyorder, min_window=min_window
    )[0]


def _candidates(n: int, m: int, polyorder: int, min_window: int | None) -> tuple[int, list[int]]:
    """The floor and the usable candidate windows for a segment of m of n samples."""
    floor = default_window_length(m, polyorder) if min_window is None else min_window
    floor = min(floor, n if n % 2 == 1 else n - 1)
    cap = max(floor, min(round(MAX_WINDOW_FRACTION * m), n))
    grid = np.round(np.geomspace(floor, cap, N_WINDOW_CANDIDATES)).astype(int)
    candidates = np.unique(np.clip(grid | 1, floor, n if n % 2 == 1 else n - 1))
    return floor, [int(w) for w in candidates if w > polyorder]


@lru_cache(maxsize=1024)
def _leverage_sums(n_samples: int, window_length: int, polyorder: int) -> np.ndarray:
    """``[0, cumsum(leverages)]`` (T + 1,): segment sums of the leverages by differences."""
    out = np.concatenate([[0.0], np.cumsum(_savgol_leverages(n_samples, window_length, polyorder))])
    out.setflags(write=False)
    return out


def _residual_sums(values, windows, polyorder, first, last, widths):
    """``(w, rss)`` per window: each column's RSS of the smoothing over its segment (C,).

    ``first``/``last`` (per record) and ``widths`` (columns per record) give the segment of
    each column. With numba the edges and the sums are one compiled call per window
    (:func:`~drake_dmp.demonstrations.loops.masked_rss_loops`); else in numpy from
    :func:`~drake_dmp.demonstrations.savgol.savgol_smooth_many`.
    """
    n = values.shape[0]
    first_c, last_c = np.repeat(first, widths), np.repeat(last, widths)
    kernel = compiled(masked_rss_loops)
    if kernel is None:
        rows = np.arange(n)[:, None]
        mask = (rows >= first_c) & (rows <= last_c)
        for w, smoothed in savgol_smooth_many(values, windows, polyorder):
            r = np.where(mask, smoothed - values, 0.0)
            yield w, np.sum(r * r, axis=0)
        return
    values_t = np.ascontiguousarray(values.T)
    spectrum = np.fft.rfft(values_t, axis=-1)
    rss = np.empty(values_t.shape[0])
    for w in windows:
        interior = np.fft.irfft(spectrum * _circular_response(w, polyorder, n), n, axis=-1)
        kernel(interior, values_t, *edge_factors(w, polyorder), first_c, last_c, rss)
        yield w, rss


def select_window_lengths(
    records: Sequence[tuple[np.ndarray, np.ndarray, tuple[int, int]]],
    *,
    polyorder: int = DEFAULT_POLYORDER,
    min_window: int | None = None,
) -> list[int]:
    """:func:`select_window_length` for many ``(times, positions, segment)`` records at once.

    Records of the same length with the same candidate windows are scored together: one
    FFT of all their DoF, one inverse FFT per candidate window, and each record's residual
    summed over its own segment (masked column sums). The windows are those of
    :func:`select_window_length` (which calls this with one record).

    Returns:
        One odd window per record.
    """
    out = [0] * len(records)
    groups: dict[tuple[int, tuple[int, ...]], list] = {}
    for j, (times, positions, (i0, i1)) in enumerate(records):
        n = len(times)
        m = i1 - i0 + 1
        floor, usable = _candidates(n, m, polyorder, min_window)
        out[j] = floor
        if usable:
            q = _on_uniform_grid(times, np.asarray(positions, float)).reshape(n, -1)
            groups.setdefault((n, tuple(usable)), []).append((j, q, i0, i1))
    for (n, usable), members in groups.items():
        values = np.hstack([q for _j, q, _i0, _i1 in members])
        first = np.array([i0 for _j, _q, i0, _i1 in members])
        last = np.array([i1 for _j, _q, _i0, i1 in members])
        m = last - first + 1
        widths = [q.shape[1] for _j, q, _i0, _i1 in members]
        starts = np.concatenate([[0], np.cumsum(widths)[:-1]])
        scores = np.full((len(usable), len(members)), np.inf)
        for k, (w, rss) in enumerate(
            _residual_sums(values, usable, polyorder, first, last, widths)
        ):
            rss = np.add.reduceat(rss, starts)
            lev = _leverage_sums(n, w, polyorder)
            dof_fraction = (lev[last + 1] - lev[first]) / m
            ok = dof_fraction < 1.0
            scores[k, ok] = rss[ok] / m[ok] / (1.0 - dof_fraction[ok]) ** 2
        for g, (j, _q, _i0, _i1) in enumerate(members):
            if np.any(np.isfinite(scores[:, g])):
                out[j] = usable[int(np.argmin(scores[:, g]))]
    return out
