"""An independent statement of the MPC QP (13)-(15), solved by Drake's Clarabel directly.

Written from the paper's equations for the tests, sharing no code with
:mod:`drake_dmp.online.mpc` beyond the reference window and the discrete dynamics
(Ā, B̄) of the :class:`~drake_dmp.online.references.ReferenceTable` (tested on its own):
the predicted states are rolled out step by step, the objective is summed term by term
and the constraints are written per time step in absolute positions.
"""

from __future__ import annotations

from dataclasses import dataclass

import daqp
import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram, SolverOptions


@dataclass
class ReferenceStep:
    """The reference solution at one step (absolute coordinates)."""

    weights: np.ndarray  # λ[k] (F, D)
    aux: np.ndarray  # λ̃[k] (F,)
    next_state: np.ndarray  # x[k+1] (F, 2)
    predicted_states: np.ndarray  # x[k+1..k+P] (P, F, 2)
    cost: float


def reference_step(mpc, k, x, *, soft=False, constraints=None, obstacle_rows=()):
    """Solves (14)/(15) for ``mpc``'s options at step k from the absolute state x (F, 2).

    Args:
        mpc: A :class:`~drake_dmp.online.mpc.DmpMpc` (only its options are read).
        k: Step index.
        x: State (F, 2).
        soft: Soften every position row (limits and half-spaces) with a free slack of cost
            ``soft_penalty/2 t²``; velocity limits stay hard.
        constraints: Half-spaces ``(normal, offset, t_start, t_end)``, ``normalᵀq + offset
            ≤ 0`` (default: ``mpc.constraints``).
        obstacle_rows: Extra rows ``(p, normal, offset)`` imposed at step k+p only.
    """
    pb = _problem(mpc, k, x, constraints, obstacle_rows)
    F, D, P = mpc.F, mpc.D, mpc.P
    n_all = F * (P + 1) * (D + 1)
    n_slack = len(pb.pos_rows) if soft else 0
    A, a = _inequalities(pb, n_slack)
    if soft:  # row z + off - t ≤ 0 with t free, cost penalty/2 t²
        A[len(pb.A_rows) :, n_all:] = -np.eye(n_slack)
    Qn = np.zeros((n_all + n_slack, n_all + n_slack))
    Qn[:n_all, :n_all] = pb.Q
    Qn[n_all:, n_all:] = mpc.spec.soft_penalty * np.eye(n_slack)
    _regularise(Qn, F, D, P)
    bn = np.concatenate([pb.b, np.zeros(n_slack)])
    E = _pad(np.array(pb.E_rows), n_slack)
    zn, z_ip = _solve(pb.prog, Qn, bn, E, np.array(pb.e_vals), A, a, pb.Gam, n_slack)
    return _result(pb, F, D, P, zn, z_ip, float(0.5 * zn @ Qn @ zn + bn @ zn))


def plan_cost(mpc, k, x, G, *, constraints=None, obstacle_rows=()):
    """The objective :func:`reference_step` minimises (its ``cost``), of a plan G (F, P+1, D+1)."""
    pb = _problem(mpc, k, x, constraints, obstacle_rows)
    Qn = pb.Q.copy()
    _regularise(Qn, mpc.F, mpc.D, mpc.P)
    z = np.asarray(G, dtype=float).reshape(-1)
    return float(0.5 * z @ Qn @ z + pb.b @ z)


