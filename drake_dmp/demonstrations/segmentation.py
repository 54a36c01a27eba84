"""Segmentation of a demonstration into rest, motion, rest (paper Sec. 3).

:func:`find_motion_segment` thresholds the smoothed speed (relative to the peak speed and,
for noisy recordings, to the velocity noise); :func:`rest_boundary` locates where a motion
leaves or reaches rest from the raw positions by a two-phase least-squares fit, for
recordings so noisy that the smoothed speed blurs the boundary over many samples.
Shapes: velocities and positions are (T, F); indices are inclusive sample indices.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

#: Numerically at rest: speed below this fraction of the peak speed.
REST_FRACTION = 1e-6
#: Polynomial degree of the motion phase in :func:`rest_boundary`.
BOUNDARY_DEGREE = 1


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

    def moved(self, start: int, stop: int, speed: np.ndarray) -> MotionSegment:
        """The segment with new boundaries, their speed ratios taken from ``speed`` (T,)."""
        return MotionSegment(
            start=start,
            stop=stop,
            peak_speed=self.peak_speed,
            start_speed_ratio=float(speed[start] / self.peak_speed),
            stop_speed_ratio=float(speed[stop] / self.peak_speed),
            threshold=self.threshold,
        )


def find_motion_segment(
    velocities: np.ndarray, *, threshold: float, noise_floor: np.ndarray | None = None
) -> MotionSegment | None:
    """Find where the motion starts (any DoF moves) and ends (all DoF stopped).

    The speed of the demonstration at a sample is ``max_f |v_f|``. A sample is *moving* when
    some DoF's speed ``|v_f|`` exceeds ``threshold`` times the peak speed of the
    demonstration and that DoF's ``noise_floor`` (the speed its velocity noise reaches, so
    that noise in rest is not taken for motion). The segment
    runs from the first to the last moving sample, and each boundary is then moved outward
    to the nearest local minimum of the speed (or a sample numerically at rest), so that a
    motion that comes to rest is cut where it is at rest, not where it crosses the threshold.

    The threshold is relative to the fastest DoF (not to each DoF's own peak) so that a DoF
    that barely moves, whose speed is mostly sensor noise, cannot keep the segment open; it
    therefore assumes the DoF share comparable units (joint angles, or Cartesian positions).

    Args:
        velocities: Velocities (T, F) in the demonstration's time units.
        threshold: Relative threshold in (0, 1).
        noise_floor: Speeds (F,) or (T, F) below which a DoF counts as at rest; None: 0.

    Returns:
        The segment, or None when the demonstration never moves (peak speed 0).
    """
    speed = np.max(np.abs(velocities), axis=1)
    peak = float(speed.max())
    if not peak > 0.0:
        return None
    limit = threshold * peak if noise_floor is None else np.maximum(threshold * peak, noise_floor)
    moving = np.flatnonzero(np.any(np.abs(velocities) > limit, axis=1))
    if len(moving) == 0:  # all below the noise floor: keep the fastest sample
        moving = np.array([int(np.argmax(speed))])
    start, stop = int(moving[0]), int(moving[-1])
    rest = REST_FRACTION * peak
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


def rest_boundary(
    positions: np.ndarray, lo: int, hi: int, *, side: Literal["start", "stop"]
) -> int:
    """Where the motion leaves (``"start"``) or reaches (``"stop"``) rest, within [lo, hi].

    Two-phase regression (a change-point estimate) on the raw positions of the samples
    ``lo..hi``: for every candidate index k the positions are fitted, per DoF, by a
    constant on the rest side of k and by the constant plus a polynomial of degree
    :data:`BOUNDARY_DEGREE` (1: a line) in the time from k on the motion side (position
    continuous at k, the velocity may jump); k with the smallest residual sum of squares
    over all DoF is returned. An abrupt start is located to a few samples under noise; a
    smooth onset (minimum jerk) is placed where the line through the motion meets the
    rest, later than the true onset (degrees 2 and 3 measured no better on padded noisy
    LASA: less bias, more variance). The smoothed speed of a wide filter instead spreads
    the boundary over half its window.

    Args:
        positions: Raw positions (T, F) on a uniform time grid.
        lo: First sample of the search interval.
        hi: Last sample of the search interval (at least lo + 2 BOUNDARY_DEGREE + 2).
        side: ``"start"``: rest before k; ``"stop"``: rest after k.

    Returns:
        The last sample at rest before the motion (``"start"``) or the first at rest after
        it (``"stop"``), in ``lo..hi``.
    """
    q = np.asarray(positions, float)[lo : hi + 1].reshape(hi - lo + 1, -1)
    if side == "stop":
        q = q[::-1]
    q = q - q[0]
    n = len(q)
    u = np.arange(n) / (n - 1)
    ks = np.arange(n - 2 * BOUNDARY_DEGREE - 1)
    lag = np.maximum(u[None, :] - u[ks, None], 0.0)  # (K, n)
    X = np.stack([np.ones_like(lag)] + [lag**j for j in range(1, BOUNDARY_DEGREE + 1)], axis=-1)
    A = np.einsum("kni,knj->kij", X, X)
    B = np.einsum("kni,nf->kif", X, q)
    beta = np.linalg.solve(A, B)
    rss = float(np.sum(q * q)) - np.einsum("kif,kif->k", beta, B)
    k = int(ks[np.argmin(rss)])
    return lo + k if side == "start" else hi - k
