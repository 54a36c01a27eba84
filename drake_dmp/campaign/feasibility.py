"""Is the hard-constrained MPC step feasible? An independent check with Clarabel (via Drake).

A step whose hard QP (14)/(15) the controller did not solve (a fallback step) is re-posed
here from its inputs alone, without the controller's code: the states of the window are
variables tied by the augmented dynamics (11)

    x_f[p+1] = Ā x_f[p] + B̄ (u_f[p]ᵀ λ_f[p] + λ̃_f[p]),   x_f[0] = x_f[k] - [g_f, 0]

with ``λ_f[p] ≥ 0, 1ᵀλ_f[p] = 1`` (p = 0..P), the step's constraint rows ``hᵀq[k+p] + e ≤
0`` (p = 1..P, absolute positions) and the joint limits, and the least-norm auxiliary input
``min Σ λ̃²`` as objective (so the answer also says how large a λ̃ the step needs). It is
solved with Drake's ``ClarabelSolver`` (interior point, conic; not the DAQP active set of the
controller's fast path) and the answer is *verified*: the returned inputs are rolled out
through the dynamics again and every row is checked, because a solver's "solved" alone is
not trusted (issue 8: the Clarabel backend reported solved plans that broke rows).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram, SolutionResult

#: Row tolerance of the verification (the project's "meets every row within 1e-6").
ROW_TOL = 1e-6
#: λ̃ is a variable in units of this (the needed λ̃ reach 1e3-1e5 through B̄ ~ 1e-4).
AUX_SCALE = 1e3


@dataclass(frozen=True)
class Feasibility:
    """Answer of :func:`hard_step_feasibility`.

    Attributes:
        verdict: ``"feasible"`` (solved and verified), ``"infeasible"`` (Clarabel's
            certificate), ``"unverified"`` (solved but the roll-out breaks a row by more
            than :data:`ROW_TOL`) or ``"failed"`` (any other solver result).
        max_violation: Largest row or simplex violation of the verified roll-out.
        max_aux: Largest |λ̃| of the least-norm solution (NaN unless solved).
        solver_result: Drake's ``SolutionResult`` name.
    """

    verdict: str
    max_violation: float
    max_aux: float
    solver_result: str


def hard_step_feasibility(
    A_d: np.ndarray,
    B_d: np.ndarray,
    x: np.ndarray,
    R: np.ndarray,
    u: np.ndarray,
    goal: np.ndarray,
    normals: np.ndarray,
    offsets: np.ndarray,
    active: np.ndarray,
    *,
    position_limits: np.ndarray | None = None,
    velocity_limits: np.ndarray | None = None,
) -> Feasibility:
    """Whether the hard QP of one MPC step has a feasible point (see the module docstring).

    Args:
        A_d: Ā (2, 2) of the reference table.
        B_d: B̄ (2,).
        x: State x[k] (F, 2) = [q, q̇], absolute.
        R: Reference window (P+1, F, D, 2) (used for its shape only: the constraints do not
            depend on it).
        u: Forcing window (P+1, F, D).
        goal: Goal (F,).
        normals: Constraint normals h (P, C, F) for steps k+1..k+P (absolute positions).
        offsets: Offsets e (P, C).
        active: Which rows are imposed (P, C).
        position_limits: Optional (F, 2) position limits.
        velocity_limits: Optional (F, 2) velocity limits.
    """
    P1, F, D = u.shape
    P = P1 - 1
    if R.shape[:3] != (P1, F, D) or x.shape != (F, 2):
        raise ValueError(f"R, u and x shapes disagree: {R.shape}, {u.shape}, {x.shape}")
    prog = MathematicalProgram()
    lam = prog.NewContinuousVariables(F * P1 * D, "lam").reshape(F, P1, D)
    w = prog.NewContinuousVariables(F * P1, "aux").reshape(F, P1)
    X = prog.NewContinuousVariables(F * P * 2, "x").reshape(F, P, 2)
    prog.AddBoundingBoxConstraint(0.0, np.inf, lam.ravel())
    for f in range(F):
        for p in range(P1):
            prog.AddLinearEqualityConstraint(np.ones((1, D)), [1.0], lam[f, p])
    xs = x.astype(float).copy()
    xs[:, 0] -= goal
    for f in range(F):
        prev = None
        for p in range(P):
            # x[p+1] - Ā x[p] - B̄ (u[p]ᵀλ[p] + s w[p]) = 0 (x[0] fixed)
            for i in range(2):
                coeffs = [1.0]
                variables = [X[f, p, i]]
                rhs = 0.0
                if prev is None:
                    rhs = float(A_d[i] @ xs[f])
                else:
                    coeffs += [-A_d[i, 0], -A_d[i, 1]]
                    variables += [prev[0], prev[1]]
                coeffs += list(-B_d[i] * u[p, f])
                variables += list(lam[f, p])
                coeffs.append(-B_d[i] * AUX_SCALE)
                variables.append(w[f, p])
                prog.AddLinearEqualityConstraint(np.array([coeffs]), [rhs], variables)
            prev = X[f, p]
    for p in range(P):
        for c in np.flatnonzero(active[p]):
            h = normals[p, c]
            bound = -offsets[p, c] - h @ goal
            prog.AddLinearConstraint(h[None, :], [-np.inf], [bound], X[:, p, 0])
    for limits, i in ((position_limits, 0), (velocity_limits, 1)):
        if limits is not None:
            lo = limits[:, 0] - (goal if i == 0 else 0.0)
            hi = limits[:, 1] - (goal if i == 0 else 0.0)
            for f in range(F):
                if np.isfinite(lo[f]) or np.isfinite(hi[f]):
                    prog.AddBoundingBoxConstraint(lo[f], hi[f], X[f, :, i])
    prog.AddQuadraticCost(2.0 * np.eye(F * P1), np.zeros(F * P1), w.ravel(), is_convex=True)
    result = ClarabelSolver().Solve(prog)
    name = result.get_solution_result().name
    if result.get_solution_result() == SolutionResult.kInfeasibleConstraints:
        return Feasibility("infeasible", np.nan, np.nan, name)
    if not result.is_success():
        return Feasibility("failed", np.nan, np.nan, name)
    lam_v = result.GetSolution(lam.ravel()).reshape(F, P1, D)
    aux_v = AUX_SCALE * result.GetSolution(w.ravel()).reshape(F, P1)
    violation = _rollout_violation(
        A_d, B_d, xs, u, lam_v, aux_v, goal, normals, offsets, active,
        position_limits, velocity_limits,
    )  # fmt: skip
    verdict = "feasible" if violation <= ROW_TOL else "unverified"
    return Feasibility(verdict, violation, float(np.max(np.abs(aux_v))), name)


def _rollout_violation(
    A_d, B_d, xs, u, lam, aux, goal, normals, offsets, active, position_limits, velocity_limits
) -> float:
    """Largest violation of the simplex, the rows and the limits by the rolled-out inputs."""
    worst = max(float(np.max(-lam)), float(np.max(np.abs(lam.sum(axis=-1) - 1.0))))
    state = xs.copy()
    for p in range(u.shape[0] - 1):
        drive = np.sum(u[p] * lam[:, p], axis=1) + aux[:, p]
        state = state @ A_d.T + drive[:, None] * B_d
        q = state[:, 0] + goal
        rows = active[p]
        if np.any(rows):
            worst = max(worst, float(np.max(normals[p, rows] @ q + offsets[p, rows])))
        for limits, value in ((position_limits, q), (velocity_limits, state[:, 1])):
            if limits is not None:
                over = np.maximum(limits[:, 0] - value, value - limits[:, 1])
                worst = max(worst, float(np.max(over)))
    return max(worst, 0.0)
