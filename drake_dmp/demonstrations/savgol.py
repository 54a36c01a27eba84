"""Savitzky-Golay filtering as ``scipy.signal.savgol_filter(..., mode="interp")``, with cached maps.

The filter is linear: the interior is a convolution with the filter's coefficients and
each edge (the first and last ``window // 2`` samples) the polynomial fitted to the first
or last window, evaluated there, i.e. a fixed matrix (``window // 2``, ``window``) applied
to that window. SciPy recomputes the coefficients and refits both edges (``polyfit``) on
every call; the window selection of :mod:`~drake_dmp.demonstrations.preprocessing` calls
the filter ~40 times per demonstration with recurring windows, so here the coefficients
and the edge matrices are computed once per ``(window, polyorder, deriv)`` for unit
spacing and kept (a spacing ``delta`` divides them by ``delta**deriv``). The interior
is the same ``convolve1d`` SciPy uses; the edges agree with SciPy's to rounding (checked
in the tests). :func:`savgol_residual_sums` scores many windows at once for the window
choice.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.ndimage import convolve1d
from scipy.signal import savgol_coeffs


@lru_cache(maxsize=1024)
def _maps(window: int, polyorder: int, deriv: int) -> tuple[np.ndarray, ...]:
    """Coefficients (window,) and left/right edge matrices (half, window) for unit spacing.

    A spacing ``delta`` divides them by ``delta**deriv``; the cache is therefore shared by
    records of any sample period.
    """
    coeffs = savgol_coeffs(window, polyorder, deriv=deriv)
    half = window // 2
    x = np.arange(window, dtype=float)
    fit = np.linalg.pinv(np.vander(x, polyorder + 1))  # polynomial coefficients, high first
    powers = np.arange(polyorder, -1, -1)  # exponents of np.vander's columns
    keep = powers >= deriv
    factor = np.ones(polyorder + 1)
    for j in range(deriv):
        factor *= np.where(keep, powers - j, 0.0)

    def evaluate(at: np.ndarray) -> np.ndarray:
        basis = np.where(keep, at[:, None] ** np.maximum(powers - deriv, 0), 0.0) * factor
        return basis @ fit

    left = evaluate(np.arange(half, dtype=float))
    right = evaluate(np.arange(window - half, window, dtype=float))
    for a in (coeffs, left, right):
        a.setflags(write=False)
    return coeffs, left, right


@lru_cache(maxsize=1024)
def edge_factors(window: int, polyorder: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The smoothing edges (``deriv=0``) factored: ``left = bl @ fit``, ``right = br @ fit``.

    ``fit`` (p + 1, window) maps a window to the coefficients of its least-squares
    polynomial in the scaled offset ``(k - window // 2) / (window // 2)`` (a well conditioned
    basis on [-1, 1]); ``bl`` and ``br`` (window // 2, p + 1) evaluate it at the first and
    last ``window // 2`` samples. Fitting once and evaluating costs O(p window) per edge
    instead of O(window²) for the edge matrices of :func:`_maps` (the same projection).
    """
    half = window // 2
    x = (np.arange(window, dtype=float) - half) / max(half, 1)
    basis = np.vander(x, polyorder + 1, increasing=True)
    fit = np.ascontiguousarray(np.linalg.pinv(basis))
    left = np.ascontiguousarray(basis[:half])
    right = np.ascontiguousarray(basis[window - half :])
    for a in (fit, left, right):
        a.setflags(write=False)
    return fit, left, right


@lru_cache(maxsize=1024)
def _circular_response(window: int, polyorder: int, size: int) -> np.ndarray:
    """Real ``rfft`` (size // 2 + 1,) of the symmetric smoothing kernel wrapped on ``size``."""
    coeffs = _maps(window, polyorder, 0)[0]
    half = window // 2
    kernel = np.zeros(size)
    kernel[np.arange(-half, half + 1) % size] = coeffs
    out = np.fft.rfft(kernel).real  # the kernel is even: its spectrum is real
    out.setflags(write=False)
    return out


