"""Learning one DoF: the constrained nonlinear least squares (6) subject to (5).

For one DoF with D demonstrations sampled at the phases ``s`` (M,), normalised time
(τ = 1), the acceleration residual of demonstration d is
``r_d = α q̄_d + β q̄'_d + Φ(c, σ) w_d - q̄''_d`` and the objective is ``½ Σ_d ‖r_d‖²``.

The weights enter linearly, so we solve it by *variable projection* (Golub & Pereyra):
for given basis parameters ``p = (c, σ)`` the D weight vectors are the least-squares
solution, and the reduced objective ``f(p)`` has the exact gradient
``∂f/∂p = Σ_d r_dᵀ (∂Φ/∂p) w_d`` (the weights are stationary). SLSQP then handles the
2N basis parameters under the linear constraints (5). The fixed basis (equidistant
centres, widths on the constraint) is the feasible start and the fallback: the returned
objective is never worse than it.

Conditioning (our addition): the weights solve a ridge-regularised least squares,
``min ‖Φ w_d - y_d‖² + λ ‖w_d‖²`` with ``λ = ρ ‖Φ₀‖_F² / N`` (``ρ = DmpConfig.ridge``,
Φ₀ the fixed-basis matrix of the problem, held constant during the optimisation), and the
reduced objective includes ``½ λ Σ_d ‖w_d‖²``; the gradient formula is unchanged because the
weights are still stationary. Without it the optimiser may pile centres at the minimum
spacing Δc, where neighbouring Gaussians are nearly collinear and the weights grow to
10⁴-10⁷ times the forcing values while cancelling each other (LASA, N = 5-15).
``objective`` reports the plain
residual (6); ``condition_number`` the 2-norm condition number of Φ at the result.

The optional *trajectory refinement* minimises the integrated position error instead,
``½ Σ_d ‖q_d(x̄_d(0); w_d, p) - q̄_d‖²``. The reproduced positions are affine in the
weights, ``q_d = q_free,d + L Φ_nodes(p) w_d`` with a fixed linear operator ``L`` (exact
propagation and Gauss-Legendre quadrature on a fine grid), so the same variable
projection applies.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.linalg
from scipy.linalg.lapack import dpotrf as _potrf
from scipy.linalg.lapack import dpotrs as _potrs

from drake_dmp.compiled import compiled
from drake_dmp.learning.fit_loops import feasibility_loops, reduced_objective_loops
from drake_dmp.learning.slsqp import minimize_linear
from drake_dmp.model.basis import (
    basis_jacobians,
    constraint_violation,
    fixed_basis,
    gaussian_basis,
    linear_constraints,
)
from drake_dmp.model.config import DmpConfig
from drake_dmp.model.dynamics import GL_NODES, GL_WEIGHTS, system_matrices

FEASIBILITY_TOL = 1e-9


class FitWarning(UserWarning):
    """The optimiser did not converge or could not improve on the fixed basis."""


@dataclass(frozen=True)
class DofFit:
    """Result of learning one DoF.

    Attributes:
        centers: Basis centres (N,).
        widths: Basis widths (N,).
        weights: One weight vector per demonstration (D, N).
        objective: Acceleration objective (6) at the returned parameters.
        fixed_objective: Objective (6) of the fixed-basis fit (the start).
        trajectory_objective: Position objective at the returned parameters, when refined.
        fixed_trajectory_objective: Position objective before refinement, when refined.
        status: Solver status message.
        success: Whether the solver reported convergence (or nothing was to be done).
        iterations: Solver iterations (accumulated over both stages).
        seconds: Wall time of the fit.
        method: ``"fixed"``, ``"optimized"`` or ``"refined"``.
        condition_number: 2-norm condition number of the basis matrix Φ at the samples
            (the matrix whose least squares gives the weights).
    """

    centers: np.ndarray
    widths: np.ndarray
    weights: np.ndarray
    objective: float
    fixed_objective: float
    trajectory_objective: float | None
    fixed_trajectory_objective: float | None
    status: str
    success: bool
    iterations: int
    seconds: float
    method: str
    condition_number: float = float("nan")


def _lstsq(phi: np.ndarray, y: np.ndarray, ridge: float = 0.0) -> np.ndarray:
    """Least squares ``argmin ‖Φ w - y‖² + ridge ‖w‖²`` (an augmented, stable lstsq)."""
    if ridge <= 0.0:
        return np.linalg.lstsq(phi, y, rcond=None)[0]
    n = phi.shape[1]
    augmented = np.vstack([phi, np.sqrt(ridge) * np.eye(n)])
    rhs = np.vstack([y, np.zeros((n, y.shape[1]))])
    return np.linalg.lstsq(augmented, rhs, rcond=None)[0]


def acceleration_targets(
    positions: np.ndarray, velocities: np.ndarray, accelerations: np.ndarray, config: DmpConfig
) -> np.ndarray:
    """Forcing values each demonstration needs: ``q̄'' - α q̄ - β q̄'`` as (M, D)."""
    return (accelerations - config.alpha * positions - config.beta * velocities).T


