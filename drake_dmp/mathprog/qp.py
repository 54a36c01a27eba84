"""QP backends through Drake's ``MathematicalProgram`` (the reference and check paths).

Same protocol as :mod:`drake_dmp.online.qp` (``make_qp_solver("mathprog" | "clarabel")``
returns these): :class:`MathProgBackend` (``OsqpSolver``) and :class:`ClarabelBackend`.

Rows with ``l == u`` are given to the program as a ``LinearEqualityConstraint`` (Clarabel's
zero cone), the others as one ``LinearConstraint``: Drake hands the rows of a
``LinearConstraint`` to Clarabel as two inequalities each, even when ``l == u``, which
leaves an interior point method no interior (measured on the MPC's dynamics rows: the
primal residual stalls at ~1e-4 and Clarabel stops with ``InsufficientProgress``).
"""

from __future__ import annotations

import contextlib
import logging
from typing import Any

import numpy as np
import osqp
import scipy.sparse as sp
from pydrake.solvers import ClarabelSolver, MathematicalProgram, OsqpSolver, SolverOptions

from drake_dmp.online.qp import QpBackend, QpResult, QpStatus


@contextlib.contextmanager
def _solver_quiet():
    """Drake's INFO log of a solve (``Clarabel returns InsufficientProgress``) kept out.

    The status is reported by the :class:`QpResult` (``raw_status``); at INFO, Drake's
    default handler printed one line per failed attempt, e.g. in every campaign worker.
    """
    log = logging.getLogger("drake")
    previous = log.level
    if log.getEffectiveLevel() < logging.WARNING:
        log.setLevel(logging.WARNING)
    try:
        yield
    finally:
        log.setLevel(previous)


class _DrakeBackend(QpBackend):
    """A Drake ``MathematicalProgram`` built once; coefficients updated in place."""

    _settings: dict[str, Any]  # solver option name -> value, set by each subclass

    def _solver_class(self) -> type:
        raise NotImplementedError

    def _make_solver(self):
        return self._solver_class()()

    def _options(self):
        opts = SolverOptions()
        solver_id = self._solver_class().id()
        for key, val in self._settings.items():
            opts.SetOption(solver_id, key, int(val) if isinstance(val, bool) else val)
        return opts

    def _setup_backend(self) -> None:
        self._prog = MathematicalProgram()
        self._z = self._prog.NewContinuousVariables(self._n, "z")
        self._cost = self._prog.AddQuadraticCost(
            self._P_full().toarray(), self._q, self._z, is_convex=True
        )
        self._eq = self._l == self._u  # fixed with the program; a change rebuilds it
        A = sp.csr_matrix(self._A)
        self._A_eq = A[self._eq]
        self._con_eq = self._prog.AddLinearEqualityConstraint(
            self._A_eq, self._u[self._eq], self._z
        )
        ineq = ~self._eq
        self._con = self._prog.AddLinearConstraint(A[ineq], self._l[ineq], self._u[ineq], self._z)
        self._drake_solver = self._make_solver()
        self._drake_options = self._options()

    def _update_backend(self, changed: dict) -> None:
        if ("l" in changed or "u" in changed) and not np.array_equal(self._l == self._u, self._eq):
            self._setup_backend()  # the split into equality and inequality rows changed
            return
        if "P" in changed or "q" in changed:
            Q = self._P_full().toarray() if "P" in changed else self._cost.evaluator().Q()
            self._cost.evaluator().UpdateCoefficients(Q, self._q, 0.0, is_convex=True)
        ineq = ~self._eq
        if "A" in changed:
            A = sp.csr_matrix(self._A)
            self._A_eq = A[self._eq]
            self._con_eq.evaluator().UpdateCoefficients(self._A_eq, self._u[self._eq])
            self._con.evaluator().UpdateCoefficients(A[ineq], self._l[ineq], self._u[ineq])
        elif "l" in changed or "u" in changed:
            self._con_eq.evaluator().UpdateCoefficients(self._A_eq, self._u[self._eq])
            self._con.evaluator().UpdateLowerBound(self._l[ineq])
            self._con.evaluator().UpdateUpperBound(self._u[ineq])

    def _map_status(self, result) -> tuple[QpStatus, str, int]:
        raise NotImplementedError

    def _solve_backend(self, t0: float) -> QpResult:
        guess = self._x_good if self._x_good is not None else np.zeros(self._n)
        with _solver_quiet():
            result = self._drake_solver.Solve(self._prog, guess, self._drake_options)
        status, raw, iters = self._map_status(result)
        return self._result(result.GetSolution(self._z), status, iters, t0, raw)


