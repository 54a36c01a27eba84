"""An independent formulation of the MPC step (13)-(15), solved by Clarabel, to check it.

Written from the paper's equations, not from :mod:`drake_dmp.online.mpc`'s matrices: per DoF f
the decision variables are ``γ_f[k+p] = [λ_f[k+p]; λ̃_f[k+p]]`` (p = 0..P) and the
predicted states ``x_f[k+p]`` (p = 1..P), tied by the augmented dynamics (11)
``x_f[k+p+1] = Ā x_f[k+p] + B̄ (u_f[k+p]ᵀ λ_f[k+p] + λ̃_f[k+p])`` as equality rows. The
objective is

    J = Σ_f Σ_{p=0..P} ‖x_f[k+p] - R_f[k+p]ᵀ λ_f[k+p]‖²_H + κ l_f[k]ᵀ λ_f[k]
        + ν Σ_{f,p} λ̃_f[k+p]² + ρ Σ_{f, p≥1} ‖λ_f[k+p] - λ_f[k+p-1]‖²

(``l_fd = ‖x_f[k] - x̄_fd[k]‖``, positions shifted by the goal), subject to the simplex
``1ᵀλ = 1, λ ≥ 0``, the rows ``Hᵀq + E ≤ 0`` on the absolute positions q[k+1..k+P] and
the position limits. It is solved by Drake's ``ClarabelSolver`` (interior point, see
:func:`solve_reference`), whose solution is then polished to the exact active-set one and
certified (:mod:`drake_dmp.mathprog.certify`: feasible, dual feasible, with bounds on
``‖λ̃ - λ̃*‖`` and ``J - J*``); :func:`objective` evaluates J at any plan, so two solutions
are compared by J, not by the solvers' own objective values, and :func:`violation`
measures a plan's largest violation of a row.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_dmp.mathprog import certify
from drake_dmp.online.mpc import DmpMpc
from drake_dmp.online.mpc.stress import OneStepProblem, problem_mpc


@dataclass(frozen=True)
class ReferenceSolution:
    """Clarabel's solution of a one-step problem.

    Attributes:
        solved: Clarabel reported (Almost)Solved and the plan meets every row within 1e-6.
        status: Clarabel's status string.
        plan: Γ (F, P+1, D+1) = [λ, λ̃] per step.
        states: Predicted x[k+1..k+P] (F, P, 2), absolute positions.
        objective: J at the plan (:func:`objective`).
        max_violation: Largest violation of a row, a limit, the simplex or λ ≥ 0.
        certified: The plan is Clarabel's polished to an exact active-set solution and
            certified (:func:`~drake_dmp.mathprog.certify.polish`): feasible, dual feasible.
        aux_bound: Certified bound on ``‖λ̃ - λ̃*‖₂`` (inf when not certified).
        objective_bound: Certified bound on ``J - J*`` (inf when not certified).
    """

    solved: bool
    status: str
    plan: np.ndarray
    states: np.ndarray
    objective: float
    max_violation: float
    certified: bool = False
    aux_bound: float = np.inf
    objective_bound: float = np.inf


def _rollout(mpc: DmpMpc, x: np.ndarray, u: np.ndarray, G: np.ndarray) -> np.ndarray:
    """Shifted states x[k..k+P] (F, P+1, 2) of plan G (F, P+1, D+1) from shifted x (F, 2)."""
    A, B = mpc.references.A_d, mpc.references.B_d
    D = mpc.D
    X = [x]
    for p in range(mpc.P):
        drive = np.sum(u[p] * G[:, p, :D], axis=1) + G[:, p, D]
        X.append(X[-1] @ A.T + drive[:, None] * B)
    return np.stack(X, axis=1)


def objective(prob: OneStepProblem, plan: np.ndarray, mpc: DmpMpc | None = None) -> float:
    """J (module docstring) of a plan Γ (F, P+1, D+1) for ``prob`` (smoothing ρ of ``mpc``)."""
    mpc = problem_mpc(prob) if mpc is None else mpc
    R, u = mpc.references.window(prob.k, prob.horizon)
    xs = prob.x.copy()
    xs[:, 0] -= mpc.goal
    X = _rollout(mpc, xs, u, plan)  # (F, P+1, 2)
    D = mpc.D
    lam, aux = plan[..., :D], plan[..., D]
    res = X - np.einsum("fpd,pfdi->fpi", lam, R)
    J = float(np.einsum("fpi,ij,fpj->", res, mpc.H, res))
    dist = np.linalg.norm(xs[:, None, :] - R[0], axis=-1)  # (F, D)
    J += mpc.kappa * float(np.sum(dist * lam[:, 0]))
    J += mpc.nu * float(np.sum(aux**2))
    rho = mpc.spec.smoothing
    J += rho * float(np.sum(np.diff(lam, axis=1) ** 2))
    return J


def violation(prob: OneStepProblem, plan: np.ndarray, mpc: DmpMpc | None = None) -> float:
    """Largest violation by plan Γ of a row, a position limit, ``1ᵀλ = 1`` or ``λ ≥ 0``."""
    mpc = problem_mpc(prob) if mpc is None else mpc
    _R, u = mpc.references.window(prob.k, prob.horizon)
    xs = prob.x.copy()
    xs[:, 0] -= mpc.goal
    q = _rollout(mpc, xs, u, plan)[:, 1:, 0] + mpc.goal[:, None]  # (F, P) absolute
    D = mpc.D
    lam = plan[..., :D]
    v = [np.abs(lam.sum(-1) - 1.0).max(), max(0.0, -lam.min())]
    on = np.any(prob.H != 0, axis=-1)
    if on.any():
        g = np.einsum("pcf,fp->pc", prob.H, q) + prob.E
        v.append(max(0.0, float(g[on].max())))
    if prob.position_limits is not None:
        lim = prob.position_limits
        v.append(max(0.0, float(np.max(lim[:, :1] - q)), float(np.max(q - lim[:, 1:]))))
    return float(max(v))


#: Scalings of λ̃ (as multiples of ``1/B̄_q̇``) and Clarabel tolerances tried in turn.
ATTEMPTS = ((1.0, 1e-9), (0.01, 1e-9), (100.0, 1e-9), (1.0, 1e-8))


def solve_reference(prob: OneStepProblem, *, polish: bool = True) -> ReferenceSolution:
    """Solve ``prob`` by the independent formulation with Clarabel (module docstring).

    Condensed: the positions and residuals are affine in the plan; their matrices are
    built column by column by simulating (11) for unit plans (:func:`_rollout`), so they
    share no code with :mod:`drake_dmp.online.mpc`'s prediction matrices. The auxiliary
    input is scaled (``λ̃ = s w``, ``s`` a multiple of ``1/B̄_q̇``), the objective by its
    value at the zero plan and every row to unit norm. Clarabel (interior point) stalls on
    some of these problems (InsufficientProgress, AlmostSolved off the rows, a false
    PrimalInfeasible on 1 of 300): the :data:`ATTEMPTS` are tried until one is
    ``Solved`` within 1e-7 of every row; the best feasible one (lowest J) is returned.

    With ``polish`` (default) each attempt's solution is then polished to the exact
    active-set solution of the same (scaled) QP and certified
    (:func:`~drake_dmp.mathprog.certify.polish`; J is 2ν-strongly convex in λ̃ and λ lies
    in a product of simplices, diameter ``√(2F(P+1))``): the first certified one is
    returned, with its bounds on ``‖λ̃ - λ̃*‖`` and ``J - J*``. (The interior point alone
    leaves λ̃ free by up to ``√(gap / ν)``, ~1e-4 at J ~ 1e10.)
    """
    mpc = problem_mpc(prob)
    best = None
    for s_mult, tol in ATTEMPTS:
        sol = _solve_once(prob, mpc, s_mult / abs(mpc.references.B_d[1]), tol, polish)
        if sol.certified:
            return sol
        if sol.solved and (best is None or sol.objective < best.objective):
            best = sol
        if not polish and sol.status == "Solved" and sol.max_violation <= 1e-7:
            break
    return sol if best is None else best


def _solve_once(prob, mpc, s_aux, tol, polish=False) -> ReferenceSolution:
    from pydrake.solvers import ClarabelSolver, MathematicalProgram, SolverOptions

    F, D, P = mpc.F, mpc.D, mpc.P
    D1 = D + 1
    R, u = mpc.references.window(prob.k, P)
    xs = prob.x.copy()
    xs[:, 0] -= mpc.goal
    rho = mpc.spec.smoothing
    nz = F * (P + 1) * D1

    def plan_of(z):
        G = z.reshape(F, P + 1, D1).copy()
        G[..., D] *= s_aux
        return G

    def affine(z):  # weighted residuals r (J = ‖r‖² + κ lᵀλ[k]) and positions q[k+1..k+P]
        G = plan_of(z)
        X = _rollout(mpc, xs, u, G)
        res = X - np.einsum("fpd,pfdi->fpi", G[..., :D], R)
        Lh = np.linalg.cholesky(mpc.H).T  # ‖r‖²_H = ‖Lh r‖²
        r = [
            (res @ Lh.T).ravel(),
            np.sqrt(mpc.nu) * G[..., D].ravel(),
            np.sqrt(rho) * np.diff(G[..., :D], axis=1).ravel(),
        ]
        return np.concatenate(r), X[:, 1:, 0] + mpc.goal[:, None]

    r0, q0 = affine(np.zeros(nz))
    M = np.empty((r0.size, nz))
    Mq = np.empty((F, P, nz))
    for i in range(nz):
        e = np.zeros(nz)
        e[i] = 1.0
        r, q = affine(e)
        M[:, i] = r - r0
        Mq[..., i] = q - q0
    dist = np.linalg.norm(xs[:, None, :] - R[0], axis=-1)
    lin = np.zeros((F, P + 1, D1))
    lin[:, 0, :D] = mpc.kappa * dist
    js = max(1.0, float(r0 @ r0))
    Q = 2.0 * M.T @ M / js
    b = (2.0 * M.T @ r0 + lin.ravel()) / js
    simplex = np.zeros((F * (P + 1), nz))
    for i in range(F * (P + 1)):
        simplex[i, i * D1 + np.arange(D)] = 1.0
    simplex /= np.sqrt(D)  # unit rows, = 1/√D
    rows, lo, hi = [], [], []
    for p in range(P):
        for c in range(prob.H.shape[1]):
            h = prob.H[p, c]
            if np.any(h != 0):
                rows.append((h @ Mq[:, p])[None])
                lo.append([-np.inf])
                hi.append([-prob.E[p, c] - h @ q0[:, p]])
    if prob.position_limits is not None:
        lim = prob.position_limits
        for f in range(F):
            rows.append(Mq[f])
            lo.append(lim[f, 0] - q0[f])
            hi.append(lim[f, 1] - q0[f])
    lam_idx = np.array([i for i in range(nz) if i % D1 != D])
    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(nz, "z")
    prog.AddQuadraticCost(Q, b, float(r0 @ r0) / js, z, is_convex=True)
    # the simplex as equality rows: Drake passes a LinearConstraint's l == u rows to
    # Clarabel as two inequalities, which leaves an interior-point method no interior
    prog.AddLinearEqualityConstraint(simplex, np.full(F * (P + 1), 1.0 / np.sqrt(D)), z)
    if rows:
        A = np.vstack(rows)
        lo, hi = np.concatenate(lo), np.concatenate(hi)
        norm = np.linalg.norm(A, axis=1)
        A, lo, hi = A / norm[:, None], lo / norm, hi / norm
        prog.AddLinearConstraint(A, lo, hi, z)
    prog.AddBoundingBoxConstraint(0.0, np.inf, z[lam_idx])
    opts = SolverOptions()
    sid = ClarabelSolver.id()
    for key in ("tol_gap_abs", "tol_gap_rel", "tol_feas"):
        opts.SetOption(sid, key, tol)
    opts.SetOption(sid, "max_iter", 500)
    result = ClarabelSolver().Solve(prog, None, opts)
    status = str(result.get_solver_details().status)
    G = plan_of(np.asarray(result.GetSolution(z), dtype=float))
    X = _rollout(mpc, xs, u, G)[:, 1:].copy()
    X[..., 0] += mpc.goal[:, None]
    if not np.all(np.isfinite(G)):
        return ReferenceSolution(False, status, G, X, np.inf, np.inf)
    viol = violation(prob, G, mpc)
    J = objective(prob, G, mpc)
    ok = status in ("Solved", "AlmostSolved") and viol <= 1e-6
    if not (polish and ok):
        return ReferenceSolution(ok, status, G, X, J, viol)
    # polish: G z ≤ h from the rows (both sides) and λ ≥ 0; S z = s the simplex
    Gs, hs = [], []
    if rows:
        fin_hi, fin_lo = np.isfinite(hi), np.isfinite(lo)
        Gs += [A[fin_hi], -A[fin_lo]]
        hs += [hi[fin_hi], -lo[fin_lo]]
    Gs.append(-np.eye(nz)[lam_idx])
    hs.append(np.zeros(len(lam_idx)))
    aux_mask = np.zeros(nz, dtype=bool)
    aux_mask[D::D1] = True
    cert = certify.polish(
        Q, b, simplex, np.full(F * (P + 1), 1.0 / np.sqrt(D)), np.vstack(Gs),
        np.concatenate(hs), np.asarray(result.GetSolution(z), dtype=float),
        strong=aux_mask, strong_modulus=mpc.nu * s_aux**2 / js,
        other_diameter=float(np.sqrt(2.0 * F * (P + 1))),
    )  # fmt: skip
    if not cert.certified:
        return ReferenceSolution(ok, status, G, X, J, viol)
    G = plan_of(cert.z)
    X = _rollout(mpc, xs, u, G)[:, 1:].copy()
    X[..., 0] += mpc.goal[:, None]
    return ReferenceSolution(
        True, f"{status}, polished", G, X, objective(prob, G, mpc), violation(prob, G, mpc),
        certified=True, aux_bound=float(s_aux * cert.strong_bound),
        objective_bound=float(js * cert.objective_bound),
    )  # fmt: skip


@dataclass(frozen=True)
class StepCheck:
    """A :class:`DmpMpc` step compared with the reference (:func:`check_step`).

    Attributes:
        solved: The step's status is SOLVED.
        reference_solved: The reference solved the problem (see :func:`solve_reference`).
        objective: J of the step's plan; ``reference_objective``: J of the reference's.
        relative_excess: ``(J_step - J_ref) / max(|J_ref|, floor)``.
        aux_error: ``max |λ̃_step - λ̃_ref| / max(1, |λ̃_ref|)`` over the window.
        violation: Largest row violation of the step's plan.
        reference_certified: The reference is polished and certified (then λ̃_ref is
            within ``aux_bound`` of the optimum λ̃*, J_ref within ``objective_bound``).
        aux_bound: ``‖λ̃_ref - λ̃*‖₂ / max(1, min |λ̃_ref|)`` certified (inf if not).
        objective_bound: ``(J_ref - J*) / max(|J_ref|, floor)`` certified (inf if not).
    """

    solved: bool
    reference_solved: bool
    objective: float
    reference_objective: float
    relative_excess: float
    aux_error: float
    violation: float
    reference_certified: bool = False
    aux_bound: float = np.inf
    objective_bound: float = np.inf


#: Floor of the objective in the relative comparison (J is ≥ 0; J of the problems ranges
#: from 1e-12 to 1e11, and below 1 a relative test would compare rounding).
OBJECTIVE_FLOOR = 1.0


def check_step(prob: OneStepProblem, step, ref: ReferenceSolution | None = None) -> StepCheck:
    """Compare the step ``step`` (an ``MpcStep`` of ``prob``) with the reference."""
    from drake_dmp.online.mpc.types import MpcStatus

    mpc = problem_mpc(prob)
    ref = solve_reference(prob) if ref is None else ref
    G = step.plan.transpose(1, 0, 2)
    J = objective(prob, G, mpc)
    aux_ref = ref.plan[..., -1]
    scale = max(abs(ref.objective), OBJECTIVE_FLOOR)
    return StepCheck(
        solved=step.status is MpcStatus.SOLVED,
        reference_solved=ref.solved,
        objective=J,
        reference_objective=ref.objective,
        relative_excess=(J - ref.objective) / scale,
        aux_error=float(np.max(np.abs(G[..., -1] - aux_ref) / np.maximum(1.0, np.abs(aux_ref)))),
        violation=violation(prob, G, mpc),
        reference_certified=ref.certified,
        aux_bound=ref.aux_bound / max(1.0, float(np.abs(aux_ref).min())),
        objective_bound=ref.objective_bound / scale,
    )
