"""The SOLVED check of a plan and the fallbacks (1)-(3) of :class:`~drake_dmp.online.mpc.DmpMpc`.

A QP counts as solved only if its plan meets every imposed row, limit and ``1ᵀλ = 1, λ ≥ 0``
within :data:`~drake_dmp.online.mpc.checks.SOLVED_TOL` (:func:`verified`). When it does
not, :func:`fallback` tries, in this order:

1. the previous hard-constrained plan shifted by the steps since it was made (at most P),
   if it meets this step's rows from this state;
2. the softened QP, lexicographic: the least violation of the rows and position limits
   first (:func:`~drake_dmp.online.mpc.violation.minimal_violation`, LPs: ``V_s*`` of the
   sample rows, then ``V*`` in total, so a sample is never put inside an obstacle to keep
   a segment clear), then the MPC objective with ``Σ t ≤ V*`` and ``Σ t_sample ≤ V_s*``
   (:mod:`~drake_dmp.online.mpc.lexicographic`;
   when ``V* = 0`` first the hard QP relaxed by 1e-7), so keeping a row is never traded
   against ν or κ; if that QP fails (DAQP on the ill-conditioned steps), the hard QP with
   each row relaxed by the LP's own slack (no position limit broken; V* in total, the
   best plan for the LP's split), then the LP's plan with the least ``Σ |λ̃|`` (each
   plan accepted only within both bounds, :func:`_within`); only if the LP fails, the
   formulation's quadratic-penalty soft QP;
3. the projector DS (8) (λ from (10), λ̃ = 0).

Before any fallback, a hard QP that the condensed formulation did not solve is re-solved
by :class:`RobustSolve` (the sparse formulation on an interior-point backend, Clarabel by
default): DAQP, a dual active-set method, reported feasible QPs infeasible when the plan
needs a large λ̃ (issue 8: 15 steps of the 10k campaign, |λ̃*| 23-3,062, every one feasible
by the minimal-violation LP and by an independent Clarabel solve), and no row scaling,
Tikhonov value (up to 1e-3) or proximal setting of DAQP solved all of them: its working-set
matrix ``A H⁻¹ Aᵀ`` spans more orders of magnitude (2ν on λ̃ against the 1e-7 Tikhonov
term on λ, B̄-sized λ̃ coefficients) than its absolute tolerances allow. An interior-point
method does not factor that matrix; its plan is verified like any other (1e-6).

The functions are pure: they take the formulation and the step's data and return arrays.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from drake_dmp.online.mpc.checks import (
    SOLVED_TOL,
    clip_weights,
    plan_breaches,
    plan_worst,
    rollout,
)
from drake_dmp.online.mpc.lexicographic import total_bound_step
from drake_dmp.online.mpc.types import MpcSpec, MpcStatus
from drake_dmp.online.mpc.violation import Violation, minimal_violation
from drake_dmp.online.projector import project
from drake_dmp.online.qp import QpStatus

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


#: Re-solves of :class:`RobustSolve` with the rows tightened by twice the last plan's
#: violation, when that is at most TIGHTEN_MAX (interior-point accuracy, seen 1.6e-6 to
#: 1.1e-5 on the campaign's ill-conditioned steps); the plan is verified on the real rows.
TIGHTEN_TRIES = 2
TIGHTEN_MAX = 1e-4


#: Backend options of the further attempts of :class:`RobustSolve` when the first (the
#: backend's defaults) is not verified. Clarabel without its Ruiz equilibration solved all
#: 6 recorded false-infeasible steps of issue 8 (tests/data/false_infeasible.npz), with
#: the least-norm λ̃ of the campaign's independent check (|λ̃| 64.08 on trial 9631 step
#: 42, 5.82 on trial 2184 step 42); with it, those two stop InsufficientProgress or
#: AlmostSolved with the plan 1.1e-4 off a row. It stays the second attempt: the first
#: solved the other 4 as well.
FURTHER_ATTEMPTS: dict[str, tuple[dict, ...]] = {"clarabel": ({"equilibrate_enable": False},)}


class RobustSolve:
    """The hard QP on the sparse formulation and ``backend``, for the steps DAQP failed.

    Attempts: the backend with its defaults (not with ``further_only``: the controller's
    own sparse formulation on that backend has just failed), then with each of
    :data:`FURTHER_ATTEMPTS` until one plan is verified; no attempt left: off. Built on
    the first use (the backend may need pydrake: when it cannot be made, the re-solve is
    off and :meth:`solve` returns None).
    """

    def __init__(self, spec: MpcSpec, backend: str | None, *, further_only: bool = False):
        self.spec, self.backend = spec, backend
        self._first = not further_only
        if further_only and not FURTHER_ATTEMPTS.get(backend):
            self.backend = None
        self._formulations = None

    def solve(self, k, xs, R, u, Hc, Ec, act):
        """``(ok, status, raw, Γ, X, ms)`` of the verified re-solve, or None when off."""
        if self.backend is None:
            return None
        if self._formulations is None:
            from drake_dmp.online.mpc.sparse import SparseFormulation

            options = ({},) if self._first else ()
            options += FURTHER_ATTEMPTS.get(self.backend, ())
            try:
                self._formulations = [
                    SparseFormulation(self.spec, self.backend, o) for o in options
                ]
            except ImportError as err:  # e.g. no pydrake for "clarabel"
                logger.warning(
                    "robust re-solve off: backend %r unavailable (%s)", self.backend, err
                )
                self.backend = None
                return None
        ms, raws = 0.0, []
        for formulation in self._formulations:
            ok, st, raw, G, X, t = self._attempt(formulation, k, xs, R, u, Hc, Ec, act)
            ms += t
            raws.append(raw)
            if ok:
                break
        return ok, st, f"{self.backend}: {'; then '.join(raws)}", G, X, ms

    def _attempt(self, formulation, k, xs, R, u, Hc, Ec, act):
        """One attempt, with the rows tightened when its plan is a little off them."""
        norm = np.linalg.norm(Hc, axis=-1)
        Et, ms = Ec, 0.0
        for _ in range(1 + TIGHTEN_TRIES):
            ok, st, raw, G, X, t = formulation.solve(xs, R, u, Hc, Et, act, {})
            ms += t
            if not ok:
                break
            X = rollout(self.spec, xs, u, G)  # (the sparse states are solver variables)
            ok, G, X, why = verified(self.spec, True, k, xs, u, Hc, Ec, act, G, X)
            if ok:
                break
            st, raw = QpStatus.SOLVED_INACCURATE, why
            worst = plan_worst(self.spec, Hc, Ec, act, G, X)
            if not worst <= TIGHTEN_MAX:  # NaN or far off: not a matter of accuracy
                break
            # an interior-point plan a little off its rows: the rows tightened by twice that
            Et = Ec + np.where(act, 2.0 * worst * norm, 0.0)
        return ok, st, raw, G, X, ms


def _within(spec, k, Hc, Ec, act, G, X, mv: Violation):
    """The breaches of plan G, or None if it breaks more than the least violation.

    Only rows and position limits may be broken: by at most ``V*`` in total and ``V_s*``
    on the sample rows (and position limits), within :data:`SOLVED_TOL` each.
    """
    breaches = plan_breaches(spec, k, Hc, Ec, act, G, X)[1]
    if any(b.kind not in ("row", "position_limit") for b in breaches):
        return None
    on_sample = sum(
        b.amount for b in breaches if b.kind != "row" or mv.sample_rows[b.step - k - 1, b.index]
    )
    if on_sample > mv.sample_total + SOLVED_TOL:
        return None
    if sum(b.amount for b in breaches) > mv.total + SOLVED_TOL:
        return None
    return breaches


def fallback(
    spec: MpcSpec, formulation, states_exact: bool, plan, k, xs, R, u, Hc, Ec, act, why,
    robust: RobustSolve | None = None,
    condensed=None,
):  # fmt: skip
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
        robust: The :class:`RobustSolve` of the controller: it re-solves the relaxed QP
            of (2) when ``formulation`` does not solve it.
        condensed: A :class:`~drake_dmp.online.mpc.condensed.CondensedFormulation` of the
            spec for stage 2 of (2) (:mod:`~drake_dmp.online.mpc.lexicographic`).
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
    ok, how = False, ""
    mv = minimal_violation(spec, xs, u, Hc, Ec, act)

    def relaxed(t_rows):  # the hard QP with each row relaxed by t_rows + 1e-7
        norm = np.linalg.norm(Hc, axis=-1)
        Ec2 = Ec - np.where(act, (t_rows + SOLVED_TOL / 10) * norm, 0.0)
        ok, _st, _raw, G, X, _ms = formulation.solve(xs, R, u, Hc, Ec2, act, {})
        if ok:
            ok, G, X, _why = verified(spec, states_exact, k, xs, u, Hc, Ec2, act, G, X)
        if not ok and robust is not None:
            again = robust.solve(k, xs, R, u, Hc, Ec2, act)
            if again is not None and again[0]:
                ok, G, X = True, again[3], again[4]
        return ok, G, X

    breaches = None
    if mv is not None:
        v_star = mv.total
        if v_star <= SOLVED_TOL / 10:  # the hard QP is feasible: solve it relaxed by 1e-7
            ok, G, X = relaxed(np.zeros_like(mv.t_rows))
            how = "the hard QP relaxed by 1e-7"
            breaches = plan_breaches(spec, k, Hc, Ec, act, G, X)[1] if ok else None
        if breaches is None and condensed is not None:  # stage 2: Σ t ≤ V*, Σ t_s ≤ V_s*
            sample = (mv.sample_rows, mv.sample_total)
            out = total_bound_step(condensed, xs, R, u, Hc, Ec, act, v_star, sample)
            if out is not None:
                G = clip_weights(out[0], D)
                X = rollout(spec, xs, u, G)
                breaches = _within(spec, k, Hc, Ec, act, G, X, mv)
                how = "lexicographic"
        if breaches is None and v_star > SOLVED_TOL / 10 and not np.any(mv.t_pos > 0.0):
            # each row relaxed by the LP's own slack: V* in total, the best plan for that split
            ok, G, X = relaxed(mv.t_rows)
            breaches = _within(spec, k, Hc, Ec, act, G, X, mv) if ok else None
            how = "rows relaxed by the LP's slacks"
        if breaches is None:  # the LP's own plan: the least violation, not the best objective
            G = clip_weights(mv.plan, D)
            X = rollout(spec, xs, u, G)
            breaches = _within(spec, k, Hc, Ec, act, G, X, mv)
            how = "least violation, least |aux| (LP)"
    ok = breaches is not None
    if not ok:
        ok, G, X, _ms = formulation.solve_soft(xs, R, u, Hc, Ec, act)
        how = "quadratic slack penalty"
        if ok:
            G = clip_weights(G, D)
            if not states_exact:
                X = rollout(spec, xs, u, G)
            breaches = plan_breaches(spec, k, Hc, Ec, act, G, X)[1]
    ms = (time.perf_counter() - t0) * 1e3
    if ok:
        logger.warning(
            "MPC step %d: QP not solved (%s); constraints softened (%s), breaking %s",
            k, why, how, ", ".join(f"{b.kind} {b.index} at step {b.step} by {b.amount:.3g}"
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
