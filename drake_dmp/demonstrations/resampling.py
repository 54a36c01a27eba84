"""Resampling of a motion segment onto M points of normalised time (paper Sec. 3, step 5).

:func:`resample_segment` interpolates positions by the cubic Hermite spline through the
positions and velocities, velocities by the one through velocities and accelerations, and
accelerations by a not-a-knot cubic spline. With numba the interpolants and the spline's
slopes are one compiled call each (:mod:`~drake_dmp.demonstrations.loops`; the numpy
twins are :func:`_hermite` without a kernel and ``scipy.interpolate.CubicSpline``).
Shapes: times (T,), values (T, F), outputs (M, F).
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from drake_dmp.compiled import compiled
from drake_dmp.demonstrations.loops import hermite_loops, spline_loops


def resample_segment(
    times: np.ndarray,
    positions: np.ndarray,
    velocities: np.ndarray,
    accelerations: np.ndarray,
    n_samples: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Resample a segment onto ``n_samples`` equidistant points of normalised time.

    Positions are interpolated by the cubic Hermite spline through the positions *and*
    velocities, velocities by the Hermite spline through velocities and accelerations, and
    accelerations by a cubic spline, so each resampled derivative agrees with the
    interpolant of the quantity above it at the samples.

    Args:
        times: Segment times (T,), strictly increasing (any origin).
        positions: Smoothed positions (T, F).
        velocities: Velocities (T, F) per second.
        accelerations: Accelerations (T, F) per second².
        n_samples: Number M of output points.

    Returns:
        ``(q, q', q'')``, each (M, F); derivatives with respect to t̄ = (t - t_0) / T_d,
        i.e. ``q' = q̇ T_d`` and ``q'' = q̈ T_d²``.
    """
    duration = times[-1] - times[0]
    query = times[0] + np.linspace(0.0, 1.0, n_samples) * duration
    query[0], query[-1] = times[0], times[-1]
    F = positions.shape[1]
    # One Hermite interpolant for q (slopes v) and v (slopes a): the columns are independent.
    both = _hermite(
        times,
        np.hstack([positions, velocities]),
        np.hstack([velocities, accelerations]),
        query,
        compiled(hermite_loops),
    )
    q, v = both[:, :F], both[:, F:]
    a = _spline_values(times, accelerations, query)
    q[-1] = positions[-1]
    return q, v * duration, a * duration**2


def _spline_values(x: np.ndarray, y: np.ndarray, query: np.ndarray) -> np.ndarray:
    """``CubicSpline(x, y, axis=0)(query)`` (not-a-knot); with numba in one call, bit for bit."""
    kernel = compiled(spline_loops) if len(x) >= 4 else None
    if kernel is not None:
        out = np.empty((len(query), y.shape[1]))
        if kernel(
            np.ascontiguousarray(x, dtype=float),
            np.ascontiguousarray(y, dtype=float),
            np.ascontiguousarray(query, dtype=float),
            out,
        ):
            return out
    return CubicSpline(x, y, axis=0)(query)


def _hermite(
    x: np.ndarray, y: np.ndarray, dydx: np.ndarray, query: np.ndarray, kernel=None
) -> np.ndarray:
    """``CubicHermiteSpline(x, y, dydx, axis=0)(query)`` without building the spline.

    ``kernel``: :func:`~drake_dmp.demonstrations.loops.hermite_loops` compiled (the same
    arithmetic in one call), or None for numpy.
    """
    if kernel is not None:
        out = np.empty((len(query), y.shape[1]))
        kernel(
            np.ascontiguousarray(x, dtype=float),
            np.ascontiguousarray(y, dtype=float),
            np.ascontiguousarray(dydx, dtype=float),
            np.ascontiguousarray(query, dtype=float),
            out,
        )
        return out
    k = np.clip(np.searchsorted(x, query, side="right") - 1, 0, len(x) - 2)
    h = (x[k + 1] - x[k])[:, None]
    s = (query - x[k])[:, None] / h
    s2, s3 = s * s, s * s * s
    return (
        (2 * s3 - 3 * s2 + 1) * y[k]
        + (s3 - 2 * s2 + s) * h * dydx[k]
        + (3 * s2 - 2 * s3) * y[k + 1]
        + (s3 - s2) * h * dydx[k + 1]
    )