@dataclass(frozen=True)
class _Propagator:
    """Maps forcing values at quadrature nodes to positions at the samples (τ = 1)."""

    nodes: np.ndarray  # (S*3,) phases of the quadrature nodes
    L: np.ndarray  # (M, S*3) positions from forcing
    free: np.ndarray  # (M, 2) positions from the initial state [q, q']


@lru_cache(maxsize=16)
def _propagator(
    phase_key: tuple[float, ...], alpha: float, beta: float, substeps: int
) -> _Propagator:
    phase = np.asarray(phase_key)
    if not np.allclose(np.diff(phase), phase[1] - phase[0]):
        raise ValueError("trajectory refinement needs uniformly spaced phases")
    A, B = system_matrices(DmpConfig(alpha=alpha, beta=beta))
    h = (phase[1] - phase[0]) / substeps
    n_steps = (len(phase) - 1) * substeps
    Ad = scipy.linalg.expm(A * h)
    Gj = np.stack(
        [
            w * h * scipy.linalg.expm(A * h * (1 - th)) @ B
            for th, w in zip(GL_NODES, GL_WEIGHTS, strict=True)
        ]
    )
    powers = np.empty((n_steps + 1, 2))  # e1ᵀ Ad^l
    row = np.array([1.0, 0.0])
    for lag in range(n_steps + 1):
        powers[lag] = row
        row = row @ Ad
    coeff = powers[:n_steps] @ Gj.T  # (lags, 3): e1ᵀ Ad^lag Gj
    M = len(phase)
    L = np.zeros((M, n_steps, 3))
    for m in range(1, M):
        k = m * substeps
        L[m, :k] = coeff[k - 1 :: -1][:k]
    free = powers[::substeps][:M]
    t = phase[0] + h * np.arange(n_steps)
    nodes = (t[:, None] + h * GL_NODES[None, :]).ravel()
    return _Propagator(nodes=nodes, L=L.reshape(M, -1), free=free)


#: Smallest ridge, relative to ``trace(ΦᵀΦ)``, for which the optimisation solves the weights
#: by Cholesky on the normal equations (condition number below ~1e10, weights to ~1e-6
#: relative, the objective to second order); below it, or if Cholesky fails, the stable
#: augmented least squares :func:`_lstsq`.
NORMAL_EQUATIONS_MIN_RIDGE = 1e-10


