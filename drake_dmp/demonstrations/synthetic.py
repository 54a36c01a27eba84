"""Synthetic demonstrations: minimum-jerk point-to-point motions, optionally through via points.

Without via points the motion is the closed-form quintic (Flash & Hogan 1985)
``q(t) = q0 + (g - q0) (10 τ³ - 15 τ⁴ + 6 τ⁵)``, τ = t / duration, which starts and ends at
rest (zero velocity and acceleration).

With K via points at times ``0 < t_1 < ... < t_K < duration`` the motion is Flash and
Hogan's via-point solution of min ∫ ‖d³q/dt³‖² dt: K + 1 quintic pieces (the Euler-Lagrange
equation is q⁽⁶⁾ = 0) passing through each via point with continuous derivatives up to the
fourth (only the fifth jumps), at rest at both ends; the 6 (K + 1) coefficients per DoF come
from one linear solve. The via *times* are inputs (default equally spaced), not optimised.

Times in the returned demonstrations start at 0; the motion itself starts after
``rest_before`` seconds of samples at rest and is followed by ``rest_after`` seconds at rest,
so that segmentation has something to remove.
"""

from __future__ import annotations

from collections.abc import Sequence
from math import factorial

import numpy as np

from drake_dmp.demonstrations.poses import PoseDemonstration, PoseDemonstrationSet
from drake_dmp.demonstrations.recordings import Demonstration, DemonstrationSet
from drake_dmp.model import checks
from drake_dmp.model.orientation import check_quaternion, check_quaternions, slerp


def _as_point(name: str, value, n_dofs: int | None = None) -> np.ndarray:
    p = np.atleast_1d(np.asarray(value, dtype=float))
    if p.ndim != 1 or (n_dofs is not None and p.shape != (n_dofs,)):
        want = "(F,)" if n_dofs is None else f"({n_dofs},)"
        raise ValueError(f"{name} must have shape {want}; got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{name} must be finite; got {p}")
    return p


def _via(via_points, via_times, duration: float, n_dofs: int):
    if via_points is None:
        if via_times is not None:
            raise ValueError("via_times given without via_points; expected both or neither")
        return np.empty((0, n_dofs)), np.empty(0)
    pts = np.asarray(via_points, dtype=float)
    if pts.ndim == 1 and n_dofs == 1:
        pts = pts[:, None]
    if pts.ndim != 2 or pts.shape[1] != n_dofs or not np.all(np.isfinite(pts)):
        raise ValueError(f"via_points must be finite with shape (K, {n_dofs}); got {pts.shape}")
    k = len(pts)
    if via_times is None:
        times = duration * np.arange(1, k + 1) / (k + 1)
    else:
        times = np.asarray(via_times, dtype=float)
        if times.shape != (k,):
            raise ValueError(f"via_times must have shape ({k},) like via_points; got {times.shape}")
        if not (np.all(np.diff(times) > 0) and times[0] > 0 and times[-1] < duration):
            raise ValueError(
                f"via_times must be strictly increasing inside (0, duration={duration}); "
                f"got {times}"
            )
    return pts, times


def _derivative_row(u: float, r: int) -> np.ndarray:
    """Row giving the r-th derivative of Σ c_k u^k (k = 0..5) at u."""
    row = np.zeros(6)
    for k in range(r, 6):
        row[k] = factorial(k) / factorial(k - r) * u ** (k - r)
    return row


def _via_coefficients(start, goal, pts, knots, duration):
    """Quintic coefficients (K+1, 6, F) in local time u = (t - knot) / duration."""
    n_pieces = len(knots) - 1
    h = np.diff(knots) / duration
    n = 6 * n_pieces
    A = np.zeros((n, n))
    b = np.zeros((n, len(start)))
    row = 0

    def put(piece: int, u: float, r: int, sign: float = 1.0) -> None:
        A[row, 6 * piece : 6 * piece + 6] += sign * _derivative_row(u, r)

    for r in range(3):  # start: position, velocity, acceleration
        put(0, 0.0, r)
        b[row] = start if r == 0 else 0.0
        row += 1
    for r in range(3):  # goal at rest
        put(n_pieces - 1, h[-1], r)
        b[row] = goal if r == 0 else 0.0
        row += 1
    for i in range(1, n_pieces):
        put(i - 1, h[i - 1], 0)
        b[row] = pts[i - 1]
        row += 1
        put(i, 0.0, 0)
        b[row] = pts[i - 1]
        row += 1
        for r in range(1, 5):
            put(i - 1, h[i - 1], r)
            put(i, 0.0, r, -1.0)
            row += 1
    return np.linalg.solve(A, b).reshape(n_pieces, 6, -1)


