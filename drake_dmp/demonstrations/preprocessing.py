"""Numerical building blocks of the demonstration preprocessing (paper Sec. 3 and 6).

Three steps act on one demonstration sampled at times ``t`` (shape ``(T,)``) with positions
``q`` (shape ``(T, F)``), all in the demonstration's own units (seconds, position units):

1. :func:`smooth_and_differentiate`: a least-squares smoother that also differentiates,
   giving smoothed positions, velocities and accelerations at the samples.
2. :func:`find_motion_segment`: the indices of the sample where the motion starts and the
   sample where all DoF have stopped, from a relative velocity threshold.
3. :func:`resample_segment`: cubic Hermite resampling of a segment onto ``M`` equidistant
   points of normalised time t̄ ∈ [0, 1], with derivatives converted to t̄.

:meth:`~drake_dmp.demonstrations.recordings.DemonstrationSet.preprocess` chains them; they
are public so that a caller can inspect or replace a step.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.interpolate import CubicHermiteSpline, CubicSpline, make_smoothing_spline
from scipy.signal import savgol_filter

Smoothing = Literal["savgol", "spline", "none"]
SMOOTHING_METHODS: tuple[str, ...] = ("savgol", "spline", "none")

#: Default relative velocity threshold for segmentation (fraction of the peak speed).
DEFAULT_VELOCITY_THRESHOLD = 0.02
#: Savitzky-Golay polynomial order: cubic, the lowest order whose second derivative is not
#: a constant over the window.
DEFAULT_POLYORDER = 3
#: Default Savitzky-Golay window as a fraction of the number of samples.
DEFAULT_WINDOW_FRACTION = 0.02
#: Numerically at rest: speed below this fraction of the peak speed.
_REST_FRACTION = 1e-6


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
    dt = np.diff(times)
    return bool(np.ptp(dt) <= 1e-6 * np.mean(dt))


def _savgol(
    times: np.ndarray, values: np.ndarray, deriv: int, window_length: int, polyorder: int
) -> np.ndarray:
    """Savitzky-Golay filter along axis 0 that tolerates non-uniform sample times.

    Non-uniform records are interpolated (cubic spline) onto a uniform grid with the same
    number of samples, filtered there, and interpolated back to the original times.
    """
    if _is_uniform(times):
        delta = (times[-1] - times[0]) / (len(times) - 1)
        return savgol_filter(values, window_length, polyorder, deriv=deriv, delta=delta, axis=0)
    grid = np.linspace(times[0], times[-1], len(times))
    on_grid = CubicSpline(times, values, axis=0)(grid)
    delta = grid[1] - grid[0]
    filtered = savgol_filter(on_grid, window_length, polyorder, deriv=deriv, delta=delta, axis=0)
    return CubicSpline(grid, filtered, axis=0)(times)


def _spline(times: np.ndarray, values: np.ndarray, lam: float | None) -> list:
    return [make_smoothing_spline(times, values[:, f], lam=lam) for f in range(values.shape[1])]


def smooth_and_differentiate(
    times: np.ndarray,
    positions: np.ndarray,
    *,
    velocities: np.ndarray | None = None,
    accelerations: np.ndarray | None = None,
    smoothing: Smoothing = "savgol",
    window_length: int | None = None,
    polyorder: int = DEFAULT_POLYORDER,
    spline_lambda: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Smooth the positions and differentiate them numerically (least squares).

    Methods:
        ``"savgol"``: Savitzky-Golay filter (local least-squares polynomial of order
        ``polyorder`` over ``window_length`` samples, ``scipy.signal.savgol_filter`` with
        ``deriv=0, 1, 2``; edges by the ``"interp"`` mode, i.e. the polynomial fitted to the
        first/last window). Default, because it is linear, has no tuning beyond the window,
        and keeps the shape of fast human motions.
        ``"spline"``: cubic smoothing spline (``scipy.interpolate.make_smoothing_spline``)
        per DoF; ``spline_lambda=None`` picks the smoothing by generalised cross-validation.
        Its natural end conditions force zero acceleration at both ends of the record, which
        is right for motions padded with rest but biases records that end in motion (LASA).
        ``"none"``: positions unchanged, second-order finite differences (``np.gradient``).

    Given velocities/accelerations are used as they are; missing accelerations are then
    obtained by differentiating the given velocities with the same method.

    Args:
        times: Sample times, shape (T,), strictly increasing.
        positions: Positions, shape (T, F).
        velocities: Optional measured velocities, shape (T, F).
        accelerations: Optional measured accelerations, shape (T, F).
        smoothing: ``"savgol"``, ``"spline"`` or ``"none"``.
        window_length: Savitzky-Golay window (odd, samples); None: :func:`default_window_length`.
        polyorder: Savitzky-Golay polynomial order (>= 2 so accelerations exist).
        spline_lambda: Smoothing-spline regularisation; None: generalised cross-validation.

    Returns:
        ``(positions, velocities, accelerations)``, each (T, F), per second and per second².

    Raises:
        ValueError: On an unknown method or a window that does not fit the record.
    """
    n = len(times)
    if smoothing not in SMOOTHING_METHODS:
        raise ValueError(f"smoothing must be one of {SMOOTHING_METHODS}; got {smoothing!r}")
    if smoothing == "savgol":
        if polyorder < 2:
            raise ValueError(f"polyorder must be >= 2 (accelerations); got {polyorder}")
        window = default_window_length(n, polyorder) if window_length is None else window_length
        if window % 2 == 0 or window <= polyorder or window > n:
            raise ValueError(
                f"window_length must be odd, > polyorder ({polyorder}) and <= the number of "
                f"samples ({n}); got {window}"
            )
        q = _savgol(times, positions, 0, window, polyorder)
        v = _savgol(times, positions, 1, window, polyorder) if velocities is None else velocities
        if accelerations is not None:
            a = accelerations
        elif velocities is None:
            a = _savgol(times, positions, 2, window, polyorder)
        else:
            a = _savgol(times, velocities, 1, window, polyorder)
    elif smoothing == "spline":
        if n < 5:
            raise ValueError(f"smoothing='spline' needs at least 5 samples; got {n}")
        splines = _spline(times, positions, spline_lambda)
        q = np.column_stack([s(times) for s in splines])
        if velocities is None:
            v = np.column_stack([s.derivative(1)(times) for s in splines])
        else:
            v = velocities
        if accelerations is not None:
            a = accelerations
        elif velocities is None:
            a = np.column_stack([s.derivative(2)(times) for s in splines])
        else:
            vs = _spline(times, velocities, spline_lambda)
            a = np.column_stack([s.derivative(1)(times) for s in vs])
    else:
        q = positions
        v = (
            np.gradient(positions, times, axis=0, edge_order=2)
            if velocities is None
            else velocities
        )
        a = np.gradient(v, times, axis=0, edge_order=2) if accelerations is None else accelerations
    return np.asarray(q, float), np.asarray(v, float), np.asarray(a, float)