class MathProgBackend(_DrakeBackend):
    """Drake ``MathematicalProgram`` + ``OsqpSolver`` (the reference path).

    Drake re-runs the OSQP setup on every ``Solve``; the previous solution is passed as the
    initial guess.

    Args:
        eps_abs: Absolute tolerance.
        eps_rel: Relative tolerance.
        max_iter: Iteration limit.
        polishing: Run OSQP's solution polishing.
        **settings: Further OSQP 1.x option names, passed through ``SolverOptions``.
    """

    name = "mathprog"

    def __init__(
        self,
        *,
        eps_abs: float = 1e-7,
        eps_rel: float = 1e-7,
        max_iter: int = 20000,
        polishing: bool = True,
        **settings: Any,
    ) -> None:
        super().__init__()
        self._settings = dict(
            eps_abs=eps_abs, eps_rel=eps_rel, max_iter=max_iter, polishing=int(polishing)
        )
        self._settings.update(settings)

    def _solver_class(self) -> type:
        return OsqpSolver

    def _map_status(self, result):
        st = osqp.SolverStatus
        d = result.get_solver_details()
        code = d.status_val
        status = {
            int(st.OSQP_SOLVED): QpStatus.SOLVED,
            int(st.OSQP_SOLVED_INACCURATE): QpStatus.SOLVED_INACCURATE,
            int(st.OSQP_PRIMAL_INFEASIBLE): QpStatus.INFEASIBLE,
            int(st.OSQP_PRIMAL_INFEASIBLE_INACCURATE): QpStatus.INFEASIBLE,
            int(st.OSQP_MAX_ITER_REACHED): QpStatus.MAX_ITER,
            int(st.OSQP_TIME_LIMIT_REACHED): QpStatus.MAX_ITER,
        }.get(int(code), QpStatus.FAILED)
        return status, f"{result.get_solution_result().name} (osqp status_val {code})", d.iter


class ClarabelBackend(_DrakeBackend):
    """Drake ``ClarabelSolver`` (interior point) through ``MathematicalProgram``.

    The independent check for the OSQP/DAQP paths; no warm start (interior point).

    Objective normalisation: on the MPC's problems the objective ranges from ~1 (free
    motion) to ~1e9 (ν λ̃² with λ̃ ~ 300 against a limit), and Clarabel stalls
    (``InsufficientProgress``, rows missed by ~1e-3) when it is far above 1; divided by
    the magnitude of its optimum, every one of those problems solves (measured on the
    bench's fig10 and hand steps). The optimum is not known before the solve, so a solve
    that does not end ``Solved`` is repeated, at most ``retries`` times, with the objective
    divided by ``max(1, 10 |J(x)|)``, x the point of the previous attempt (a stalled
    point lies off the rows and below the optimum: measured 1/10 of it on the hand case).
    The tolerances then act on the normalised objective; ``objective`` and ``x`` are
    always those of the problem as given.

    Args:
        tol: Used for Clarabel's ``tol_gap_abs``, ``tol_gap_rel`` and ``tol_feas``.
        retries: Solves with a normalised objective after one that is not ``Solved``.
        **settings: Further Clarabel option names, passed through ``SolverOptions``.
    """

    name = "clarabel"

    def __init__(self, *, tol: float = 1e-10, retries: int = 3, **settings: Any) -> None:
        super().__init__()
        if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
            raise ValueError(f"retries must be a non-negative int; got {retries!r}")
        self._retries = retries
        self._settings = dict(tol_gap_abs=tol, tol_gap_rel=tol, tol_feas=tol)
        self._settings.update(settings)

    def _solver_class(self) -> type:
        return ClarabelSolver

    def _map_status(self, result):
        d = result.get_solver_details()
        raw = str(d.status)
        status = {
            "Solved": QpStatus.SOLVED,
            "AlmostSolved": QpStatus.SOLVED_INACCURATE,
            "PrimalInfeasible": QpStatus.INFEASIBLE,
            "AlmostPrimalInfeasible": QpStatus.INFEASIBLE,
            "MaxIterations": QpStatus.MAX_ITER,
            "MaxTime": QpStatus.MAX_ITER,
        }.get(raw, QpStatus.FAILED)
        return status, raw, d.iterations

    def _solve_backend(self, t0: float) -> QpResult:
        Q = self._cost.evaluator().Q()
        scale, used, iters, notes = 1.0, 1.0, 0, []
        try:
            for attempt in range(1 + self._retries):
                if attempt:
                    used = scale
                    self._cost.evaluator().UpdateCoefficients(
                        Q / scale, self._q / scale, 0.0, is_convex=True
                    )
                with _solver_quiet():
                    result = self._drake_solver.Solve(self._prog, None, self._drake_options)
                status, raw, n_it = self._map_status(result)
                iters += n_it
                x = np.asarray(result.GetSolution(self._z), dtype=float)
                if raw == "Solved" or not np.all(np.isfinite(x)):
                    break
                notes.append(raw)
                J = 0.5 * x @ (Q @ x) + self._q @ x
                scale = max(1.0, 10.0 * abs(float(J)))
        finally:
            if used != 1.0:
                self._cost.evaluator().UpdateCoefficients(Q, self._q, 0.0, is_convex=True)
        if notes:
            raw = f"{raw} (objective / {used:.3g}; before: {', '.join(notes)})"
        return self._result(x, status, iters, t0, raw)


#: ``make_qp_solver`` names of these backends.
DRAKE_BACKEND_CLASSES: dict[str, type[QpBackend]] = {
    "mathprog": MathProgBackend,
    "clarabel": ClarabelBackend,
}
