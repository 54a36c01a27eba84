"""QP backends through Drake's ``MathematicalProgram`` (the reference and check paths).

Same protocol as :mod:`drake_dmp.online.qp` (``make_qp_solver("mathprog" | "clarabel")``
returns these): :class:`MathProgBackend` (``OsqpSolver``) and :class:`ClarabelBackend`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import osqp
from pydrake.solvers import ClarabelSolver, MathematicalProgram, OsqpSolver, SolverOptions

from drake_dmp.online.qp import QpBackend, QpResult, QpStatus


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
        self._con = self._prog.AddLinearConstraint(self._A, self._l, self._u, self._z)
        self._drake_solver = self._make_solver()
        self._drake_options = self._options()

    def _update_backend(self, changed: dict) -> None:
        if "P" in changed or "q" in changed:
            Q = self._P_full().toarray() if "P" in changed else self._cost.evaluator().Q()
            self._cost.evaluator().UpdateCoefficients(Q, self._q, 0.0, is_convex=True)
        if "A" in changed:
            self._con.evaluator().UpdateCoefficients(self._A, self._l, self._u)
        elif "l" in changed or "u" in changed:
            self._con.evaluator().UpdateLowerBound(self._l)
            self._con.evaluator().UpdateUpperBound(self._u)

    def _map_status(self, result) -> tuple[QpStatus, str, int]:
        raise NotImplementedError

    def _solve_backend(self, t0: float) -> QpResult:
        guess = self._x_good if self._x_good is not None else np.zeros(self._n)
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

    Args:
        tol: Used for Clarabel's ``tol_gap_abs``, ``tol_gap_rel`` and ``tol_feas``.
        **settings: Further Clarabel option names, passed through ``SolverOptions``.
    """

    name = "clarabel"

    def __init__(self, *, tol: float = 1e-10, **settings: Any) -> None:
        super().__init__()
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


#: ``make_qp_solver`` names of these backends.
DRAKE_BACKEND_CLASSES: dict[str, type[QpBackend]] = {
    "mathprog": MathProgBackend,
    "clarabel": ClarabelBackend,
}
