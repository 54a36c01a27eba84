"""The SOLVED check of a plan and the fallbacks (1)-(3) of :class:`~drake_dmp.online.mpc.DmpMpc`.

A QP counts as solved only if its plan meets every imposed row, limit and ``1ᵀλ = 1, λ ≥ 0``
within :data:`~drake_dmp.online.mpc.checks.SOLVED_TOL` (:func:`verified`). When it does
not, :func:`fallback` tries, in this order:

1. the previous hard-constrained plan shifted by the steps since it was made (at most P),
   if it meets this step's rows from this state;
2. the softened QP, lexicographic: the least total violation first
   (:func:`~drake_dmp.online.mpc.checks.minimal_violation`, an LP), then the QP with the
   rows relaxed by exactly that much, so keeping a row is never traded against ν or κ; when
   a position limit must be broken, or that fails, the formulation's quadratic-penalty
   soft QP;
3. the projector DS (8) (λ from (10), λ̃ = 0).

Both functions are pure: they take the formulation and the step's data and return arrays.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from drake_dmp.online.mpc.checks import (
    SOLVED_TOL,
    clip_weights,
    minimal_violation,
    plan_breaches,
    plan_worst,
    rollout,
)
from drake_dmp.online.mpc.types import MpcSpec, MpcStatus
from drake_dmp.online.projector import project

logger = logging.getLogger(__name__)


def verified(spec: MpcSpec, states_exact: bool, k, xs, u, Hc, Ec, act, G, X):
    """A solved plan checked against every imposed row: ``(ok, Γ, X, why)``.

    Args:
        spec: The controller's :class:`MpcSpec`.
        states_exact: Whether ``X`` is the exact rollout of ``G`` (the condensed
            formulation's); otherwise (the sparse formulation's states are solver
            variables) the states are recomputed from the plan, since the input is applied
            from Γ.
        k: Step index.
        xs: Shifted state (F, 2).
        u: Reference inputs of the window (P+1, F, D).
        Hc: Slot normals (P, C, F).
        Ec: Slot offsets (P, C), shifted coordinates.
        act: Active slots (P, C).
        G: The plan Γ (F, P+1, D+1).
        X: Its predicted states (F, P, 2), shifted.

    Returns:
        ``ok``, the plan with its weights clipped by :func:`clip_weights` (when ok), the
        states, and why the check failed ("" when ok).
    """
    if not states_exact:
        X = rollout(spec, xs, u, G)
    worst = plan_worst(spec, Hc, Ec, act, G, X)  # the breaches only when needed
    if not worst <= SOLVED_TOL:  # NaN: inf
        why = (plan_breaches(spec, k, Hc, Ec, act, G, X)[1] or ("NaN",))[0]
        return False, G, X, f"solver's plan off its rows by {worst:.3g} ({why})"
    return True, clip_weights(G, spec.D), X, ""


def fallback(spec: MpcSpec, formulation, states_exact: bool, plan, k, xs, R, u, Hc, Ec, act, why):
    """Fallbacks (1)-(3) (module docstring): ``(Γ, X, status, plan to remember, ms, breaches)``.

    Args:
        spec: The controller's :class:`MpcSpec`.
        formulation: The QP formulation (``solve`` and ``solve_soft``).
        states_exact: See :func:`verified`.
        plan: The remembered plan ``(k, Γ, X, hard)`` or None.
        k: Step index.
        xs: Shifted state (F, 2).
        R: Reference states of the window (P+1, F, D, 2), shifted.
        u: Reference inputs of the window (P+1, F, D).
        Hc: Slot normals (P, C, F).
        Ec: Slot offsets (P, C), shifted coordinates.
        act: Active slots (P, C).
        why: Why the hard QP was not solved (for the log).
    """
    t0 = time.perf_counter()
    P, D = spec.P, spec.D
    if plan is not None and plan[3] and 0 < k - plan[0] < P:
        i = k - plan[0]
        G = np.concatenate([plan[1][:, i:], np.repeat(plan[1][:, -1:], i, axis=1)], axis=1)
        X = rollout(spec, xs, u, G)
        if plan_breaches(spec, k, Hc, Ec, act, G, X)[0] <= SOLVED_TOL:
            msg = "MPC step %d: QP not solved (%s); using the plan of step %d"
            logger.info(msg, k, why, plan[0])
            return G, X, MpcStatus.FALLBACK_SHIFTED, plan, 0.0, ()
    ok = False
    mv = minimal_violation(spec, xs, u, Hc, Ec, act)
    if mv is not None and not np.any(mv[1] > 0.0):
        norm = np.linalg.norm(Hc, axis=-1)
        Ec2 = Ec - np.where(act, (mv[0] + SOLVED_TOL / 10) * norm, 0.0)
        ok, _st, _raw, G, X, _ms = formulation.solve(xs, R, u, Hc, Ec2, act, {})
        if ok:
            ok, G, X, _why = verified(spec, states_exact, k, xs, u, Hc, Ec2, act, G, X)
    if not ok:
        ok, G, X, _ms = formulation.solve_soft(xs, R, u, Hc, Ec, act)
        if ok and not states_exact:
            X = rollout(spec, xs, u, G)
    ms = (time.perf_counter() - t0) * 1e3
    if ok:
        G = clip_weights(G, D)
        _worst, breaches = plan_breaches(spec, k, Hc, Ec, act, G, X)
        logger.warning(
            "MPC step %d: QP not solved (%s); constraints softened, breaking %s",
            k, why, ", ".join(f"{b.kind} {b.index} at step {b.step} by {b.amount:.3g}"
                              for b in breaches) or "none",
        )  # fmt: skip
        return G, X, MpcStatus.FALLBACK_SOFT, (k, G, X, False), ms, breaches
    logger.warning("MPC step %d: QP and softened QP failed (%s); projector DS (8)", k, why)
    proj = project(xs, R[0], H=spec.H, kappa=spec.kappa)
    G = np.zeros((spec.F, P + 1, D + 1))
    G[..., :D] = proj.weights[:, None, :]
    X = rollout(spec, xs, u, G)
    breaches = plan_breaches(spec, k, Hc, Ec, act, G, X)[1]
    return G, X, MpcStatus.FALLBACK_PROJECTOR, None, ms, breaches