def reference_lexicographic_step(mpc, k, x, *, constraints=None, obstacle_rows=()):
    """The softened step as a lexicographic problem, solved in two stages.

    Stage 1 (an LP, Clarabel): the least weighted violation ``V* = min Σ t_i`` of the
    position rows ``row_i z + off_i ≤ |n_i| t_i``, ``t ≥ 0`` (t in distance units: each
    row divided by the norm of its normal), the simplex and velocity limits hard. Stage 2:
    the MPC objective (14) over (z, t) with the same rows, ``t ≥ 0`` and ``Σ t ≤ V*``: the
    violation fixed at its optimum, however the LP splits it among the rows.

    Returns:
        ``(V*, ReferenceStep)``.
    """
    pb = _problem(mpc, k, x, constraints, obstacle_rows)
    F, D, P = mpc.F, mpc.D, mpc.P
    n_all, m = F * (P + 1) * (D + 1), len(pb.pos_rows)
    A, a = _inequalities(pb, m)
    norms = np.array([norm for _row, _off, norm in pb.pos_rows])
    A[len(pb.A_rows) :, n_all:] = -np.diag(norms)
    A = np.vstack([A, np.hstack([np.zeros((m, n_all)), -np.eye(m)])])  # t ≥ 0
    a = np.concatenate([a, np.zeros(m)])
    E = _pad(np.array(pb.E_rows), m)
    e = np.array(pb.e_vals)
    # stage 1: min Σ t
    lp = MathematicalProgram()
    z = lp.NewContinuousVariables(n_all + m, "z")
    lp.AddLinearCost(np.concatenate([np.zeros(n_all), np.ones(m)]), 0.0, z)
    lp.AddLinearEqualityConstraint(E, e, z)
    lp.AddLinearConstraint(A, np.full(len(a), -np.inf), a, z)
    result = ClarabelSolver().Solve(lp, None, _clarabel_options())
    if not result.is_success():
        raise RuntimeError(f"stage-1 LP not solved by Clarabel: {result.get_solution_result()}")
    v_star = float(result.GetSolution(z)[n_all:].sum())
    # stage 2: the MPC objective with Σ t ≤ V* (+ 1e-9, the LP's accuracy)
    A2 = np.vstack([A, np.concatenate([np.zeros(n_all), np.ones(m)])])
    a2 = np.concatenate([a, [v_star + 1e-9]])
    Qn = np.zeros((n_all + m, n_all + m))
    Qn[:n_all, :n_all] = pb.Q
    _regularise(Qn, F, D, P)
    Qn[n_all:, n_all:] = 1e-10 * np.eye(m)  # t enters the objective only through Σ t ≤ V*
    bn = np.concatenate([pb.b, np.zeros(m)])
    zn, z_ip = _solve(pb.prog, Qn, bn, E, e, A2, a2, pb.Gam, m)
    return v_star, _result(pb, F, D, P, zn, z_ip, float(0.5 * zn @ Qn @ zn + bn @ zn))


def _pad(M, n):
    return np.hstack([M, np.zeros((M.shape[0], n))])


def _inequalities(pb, n_slack):
    """``A [z; t] ≤ a``: the hard rows, then the position rows (no slack column set)."""
    rows = [*pb.A_rows, *(row for row, _off, _norm in pb.pos_rows)]
    vals = [*pb.a_vals, *(-off for _row, off, _norm in pb.pos_rows)]
    return _pad(np.array(rows), n_slack), np.array(vals, dtype=float)


def _regularise(Qn, F, D, P):
    """Adds 1e-10 ‖λ‖²: with a small κ the future weights are not unique (the predicted
    states are); this picks one without moving the states measurably, so that the KKT
    system is regular."""
    ng = (P + 1) * (D + 1)
    lam = [f * ng + p * (D + 1) + d for f in range(F) for p in range(P + 1) for d in range(D)]
    Qn[lam, lam] += 2e-10


def _result(pb, F, D, P, zn, z_ip, cost):
    """The states of the exact and interior-point solutions, checked against each other."""
    G = zn[: F * (P + 1) * (D + 1)].reshape(F, P + 1, D + 1)
    G_ip = z_ip[: F * (P + 1) * (D + 1)].reshape(F, P + 1, D + 1)
    X, X_ip = np.empty((P, F, 2)), np.empty((P, F, 2))
    for f in range(F):
        for p in range(1, P + 1):
            X[p - 1, f] = pb.pred_c[f][p] + pb.pred_M[f][p] @ G[f].ravel()
            X_ip[p - 1, f] = pb.pred_c[f][p] + pb.pred_M[f][p] @ G_ip[f].ravel()
    X[..., 0] += pb.goal
    X_ip[..., 0] += pb.goal
    gap = np.abs(X - X_ip).max()
    if gap > 5e-5:
        raise RuntimeError(f"reference QP: DAQP and Clarabel disagree by {gap:.1e} in the states")
    return ReferenceStep(
        weights=G[:, 0, :D],
        aux=G[:, 0, D],
        next_state=X[0].copy(),
        predicted_states=X,
        cost=cost,
    )


