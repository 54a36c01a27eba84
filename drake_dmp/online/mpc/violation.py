"""Stage 1 of the softened fallback: the least violation of the rows, sample rows first.

:func:`minimal_violation` finds, by exact LPs (HiGHS), how little the rows of a step that
has no feasible plan must be broken. The rows are in two tiers:

- the *sample rows*: every coupling row but the segment slots, and the finite position
  limits (each side). They keep the samples, the states the robot is at, out of the
  obstacles;
- the *segment rows* (``MpcSpec.segment_slots``, the swept obstacle faces: the face of
  time t+1 imposed on the sample at t). They keep the straight segment between two samples
  clear.

The tiers are lexicographic: first ``V_s* = min Σ t`` over the sample rows (segment rows
free), then ``V* = min Σ t`` over all rows with ``Σ t_sample ≤ V_s*``. A sample row is
never broken to spare a segment row. Issue 8, trials 2785 and 3136 of the 10k campaign:
the face of t and the swept face of t+1 of one obstacle (a moving obstacle closing the gap
to another) leave no point at t; the least *total* violation put 5.3 mm (2785) and 1.4e-6
(3136) on the sample row, so the robot entered the obstacle at the sample, while the
samples could be kept clear (the step is feasible without the segment rows, by the
campaign's independent Clarabel check): the breach is now on the segment row only, a
segment that clips a corner instead of a sample inside. With one tier (no segment slots)
this is the single LP ``min Σ t`` of session 4.

The velocity limits and ``1ᵀλ = 1, λ ≥ 0`` stay hard (always feasible: λ̃ is free).
Shapes as in :mod:`drake_dmp.online.mpc.controller` (shifted positions).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.optimize as so
import scipy.sparse as sp

from drake_dmp.online.mpc.prediction import prediction_upsilon, state_powers
from drake_dmp.online.mpc.types import MpcSpec

#: Allowance on the bounds ``Σ t ≤ V`` of a later LP or QP (the LPs' accuracy).
TIER_TOL = 1e-8


@dataclass(frozen=True)
class Violation:
    """The answer of :func:`minimal_violation`.

    Attributes:
        t_rows: (P, C) slack of each active row (distance units).
        t_pos: (F, P) the larger slack of the two sides of each position limit.
        total: ``V*``, the least total violation given :attr:`sample_total`.
        sample_total: ``V_s*``, the least violation of the sample rows (= ``total`` when
            the step has no segment rows).
        sample_rows: (P, C) mask of the active sample rows.
        plan: A plan Γ (F, P+1, D+1) with these slacks: of those, the least ``Σ |λ̃|``
            (a further LP), not the optimum of the MPC objective (stage 2,
            :mod:`~drake_dmp.online.mpc.lexicographic`).
    """

    t_rows: np.ndarray
    t_pos: np.ndarray
    total: float
    sample_total: float
    sample_rows: np.ndarray
    plan: np.ndarray


def sample_mask(spec: MpcSpec, act: np.ndarray) -> np.ndarray:
    """(P, C) the active rows that are not segment rows (``spec.segment_slots``)."""
    mask = act.copy()
    if spec.segment_slots:
        mask[:, list(spec.segment_slots)] = False
    return mask


def minimal_violation(spec: MpcSpec, xs, u, Hc, Ec, act) -> Violation | None:
    """The least violation of the rows, sample rows first (module docstring); None if an LP fails.

    Args:
        spec: The controller's :class:`~drake_dmp.online.mpc.types.MpcSpec`.
        xs: Shifted state (F, 2).
        u: Reference inputs of the window (P+1, F, D).
        Hc: Slot normals (P, C, F).
        Ec: Slot offsets (P, C), shifted coordinates.
        act: Active slots (P, C).
    """
    F, D, P = spec.F, spec.D, spec.P
    D1, ng = D + 1, (P + 1) * (D + 1)
    PhiQ = state_powers(spec.A_d, P, start=1)  # (2P, 2)
    free = (xs @ PhiQ.T).reshape(F, P, 2)
    U = np.stack([prediction_upsilon(u[:, f], spec.A_d, spec.B_d) for f in range(F)])
    Uq, Uv = U[:, 0::2], U[:, 1::2]  # (F, P, ng)
    p_idx, c_idx = np.nonzero(act)
    n_rows = len(p_idx)
    lim = spec.position_limits
    n_pos = 0 if lim is None else 2 * F * P
    n = F * ng + n_rows + n_pos
    rows, rhs = [], []

    def block(f, M):  # M (m, ng) on DoF f's Γ
        out = sp.lil_matrix((M.shape[0], n))
        out[:, f * ng : (f + 1) * ng] = M
        return out

    for i, (p, c) in enumerate(zip(p_idx, c_idx, strict=True)):
        h = Hc[p, c] / np.linalg.norm(Hc[p, c])
        r = sp.lil_matrix((1, n))
        for f in range(F):
            if h[f] != 0:
                r[0, f * ng : (f + 1) * ng] = h[f] * Uq[f, p]
        r[0, F * ng + i] = -1.0
        rows.append(r)
        rhs.append([-Ec[p, c] / np.linalg.norm(Hc[p, c]) - h @ free[:, p, 0]])
    if lim is not None:
        qlo = lim[:, 0] - spec.goal
        qhi = lim[:, 1] - spec.goal
        for f in range(F):
            for side, sign, b in ((0, 1.0, qhi[f]), (1, -1.0, -qlo[f])):
                r = block(f, sign * Uq[f])
                j0 = F * ng + n_rows + (2 * f + side) * P
                r[np.arange(P), j0 + np.arange(P)] = -1.0
                rows.append(r)
                rhs.append(np.where(np.isfinite(b), b - sign * free[f, :, 0], 1e30))
    if spec.velocity_limits is not None:
        vl = spec.velocity_limits
        for f in range(F):
            rows.append(block(f, Uv[f]))
            rhs.append(vl[f, 1] - free[f, :, 1])
            rows.append(block(f, -Uv[f]))
            rhs.append(free[f, :, 1] - vl[f, 0])
    eq = sp.lil_matrix((F * (P + 1), n))
    for f in range(F):
        for p in range(P + 1):
            eq[f * (P + 1) + p, f * ng + p * D1 + np.arange(D)] = 1.0
    eq = eq.tocsr()
    bounds = np.zeros((n, 2))
    bounds[:, 1] = np.inf
    aux = (np.arange(F * ng) % D1) == D
    bounds[: F * ng][aux] = (-np.inf, np.inf)
    samples = sample_mask(spec, act)
    is_sample = np.r_[samples[p_idx, c_idx], np.ones(n_pos, dtype=bool)]
    cost = np.r_[np.zeros(F * ng), np.ones(n_rows + n_pos)]
    cost_s = np.r_[np.zeros(F * ng), is_sample.astype(float)]
    A_ub = sp.vstack(rows).tocsr() if rows else sp.csr_matrix((0, n))
    b_ub = np.concatenate([np.ravel(r) for r in rhs]) if rhs else np.zeros(0)

    def lp(c, extra=()):  # min c·z over the rows, with further rows (a, b): a·z ≤ b
        A = sp.vstack([A_ub, *(sp.csr_matrix(a[None, :]) for a, _ in extra)]).tocsr()
        b = np.r_[b_ub, [b for _, b in extra]]
        res = so.linprog(
            c, A_ub=A, b_ub=b, A_eq=eq, b_eq=np.ones(F * (P + 1)), bounds=bounds, method="highs"
        )
        return res if res.status == 0 else None

    two_tiers = bool(np.any(~is_sample[:n_rows]))
    bound_rows = []
    if two_tiers:  # tier 1: the sample rows alone, the segment rows free
        res = lp(cost_s)
        if res is None:
            return None
        v_sample = float(max(res.fun, 0.0))
        bound_rows.append((cost_s, v_sample + TIER_TOL))
    res = lp(cost, bound_rows)
    if res is None:
        return None
    v_star = float(max(res.fun, 0.0))
    if not two_tiers:
        v_sample = v_star
    bound_rows.append((cost, v_star + TIER_TOL))
    # the plan: least Σ |λ̃| among those with these totals (the vertex of the LP can take
    # any λ̃ the rows allow, and a plan far off the DMP drives the later states away)
    n_aux = F * (P + 1)
    sel = sp.csr_matrix((np.ones(n_aux), (np.arange(n_aux), np.flatnonzero(aux))), shape=(n_aux, n))
    eye = sp.identity(n_aux, format="csr")
    A2 = sp.vstack([
        sp.hstack([A_ub, sp.csr_matrix((A_ub.shape[0], n_aux))]),
        *(sp.hstack([sp.csr_matrix(a[None, :]), sp.csr_matrix((1, n_aux))]) for a, _ in bound_rows),
        sp.hstack([sel, -eye]),
        sp.hstack([-sel, -eye]),
    ]).tocsr()  # fmt: skip
    res2 = so.linprog(
        np.r_[np.zeros(n), np.ones(n_aux)],
        A_ub=A2, b_ub=np.r_[b_ub, [b for _, b in bound_rows], np.zeros(2 * n_aux)],
        A_eq=sp.hstack([eq, sp.csr_matrix((eq.shape[0], n_aux))]).tocsr(),
        b_eq=np.ones(F * (P + 1)),
        bounds=np.vstack([bounds, np.tile([0.0, np.inf], (n_aux, 1))]), method="highs",
    )  # fmt: skip
    if res2.status == 0:
        res = res2
    t = res.x[F * ng : F * ng + n_rows + n_pos]
    t_rows = np.zeros((P, spec.C))
    t_rows[p_idx, c_idx] = t[:n_rows]
    t_pos = np.zeros((F, P))
    if lim is not None:
        t_pos = t[n_rows:].reshape(F, 2, P).max(axis=1)
    G = res.x[: F * ng].reshape(F, P + 1, D1)
    return Violation(t_rows, t_pos, v_star, v_sample, samples, G)
