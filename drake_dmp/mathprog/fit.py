"""Learning one DoF through Drake's ``MathematicalProgram`` (the full-space NLP (6)).

The alternative to the variable projection of :mod:`drake_dmp.learning.fit`: all N(D + 2)
parameters ``x = (w_1, ..., w_D, c, σ)`` are decision variables of one program with the
objective (6), ``½ Σ_d ‖Φ(c, σ) w_d - y_d‖²`` (``y_d`` the forcing values the
demonstration needs), scaled by its value at the start, and the linear constraints (5)
plus the width floor on ``(c, σ)``. The cost is a Python function with an analytic
gradient: Drake calls it with floats (value only) or with ``AutoDiffXd`` arrays, for
which value and gradient are computed with numpy and returned as one ``AutoDiffXd``
whose derivatives are ``∇f @ ∂x`` (the chain rule through the solver's seed).

The start is the fixed basis with its least-squares weights (a feasible point), and the
fallback: the returned parameters always satisfy (5) (violation <= 1e-9) and their
objective is never worse than the fixed basis. SNOPT or IPOPT (both ship with Drake).
"""

from __future__ import annotations

import time
import warnings
from typing import Literal

import numpy as np
import scipy.linalg
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue
from pydrake.solvers import (
    IpoptSolver,
    MathematicalProgram,
    MathematicalProgramResult,
    SnoptSolver,
    SolverOptions,
)

from drake_dmp.learning.fit import (
    FEASIBILITY_TOL,
    DofFit,
    FitWarning,
    acceleration_targets,
    check_fit,
    repair_parameters,
)
from drake_dmp.model.basis import (
    basis_jacobians,
    fixed_basis,
    gaussian_basis,
    linear_constraints,
)
from drake_dmp.model.config import DmpConfig

Solver = Literal["snopt", "ipopt"]
SOLVERS = ("snopt", "ipopt")