def _clarabel_options():
    options = SolverOptions()
    for name in ("tol_gap_abs", "tol_gap_rel", "tol_feas"):
        options.SetOption(ClarabelSolver.id(), name, 1e-11)
    return options


def _solve(prog, Q, b, E, e, A, a, Gam, n_slack):
    """``min ½zᵀQz + bᵀz, E z = e, A z ≤ a`` by DAQP (exact active set), checked by Clarabel.

    The interior-point answer alone is good to ~1e-7 in the states on these badly scaled
    problems (ν = 1e4 against B̄ ~ 1e-4), so the exact solution is the reference and
    Clarabel's must agree with it to 5e-5 (a check of the reference itself; measured up to
    2.2e-5 on the softened QP, whose penalty 1e6 is the worst scaled).
    """
    norms = np.linalg.norm(np.vstack([E, A]), axis=1)  # unit rows: DAQP's tolerances are absolute
    M = np.vstack([E, A]) / norms[:, None]
    lo = np.concatenate([e, np.full(len(a), -1e30)]) / norms
    hi = np.concatenate([e, a]) / norms
    sense = np.concatenate([np.full(len(e), 5), np.zeros(len(a))]).astype(np.intc)
    z1, _, flag, _ = daqp.solve(Q, b, M, hi, lo, sense, primal_tol=1e-11, iter_limit=100000)
    if flag not in (1, 2):
        raise RuntimeError(f"reference QP not solved by DAQP (exit flag {flag})")
    z = np.concatenate([*Gam, prog.NewContinuousVariables(n_slack, "slack")])
    prog.AddQuadraticCost(Q, b, z, is_convex=True)
    prog.AddLinearEqualityConstraint(E, e, z)
    prog.AddLinearConstraint(A, np.full(len(a), -np.inf), a, z)
    result = ClarabelSolver().Solve(prog, None, _clarabel_options())
    if not result.is_success():
        raise RuntimeError(f"reference QP not solved by Clarabel: {result.get_solution_result()}")
    return z1, result.GetSolution(z)


@dataclass
class _Problem:
    """The QP (14)/(15) at one step over z = [Γ_1, ..., Γ_F] before any softening."""

    Q: np.ndarray  # objective ½zᵀQz + bᵀz
    b: np.ndarray
    E_rows: list  # simplex equalities E z = e
    e_vals: list
    A_rows: list  # hard inequalities A z ≤ a (λ ≥ 0, velocity limits)
    a_vals: list
    pos_rows: list  # (row, offset, |normal|): row z + offset ≤ 0 (rows and position limits)
    pred_c: list  # x_f[k+p] = pred_c[f][p] + pred_M[f][p] Γ_f (shifted)
    pred_M: list
    goal: np.ndarray
    prog: MathematicalProgram
    Gam: list


