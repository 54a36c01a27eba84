"""Stage 2 of the softened fallback: the MPC objective with the total violation bounded.

Stage 1 (:func:`~drake_dmp.online.mpc.violation.minimal_violation`, LPs) gives the least
total violation ``V* = min Σ t`` of the rows (unit normals, distance units) and the finite
position limits, the sample rows first (their least violation ``V_s*``). Stage 2
(:func:`total_bound_step`) minimises the MPC objective (14) over the plan and the slacks
with every row ``a_i q - t_i ≤ b_i``, ``t ≥ 0``, ``Σ t ≤ V* + TOTAL_TOL`` and
``Σ t_sample ≤ V_s* + TOTAL_TOL``: the violation is kept at its optimum however it is split among
the rows (relaxing each row by the LP's own vertex slack instead pins the plan to the
LP's arbitrary split: issue 8, 'split' case of tests/test_mpc_lexicographic.py). The
simplex and the velocity limits stay hard.

It is one dense QP over every DoF in the condensed variables of
:class:`~drake_dmp.online.mpc.condensed.CondensedFormulation` (``y_f``, λ_D eliminated)
and the slacks, solved by DAQP (on Clarabel when DAQP fails: :data:`STAGE2_BACKEND`; the
caller checks the plan against both bounds either way); the slacks get the curvature
``SLACK_TIKHONOV`` so the Hessian is positive definite (they enter the objective only
through ``Σ t ≤ V*``).
"""

from __future__ import annotations

import daqp
import numpy as np
import scipy.sparse as sp

from drake_dmp.online.mpc.daqp_kernel import normalise_rows
from drake_dmp.online.qp import INF_BOUND, make_qp_solver

#: Allowance on ``Σ t ≤ V*`` (distance units): the LP's accuracy, far below the 1e-6 check.
TOTAL_TOL = 1e-8
#: Curvature of the slacks in stage 2 (as the formulation's Tikhonov term on λ).
SLACK_TIKHONOV = 1e-7
#: Backend and options of stage 2 when DAQP fails: Clarabel without equilibration (on
#: trial 2785 step 52 and trial 3136 step 77 of the 10k campaign DAQP fails; Clarabel with
#: its defaults stops InsufficientProgress on the first, without equilibration it solves
#: both, as in :data:`~drake_dmp.online.mpc.fallbacks.FURTHER_ATTEMPTS`).
STAGE2_BACKEND = ("clarabel", {"equilibrate_enable": False})