@dataclass(frozen=True)
class MotionSegment:
    """Result of :func:`find_motion_segment` (indices inclusive)."""

    start: int
    stop: int
    peak_speed: float
    start_speed_ratio: float
    stop_speed_ratio: float
    threshold: float

    @property
    def starts_at_rest(self) -> bool:
        """Whether the speed at ``start`` is at most the threshold."""
        return self.start_speed_ratio <= self.threshold

    @property
    def ends_at_rest(self) -> bool:
        """Whether the speed at ``stop`` is at most the threshold."""
        return self.stop_speed_ratio <= self.threshold


def find_motion_segment(velocities: np.ndarray, *, threshold: float) -> MotionSegment | None:
    """Find where the motion starts (any DoF moves) and ends (all DoF stopped).

    The speed of the demonstration at a sample is ``max_f |v_f|``. A sample is *moving* when
    its speed exceeds ``threshold`` times the peak speed of the demonstration. The segment
    runs from the first to the last moving sample, and each boundary is then moved outward
    to the nearest local minimum of the speed (or a sample numerically at rest), so that a
    motion that comes to rest is cut where it is at rest, not where it crosses the threshold.

    The threshold is relative to the fastest DoF (not to each DoF's own peak) so that a DoF
    that barely moves, whose speed is mostly sensor noise, cannot keep the segment open; it
    therefore assumes the DoF share comparable units (joint angles, or Cartesian positions).

    Args:
        velocities: Velocities (T, F) in the demonstration's time units.
        threshold: Relative threshold in (0, 1).

    Returns:
        The segment, or None when the demonstration never moves (peak speed 0).
    """
    speed = np.max(np.abs(velocities), axis=1)
    peak = float(speed.max())
    if not peak > 0.0:
        return None
    moving = np.flatnonzero(speed > threshold * peak)
    start, stop = int(moving[0]), int(moving[-1])
    rest = _REST_FRACTION * peak
    while start > 0 and speed[start] > rest and speed[start - 1] < speed[start]:
        start -= 1
    last = len(speed) - 1
    while stop < last and speed[stop] > rest and speed[stop + 1] < speed[stop]:
        stop += 1
    return MotionSegment(
        start=start,
        stop=stop,
        peak_speed=peak,
        start_speed_ratio=float(speed[start] / peak),
        stop_speed_ratio=float(speed[stop] / peak),
        threshold=threshold,
    )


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
    q = CubicHermiteSpline(times, positions, velocities, axis=0)(query)
    v = CubicHermiteSpline(times, velocities, accelerations, axis=0)(query)
    a = CubicSpline(times, accelerations, axis=0)(query)
    q[-1] = positions[-1]
    return q, v * duration, a * duration**2