def _problem(mpc, k, x, constraints, obstacle_rows):
    """Writes the QP (14)/(15) of ``mpc`` at step k from the absolute state x."""
    F, D, P = mpc.F, mpc.D, mpc.P
    g = np.asarray(mpc.goal, dtype=float)
    R, u = mpc.references.window(k, P)  # (P+1, F, D, 2), (P+1, F, D) shifted
    A_d, B_d = np.asarray(mpc.references.A_d), np.asarray(mpc.references.B_d)
    H, kappa, nu, rho = mpc.H, mpc.kappa, mpc.nu, mpc.spec.smoothing
    xs = np.asarray(x, dtype=float).copy()
    xs[:, 0] -= g
    ng = (P + 1) * (D + 1)  # Γ_f = [λ[k+p], λ̃[k+p]] for p = 0..P
    prog = MathematicalProgram()
    Gam = [prog.NewContinuousVariables(ng, f"gamma{f}") for f in range(F)]
    # predicted state x_f[k+p] = c[p] + M[p] Γ_f, rolled out one step at a time
    pred_c, pred_M = [], []
    for f in range(F):
        c, M = [xs[f]], [np.zeros((2, ng))]
        for p in range(P):
            drive = np.zeros(ng)
            drive[p * (D + 1) : p * (D + 1) + D] = u[p, f]
            drive[p * (D + 1) + D] = 1.0
            c.append(A_d @ c[-1])
            M.append(A_d @ M[-1] + np.outer(B_d, drive))
        pred_c.append(c)
        pred_M.append(M)
    n_all = F * ng
    Q = np.zeros((n_all, n_all))
    b = np.zeros(n_all)

    def add_quadratic(rows, offset, W):  # Σ (rows z + offset)ᵀ W (rows z + offset)
        nonlocal Q, b
        Q += 2.0 * rows.T @ W @ rows
        b += 2.0 * rows.T @ W @ offset

    for f in range(F):
        sl = slice(f * ng, (f + 1) * ng)
        for p in range(P + 1):
            rows = np.zeros((2, n_all))
            rows[:, sl] = pred_M[f][p]
            lam = slice(f * ng + p * (D + 1), f * ng + p * (D + 1) + D)
            rows[:, lam] -= R[p, f].T  # ΔX = x - Σ_d λ_d R_d
            add_quadratic(rows, pred_c[f][p], H)
            aux = f * ng + p * (D + 1) + D
            Q[aux, aux] += 2.0 * nu
            if p > 0 and rho > 0:
                diff = np.zeros((D, n_all))
                diff[:, lam] = np.eye(D)
                diff[:, slice(lam.start - (D + 1), lam.stop - (D + 1))] -= np.eye(D)
                add_quadratic(diff, np.zeros(D), rho * np.eye(D))
        dist = np.linalg.norm(xs[f][None, :] - R[0, f], axis=1)  # l[k] of (13)
        b[f * ng : f * ng + D] += kappa * dist
    # every constraint as rows over z: equalities E z = e, inequalities A z ≤ a
    E_rows, e_vals, A_rows, a_vals = [], [], [], []
    for f in range(F):  # simplex (13): 1ᵀλ = 1, λ ≥ 0 at every p
        for p in range(P + 1):
            lam = f * ng + p * (D + 1) + np.arange(D)
            row = np.zeros(n_all)
            row[lam] = 1.0
            E_rows.append(row)
            e_vals.append(1.0)
            for i in lam:
                row = np.zeros(n_all)
                row[i] = -1.0
                A_rows.append(row)
                a_vals.append(0.0)
    pos_rows = []  # (row, offset): row z + offset ≤ 0 on absolute positions
    cons = mpc.constraints if constraints is None else constraints
    for p in range(1, P + 1):
        t = (k + p) * mpc.dt
        q_rows = [np.zeros(n_all) for _ in range(F)]
        q_off = np.zeros(F)
        for f in range(F):
            q_rows[f][f * ng : (f + 1) * ng] = pred_M[f][p][0]
            q_off[f] = pred_c[f][p][0] + g[f]  # absolute position = row z + off
        for c in cons:
            normal, offset, t0, t1 = (
                (c.normal, c.offset, c.t_start, c.t_end) if hasattr(c, "normal") else c
            )
            if t0 <= t < t1:
                row = sum(normal[f] * q_rows[f] for f in range(F))
                pos_rows.append((row, normal @ q_off + offset, np.linalg.norm(normal)))
        for pp, normal, offset in obstacle_rows:
            if pp == p:
                row = sum(normal[f] * q_rows[f] for f in range(F))
                pos_rows.append((row, normal @ q_off + offset, np.linalg.norm(normal)))
        if mpc.position_limits is not None:
            for f in range(F):
                lo, hi = mpc.position_limits[f]
                if np.isfinite(hi):
                    pos_rows.append((q_rows[f], q_off[f] - hi, 1.0))
                if np.isfinite(lo):
                    pos_rows.append((-q_rows[f], lo - q_off[f], 1.0))
        if mpc.velocity_limits is not None:  # hard, also in the softened QP
            for f in range(F):
                v_row = np.zeros(n_all)
                v_row[f * ng : (f + 1) * ng] = pred_M[f][p][1]
                lo, hi = mpc.velocity_limits[f]
                vc = pred_c[f][p][1]
                A_rows += [v_row, -v_row]
                a_vals += [hi - vc, vc - lo]
    return _Problem(Q, b, E_rows, e_vals, A_rows, a_vals, pos_rows, pred_c, pred_M, g, prog, Gam)