class _FullObjective:
    """Objective (6) in the full variables with its analytic gradient, divided by ``scale``."""

    def __init__(self, phase: np.ndarray, targets: np.ndarray, n_basis: int, transform: np.ndarray):
        self.phase = phase
        self.targets = targets  # (M, D)
        self.n = n_basis
        self.d = targets.shape[1]
        self.transform = transform  # (N, N): w_d = T @ v_d for the solver's variables v_d
        self.scale = 1.0
        self.evaluations = 0

    def to_solver(self, weights: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Solver variables from weights (D, N) and ``p = [c; σ]``."""
        v = np.linalg.solve(self.transform, weights.T).T
        return np.concatenate([v.ravel(), p])

    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return weights (D, N), centres (N,), widths (N,) of a decision vector."""
        k = self.d * self.n
        w = x[:k].reshape(self.d, self.n) @ self.transform.T
        return w, x[k : k + self.n], x[k + self.n :]

    def unscaled(self, x: np.ndarray) -> float:
        """Objective (6), not scaled."""
        w, c, sig = self.split(x)
        r = gaussian_basis(self.phase, c, sig) @ w.T - self.targets
        return 0.5 * float(np.sum(r * r))

    def value_and_gradient(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        """Scaled objective and its gradient with respect to ``x``."""
        w, c, sig = self.split(x)
        phi, dc, ds = basis_jacobians(self.phase, c, sig)
        r = phi @ w.T - self.targets  # (M, D)
        g = r @ w  # (M, N): Σ_d r_{d,m} w_{d,n}
        grad = np.concatenate(
            [(r.T @ phi @ self.transform).ravel(), np.sum(g * dc, axis=0), np.sum(g * ds, axis=0)]
        )
        return 0.5 * float(np.sum(r * r)) / self.scale, grad / self.scale

    def __call__(self, x: np.ndarray):
        """Cost callback for Drake: float input gives a float, AutoDiffXd input an AutoDiffXd."""
        self.evaluations += 1
        if x.dtype == object:
            f, grad = self.value_and_gradient(ExtractValue(x).ravel())
            return AutoDiffXd(f, grad @ ExtractGradient(x))
        return self.unscaled(np.asarray(x, dtype=float)) / self.scale


def _solver_options(solver: Solver, max_iter: int) -> tuple[object, SolverOptions]:
    options = SolverOptions()
    if solver == "snopt":
        sid = SnoptSolver.id()
        options.SetOption(sid, "Major iterations limit", int(max_iter))
        options.SetOption(sid, "Iterations limit", int(max_iter) * 100)
        options.SetOption(sid, "Major optimality tolerance", 1e-10)
        options.SetOption(sid, "Major feasibility tolerance", 1e-10)
        options.SetOption(sid, "Minor feasibility tolerance", 1e-10)
        return SnoptSolver(), options
    sid = IpoptSolver.id()
    options.SetOption(sid, "max_iter", int(max_iter))
    options.SetOption(sid, "tol", 1e-10)
    options.SetOption(sid, "print_level", 0)
    return IpoptSolver(), options


def _run_solver(
    engine, prog: MathematicalProgram, x0: np.ndarray, options: SolverOptions
) -> MathematicalProgramResult:
    return engine.Solve(prog, x0, options)


def solver_status(solver: Solver, result: MathematicalProgramResult) -> str:
    """Readable status: the solution result plus SNOPT's info code or IPOPT's status."""
    text = str(result.get_solution_result()).split(".")[-1]
    details = result.get_solver_details()
    if solver == "snopt":
        return f"{text}, SNOPT info {details.info}"
    return f"{text}, IPOPT status {details.status} ({details.ConvertStatusToString()})"


def _solve(
    objective: _FullObjective,
    x0: np.ndarray,
    config: DmpConfig,
    n_samples: int,
    solver: Solver,
    max_iter: int,
) -> tuple[np.ndarray, float, str, bool, bool, int]:
    """Run the NLP; return (x, objective, status, success, improved, evaluations)."""
    n, k = objective.n, objective.d * objective.n
    f0 = objective.unscaled(x0)
    objective.scale = f0 if f0 > 0 else 1.0
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(len(x0), "x")
    prog.AddCost(objective, x)
    G, g = linear_constraints(n, config, n_samples)
    prog.AddLinearConstraint(G, np.full(len(g), -np.inf), g, x[k:])
    engine, options = _solver_options(solver, max_iter)
    if not engine.available() or not engine.enabled():
        raise RuntimeError(f"solver={solver!r} is not available in this Drake build")
    result = _run_solver(engine, prog, x0, options)
    status = solver_status(solver, result)
    success = bool(result.is_success())
    xs = np.asarray(result.GetSolution(x), dtype=float)
    if not np.all(np.isfinite(xs)):
        return x0, f0, status, success, False, objective.evaluations
    p = xs[k:]
    if np.max(G @ p - g) > 0:
        p = repair_parameters(p, n, config, n_samples)
        phi = gaussian_basis(objective.phase, p[:n], p[n:])  # weights for the repaired basis
        w = np.linalg.lstsq(phi, objective.targets, rcond=None)[0].T
        xs = objective.to_solver(w, p)
    if np.max(G @ p - g) > FEASIBILITY_TOL:
        return x0, f0, status, success, False, objective.evaluations
    f = objective.unscaled(xs)
    if not f <= f0:
        return x0, f0, status, success, False, objective.evaluations
    return xs, f, status, success, True, objective.evaluations


def fit_dof_mathprog(
    positions: np.ndarray,
    velocities: np.ndarray,
    accelerations: np.ndarray,
    phase: np.ndarray,
    *,
    n_basis: int,
    config: DmpConfig,
    solver: Solver = "snopt",
    max_iter: int = 500,
    precondition: bool = True,
    name: str = "q0",
) -> DofFit:
    """Learn the shared basis and D weight vectors of one DoF with a ``MathematicalProgram``.

    Same inputs and result as :func:`drake_dmp.learning.fit.fit_dof` with ``optimize_basis=True``,
    no refinement and ``DmpConfig.ridge = 0``: this NLP solves the plain (6), without the
    ridge term (``config.ridge`` is ignored).

    Args:
        positions: Shifted positions q̄ (D, M), ending at 0.
        velocities: q̄' with respect to normalised time (D, M).
        accelerations: q̄'' with respect to normalised time (D, M).
        phase: Phases of the samples (M,), from 0 to 1.
        n_basis: Number N of basis functions.
        config: Fixed parameters (α, β, ε, Δc, width floor).
        solver: ``"snopt"`` or ``"ipopt"``.
        max_iter: Major (SNOPT) or outer (IPOPT) iteration limit.
        precondition: Give the solver ``v_d = R0 w_d`` instead of ``w_d``, with
            ``Φ(c0, σ0) = Q0 R0`` at the fixed basis (a fixed linear change of variables;
            without it the weight block is as ill-conditioned as ``Φᵀ Φ``).
        name: DoF name used in messages.

    Returns:
        The fit; ``weights`` has shape (D, N); ``iterations`` counts cost evaluations
        (Drake does not report the solvers' iteration counts).

    Raises:
        ValueError: If ``solver`` is not one of ``"snopt"``, ``"ipopt"``.
        RuntimeError: If the solver is not available in this Drake build.
    """
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {SOLVERS}; got {solver!r}")
    start = time.perf_counter()
    M = len(phase)
    centers, widths = fixed_basis(n_basis, config, M)
    targets = acceleration_targets(positions, velocities, accelerations, config)
    phi0 = gaussian_basis(phase, centers, widths)
    w0 = np.linalg.lstsq(phi0, targets, rcond=None)[0].T  # (D, N)
    if precondition:  # Φ0 w = Q0 v: the weight block of the Hessian is I at the start
        transform = scipy.linalg.solve_triangular(np.linalg.qr(phi0, mode="r"), np.eye(n_basis))
    else:
        transform = np.eye(n_basis)
    objective = _FullObjective(np.asarray(phase, dtype=float), targets, n_basis, transform)
    x0 = objective.to_solver(w0, np.concatenate([centers, widths]))
    fixed_objective = objective.unscaled(x0)
    x, value, status, success, evaluations, method = (
        x0,
        fixed_objective,
        "fixed basis",
        True,
        0,
        "fixed",
    )
    if np.any(targets != 0):
        x, value, status, success, improved, evaluations = _solve(
            objective, x0, config, M, solver, max_iter
        )
        method = "optimized"
        if not improved:
            warnings.warn(
                f"DoF '{name}': the basis optimisation returned no feasible improvement "
                f"({solver.upper()}: {status}); keeping the fixed basis",
                FitWarning,
                stacklevel=2,
            )
            method = "fixed"
    weights, c, sig = objective.split(x)
    check_fit(name, c, sig, weights, config, M)
    return DofFit(
        centers=c.copy(),
        widths=sig.copy(),
        weights=weights.copy(),
        objective=value,
        fixed_objective=fixed_objective,
        trajectory_objective=None,
        fixed_trajectory_objective=None,
        status=status,
        success=success,
        iterations=evaluations,
        seconds=time.perf_counter() - start,
        method=method,
    )
