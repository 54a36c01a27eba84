"""What a plan promises, checked: row violations (breaches), weights, goal progress.

A step reports SOLVED only if its plan meets every imposed row within :data:`SOLVED_TOL`
(task units): the coupling rows ``Hᵀq + E ≤ 0`` (normalised to unit normals, so the
amount is a distance), the position and velocity limits, ``1ᵀλ = 1`` and ``λ ≥ 0``.
:func:`plan_breaches` measures it on the predicted states (:func:`rollout` recomputes
them from the plan for formulations whose states are solver variables). Weights that are
negative within the tolerance are clipped and renormalised (:func:`clip_weights`).

The first stage of the softened fallback, the least violation with which the rows can be
met, is :func:`~drake_dmp.online.mpc.violation.minimal_violation`.

Shapes as in :mod:`drake_dmp.online.mpc.controller` (shifted positions).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drake_dmp.compiled import compiled, writable
from drake_dmp.model.dynamics import zoh_step
from drake_dmp.online.mpc.plan_loops import plan_worst_loops
from drake_dmp.online.mpc.types import MpcSpec

#: Largest violation of an imposed row, limit or simplex condition of a SOLVED plan.
SOLVED_TOL = 1e-6


@dataclass(frozen=True)
class Breach:
    """One imposed condition that a plan breaks.

    Attributes:
        kind: ``"row"`` (coupling slot ``index``: a fixed constraint, an obstacle face or
            an extra row), ``"position_limit"`` / ``"velocity_limit"`` (DoF ``index``) or
            ``"weights"`` (DoF ``index``: ``1ᵀλ = 1`` or ``λ ≥ 0``).
        index: Slot or DoF.
        step: Absolute step index of the predicted state (k+1 .. k+P; k for weights).
        amount: By how much (distance for rows, units or units/s for limits).
    """

    kind: str
    index: int
    step: int
    amount: float


def rollout(spec: MpcSpec, xs: np.ndarray, u: np.ndarray, G: np.ndarray) -> np.ndarray:
    """Shifted states x[k+1..k+P] (F, P, 2) of plan G (F, P+1, D+1) from xs (F, 2)."""
    D = spec.D
    X = np.empty((spec.F, spec.P, 2))
    x = xs
    for p in range(spec.P):
        x = zoh_step(x, np.sum(u[p] * G[:, p, :D], axis=1) + G[:, p, D], spec.A_d, spec.B_d)
        X[:, p] = x
    return X


def plan_breaches(spec, k, Hc, Ec, act, G, X, *, tol=SOLVED_TOL):
    """``(largest violation, breaches above tol)`` of plan G with predicted states X."""
    q = X[..., 0]  # (F, P)
    parts = []
    if act.any():
        norm = np.linalg.norm(Hc, axis=-1)
        g = (np.einsum("pcf,fp->pc", Hc, q) + Ec) / np.where(norm > 0, norm, 1.0)
        parts.append(("row", np.where(act, g, -np.inf)))  # (P, C)
    for kind, lim, vals in (
        ("position_limit", spec.position_limits, q + spec.goal[:, None]),
        ("velocity_limit", spec.velocity_limits, X[..., 1]),
    ):
        if lim is not None:
            parts.append((kind, np.maximum(lim[:, :1] - vals, vals - lim[:, 1:]).T))  # (P, F)
    lam = G[..., : spec.D]
    wv = np.maximum(np.abs(lam.sum(-1) - 1.0), -lam.min(-1))  # (F, P+1)
    parts.append(("weights", wv.T))  # (P+1, F)
    worst = max(0.0, *(float(a.max()) for _k, a in parts))
    if worst <= tol:
        return worst, ()
    out = []
    for kind, a in parts:
        first = k if kind == "weights" else k + 1
        for p, i in zip(*np.nonzero(a > tol), strict=True):
            out.append(Breach(kind, int(i), first + int(p), float(a[p, i])))
    return worst, tuple(out)


def plan_worst(spec: MpcSpec, Hc, Ec, act, G, X) -> float:
    """The largest violation of :func:`plan_breaches` (inf if the plan or X has a NaN).

    Compiled (:mod:`~drake_dmp.online.mpc.plan_loops`) when numba is available, else
    :func:`plan_worst_numpy`; the two agree to rounding.
    """
    loops = compiled(plan_worst_loops)
    if loops is None:
        return plan_worst_numpy(spec, Hc, Ec, act, G, X)
    empty = _NO_LIMITS
    return loops(
        writable(Hc), writable(Ec), np.ascontiguousarray(act), writable(G), writable(X),
        spec.goal, empty if spec.position_limits is None else spec.position_limits,
        empty if spec.velocity_limits is None else spec.velocity_limits, spec.D,
    )  # fmt: skip


_NO_LIMITS = np.zeros((0, 2))


def plan_worst_numpy(spec: MpcSpec, Hc, Ec, act, G, X) -> float:
    """:func:`plan_worst` in numpy: :func:`plan_breaches`' largest violation, NaN as inf."""
    if np.isnan(X).any() or np.isnan(G).any():  # a NaN never counts as met
        return np.inf
    return plan_breaches(spec, 0, Hc, Ec, act, G, X, tol=np.inf)[0]


