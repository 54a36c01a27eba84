"""Demonstrations: recorded point-to-point motions and their preprocessing (paper Sec. 3, 6).

Notation: D demonstrations of the same F degrees of freedom (DoF); demonstration d has T_d
samples at its own times. After :meth:`DemonstrationSet.preprocess` every demonstration is
segmented (motion start to stop), smoothed and differentiated, rescaled to normalised time
t̄ ∈ [0, 1], shifted so that it ends at the origin and resampled to M points:

- ``ProcessedDemonstrations.positions``: (F, D, M), ``q - goal`` in the original units;
- ``velocities`` / ``accelerations``: (F, D, M), derivatives with respect to t̄, i.e.
  ``q' = q̇ T_d`` and ``q'' = q̈ T_d²`` with T_d the segmented duration in seconds.

Demonstration indices in messages are 0-based (``demonstration 3`` is ``demos[3]``).
"""

from __future__ import annotations

import logging
import time
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np

from drake_dmp.demonstrations import preprocessing, stages
from drake_dmp.demonstrations.preprocessing import (
    DEFAULT_POLYORDER,
    DEFAULT_VELOCITY_THRESHOLD,
    Smoothing,
)
from drake_dmp.demonstrations.resampling import resample_segment
from drake_dmp.model import checks

logger = logging.getLogger(__name__)

#: Fewest samples a demonstration (or its segmented motion) may have.
MIN_SAMPLES = 4


class DemonstrationWarning(UserWarning):
    """A demonstration is usable but suspicious (e.g. it does not come to rest)."""


def demonstration_tuple(demonstrations, kind: type) -> tuple:
    """``demonstrations`` as a non-empty tuple of ``kind`` instances.

    Raises:
        TypeError: For a single demonstration, a string or a non-iterable, or an entry of
            another type (named ``demonstration d``).
        ValueError: For an empty sequence.
    """
    name = kind.__name__
    if isinstance(demonstrations, kind | str) or not hasattr(demonstrations, "__iter__"):
        raise TypeError(
            f"demonstrations must be a sequence of {name}; got {type(demonstrations).__name__}"
        )
    demos = tuple(demonstrations)
    if not demos:
        raise ValueError(f"demonstrations is empty; expected at least one {name}")
    for d, demo in enumerate(demos):
        if not isinstance(demo, kind):
            raise TypeError(f"demonstration {d} must be a {name}; got {type(demo).__name__}")
    return demos


def _frozen(array: np.ndarray) -> np.ndarray:
    out = np.array(array, dtype=float, copy=True)
    out.setflags(write=False)
    return out


def _dof_label(f: int, dof_names: Sequence[str] | None) -> str:
    return f"DoF {dof_names[f]!r}" if dof_names is not None else f"DoF {f}"


def _check_finite(name: str, values: np.ndarray, where: str, dof_names) -> None:
    bad = ~np.isfinite(values)
    if bad.any():
        k, f = (int(i) for i in np.argwhere(bad)[0])
        raise ValueError(
            f"{where}{name} of {_dof_label(f, dof_names)} is {values[k, f]} at sample {k} "
            f"({int(bad.sum())} non-finite entries); expected finite numbers"
        )


def _validated(times, positions, velocities, accelerations, *, where: str = "", dof_names=None):
    """Validate and convert the arrays of one demonstration; ``where`` prefixes messages."""
    t = checks.real_array(f"{where}times", times, finite=False)
    if t.ndim != 1:
        raise ValueError(f"{where}times must be 1-D (T,); got shape {t.shape}")
    if len(t) < MIN_SAMPLES:
        raise ValueError(f"{where}has {len(t)} samples; expected at least {MIN_SAMPLES}")
    if not np.all(np.isfinite(t)):
        k = int(np.flatnonzero(~np.isfinite(t))[0])
        raise ValueError(f"{where}times[{k}] is {t[k]}; expected finite numbers")
    steps = np.diff(t)
    if np.any(steps <= 0):
        k = int(np.flatnonzero(steps <= 0)[0])
        raise ValueError(
            f"{where}times must be strictly increasing; got times[{k}] = {t[k]} and "
            f"times[{k + 1}] = {t[k + 1]}"
        )
    q = checks.real_array(f"{where}positions", positions, finite=False)
    if q.ndim == 1:
        q = q[:, None]
    if q.ndim != 2 or q.shape[0] != len(t):
        raise ValueError(
            f"{where}positions must have shape (T, F) = ({len(t)}, F) to match times; "
            f"got shape {q.shape}"
        )
    if q.shape[1] < 1:
        raise ValueError(f"{where}positions must have at least one DoF column; got shape {q.shape}")
    if dof_names is not None and len(dof_names) != q.shape[1]:
        dof_names = None
    _check_finite("positions", q, where, dof_names)
    out = [t, q]
    for name, values in (("velocities", velocities), ("accelerations", accelerations)):
        if values is None:
            out.append(None)
            continue
        v = checks.real_array(f"{where}{name}", values, finite=False)
        if v.ndim == 1:
            v = v[:, None]
        if v.shape != q.shape:
            raise ValueError(
                f"{where}{name} must have the shape of positions {q.shape}; got {v.shape}"
            )
        _check_finite(name, v, where, dof_names)
        out.append(v)
    return tuple(out)