def minimum_jerk_state(
    times: np.ndarray,
    start,
    goal,
    *,
    duration: float,
    via_points=None,
    via_times=None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Analytic minimum-jerk positions, velocities and accelerations.

    Args:
        times: Query times in seconds, shape (T,); the motion runs on [0, duration] and is at
            rest at ``start`` before and at ``goal`` after.
        start: Start position, shape (F,) (a scalar is one DoF).
        goal: Goal position, shape (F,).
        duration: Motion duration in seconds (> 0).
        via_points: Optional via points, shape (K, F).
        via_times: Optional via times, shape (K,), in (0, duration); default equally spaced.

    Returns:
        ``(q, q̇, q̈)``, each (T, F), per second and per second².
    """
    if not np.isfinite(duration) or duration <= 0:
        raise ValueError(f"duration must be a positive number of seconds; got {duration}")
    q0 = _as_point("start", start)
    g = _as_point("goal", goal, len(q0))
    pts, vt = _via(via_points, via_times, duration, len(q0))
    t = np.clip(np.asarray(times, dtype=float), 0.0, duration)
    inside = (np.asarray(times) > 0.0) & (np.asarray(times) < duration)
    if len(pts) == 0:
        tau = t / duration
        shape = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        dshape = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / duration
        ddshape = (60 * tau - 180 * tau**2 + 120 * tau**3) / duration**2
        delta = g - q0
        q = q0 + shape[:, None] * delta
        v = dshape[:, None] * delta
        a = ddshape[:, None] * delta
    else:
        knots = np.concatenate([[0.0], vt, [duration]])
        coef = _via_coefficients(q0, g, pts, knots, duration)
        piece = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(knots) - 2)
        u = (t - knots[piece]) / duration
        q, v, a = (
            np.einsum("tk,tkf->tf", np.stack([_derivative_row(x, r) for x in u]), coef[piece])
            / duration**r
            for r in range(3)
        )
    v = v * inside[:, None]
    a = a * inside[:, None]
    return q, v, a


def minimum_jerk(
    start,
    goal,
    *,
    duration: float,
    n_samples: int = 101,
    via_points=None,
    via_times=None,
    rest_before: float = 0.0,
    rest_after: float = 0.0,
    noise_std: float = 0.0,
    seed: int | np.random.Generator | None = None,
    include_derivatives: bool = False,
) -> Demonstration:
    """One minimum-jerk demonstration, optionally padded with rest and noisy.

    Args:
        start: Start position, shape (F,).
        goal: Goal position, shape (F,).
        duration: Motion duration in seconds (> 0).
        n_samples: Samples over the motion itself (endpoints included); the sample period
            ``duration / (n_samples - 1)`` is kept in the rest padding.
        via_points: Optional via points, shape (K, F).
        via_times: Optional via times (K,) in (0, duration), relative to the motion start.
        rest_before: Seconds at rest before the motion (rounded to whole samples).
        rest_after: Seconds at rest after the motion.
        noise_std: Standard deviation of Gaussian noise added to the positions only.
        seed: Seed or generator for the noise.
        include_derivatives: Attach the analytic (noise-free) velocities and accelerations.

    Returns:
        The demonstration, times starting at 0.
    """
    if isinstance(n_samples, bool) or not isinstance(n_samples, int | np.integer) or n_samples < 4:
        raise ValueError(f"n_samples must be an integer >= 4; got {n_samples!r}")
    for name, value in (("rest_before", rest_before), ("rest_after", rest_after)):
        if not np.isfinite(value) or value < 0:
            raise ValueError(f"{name} must be >= 0 seconds; got {value}")
    if not np.isfinite(noise_std) or noise_std < 0:
        raise ValueError(f"noise_std must be >= 0; got {noise_std}")
    if not np.isfinite(duration) or duration <= 0:
        raise ValueError(f"duration must be a positive number of seconds; got {duration}")
    dt = duration / (n_samples - 1)
    n_before, n_after = round(rest_before / dt), round(rest_after / dt)
    k = np.arange(-n_before, n_samples + n_after)
    motion_times = k * dt
    q, v, a = minimum_jerk_state(
        motion_times, start, goal, duration=duration, via_points=via_points, via_times=via_times
    )
    if noise_std > 0:
        q = q + np.random.default_rng(seed).normal(0.0, noise_std, size=q.shape)
    times = (k + n_before) * dt
    if include_derivatives:
        return Demonstration(times, q, v, a)
    return Demonstration(times, q)


def minimum_jerk_set(
    starts,
    goal,
    *,
    duration: float | Sequence[float],
    n_samples: int = 101,
    via_points=None,
    via_times=None,
    rest_before: float = 0.0,
    rest_after: float = 0.0,
    noise_std: float = 0.0,
    seed: int | None = None,
    include_derivatives: bool = False,
    dof_names: Sequence[str] | None = None,
) -> DemonstrationSet:
    """D minimum-jerk demonstrations from different starts to one goal.

    Args:
        starts: Start positions, shape (D, F).
        goal: Goal shared by all, shape (F,), or one per demonstration, shape (D, F).
        duration: One duration for all or D durations (seconds).
        n_samples: Samples over each motion.
        via_points: Optional via points (K, F) shared by all demonstrations.
        via_times: Optional via times (K,); with several durations give None (equally spaced).
        rest_before: Seconds at rest before each motion.
        rest_after: Seconds at rest after each motion.
        noise_std: Position noise standard deviation.
        seed: Seed of one generator used for all demonstrations in order.
        include_derivatives: Attach analytic velocities and accelerations.
        dof_names: Optional F names.

    Returns:
        The set.
    """
    q0 = np.asarray(starts, dtype=float)
    if q0.ndim != 2:
        raise ValueError(f"starts must have shape (D, F); got {q0.shape}")
    n_demos, n_dofs = q0.shape
    g = np.asarray(goal, dtype=float)
    goals = np.broadcast_to(g, (n_demos, n_dofs)) if g.shape == (n_dofs,) else g
    if goals.shape != (n_demos, n_dofs):
        raise ValueError(
            f"goal must have shape ({n_dofs},) or ({n_demos}, {n_dofs}); got {g.shape}"
        )
    durations = np.broadcast_to(np.asarray(duration, dtype=float), (n_demos,))
    rng = np.random.default_rng(seed)
    demos = [
        minimum_jerk(
            q0[d],
            goals[d],
            duration=float(durations[d]),
            n_samples=n_samples,
            via_points=via_points,
            via_times=via_times,
            rest_before=rest_before,
            rest_after=rest_after,
            noise_std=noise_std,
            seed=rng,
            include_derivatives=include_derivatives,
        )
        for d in range(n_demos)
    ]
    return DemonstrationSet(demos, dof_names=dof_names)


def with_white_noise(
    demos: DemonstrationSet, level: float, *, seed: int | None = 0
) -> DemonstrationSet:
    """The set with white Gaussian noise added to the positions (robustness studies).

    Args:
        demos: The recordings.
        level: Noise standard deviation as a fraction of each DoF's range in each
            demonstration (``0.01`` is 1 % of the range).
        seed: Seed of the generator (one for the whole set, demonstrations in order).

    Returns:
        A new set with the same times, DoF names and ``ends_at_rest``; measured
        velocities/accelerations are dropped (they would not be noisy).
    """
    if not (np.isfinite(level) and level >= 0):
        raise ValueError(f"level must be a fraction of the range >= 0; got {level}")
    rng = np.random.default_rng(seed)
    noisy = []
    for demo in demos:
        sigma = level * np.ptp(demo.positions, axis=0)
        noisy.append(
            Demonstration(
                demo.times, demo.positions + sigma * rng.standard_normal(demo.positions.shape)
            )
        )
    return DemonstrationSet(noisy, dof_names=demos.dof_names, ends_at_rest=demos.ends_at_rest)


def rest_samples(demo: Demonstration, before: float, after: float) -> tuple[int, int]:
    """Samples :func:`with_rest` adds before and after ``demo`` (its mean sample period)."""
    dt = demo.duration / (demo.n_samples - 1)
    return round(before / dt), round(after / dt)


def with_rest(demos: DemonstrationSet, before: float, after: float) -> DemonstrationSet:
    """The set with ``before``/``after`` seconds of rest (held end positions) added.

    Each demonstration keeps its (mean) sample period; times start at 0. The padded set
    comes to rest, so its ``ends_at_rest`` is True.
    """
    for name, value in (("before", before), ("after", after)):
        if not (np.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be >= 0 seconds; got {value}")
    padded = []
    for demo in demos:
        dt = demo.duration / (demo.n_samples - 1)
        n_before, n_after = rest_samples(demo, before, after)
        q = demo.positions
        q = np.vstack([np.repeat(q[:1], n_before, axis=0), q, np.repeat(q[-1:], n_after, axis=0)])
        t = np.concatenate(
            [
                demo.times[0] - dt * np.arange(n_before, 0, -1),
                demo.times,
                demo.times[-1] + dt * np.arange(1, n_after + 1),
            ]
        )
        padded.append(Demonstration(t - t[0], q))
    return DemonstrationSet(padded, dof_names=demos.dof_names, ends_at_rest=True)


def minimum_jerk_slerp(times: np.ndarray, start, goal, *, duration: float) -> np.ndarray:
    """Orientations along the shortest arc from ``start`` to ``goal`` with minimum-jerk timing.

    ``q(t) = slerp(q0, g, 10 τ³ - 15 τ⁴ + 6 τ⁵)``, τ = t / duration clipped to [0, 1]: the
    rotation angle follows the quintic, at rest at both ends.

    Args:
        times: Query times (T,) in seconds.
        start: Start orientation (4,) ``[w, x, y, z]``.
        goal: Goal orientation (4,).
        duration: Motion duration in seconds (> 0).

    Returns:
        Unit quaternions (T, 4).
    """
    if not np.isfinite(duration) or duration <= 0:
        raise ValueError(f"duration must be a positive number of seconds; got {duration}")
    q0 = check_quaternion(start, name="start")
    g = check_quaternion(goal, name="goal")
    tau = np.clip(checks.real_array("times", times, ndim=1) / duration, 0.0, 1.0)
    return slerp(q0, g, 10 * tau**3 - 15 * tau**4 + 6 * tau**5)


def minimum_jerk_pose_set(
    start_positions,
    goal_position,
    start_orientations,
    goal_orientation,
    *,
    duration: float | Sequence[float],
    n_samples: int = 101,
    rest_before: float = 0.0,
    rest_after: float = 0.0,
) -> PoseDemonstrationSet:
    """D pose demonstrations: minimum-jerk positions and minimum-jerk slerp orientations.

    Args:
        start_positions: (D, 3).
        goal_position: (3,) shared or (D, 3).
        start_orientations: (D, 4) ``[w, x, y, z]``.
        goal_orientation: (4,) shared or (D, 4).
        duration: One duration or D durations (seconds).
        n_samples: Samples over each motion.
        rest_before: Seconds at rest before each motion.
        rest_after: Seconds at rest after each motion.

    Returns:
        The pose demonstrations.
    """
    positions = minimum_jerk_set(
        start_positions,
        goal_position,
        duration=duration,
        n_samples=n_samples,
        rest_before=rest_before,
        rest_after=rest_after,
    )
    D = positions.n_demos
    q0 = check_quaternions(start_orientations, name="start_orientations")
    if q0.shape != (D, 4):
        raise ValueError(f"start_orientations must have shape ({D}, 4); got {q0.shape}")
    g = check_quaternions(goal_orientation, name="goal_orientation")
    goals = np.broadcast_to(g, (D, 4)) if g.shape == (4,) else g
    if goals.shape != (D, 4):
        raise ValueError(f"goal_orientation must have shape (4,) or ({D}, 4); got {g.shape}")
    durations = np.broadcast_to(np.asarray(duration, dtype=float), (D,))
    demos = []
    for d, demo in enumerate(positions):
        dt = float(durations[d]) / (n_samples - 1)
        t_motion = demo.times - round(rest_before / dt) * dt
        quats = minimum_jerk_slerp(t_motion, q0[d], goals[d], duration=float(durations[d]))
        demos.append(PoseDemonstration(demo.times, demo.positions, quats))
    return PoseDemonstrationSet(demos)
