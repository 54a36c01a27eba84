"""Numerical building blocks of the demonstration preprocessing (paper Sec. 3 and 6).

Three steps act on one demonstration sampled at times ``t`` (shape ``(T,)``) with positions
``q`` (shape ``(T, F)``), all in the demonstration's own units (seconds, position units):

1. :func:`smooth_and_differentiate`: a least-squares smoother that also differentiates,
   giving smoothed positions, velocities and accelerations at the samples.
2. :func:`find_motion_segment`: the indices of the sample where the motion starts and the
   sample where all DoF have stopped, from a relative velocity threshold.
3. :func:`~drake_dmp.demonstrations.resampling.resample_segment` (imported here): cubic
   Hermite resampling of a segment onto ``M`` equidistant points of normalised time
   t̄ ∈ [0, 1], with derivatives converted to t̄.

:func:`smooth_and_segment` couples the first two, because the smoothing window is chosen
from the *motion*, not from the whole record:

- The window is measured in samples of the motion segment (rest before and after the
  motion does not widen it), so the segment and the window are found together by a
  fixed-point iteration (smooth, segment, re-choose the window on the segment, ...), started
  from a window of 2 % of the record; it stops when the segment repeats (at most
  :data:`MAX_SEGMENT_ITERATIONS` rounds).
- ``smoothing="auto"`` (the default) is a cubic Savitzky-Golay filter whose window is
  chosen by *generalized cross-validation* (Craven & Wahba 1979) on the motion segment,
  :func:`~drake_dmp.demonstrations.window_choice.select_window_length`: for a linear
  smoother ``q̂ = S q`` the score ``GCV(w) = m⁻¹ ‖q̂ - q‖² / (1 - tr(S)/m)²`` over the m
  segment samples estimates the prediction error without knowing the noise level, and is
  minimised over a grid of odd windows from the floor (2 % of the segment's samples) up
  to a third of the segment. On clean recordings the bias term dominates and GCV stays at
  the floor, which is the fixed ``"savgol"`` default, so clean data are processed as
  before; white noise raises the residual, and GCV widens the window (on LASA with noise
  of 1/2/5 % of the range: about 4/6/8 times the floor).
- ``smoothing="savgol"`` keeps the window at the floor (or at ``window_length``).
- Clean records (velocity noise below the threshold speed) then get their boundaries
  sharpened with a narrower differentiator, never reaching into held rest (exactly
  repeated samples, where the smoothed speed is leakage from the motion); noisy records
  get held rest trimmed from the raw positions.

:func:`smooth_and_segment_many` runs several records side by side, so that each round's
window choice scores all of them at once (the results are those of one by one).

:meth:`~drake_dmp.demonstrations.recordings.DemonstrationSet.preprocess` chains them; they
are public so that a caller can inspect or replace a step.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.interpolate import CubicSpline, make_smoothing_spline

from drake_dmp.compiled import compiled
from drake_dmp.demonstrations import stages
from drake_dmp.demonstrations.loops import noise_level_loops
from drake_dmp.demonstrations.resampling import resample_segment as resample_segment
from drake_dmp.demonstrations.savgol import (
    savgol_interior_gain,
    savgol_interp,
    savgol_noise_gain,
)
from drake_dmp.demonstrations.segmentation import (
    REST_FRACTION,
    MotionSegment,
    find_motion_segment,
    rest_boundary,
)
from drake_dmp.demonstrations.window_choice import (
    DEFAULT_POLYORDER,
    _is_uniform,
    _on_uniform_grid,
    _savgol_leverages,
    default_window_length,
    select_window_length,
    select_window_lengths,
)

Smoothing = Literal["auto", "savgol", "spline", "none"]
SMOOTHING_METHODS: tuple[str, ...] = ("auto", "savgol", "spline", "none")

#: Default relative velocity threshold for segmentation (fraction of the peak speed).
DEFAULT_VELOCITY_THRESHOLD = 0.02
#: Rounds of the smooth/segment fixed-point iteration of :func:`smooth_and_segment`.
MAX_SEGMENT_ITERATIONS = 5
#: A record is noisy when this many standard deviations of its velocity noise
#: (:func:`estimate_noise` times the differentiator's gain) exceed the threshold speed.
NOISE_FLOOR_SIGMAS = 5.0
#: Held rest: block means within this many standard errors of the first block's.
REST_SIGMAS = 4.0


def _savgol(
    times: np.ndarray, values: np.ndarray, deriv: int, window_length: int, polyorder: int
) -> np.ndarray:
    """Savitzky-Golay filter along axis 0 that tolerates non-uniform sample times.

    Non-uniform records are interpolated (cubic spline) onto a uniform grid with the same
    number of samples, filtered there, and interpolated back to the original times.
    """
    if _is_uniform(times):
        delta = (times[-1] - times[0]) / (len(times) - 1)
        return savgol_interp(values, window_length, polyorder, deriv=deriv, delta=delta)
    grid = np.linspace(times[0], times[-1], len(times))
    on_grid = CubicSpline(times, values, axis=0)(grid)
    delta = grid[1] - grid[0]
    filtered = savgol_interp(on_grid, window_length, polyorder, deriv=deriv, delta=delta)
    return CubicSpline(grid, filtered, axis=0)(times)


def _spline(times: np.ndarray, values: np.ndarray, lam: float | None) -> list:
    return [make_smoothing_spline(times, values[:, f], lam=lam) for f in range(values.shape[1])]


def estimate_noise(times: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """Standard deviation of white position noise per DoF, from second differences.

    For white noise of standard deviation σ, second differences have standard deviation
    ``√6 σ``, while those of a motion sampled densely are tiny; the robust estimate
    ``1.4826 median|Δ²q| / √6`` (median absolute deviation) is therefore the noise level
    of noisy recordings and about the rounding of clean ones. Samples where the record
    holds exactly still (held padding) are left out, so the estimate does not depend on
    the amount of such rest. Non-uniform records are first interpolated onto a uniform
    grid (as the filter does).

    Args:
        times: Sample times (T,), T >= 3.
        positions: Positions (T, F).

    Returns:
        The noise levels (F,), in position units.
    """
    q = _on_uniform_grid(times, np.asarray(positions, float)).reshape(len(times), -1)
    kernel = compiled(noise_level_loops)
    if kernel is not None:
        out = np.empty(q.shape[1])
        kernel(np.ascontiguousarray(q, dtype=float), out)
        return out
    d2 = np.diff(q, 2, axis=0)
    steps = np.diff(q, axis=0) != 0
    keep = np.any(steps[:-1] | steps[1:], axis=1)
    if not np.any(keep):
        return np.zeros(q.shape[1])
    return 1.4826 * np.median(np.abs(d2[keep]), axis=0) / np.sqrt(6.0)


def _velocity_noise_floor(
    sigma: np.ndarray, window: int, polyorder: int, times: np.ndarray
) -> np.ndarray:
    """:data:`NOISE_FLOOR_SIGMAS` x the velocity noise of the differentiator, (T, F)."""
    delta = (times[-1] - times[0]) / (len(times) - 1)
    gain = savgol_noise_gain(len(times), window, polyorder, deriv=1, delta=delta)
    return NOISE_FLOOR_SIGMAS * gain[:, None] * sigma


def smooth_and_differentiate(
    times: np.ndarray,
    positions: np.ndarray,
    *,
    velocities: np.ndarray | None = None,
    accelerations: np.ndarray | None = None,
    smoothing: Smoothing = "auto",
    window_length: int | None = None,
    polyorder: int = DEFAULT_POLYORDER,
    spline_lambda: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Smooth the positions and differentiate them numerically (least squares).

    Methods:
        ``"savgol"``: Savitzky-Golay filter (local least-squares polynomial of order
        ``polyorder`` over ``window_length`` samples, ``scipy.signal.savgol_filter`` with
        ``deriv=0, 1, 2``; edges by the ``"interp"`` mode, i.e. the polynomial fitted to the
        first/last window). Linear, no tuning beyond the window, and it keeps the shape of
        fast human motions.
        ``"auto"`` (default): ``"savgol"`` with the window chosen by generalized
        cross-validation over the whole record (:func:`select_window_length`) unless
        ``window_length`` is given; :func:`smooth_and_segment` scores the motion only.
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
        smoothing: ``"auto"``, ``"savgol"``, ``"spline"`` or ``"none"``.
        window_length: Savitzky-Golay window (odd, samples); None: :func:`default_window_length`
            (``"savgol"``) or the GCV choice (``"auto"``).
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
    if smoothing in ("auto", "savgol"):
        if polyorder < 2:
            raise ValueError(f"polyorder must be >= 2 (accelerations); got {polyorder}")
        if window_length is not None:
            window = window_length
        elif smoothing == "auto":
            window = select_window_length(times, positions, polyorder=polyorder)
        else:
            window = default_window_length(n, polyorder)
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
class SmoothedMotion:
    """Result of :func:`smooth_and_segment`: smoothed record (T, F) and its motion segment.

    Attributes:
        positions: Smoothed positions (T, F).
        velocities: Velocities (T, F) per second.
        accelerations: Accelerations (T, F) per second².
        segment: The motion segment, or None when the record never moves.
        window_length: The Savitzky-Golay window used (None for ``"spline"``/``"none"``).
    """

    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    segment: MotionSegment | None
    window_length: int | None


def smooth_and_segment(
    times: np.ndarray,
    positions: np.ndarray,
    *,
    velocities: np.ndarray | None = None,
    accelerations: np.ndarray | None = None,
    smoothing: Smoothing = "auto",
    window_length: int | None = None,
    polyorder: int = DEFAULT_POLYORDER,
    spline_lambda: float | None = None,
    threshold: float = DEFAULT_VELOCITY_THRESHOLD,
    ends_at_rest: bool = True,
) -> SmoothedMotion:
    """Smooth, differentiate and segment one record, with a window chosen on the motion.

    For ``"auto"`` and ``"savgol"`` without a ``window_length``, the window and the segment
    are found by the fixed-point iteration of the module docstring, so that rest before and
    after the motion changes neither. Otherwise one pass of
    :func:`smooth_and_differentiate` and :func:`find_motion_segment`.

    Args:
        times: Sample times (T,), strictly increasing.
        positions: Positions (T, F).
        velocities: Optional measured velocities (T, F).
        accelerations: Optional measured accelerations (T, F).
        smoothing: ``"auto"``, ``"savgol"``, ``"spline"`` or ``"none"``.
        window_length: Fixed Savitzky-Golay window (odd); None: chosen on the motion.
        polyorder: Savitzky-Golay polynomial order.
        spline_lambda: Smoothing-spline regularisation; None: generalised cross-validation.
        threshold: Relative velocity threshold of the segmentation, in (0, 1).
        ends_at_rest: False for a record that ends in motion by design (LASA; a
            :class:`~drake_dmp.demonstrations.recordings.DemonstrationSet` built with
            ``ends_at_rest=False``): its end is then never cut as held rest, even where a
            noisy record's last samples move less than the noise.

    Returns:
        The smoothed record, its segment and the window used.
    """
    return smooth_and_segment_many(
        [(times, positions, velocities, accelerations)],
        smoothing=smoothing,
        window_length=window_length,
        polyorder=polyorder,
        spline_lambda=spline_lambda,
        threshold=threshold,
        ends_at_rest=ends_at_rest,
    )[0]


def smooth_and_segment_many(
    records: list[tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]],
    *,
    smoothing: Smoothing = "auto",
    window_length: int | None = None,
    polyorder: int = DEFAULT_POLYORDER,
    spline_lambda: float | None = None,
    threshold: float = DEFAULT_VELOCITY_THRESHOLD,
    ends_at_rest: bool = True,
) -> list[SmoothedMotion]:
    """:func:`smooth_and_segment` of ``(times, positions, velocities, accelerations)`` records.

    The records run the fixed-point iteration side by side, so that each round's window
    choice scores all of them at once (:func:`select_window_lengths`); the results are
    those of :func:`smooth_and_segment` record by record.
    """

    def smooth(j: int, method: str, window: int | None) -> tuple[np.ndarray, ...]:
        times, positions, velocities, accelerations = records[j]
        return smooth_and_differentiate(
            times,
            positions,
            velocities=velocities,
            accelerations=accelerations,
            smoothing=method,
            window_length=window,
            polyorder=polyorder,
            spline_lambda=spline_lambda,
        )

    if smoothing in ("spline", "none") or window_length is not None:
        window = window_length if smoothing in ("auto", "savgol") else None
        out = []
        for j in range(len(records)):
            q, v, a = smooth(j, smoothing, window_length)
            out.append(SmoothedMotion(q, v, a, find_motion_segment(v, threshold=threshold), window))
        return out
    if smoothing not in SMOOTHING_METHODS:
        raise ValueError(f"smoothing must be one of {SMOOTHING_METHODS}; got {smoothing!r}")
    windows = [default_window_length(len(r[0]), polyorder) for r in records]
    held = [_held_span(_on_uniform_grid(r[0], np.asarray(r[1], float))) for r in records]
    tried: list[list[int]] = [[] for _ in records]
    state: list = [None] * len(records)
    active = list(range(len(records)))
    for _ in range(MAX_SEGMENT_ITERATIONS):
        scored = []
        t0 = time.perf_counter()
        for j in active:
            q, v, a = smooth(j, "savgol", windows[j])
            seg = find_motion_segment(v, threshold=threshold)
            state[j] = (q, v, a, None if seg is None else _within(seg, held[j], v))
            if seg is not None:
                scored.append(j)
        t1 = time.perf_counter()
        stages.add("smooth_segment", t1 - t0)
        if smoothing == "auto":
            chosen = select_window_lengths(
                [(records[j][0], records[j][1], (state[j][3].start, state[j][3].stop))
                 for j in scored],
                polyorder=polyorder,
            )  # fmt: skip
        else:
            chosen = [
                default_window_length(state[j][3].stop - state[j][3].start + 1, polyorder)
                for j in scored
            ]
        stages.add("window_choice", time.perf_counter() - t1)
        active = []
        for j, following in zip(scored, chosen, strict=True):
            if following != windows[j] and following not in tried[j]:
                tried[j].append(windows[j])
                windows[j] = following
                active.append(j)
        if not active:
            break
    t0 = time.perf_counter()
    out = [
        _finish(j, records[j], state[j], windows[j], held[j], smooth, smoothing, polyorder,
                threshold, ends_at_rest)
        for j in range(len(records))
    ]  # fmt: skip
    stages.add("boundaries", time.perf_counter() - t0)
    return out


def _finish(
    j: int, record, state, window: int, held, smooth, smoothing, polyorder, threshold, ends_at_rest
) -> SmoothedMotion:
    """After the iteration: sharpen a clean record's segment, or trim a noisy one's rest."""
    times, positions, velocities, _accelerations = record
    q, v, a, seg = state
    if seg is None or velocities is not None:
        return SmoothedMotion(q, v, a, seg, window)
    sigma = estimate_noise(times, positions)
    floor = _velocity_noise_floor(sigma, window, polyorder, times)
    if np.max(floor[len(times) // 2]) <= threshold * seg.peak_speed:
        seg = _refine_segment(times, positions, q, seg, window, polyorder, held)
        return SmoothedMotion(q, v, a, seg, window)
    # Noise above the threshold: held rest looks like motion to the speed. Trim it from
    # the raw positions, then choose the window on the motion that remains.
    q_grid = _on_uniform_grid(times, np.asarray(positions, float))
    seg = _trim_rest(q_grid, sigma, seg, v, window, trim_stop=ends_at_rest)
    if smoothing == "auto":
        window = select_window_length(
            times, positions, polyorder=polyorder, segment=(seg.start, seg.stop)
        )
        q, v, a = smooth(j, "savgol", window)
    return SmoothedMotion(q, v, a, seg, window)


def _held_span(q: np.ndarray) -> tuple[int, int]:
    """First and last sample of the record that are not inside held rest (T, F) on a grid.

    Held rest is exactly repeated samples (rest padding of a clean recording): the motion
    leaves rest at the last sample of a leading run of equal samples and reaches it at the
    first sample of a trailing run. Records without such runs give ``(0, T - 1)``.
    """
    steps = np.max(np.abs(np.diff(q, axis=0)), axis=1)
    moves = np.flatnonzero(steps > 1e-12 * float(np.max(np.abs(q))))
    if len(moves) == 0:
        return 0, len(q) - 1
    return int(moves[0]), int(moves[-1]) + 1


def _within(seg: MotionSegment, held: tuple[int, int], velocities: np.ndarray) -> MotionSegment:
    """``seg`` without the held rest outside ``held`` (the smoothed speed leaks into it)."""
    start, stop = max(seg.start, held[0]), min(seg.stop, held[1])
    if (start, stop) == (seg.start, seg.stop) or start >= stop:
        return seg
    return seg.moved(start, stop, np.max(np.abs(velocities), axis=1))


def _trim_rest(
    q: np.ndarray,
    sigma: np.ndarray,
    seg: MotionSegment,
    velocities: np.ndarray,
    window: int,
    *,
    trim_stop: bool = True,
) -> MotionSegment:
    """Cut held rest (constant positions plus noise) off both ends of a noisy segment.

    Blocks of ``L = max(10, window // 2)`` samples are compared with the first (last)
    block of the segment: rest continues while every DoF's block mean stays within
    ``REST_SIGMAS`` standard errors ``σ √(2 / L)`` of it. When rest spans at least two
    blocks, the boundary is located between the segment's end and one block past the
    first block that moved by a two-phase fit
    (:func:`~drake_dmp.demonstrations.segmentation.rest_boundary`). The segment only
    shrinks: a record without held rest at an end keeps that end. Motion slower than the
    tolerance per block (the slow onset of a minimum-jerk motion under noise) counts as rest.
    ``trim_stop=False`` (a record that ends in motion by design) keeps the end.
    """
    block = max(10, window // 2)
    tolerance = REST_SIGMAS * np.maximum(sigma, 1e-300) * np.sqrt(2.0 / block)
    speed = np.max(np.abs(velocities), axis=1)
    start, stop = seg.start, seg.stop

    def rest_blocks(values: np.ndarray) -> int:
        n_blocks = len(values) // block
        means = values[: n_blocks * block].reshape(n_blocks, block, -1).mean(axis=1)
        away = np.any(np.abs(means - means[0]) > tolerance, axis=1)
        return int(np.argmax(away)) if np.any(away) else 0

    k = rest_blocks(q[start : stop + 1])
    if k >= 2:  # the motion starts after the first block, by the first one that moved
        start = rest_boundary(q, start, min(start + (k + 1) * block, stop), side="start")
    k = rest_blocks(q[start : stop + 1][::-1]) if trim_stop else 0
    if k >= 2:
        stop = rest_boundary(q, max(stop - (k + 1) * block, start), stop, side="stop")
    return seg.moved(start, stop, speed)


def _refine_segment(
    times: np.ndarray,
    positions: np.ndarray,
    smoothed: np.ndarray,
    seg: MotionSegment,
    window: int,
    polyorder: int,
    held: tuple[int, int],
) -> MotionSegment:
    """Sharpen the segment boundaries with the narrowest window the noise allows.

    A window of w samples spreads the onset and the stop of the motion over ≈ w/2 samples,
    which moves the boundaries outward. The boundaries are searched again, within one
    window inward of the first estimate, in the speed of the narrowest Savitzky-Golay
    differentiator whose velocity noise (the noise level estimated from the smoothing
    residual, times the filter's gain) stays below a third of the threshold speed. The
    search never enters held rest (``held``, :func:`_held_span`), where the filter's speed
    is leakage from the motion, so rest padding changes neither boundary.
    """
    n = len(times)
    i0, i1 = seg.start, seg.stop
    # The residual away from the segment's ends, where the filter sees the motion only
    # (neither the record's edges nor held rest), so padding does not change it.
    half = window // 2
    sl = slice(i0 + half, i1 - half + 1) if i1 - i0 > 4 * half else slice(i0, i1 + 1)
    m = sl.stop - sl.start
    q = _on_uniform_grid(times, np.asarray(positions, float))
    dof_fraction = np.sum(_savgol_leverages(n, window, polyorder)[sl]) / m
    residual = _on_uniform_grid(times, smoothed)[sl] - q[sl]
    sigma = float(np.max(np.sqrt(np.sum(residual**2, axis=0) / max(m * (1 - dof_fraction), 1))))
    delta = (times[-1] - times[0]) / (n - 1)
    limit = seg.threshold * seg.peak_speed
    fine = window
    for w in range(polyorder + 2 | 1, window, 2):
        gain = savgol_interior_gain(w, polyorder, deriv=1, delta=delta)
        if 3.0 * sigma * gain <= limit:
            fine = w
            break
    if fine >= window:
        return seg
    speed = np.max(np.abs(_savgol(times, positions, 1, fine, polyorder)), axis=1)
    # The filter leaks ≈ fine/2 samples of speed into rest: where the raw record holds
    # still (equal consecutive samples, as in rest padding) the motion has stopped.
    steps = np.max(np.abs(np.diff(q, axis=0)), axis=1)
    moves = steps > 1e-12 * float(np.max(np.abs(q)))  # between samples k, k + 1
    rest = REST_FRACTION * seg.peak_speed
    start = i0
    while start < min(i0 + window, i1) and speed[start] <= limit:
        start += 1
    while start > i0 and speed[start] > rest and speed[start - 1] < speed[start]:
        if not moves[start - 1]:
            break
        start -= 1
    stop = i1
    while stop > max(i1 - window, start) and speed[stop] <= limit:
        stop -= 1
    while stop < i1 and speed[stop] > rest and speed[stop + 1] < speed[stop]:
        if not moves[stop]:
            break
        stop += 1
    return seg.moved(start, stop, speed)