@dataclass(frozen=True)
class Demonstration:
    """One recorded motion of F DoF.

    Attributes:
        times: Sample times in seconds, shape (T,), strictly increasing, T >= 4.
        positions: Positions, shape (T, F) (a 1-D array is taken as one DoF).
        velocities: Optional measured velocities per second, shape (T, F).
        accelerations: Optional measured accelerations per second², shape (T, F).

    Arrays are copied to float64 and made read-only.
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray | None = None
    accelerations: np.ndarray | None = None

    def __post_init__(self) -> None:
        arrays = _validated(self.times, self.positions, self.velocities, self.accelerations)
        for name, value in zip(
            ("times", "positions", "velocities", "accelerations"), arrays, strict=True
        ):
            object.__setattr__(self, name, None if value is None else _frozen(value))

    @property
    def n_samples(self) -> int:
        """Number of samples T."""
        return len(self.times)

    @property
    def n_dofs(self) -> int:
        """Number of DoF F."""
        return self.positions.shape[1]

    @property
    def duration(self) -> float:
        """Recorded duration ``times[-1] - times[0]`` in seconds."""
        return float(self.times[-1] - self.times[0])


def _check_dof_names(dof_names: Sequence[str] | None, n_dofs: int) -> tuple[str, ...]:
    if dof_names is None:
        return tuple(f"q{f}" for f in range(n_dofs))
    if isinstance(dof_names, str):
        raise ValueError(f"dof_names must be a sequence of strings; got the string {dof_names!r}")
    names = tuple(dof_names)
    if len(names) != n_dofs:
        raise ValueError(f"dof_names has {len(names)} names; expected {n_dofs} (one per DoF)")
    for name in names:
        if not isinstance(name, str) or not name:
            raise ValueError(f"dof_names must be non-empty strings; got {name!r}")
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ValueError(f"dof_names must be unique; got duplicates {duplicates}")
    return names


class DemonstrationSet:
    """D demonstrations of the same F DoF, each with its own time vector.

    Args:
        demonstrations: The D demonstrations.
        dof_names: Optional F names (default ``"q0", "q1", ...``).
        ends_at_rest: Whether the recordings are expected to end at rest. When True (the
            default) :meth:`preprocess` warns (:class:`DemonstrationWarning`) about any
            demonstration still moving at its last sample, which usually means a recording
            cut too early. Data sets that end in motion by design (LASA, see
            :func:`drake_dmp.datasets.load_lasa`) set it to False; the speeds are then only
            logged. The learned DS still converge to the goal either way.
    """

    def __init__(
        self,
        demonstrations: Sequence[Demonstration],
        *,
        dof_names: Sequence[str] | None = None,
        ends_at_rest: bool = True,
    ) -> None:
        if not isinstance(ends_at_rest, bool | np.bool_):
            raise TypeError(f"ends_at_rest must be a bool; got {type(ends_at_rest).__name__}")
        demos = demonstration_tuple(demonstrations, Demonstration)
        n_dofs = demos[0].n_dofs
        for d, demo in enumerate(demos):
            if demo.n_dofs != n_dofs:
                raise ValueError(
                    f"demonstration {d} has {demo.n_dofs} DoF; expected {n_dofs} "
                    "(the DoF count of demonstration 0)"
                )
        self._demos = demos
        self._dof_names = _check_dof_names(dof_names, n_dofs)
        self._ends_at_rest = bool(ends_at_rest)

    @classmethod
    def from_arrays(
        cls,
        times_list: Sequence[np.ndarray],
        positions_list: Sequence[np.ndarray],
        *,
        dof_names: Sequence[str] | None = None,
        ends_at_rest: bool = True,
    ) -> DemonstrationSet:
        """Build a set from per-demonstration arrays.

        Args:
            times_list: D arrays of shape (T_d,).
            positions_list: D arrays of shape (T_d, F).
            dof_names: Optional F names.
            ends_at_rest: As for the constructor: False for recordings that end in motion
                by design (no :class:`DemonstrationWarning`, the ends are kept).

        Returns:
            The set.

        Raises:
            ValueError: On mismatched lengths or invalid samples (the message names the
                demonstration and DoF).
        """
        times_list, positions_list = list(times_list), list(positions_list)
        if len(times_list) != len(positions_list):
            raise ValueError(
                f"times_list has {len(times_list)} entries but positions_list has "
                f"{len(positions_list)}; expected one of each per demonstration"
            )
        names = None if dof_names is None else list(dof_names)
        demos = []
        for d, (t, q) in enumerate(zip(times_list, positions_list, strict=True)):
            _validated(t, q, None, None, where=f"demonstration {d}: ", dof_names=names)
            demos.append(Demonstration(t, q))
        return cls(demos, dof_names=dof_names, ends_at_rest=ends_at_rest)

    @property
    def n_demos(self) -> int:
        """Number of demonstrations D."""
        return len(self._demos)

    @property
    def n_dofs(self) -> int:
        """Number of DoF F."""
        return self._demos[0].n_dofs

    @property
    def dof_names(self) -> tuple[str, ...]:
        """DoF names (default ``"q0", "q1", ...``)."""
        return self._dof_names

    @property
    def ends_at_rest(self) -> bool:
        """Whether the recordings are expected to end at rest (see the class docstring)."""
        return self._ends_at_rest

    @property
    def demonstrations(self) -> tuple[Demonstration, ...]:
        """The demonstrations."""
        return self._demos

    def __len__(self) -> int:
        return len(self._demos)

    def __iter__(self) -> Iterator[Demonstration]:
        return iter(self._demos)

    def __getitem__(self, index):
        """Demonstration ``index``, or a DemonstrationSet for a slice."""
        if isinstance(index, slice):
            return DemonstrationSet(
                self._demos[index], dof_names=self._dof_names, ends_at_rest=self._ends_at_rest
            )
        return self._demos[index]

    def __repr__(self) -> str:
        return f"DemonstrationSet(n_demos={self.n_demos}, dof_names={list(self._dof_names)})"

    def preprocess(
        self,
        *,
        n_samples: int = 100,
        segment: bool = True,
        velocity_threshold: float | None = None,
        smoothing: Smoothing = "auto",
        window_length: int | None = None,
        polyorder: int = DEFAULT_POLYORDER,
        spline_lambda: float | None = None,
    ) -> ProcessedDemonstrations:
        """Segment, smooth, differentiate, normalise, shift and resample (Sec. 3 and 6).

        Per demonstration:

        1. Smoothing and numerical differentiation by least squares, and
        2. segmentation (if ``segment``), found together
           (:func:`drake_dmp.demonstrations.preprocessing.smooth_and_segment`): by default a
           cubic Savitzky-Golay filter whose window generalized cross-validation chooses on
           the motion segment (at least 2 % of the motion's samples; wider for noisy
           recordings), so rest before and after the motion changes neither the window nor
           the segment. Given velocities/accelerations are used. The motion runs from the
           first sample where any DoF moves until all stopped: a DoF moves when its speed
           exceeds ``velocity_threshold`` (default 0.02) times the peak speed of the fastest
           DoF of that demonstration; the cut is moved outward to the nearest speed minimum
           (see :func:`drake_dmp.demonstrations.preprocessing.find_motion_segment`).
        3. Time rescaled to t̄ = (t - t_start) / T_d ∈ [0, 1].
        4. Shift by the goal (smoothed position at the end of the segment) so each ends at 0.
        5. Resampling to ``n_samples`` points by cubic Hermite interpolation.

        A DoF that does not move in a demonstration (start == goal) is allowed; its
        forcing term just learns (near) zero weights. A demonstration in which *no* DoF moves
        is an error. A demonstration whose record ends while it still moves gets one
        :class:`DemonstrationWarning` per call naming all such demonstrations (logged
        instead when the set was built with ``ends_at_rest=False``, as LASA is).

        Args:
            n_samples: Number M of resampled points (>= 2).
            segment: Whether to cut the rest before and after the motion.
            velocity_threshold: Relative threshold in (0, 1); None: 0.02.
            smoothing: ``"auto"`` (default: Savitzky-Golay, window by GCV), ``"savgol"``
                (window 2 % of the motion's samples), ``"spline"`` or ``"none"``.
            window_length: Savitzky-Golay window in samples (odd); None: chosen on the motion.
            polyorder: Savitzky-Golay order (default 3).
            spline_lambda: Smoothing-spline regularisation; None: cross-validation.

        Returns:
            The processed demonstrations.

        Raises:
            ValueError: On invalid options, a demonstration without motion, or a segment too
                short to resample.
        """
        if isinstance(n_samples, bool) or not isinstance(n_samples, int | np.integer):
            raise ValueError(f"n_samples must be an integer >= 2; got {n_samples!r}")
        if n_samples < 2:
            raise ValueError(f"n_samples must be an integer >= 2; got {n_samples}")
        threshold = DEFAULT_VELOCITY_THRESHOLD if velocity_threshold is None else velocity_threshold
        if isinstance(threshold, bool) or not isinstance(threshold, int | float | np.number):
            raise TypeError(
                f"velocity_threshold must be a fraction of the peak speed in (0, 1); got "
                f"{type(threshold).__name__} {threshold!r}"
            )
        checks.instance("segment", segment, bool | np.bool_)
        if window_length is not None:
            window_length = checks.integer("window_length", window_length, minimum=1)
        polyorder = checks.integer("polyorder", polyorder, minimum=0)
        if spline_lambda is not None:
            spline_lambda = checks.real_number("spline_lambda", spline_lambda, minimum=0.0)
        if not 0.0 < threshold < 1.0:
            raise ValueError(
                f"velocity_threshold must be a fraction of the peak speed in (0, 1); got "
                f"{velocity_threshold}"
            )
        F, D, M = self.n_dofs, self.n_demos, n_samples
        positions = np.empty((F, D, M))
        velocities = np.empty((F, D, M))
        accelerations = np.empty((F, D, M))
        durations = np.empty(D)
        goals = np.empty((D, F))
        start_times = np.empty(D)
        raw_times, raw_positions, moving_at_end = [], [], []
        options = {
            "smoothing": smoothing,
            "window_length": window_length,
            "polyorder": polyorder,
            "spline_lambda": spline_lambda,
            "threshold": threshold,
            "ends_at_rest": self._ends_at_rest,
        }
        records = [(d.times, d.positions, d.velocities, d.accelerations) for d in self._demos]
        try:  # all demonstrations side by side (one window choice for all per round)
            all_smoothed = preprocessing.smooth_and_segment_many(records, **options)
        except ValueError:  # find the demonstration that fails, to name it
            for d, record in enumerate(records):
                try:
                    preprocessing.smooth_and_segment_many([record], **options)
                except ValueError as err:
                    raise ValueError(f"demonstration {d}: {err}") from err
            raise
        for d, (demo, smoothed) in enumerate(zip(self._demos, all_smoothed, strict=True)):
            q, v, a = smoothed.positions, smoothed.velocities, smoothed.accelerations
            seg = smoothed.segment
            scale = float(np.max(np.abs(q)))  # round-off relative to the data (any units)
            if seg is None or seg.peak_speed * demo.duration <= 1e-12 * scale:
                raise ValueError(
                    f"demonstration {d} does not move: its velocity is zero (to round-off) in "
                    f"every DoF ({', '.join(map(repr, self._dof_names))}); "
                    "expected a point-to-point motion"
                )
            i0, i1 = (seg.start, seg.stop) if segment else (0, demo.n_samples - 1)
            if i1 - i0 + 1 < MIN_SAMPLES:
                raise ValueError(
                    f"demonstration {d}: the segmented motion spans {i1 - i0 + 1} samples "
                    f"(samples {i0} to {i1}); expected at least {MIN_SAMPLES}"
                )
            sl = slice(i0, i1 + 1)
            t = demo.times[sl]
            goal = q[i1].copy()
            scale = float(np.max(np.abs(q[sl])))
            if np.all(np.abs(q[i0] - goal) <= 1e-9 * scale):
                raise ValueError(
                    f"demonstration {d}: start equals goal in every DoF "
                    f"({', '.join(map(repr, self._dof_names))}) within 1e-9 of the position "
                    "scale; expected at least one DoF to move from its start to its goal"
                )
            # Still moving at the last sample of the record; a stop followed by rest (an
            # abrupt one in held padding, say) has come to rest.
            stop_ratio = float(np.max(np.abs(v[-1]))) / seg.peak_speed
            if stop_ratio > threshold and (not segment or seg.stop == demo.n_samples - 1):
                moving_at_end.append((d, stop_ratio))
            t0 = time.perf_counter()
            qm, vm, am = resample_segment(t, q[sl] - goal, v[sl], a[sl], M)
            stages.add("resample", time.perf_counter() - t0)
            qm[-1] = 0.0
            positions[:, d], velocities[:, d], accelerations[:, d] = qm.T, vm.T, am.T
            durations[d] = t[-1] - t[0]
            goals[d] = goal
            start_times[d] = t[0]
            raw_times.append(t - t[0])
            raw_positions.append(demo.positions[sl])
        if moving_at_end:
            listed = ", ".join(f"demonstration {d} ({100 * r:.1f} %)" for d, r in moving_at_end)
            message = (
                f"{len(moving_at_end)} demonstration(s) do not come to rest at the end; speed at "
                f"the last sample as a fraction of the peak speed: {listed}; expected at most "
                f"{100 * threshold:g} % (velocity_threshold)"
            )
            if self._ends_at_rest:
                warnings.warn(
                    f"{message}. If your recordings end in motion by design, build the set "
                    "with ends_at_rest=False",
                    DemonstrationWarning,
                    stacklevel=2,
                )
            else:
                logger.info("%s (expected: the set ends in motion by design)", message)
        return ProcessedDemonstrations(
            phase=np.linspace(0.0, 1.0, M),
            positions=positions,
            velocities=velocities,
            accelerations=accelerations,
            durations=durations,
            goals=goals,
            dof_names=self._dof_names,
            raw_times=tuple(raw_times),
            raw_positions=tuple(raw_positions),
            start_times=start_times,
        )


@dataclass(frozen=True)
class ProcessedDemonstrations:
    """Demonstrations in normalised time, shifted to end at the origin.

    Attributes:
        phase: t̄ = linspace(0, 1, M), shape (M,).
        positions: ``q - goal`` in original units, shape (F, D, M); ``positions[..., -1] == 0``.
        velocities: dq/dt̄ = q̇ T_d, shape (F, D, M).
        accelerations: d²q/dt̄² = q̈ T_d², shape (F, D, M).
        durations: Segmented durations T_d in seconds, shape (D,).
        goals: Goal (end) positions in original units, shape (D, F).
        dof_names: F names.
        raw_times: D arrays (T_d,) of the segmented raw sample times, starting at 0 s.
        raw_positions: D arrays (T_d, F) of the segmented raw (unsmoothed, unshifted) positions.
        start_times: Segment start in each recording's own clock (s), shape (D,).
    """

    phase: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    durations: np.ndarray
    goals: np.ndarray
    dof_names: tuple[str, ...]
    raw_times: tuple[np.ndarray, ...]
    raw_positions: tuple[np.ndarray, ...]
    start_times: np.ndarray | None = field(default=None)

    def __post_init__(self) -> None:
        q = np.asarray(self.positions)
        if q.ndim != 3:
            raise ValueError(f"positions must have shape (F, D, M); got {q.shape}")
        F, D, M = q.shape
        expected = {
            "phase": (M,),
            "velocities": (F, D, M),
            "accelerations": (F, D, M),
            "durations": (D,),
            "goals": (D, F),
        }
        for name, shape in expected.items():
            value = np.asarray(getattr(self, name))
            if value.shape != shape:
                raise ValueError(f"{name} must have shape {shape}; got {value.shape}")
            object.__setattr__(self, name, _frozen(value))
        object.__setattr__(self, "positions", _frozen(q))
        start = np.zeros(D) if self.start_times is None else np.asarray(self.start_times)
        if start.shape != (D,):
            raise ValueError(f"start_times must have shape ({D},); got {start.shape}")
        object.__setattr__(self, "start_times", _frozen(start))
        object.__setattr__(self, "dof_names", _check_dof_names(self.dof_names, F))
        for name in ("raw_times", "raw_positions"):
            values = tuple(_frozen(x) for x in getattr(self, name))
            if len(values) != D:
                raise ValueError(
                    f"{name} must hold {D} arrays (one per demonstration); got {len(values)}"
                )
            object.__setattr__(self, name, values)

    @property
    def n_dofs(self) -> int:
        """Number of DoF F."""
        return self.positions.shape[0]

    @property
    def n_demos(self) -> int:
        """Number of demonstrations D."""
        return self.positions.shape[1]

    @property
    def n_samples(self) -> int:
        """Number of resampled points M."""
        return self.positions.shape[2]

    @property
    def initial_states(self) -> np.ndarray:
        """Initial states [q(0) - goal, q'(0)] in normalised time, shape (F, D, 2)."""
        return np.stack([self.positions[..., 0], self.velocities[..., 0]], axis=-1)