def savgol_interp(
    values: np.ndarray,
    window: int,
    polyorder: int,
    *,
    deriv: int = 0,
    delta: float = 1.0,
) -> np.ndarray:
    """``savgol_filter(values, window, polyorder, deriv=deriv, delta=delta, axis=0)``.

    Args:
        values: Samples (T, ...) along axis 0, uniformly spaced by ``delta``.
        window: Odd window length, ``polyorder < window <= T``.
        polyorder: Polynomial order.
        deriv: Derivative order.
        delta: Sample spacing.

    Returns:
        The filtered values, the shape of ``values``.

    Raises:
        ValueError: For an even window, ``window <= polyorder`` or ``window > T``.
    """
    values = np.asarray(values, dtype=float)
    n = values.shape[0]
    if window % 2 == 0 or not polyorder < window <= n:
        raise ValueError(
            f"window must be odd with polyorder ({polyorder}) < window <= {n} samples; got {window}"
        )
    coeffs, left, right = _maps(int(window), int(polyorder), int(deriv))
    out = convolve1d(values, coeffs, axis=0, mode="constant")
    half = window // 2
    if half:
        flat = values.reshape(n, -1)
        res = out.reshape(n, -1)
        res[:half] = left @ flat[:window]
        res[n - half :] = right @ flat[n - window :]
    if deriv:
        out /= float(delta) ** deriv
    return out


def savgol_interior_gain(
    window: int, polyorder: int, *, deriv: int = 0, delta: float = 1.0
) -> float:
    """Noise gain (2-norm of the coefficients) of the filter away from the edges."""
    return _interior_gain(int(window), int(polyorder), int(deriv)) / float(delta) ** deriv


@lru_cache(maxsize=1024)
def _interior_gain(window: int, polyorder: int, deriv: int) -> float:
    return float(np.linalg.norm(_maps(window, polyorder, deriv)[0]))


def savgol_noise_gain(
    n_samples: int, window: int, polyorder: int, *, deriv: int = 0, delta: float = 1.0
) -> np.ndarray:
    """Per-sample noise gain of :func:`savgol_interp`: the 2-norm of each row of its matrix.

    White noise of standard deviation σ on the input gives output noise of standard
    deviation ``σ * gain[t]`` at sample ``t``; the edge rows (a polynomial fitted to the
    first or last window, evaluated off its centre) amplify noise more than the interior.

    Returns:
        The gains, shape (n_samples,).
    """
    _coeffs, left, right = _maps(int(window), int(polyorder), int(deriv))
    gain = np.full(n_samples, _interior_gain(int(window), int(polyorder), int(deriv)))
    half = window // 2
    if half:
        gain[:half] = np.linalg.norm(left, axis=1)
        gain[n_samples - half :] = np.linalg.norm(right, axis=1)
    return gain / float(delta) ** deriv


def savgol_smooth_many(values: np.ndarray, windows, polyorder: int):
    """Smoothed ``values`` (T, F) for each window, as :func:`savgol_interp` (``deriv=0``).

    One FFT of ``values`` serves every window: the interior is the *circular* convolution
    over the record's own length T, which wraps around only at the first and last
    ``window // 2`` samples, the edges that the edge matrices replace (``O(T log T)`` per
    window instead of ``O(T window)``; equal to rounding of the largest values). Yields
    ``(window, smoothed)``.
    """
    values = np.asarray(values, dtype=float)
    n = values.shape[0]
    flat = values.reshape(n, -1)
    windows = [int(w) for w in windows]
    spectrum = np.fft.rfft(flat.T, axis=-1)  # (F, n // 2 + 1): contiguous transforms
    for w in windows:
        if w % 2 == 0 or not polyorder < w <= n:
            raise ValueError(
                f"window must be odd with polyorder ({polyorder}) < window <= {n} samples; got {w}"
            )
        _coeffs, left, right = _maps(w, int(polyorder), 0)
        out = np.fft.irfft(spectrum * _circular_response(w, int(polyorder), n), n, axis=-1).T
        half = w // 2
        if half:
            out[:half] = left @ flat[:w]
            out[n - half :] = right @ flat[n - w :]
        yield w, out.reshape(values.shape)