def clip_weights(G: np.ndarray, D: int) -> np.ndarray:
    """λ ≥ 0: weights below -1e-12 (within tolerance of a solved QP) clipped, renormalised.

    Rounding-level negatives (≥ -1e-12, e.g. -2e-29 from the eliminated λ_D) are left as
    they are, and such a plan is returned unchanged (the same array); otherwise a copy.
    Measured before the clip: -5e-9 at |λ̃| ~ 1e3 on the stress set.
    """
    lam = G[..., :D]
    if lam.min() >= -1e-12:
        return G
    G = G.copy()
    lam = np.maximum(G[..., :D], 0.0)
    G[..., :D] = lam / lam.sum(-1, keepdims=True)
    return G


def goal_progress(progress, k: int, xs: np.ndarray, eps: float, way=None):
    """Progress toward the goal so far: ``(distance, last step of progress, bests, plain)``.

    ``plain`` is ``(best |q - goal|, its step)`` (shifted xs). The measured distance is
    ``|q - goal|``, or ``way = (length, key)`` when given (the way around the obstacles
    being detoured, :func:`~drake_dmp.online.mpc.faces.detour_distance`); ``bests`` keeps
    the best distance per key (``()``: no detour), and a step makes progress when its
    key's best falls by more than ``eps`` or its key is new (a detour starts: at most
    one new start per obstacle and side, so a detour that flickers on and off cannot
    keep a resting state from being BLOCKED).
    """
    q = xs[:, 0].copy()
    plain = math.sqrt(q.dot(q))  # np.linalg.norm's arithmetic, without its overhead
    d, key = (plain, ()) if way is None else way
    if progress is None:
        return (d, k, ((key, d),), (plain, k))
    _, last, bests, best_plain = progress
    if plain < best_plain[0] - eps:
        best_plain = (plain, k)
    known = dict(bests)
    if key not in known or d < known[key] - eps:
        known[key] = d
        return (d, k, tuple(known.items()), best_plain)
    return (d, last, bests, best_plain)


def recent_ways(history: tuple, way: float, key: tuple, plain: float, keep: int) -> tuple:
    """The last ``keep`` ``(way, key, plain)`` of the steps so far, this step's last.

    ``way`` and ``key`` as :func:`goal_progress` measures them, ``plain`` ``|q - goal|``;
    :func:`creeping` reads them.
    """
    return (*history[max(0, len(history) - keep + 1) :], (way, key, plain))


def creeping(history: tuple, n_steps: int, pace_steps: float) -> bool:
    """Whether the last ``n_steps`` closed in on the goal too slowly to matter.

    Too slowly: neither the way (along the same detour, :func:`recent_ways`) nor the
    plain distance fell by the fraction ``n_steps / pace_steps`` of what is left, so at
    that pace the goal is more than ``pace_steps`` steps away (:class:`DmpMpc`:
    ``pace_time``, default 3 τ), nor over the last third of them by a third of that (a
    state that gathers speed out of a slow start is not creeping: measured, 4 of 600
    runs reached the goal reporting BLOCKED at 1.7 /s without this). False while fewer
    steps are known or the detour changed.
    """
    if len(history) <= n_steps:
        return False
    d1, key1, p1 = history[-1]
    for n in (n_steps, max(1, n_steps // 3)):
        d0, key0, p0 = history[-1 - n]
        frac = n / pace_steps
        if key0 != key1 or d0 - d1 >= frac * d1 or p0 - p1 >= frac * p1:
            return False
    return True


def is_blocked(
    progress, k, xs, Hc, Ec, act, X, n_steps: int, eps: float, limits=None, creep=False
) -> bool:
    """No progress (by ``eps``) for ``n_steps`` while a row or a position limit binds (1e-4).

    Never at the goal (within ``10 eps``). ``limits`` are the position limits shifted by
    the goal, (F, 2), or None: a state held at a limit that keeps it from the goal (a goal
    outside the limits, or a limit in the way) is blocked as much as one held by a face.

    Progress is along the detour (:func:`goal_progress`) or a new best plain distance to
    the goal: a state that gets closer to the goal is not blocked whatever way it takes
    (a detour whose measured length stalls while the state closes in on the goal reported
    BLOCKED on the way in runs that reached the goal).

    ``creep`` (:func:`creeping` over ``n_steps``): progress too slow to matter counts as
    none (a state resting 6.5 mm off a silhouette line, 0.15 from the goal, closed in by
    1.5 mm per 0.3 s along the detour and reported SOLVED to the end).
    """
    stalled = k - max(progress[1], progress[3][1]) >= n_steps
    if not (stalled or creep):
        return False
    if np.linalg.norm(xs[:, 0]) <= 10 * eps:
        return False
    q = X[..., 0]  # (F, P) shifted predicted positions
    if limits is not None and np.any((q <= limits[:, :1] + 1e-4) | (q >= limits[:, 1:] - 1e-4)):
        return True
    if not act.any():
        return False
    norm = np.linalg.norm(Hc, axis=-1)
    g = (np.einsum("pcf,fp->pc", Hc, q) + Ec) / np.where(norm > 0, norm, 1.0)
    return bool(np.any(act & (g >= -1e-4)))