def total_bound_step(cf, xs, R, u, Hc, Ec, act, v_star: float, sample=None):
    """Stage 2 (module docstring): ``(Γ (F, P+1, D+1), X (F, P, 2))`` or None if not solved.

    Args:
        cf: A :class:`~drake_dmp.online.mpc.condensed.CondensedFormulation` of the spec.
        xs: Shifted state (F, 2).
        R: Reference states of the window (P+1, F, D, 2), shifted.
        u: Reference inputs of the window (P+1, F, D).
        Hc: Slot normals (P, C, F).
        Ec: Slot offsets (P, C), shifted coordinates.
        act: Active slots (P, C).
        v_star: The least total violation (stage 1).
        sample: ``(mask (P, C), V_s*)``: the sample rows (with every position limit) and
            their least violation, bounded too (``Σ t_sample ≤ V_s* + TOTAL_TOL``); None:
            one tier (:mod:`~drake_dmp.online.mpc.violation`).
    """
    spec = cf.spec
    F, P = spec.F, spec.P
    ny, nly = cf.ny, cf.nly
    d = cf._condense(xs, R, u)
    p_idx, c_idx = np.nonzero(act)
    lim = spec.position_limits
    pos = []  # (f, p, sign, bound): sign q ≤ bound, finite sides only
    if lim is not None:
        qlim = lim - spec.goal[:, None]
        for f in range(F):
            for sign, b in ((1.0, qlim[f, 1]), (-1.0, -qlim[f, 0])):
                if np.isfinite(b):
                    pos += [(f, p, sign, b) for p in range(P)]
    nt = len(p_idx) + len(pos)
    n = F * ny + nt
    H = np.zeros((n, n))
    f_lin = np.zeros(n)
    for f in range(F):
        s = slice(f * ny, (f + 1) * ny)
        H[s, s] = d.Hy[f]
        f_lin[s] = d.fy[f]
    H[F * ny :, F * ny :] = SLACK_TIKHONOV * 2.0 * np.eye(nt)
    lo_b = np.full(n, -INF_BOUND)  # every variable has simple bounds (±INF_BOUND: none)
    hi_b = np.full(n, INF_BOUND)
    for f in range(F):
        lo_b[f * ny : f * ny + nly] = 0.0
    lo_b[F * ny :] = 0.0
    rows, lo, hi = [], [], []
    for f in range(F):
        if cf.n_sum:
            r = np.zeros((cf.n_sum, n))
            r[:, f * ny : (f + 1) * ny] = cf.S
            rows.append(r)
            lo.append(np.full(cf.n_sum, -INF_BOUND))
            hi.append(np.ones(cf.n_sum))
    for i, (p, c) in enumerate(zip(p_idx, c_idx, strict=True)):
        norm = np.linalg.norm(Hc[p, c])
        h = Hc[p, c] / norm
        r = np.zeros((1, n))
        for f in range(F):
            r[0, f * ny : (f + 1) * ny] = h[f] * d.Uq[f, p]
        r[0, F * ny + i] = -1.0
        rows.append(r)
        lo.append([-INF_BOUND])
        hi.append([-Ec[p, c] / norm - h @ d.xfree[:, p, 0]])
    for j, (f, p, sign, b) in enumerate(pos):
        r = np.zeros((1, n))
        r[0, f * ny : (f + 1) * ny] = sign * d.Uq[f, p]
        r[0, F * ny + len(p_idx) + j] = -1.0
        rows.append(r)
        lo.append([-INF_BOUND])
        hi.append([b - sign * d.xfree[f, p, 0]])
    if spec.velocity_limits is not None:
        vl = spec.velocity_limits
        for f in range(F):
            r = np.zeros((P, n))
            r[:, f * ny : (f + 1) * ny] = d.Uv[f]
            rows.append(r)
            lo.append(vl[f, 0] - d.xfree[f, :, 1])
            hi.append(vl[f, 1] - d.xfree[f, :, 1])
    total = np.zeros((1, n))
    total[0, F * ny :] = 1.0
    rows.append(total)
    lo.append([-INF_BOUND])
    hi.append([v_star + TOTAL_TOL])
    if sample is not None and not np.all(sample[0][p_idx, c_idx]):
        on_sample = np.zeros((1, n))
        on_sample[0, F * ny :] = np.r_[sample[0][p_idx, c_idx], np.ones(len(pos))]
        rows.append(on_sample)
        lo.append([-INF_BOUND])
        hi.append([sample[1] + TOTAL_TOL])
    A = np.concatenate(rows)
    lo_all = np.concatenate([lo_b, *map(np.ravel, lo)])
    hi_all = np.concatenate([hi_b, *map(np.ravel, hi)])
    A, _sc = normalise_rows(A, lo_all, hi_all, n)
    # the objective scaled to |f| ≤ 1 (DAQP's tolerances are absolute), as in its retry
    s = 1.0 / max(1.0, float(np.max(np.abs(f_lin))))
    sense = np.zeros(len(hi_all), dtype=np.intc)
    x, _fv, flag, _info = daqp.solve(
        H * s, f_lin * s, A, hi_all, lo_all, sense, primal_tol=1e-9, iter_limit=10000
    )
    if flag not in (1, 2) or not np.all(np.isfinite(x)):
        x = _interior_point(H * s, f_lin * s, A, lo_all, hi_all, n)
        if x is None:
            return None
    Y = x[: F * ny].reshape(F, ny)
    return cf._assemble(Y, d.Uy, d.xfree)


def _interior_point(H, f, A, lo, hi, n):
    """The stage-2 QP (DAQP's data) on :data:`STAGE2_BACKEND` when DAQP fails: x or None."""
    name, options = STAGE2_BACKEND
    try:
        solver = make_qp_solver(name, **options)
    except ImportError:  # no pydrake
        return None
    lo = np.where(lo <= -INF_BOUND, -np.inf, lo)
    hi = np.where(hi >= INF_BOUND, np.inf, hi)
    A_full = sp.vstack([sp.identity(n, format="csc"), sp.csc_matrix(A)]).tocsc()
    solver.setup(sp.csc_matrix(np.triu(H)), f, A_full, lo, hi)
    res = solver.solve()
    if not res.ok or not np.all(np.isfinite(res.x)):
        return None
    return res.x