class _Problem:
    """Reduced (variable projection) objective with its gradient, scaled by ``scale``.

    During the optimisation the weights come from the normal equations
    ``(ΦᵀΦ + λI) W = ΦᵀY`` (one 7x7 Cholesky instead of a QR of the (M+N, N) augmented
    matrix: the profile of issue 11 showed ``lstsq`` as the largest cost of a fit) when the
    ridge keeps them well conditioned (:data:`NORMAL_EQUATIONS_MIN_RIDGE`); the weights that
    are returned and reported always come from :func:`_lstsq`. The value of the last
    evaluated point is kept, so the optimiser's callback does not recompute it. With numba
    the acceleration problem (no operator) evaluates in one compiled call
    (:func:`~drake_dmp.learning.fit_loops.reduced_objective_loops`, the same arithmetic in
    loops), and in numpy where that kernel declines (a small ridge, a failed Cholesky).
    """

    def __init__(
        self, s_eval: np.ndarray, targets: np.ndarray, n_basis: int, operator: np.ndarray | None
    ):
        self.s_eval = s_eval
        self.targets = targets
        self.n = n_basis
        self.operator = operator
        self.scale = 1.0
        self.ridge = 0.0
        self._last: tuple[bytes, float] | None = None
        self._loops = compiled(reduced_objective_loops) if operator is None else None
        if self._loops is not None:
            self._s = np.ascontiguousarray(s_eval, dtype=float)
            self._targets_t = np.ascontiguousarray(np.asarray(targets, dtype=float).T)

    def set_ridge(self, p0: np.ndarray, relative: float) -> None:
        """Fix ``λ = relative ‖Φ(p0)‖_F² / N`` for this problem."""
        phi = self._basis(p0, with_jacobians=False)[0]
        self.ridge = relative * float(np.sum(phi * phi)) / self.n
        self._last = None

    def condition_number(self, p: np.ndarray) -> float:
        """2-norm condition number of Φ(p)."""
        return float(np.linalg.cond(self._basis(p, with_jacobians=False)[0]))

    def _basis(self, p: np.ndarray, with_jacobians: bool) -> tuple[np.ndarray, ...]:
        c, sig = p[: self.n], p[self.n :]
        if with_jacobians:
            mats = basis_jacobians(self.s_eval, c, sig)
        else:
            mats = (gaussian_basis(self.s_eval, c, sig),)
        if self.operator is not None:  # one product for Φ and both Jacobians
            stacked = self.operator @ np.hstack(mats)
            mats = tuple(np.hsplit(stacked, len(mats)))
        return mats

    def weights_and_residual(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Weights (N, D) by the stable augmented least squares, and the residual (M, D)."""
        phi = self._basis(p, with_jacobians=False)[0]
        w = _lstsq(phi, self.targets, self.ridge)
        return w, phi @ w - self.targets

    def _fast_weights(self, phi: np.ndarray) -> np.ndarray:
        """Weights of the optimisation: Cholesky on the normal equations, else :func:`_lstsq`."""
        gram = phi.T @ phi
        if self.ridge >= NORMAL_EQUATIONS_MIN_RIDGE * float(np.trace(gram)):
            gram.flat[:: self.n + 1] += self.ridge
            factor, info = _potrf(gram, lower=1)
            if info == 0:
                w, info = _potrs(factor, phi.T @ self.targets, lower=1)
                if info == 0:
                    return w
        return _lstsq(phi, self.targets, self.ridge)

    def _evaluate(self, p: np.ndarray, with_gradient: bool) -> tuple[float, np.ndarray | None]:
        if self._loops is not None:
            grad = np.empty(2 * self.n)
            f, ok = self._loops(
                self._s,
                np.ascontiguousarray(p, dtype=float),
                self._targets_t,
                self.ridge,
                NORMAL_EQUATIONS_MIN_RIDGE,
                grad,
                with_gradient,
            )
            if ok:
                self._last = (p.tobytes(), f)
                return f, (grad if with_gradient else None)
        mats = self._basis(p, with_jacobians=with_gradient)
        phi = mats[0]
        w = self._fast_weights(phi)
        r = phi @ w - self.targets
        f = 0.5 * (float(np.vdot(r, r)) + self.ridge * float(np.vdot(w, w)))
        self._last = (p.tobytes(), f)
        if not with_gradient:
            return f, None
        g = r @ w.T  # (M, N)
        grad = np.concatenate([np.sum(g * mats[1], axis=0), np.sum(g * mats[2], axis=0)])
        return f, grad

    def value(self, p: np.ndarray) -> float:
        """Reduced objective ``½ (‖r‖² + λ ‖w‖²)`` (the one minimised)."""
        if self._last is not None and self._last[0] == p.tobytes():
            return self._last[1]
        return self._evaluate(p, with_gradient=False)[0]

    def residual_value(self, p: np.ndarray) -> float:
        """Plain residual objective ``½ ‖r‖²`` (what is reported)."""
        _, r = self.weights_and_residual(p)
        return 0.5 * float(np.sum(r * r))

    def __call__(self, p: np.ndarray) -> tuple[float, np.ndarray]:
        f, grad = self._evaluate(p, with_gradient=True)
        return f / self.scale, grad / self.scale


def repair_parameters(p: np.ndarray, n: int, config: DmpConfig, n_samples: int) -> np.ndarray:
    """Push a nearly feasible point into (5): clip, order the centres, clip the widths."""
    c = np.clip(p[:n].copy(), 0.0, 1.0)
    for i in range(1, n):
        c[i] = max(c[i], c[i - 1] + config.delta_c)
    sig = np.clip(p[n:], config.width_floor(n_samples), config.sigma_hat * (1.0 - c))
    return np.concatenate([c, sig])


def check_fit(
    name: str,
    centers: np.ndarray,
    widths: np.ndarray,
    weights: np.ndarray,
    config: DmpConfig,
    n_samples: int,
) -> None:
    """Refuse to return a fit that violates (5) or has non-finite weights."""
    violation = constraint_violation(centers, widths, config, n_samples)
    if violation > FEASIBILITY_TOL:  # unreachable by construction; never return bad parameters
        raise RuntimeError(
            f"DoF '{name}': internal error, constraints (5) violated by {violation:.3g}"
        )
    if not np.all(np.isfinite(weights)):
        raise RuntimeError(f"DoF '{name}': non-finite weights; check the demonstrations")


def _consider_numpy(
    p: np.ndarray, G: np.ndarray, g: np.ndarray, n: int, config: DmpConfig, n_samples: int
) -> tuple[float, np.ndarray, float, float] | None:
    """``(violation, repaired, its violation, moved)`` of an iterate; None when not finite.

    The numpy twin of :func:`~drake_dmp.learning.fit_loops.feasibility_loops`.
    """
    if not np.all(np.isfinite(p)):
        return None
    repaired = repair_parameters(p, n, config, n_samples)
    moved = float(np.max(np.abs(repaired - p)))
    return float(np.max(G @ p - g)), repaired, float(np.max(G @ repaired - g)), moved


def _minimize(problem: _Problem, p0: np.ndarray, config: DmpConfig, n_samples: int, max_iter: int):
    """SLSQP from the feasible ``p0``; returns the best feasible point it visited.

    SLSQP iterates may leave the feasible set, and at its iteration limit the last iterate
    need not be the best one, so every iterate is repaired, checked against (5) and kept
    if it is the best so far. Never returns a point worse than ``p0``.
    """
    G, g = linear_constraints(problem.n, config, n_samples)
    f0 = problem.value(p0)
    problem.scale = f0 if f0 > 0 else 1.0
    best = [p0, f0]

    loops = compiled(feasibility_loops)
    floor = config.width_floor(n_samples)
    repaired = np.empty_like(p0)

    def consider(p: np.ndarray) -> None:
        if loops is None:
            check = _consider_numpy(p, G, g, problem.n, config, n_samples)
            if check is None:
                return
            violation, fixed, fixed_violation, moved = check
        else:
            violation, fixed_violation, moved = loops(
                p, config.sigma_hat, config.delta_c, floor, repaired
            )
            fixed = repaired
        if violation <= 0:
            f = problem.value(p)  # the iterate, just evaluated by SLSQP: kept, not recomputed
        else:
            if not fixed_violation <= FEASIBILITY_TOL:
                return
            # Iterates outside (5) by rounding only (most of them, on the width bound)
            # repair by ~1e-16; their value is that of the iterate to that order.
            f = problem.value(p) if moved <= 1e-13 else problem.value(fixed)
            p = fixed
        if f < best[1]:
            best[:] = [p.copy(), f]

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = minimize_linear(problem, p0, G, g, maxiter=max_iter, ftol=1e-12, callback=consider)
    consider(res.x)
    p, f = best
    return p, f, res, p is not p0


def fit_dof(
    positions: np.ndarray,
    velocities: np.ndarray,
    accelerations: np.ndarray,
    phase: np.ndarray,
    *,
    n_basis: int,
    config: DmpConfig,
    optimize_basis: bool = True,
    refine: bool = False,
    max_iter: int = 200,
    substeps: int = 2,
    name: str = "q0",
) -> DofFit:
    """Learn the shared basis and D weight vectors of one DoF.

    Args:
        positions: Shifted positions q̄ (D, M), ending at 0.
        velocities: q̄' with respect to normalised time (D, M).
        accelerations: q̄'' with respect to normalised time (D, M).
        phase: Phases of the samples (M,), from 0 to 1.
        n_basis: Number N of basis functions.
        config: Fixed parameters (α, β, ε, Δc, width floor).
        optimize_basis: Solve the NLP (6); otherwise keep the fixed basis (a linear fit).
        refine: After (6), minimise the reproduced position error (needs uniform phases).
        max_iter: Iteration limit of each SLSQP stage.
        substeps: Integration sub-steps per sample interval for the refinement (2 gives
            a relative error of 1e-8 against 32 for the narrowest admissible basis).
        name: DoF name used in messages.

    Returns:
        The fit; ``weights`` has shape (D, N).
    """
    start = time.perf_counter()
    M = len(phase)
    centers, widths = fixed_basis(n_basis, config, M)
    p0 = np.concatenate([centers, widths])
    targets = acceleration_targets(positions, velocities, accelerations, config)
    accel = _Problem(phase, targets, n_basis, None)
    accel.set_ridge(p0, config.ridge)
    fixed_objective = accel.residual_value(p0)
    p, objective, status, success, iterations, method = (
        p0,
        fixed_objective,
        "fixed basis",
        True,
        0,
        "fixed",
    )
    moving = bool(np.any(targets != 0))
    if optimize_basis and moving:
        p, objective, res, improved = _minimize(accel, p0, config, M, max_iter)
        status, success, iterations, method = (
            str(res.message),
            bool(res.success),
            int(res.nit),
            "optimized",
        )
        if not improved:
            warnings.warn(
                f"DoF '{name}': the basis optimisation returned no feasible improvement "
                f"(SLSQP: {res.message}); keeping the fixed basis",
                FitWarning,
                stacklevel=3,
            )
            method = "fixed"
    traj_obj = traj_obj0 = None
    if refine and moving:
        prop = _propagator(tuple(np.asarray(phase, float)), config.alpha, config.beta, substeps)
        x0 = np.stack([positions[:, 0], velocities[:, 0]], axis=1)  # (D, 2)
        traj_targets = (positions - x0 @ prop.free.T).T  # (M, D)
        traj = _Problem(prop.nodes, traj_targets, n_basis, prop.L)
        traj.set_ridge(p0, config.ridge)
        # The reproduced-motion landscape has poor local minima: start from both the
        # acceleration fit and the fixed basis and keep the better result.
        p_ref, traj_obj, res, improved = _minimize(traj, p, config, M, max_iter)
        iterations += int(res.nit)
        if method != "fixed":
            p_alt, obj_alt, res_alt, _ = _minimize(traj, p0, config, M, max_iter)
            iterations += int(res_alt.nit)
            if obj_alt < traj_obj:
                p_ref, traj_obj, res, improved = p_alt, obj_alt, res_alt, True
        traj_obj0 = traj.residual_value(p)
        if improved:
            p, method, status, success = p_ref, "refined", str(res.message), bool(res.success)
        else:
            warnings.warn(
                f"DoF '{name}': the trajectory refinement found no feasible improvement "
                f"(SLSQP: {res.message}); keeping the acceleration fit",
                FitWarning,
                stacklevel=3,
            )
    c, sig = p[:n_basis], p[n_basis:]
    solved = traj if method == "refined" else accel
    weights = solved.weights_and_residual(p)[0]
    objective = accel.residual_value(p)
    if traj_obj is not None:
        traj_obj = traj.residual_value(p)
    check_fit(name, c, sig, weights, config, M)
    return DofFit(
        centers=c,
        widths=sig,
        weights=weights.T.copy(),
        objective=objective,
        fixed_objective=fixed_objective,
        trajectory_objective=traj_obj,
        fixed_trajectory_objective=traj_obj0,
        status=status,
        success=success,
        iterations=iterations,
        seconds=time.perf_counter() - start,
        method=method,
        condition_number=solved.condition_number(p),
    )
