"""QP backends for the MPC and projector problems.

All backends solve the same problem class

    minimise    ½ zᵀ P z + qᵀ z
    subject to  l ≤ A z ≤ u,

with ``P`` (n, n) symmetric positive (semi)definite and ``A`` (m, n), both ``scipy.sparse``
(any format; converted to CSC), and ``l``/``u`` (m,) that may hold ``±inf``. Rows with
``l == u`` are equalities. ``P`` may be passed in full symmetric storage or as its upper
triangle only (the OSQP convention): a ``P`` without strictly-lower entries is read as the
upper triangle of a symmetric matrix.

Usage (one workspace per problem, kept across control steps)::

    solver = make_qp_solver("osqp")
    solver.setup(P, q, A, l, u)
    result = solver.solve()
    solver.update(q=q_new, u=u_new)     # values only, same sparsity pattern
    result = solver.solve()             # warm-started from the previous solution

The sparsity pattern (the stored entries of ``P`` and ``A``, explicit zeros included) is fixed
at ``setup``. To let a constraint appear and vanish between steps, reserve its entries with
explicit zeros and relax its bounds to ``±inf`` while inactive.

Failures never raise from ``solve``: a solver exception becomes ``QpStatus.FAILED`` with the
message in ``raw_status``. ``x`` is always finite: on a non-ok status it is the last ok
solution (or zeros if there is none yet) and ``objective`` is ``inf``.

Backends (``make_qp_solver`` names): ``"osqp"`` (:class:`OsqpBackend`, the ``osqp`` 1.x
package with a kept workspace), ``"daqp"`` (:class:`DaqpBackend`, dense dual active set, for
small problems), ``"mathprog"`` (:class:`~drake_dmp.mathprog.qp.MathProgBackend`, Drake
``MathematicalProgram`` + ``OsqpSolver``, the reference path) and ``"clarabel"``
(:class:`~drake_dmp.mathprog.qp.ClarabelBackend`, Drake's interior-point ``ClarabelSolver``,
the independent check). This module does not import pydrake; the last two live in
:mod:`drake_dmp.mathprog.qp` and are imported when asked for.
"""

from __future__ import annotations

import enum
import logging
import math
import time
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import scipy.sparse as sp

logger = logging.getLogger(__name__)

#: Finite stand-in for ±inf where a solver wants finite bounds (OSQP, DAQP); the one home.
INF_BOUND = 1e30


class QpStatus(enum.Enum):
    """Normalised solver status."""

    SOLVED = "solved"
    SOLVED_INACCURATE = "solved_inaccurate"
    INFEASIBLE = "infeasible"
    MAX_ITER = "max_iter"
    FAILED = "failed"


@dataclass
class QpResult:
    """Outcome of one ``solve``.

    Attributes:
        x: (n,) solution; always finite (last ok solution or zeros when not ``ok``).
        status: Normalised status.
        objective: ½ xᵀPx + qᵀx at ``x`` when ``ok``, ``inf`` otherwise.
        iterations: Solver iterations (0 if unknown).
        solve_ms: Wall time of the solve call in milliseconds (Python overhead included).
        raw_status: The solver's own status string, or the exception message.
    """

    x: np.ndarray
    status: QpStatus
    objective: float
    iterations: int
    solve_ms: float
    raw_status: str

    @property
    def ok(self) -> bool:
        """True when ``x`` is a solution (``SOLVED`` or ``SOLVED_INACCURATE``)."""
        return self.status in (QpStatus.SOLVED, QpStatus.SOLVED_INACCURATE)


class QpSolver(Protocol):
    """Interface shared by all backends."""

    def setup(
        self,
        P: sp.spmatrix,
        q: np.ndarray,
        A: sp.spmatrix,
        l: np.ndarray,  # noqa: E741
        u: np.ndarray,
    ) -> None:
        """Define the problem and fix the sparsity patterns of ``P`` and ``A``."""
        ...

    def update(
        self,
        *,
        q: np.ndarray | None = None,
        l: np.ndarray | None = None,  # noqa: E741
        u: np.ndarray | None = None,
        P: sp.spmatrix | None = None,
        A: sp.spmatrix | None = None,
    ) -> None:
        """Change values; new ``P``/``A`` must have the sparsity pattern given to ``setup``."""
        ...

    def solve(self) -> QpResult:
        """Solve, warm-started from the previous solution where the backend supports it."""
        ...


def _as_csc(M: Any, name: str) -> sp.csc_matrix:
    if not sp.issparse(M):
        raise TypeError(f"{name} must be a scipy.sparse matrix; got {type(M).__name__}")
    M = sp.csc_matrix(M, dtype=float, copy=True)
    M.sum_duplicates()
    M.sort_indices()
    return M


def _as_vec(v: Any, n: int, name: str, *, allow_inf: bool = False) -> np.ndarray:
    v = np.asarray(v, dtype=float).reshape(-1) if v is not None else v
    if v is None or v.shape != (n,):
        got = None if v is None else v.shape
        raise ValueError(f"{name} must have shape ({n},); got {got}")
    if np.isnan(v).any() or (not allow_inf and np.isinf(v).any()):
        raise ValueError(f"{name} must be {'non-NaN' if allow_inf else 'finite'}; got {v}")
    return v.copy()


class QpBackend:
    """Shared validation, bookkeeping and result construction."""

    name = "base"

    def __init__(self) -> None:
        self._n = -1
        self._x_good: np.ndarray | None = None
        self._contradiction: str | None = None
        self._bounds_pending = False

    # -- problem data ---------------------------------------------------------------------
    def setup(self, P, q, A, l, u) -> None:  # noqa: E741
        """See :class:`QpSolver`."""
        P = _as_csc(P, "P")
        A = _as_csc(A, "A")
        n = P.shape[1]
        if P.shape != (n, n):
            raise ValueError(f"P must be square; got shape {P.shape}")
        if A.shape[1] != n:
            raise ValueError(f"A must have {n} columns (P is {n}x{n}); got shape {A.shape}")
        m = A.shape[0]
        self._n, self._m = n, m
        self._P_pattern = (P.indptr.copy(), P.indices.copy())
        self._A_pattern = (A.indptr.copy(), A.indices.copy())
        cols = np.repeat(np.arange(n), np.diff(P.indptr))
        self._triu_only = not np.any(P.indices > cols)
        self._triu_mask = P.indices <= cols  # positions of P.data in the upper triangle
        self._P, self._A = P, A
        self._check_symmetric(P)
        self._q = _as_vec(q, n, "q")
        self._l = _as_vec(l, m, "l", allow_inf=True)
        self._u = _as_vec(u, m, "u", allow_inf=True)
        self._check_bounds(self._l, self._u)
        self._x_good = None
        self._contradiction: str | None = None
        self._bounds_pending = False
        self._setup_backend()

    def update(self, *, q=None, l=None, u=None, P=None, A=None) -> None:  # noqa: E741
        """See :class:`QpSolver`."""
        if self._n < 0:
            raise RuntimeError("update() called before setup()")
        changed = {}
        if q is not None:
            self._q = changed["q"] = _as_vec(q, self._n, "q")
        if l is not None:
            self._l = changed["l"] = _as_vec(l, self._m, "l", allow_inf=True)
        if u is not None:
            self._u = changed["u"] = _as_vec(u, self._m, "u", allow_inf=True)
        if l is not None or u is not None or self._bounds_pending:
            # contradictory bounds (l > u) are an infeasible problem, not a programming error:
            # keep them, report INFEASIBLE from solve(), and push them once they are consistent.
            self._contradiction = self._first_contradiction(self._l, self._u)
            changed.pop("l", None)
            changed.pop("u", None)
            self._bounds_pending = self._contradiction is not None
            if not self._bounds_pending:
                changed["l"], changed["u"] = self._l, self._u
        if P is not None:
            P = self._same_pattern(P, "P", self._P_pattern, (self._n, self._n))
            self._check_symmetric(P)
            self._P = changed["P"] = P
        if A is not None:
            self._A = changed["A"] = self._same_pattern(A, "A", self._A_pattern, (self._m, self._n))
        self._update_backend(changed)

    @staticmethod
    def _same_pattern(M, name, pattern, shape) -> sp.csc_matrix:
        M = _as_csc(M, name)
        if M.shape != shape:
            raise ValueError(f"{name} must keep the setup shape {shape}; got {M.shape}")
        indptr, indices = pattern
        if not (np.array_equal(M.indptr, indptr) and np.array_equal(M.indices, indices)):
            raise ValueError(
                f"{name} must keep the sparsity pattern given to setup ({len(indices)} stored "
                f"entries); got a different pattern ({M.nnz} stored entries). Reserve entries "
                "with explicit zeros, or call setup() again"
            )
        return M

    def _check_symmetric(self, P) -> None:
        if self._triu_only:
            return
        asym = abs(P - P.T)
        if asym.nnz and asym.max() > 1e-9 * max(1.0, abs(P).max()):
            raise ValueError(
                "P must be symmetric (full storage) or upper triangular (OSQP convention); "
                f"got max |P - Pᵀ| = {asym.max():.3g}"
            )

    @staticmethod
    def _first_contradiction(l, u) -> str | None:  # noqa: E741
        bad = np.flatnonzero(l > u)
        if bad.size:
            i = bad[0]
            return f"l[{i}] = {l[i]} > u[{i}] = {u[i]}"
        return None

    def _check_bounds(self, l, u) -> None:  # noqa: E741
        msg = self._first_contradiction(l, u)
        if msg is not None:
            raise ValueError(f"l must be <= u; got {msg}")

    def _P_full(self) -> sp.csc_matrix:
        """Full symmetric P in CSC."""
        if self._triu_only:
            return sp.csc_matrix(self._P + sp.triu(self._P, 1).T)
        return self._P

    def _P_triu(self) -> sp.csc_matrix:
        """Upper triangle of P with a pattern fixed by the setup pattern."""
        P = self._P
        mask = self._triu_mask
        cols = np.repeat(np.arange(self._n), np.diff(P.indptr))
        indptr = np.concatenate([[0], np.cumsum(np.bincount(cols[mask], minlength=self._n))])
        return sp.csc_matrix((P.data[mask], P.indices[mask], indptr), shape=P.shape)

    # -- results --------------------------------------------------------------------------
    def _result(self, x, status, iterations, t0, raw) -> QpResult:
        ms = (time.perf_counter() - t0) * 1e3
        if status in (QpStatus.SOLVED, QpStatus.SOLVED_INACCURATE):
            x = None if x is None else np.asarray(x, dtype=float).reshape(-1)
            if x is None or x.shape != (self._n,) or not np.all(np.isfinite(x)):
                status, raw = QpStatus.FAILED, f"{raw} (non-finite solution)"
        if status in (QpStatus.SOLVED, QpStatus.SOLVED_INACCURATE):
            x = x.copy()
            self._x_good = x
            obj = float(0.5 * x @ (self._P_full() @ x) + self._q @ x)
            return QpResult(x, status, obj, int(iterations), ms, raw)
        logger.debug("%s solve: %s (%s)", self.name, status.name, raw)
        fallback = self._x_good.copy() if self._x_good is not None else np.zeros(self._n)
        return QpResult(fallback, status, math.inf, int(iterations), ms, raw)

    def solve(self) -> QpResult:
        """See :class:`QpSolver`."""
        if self._n < 0:
            raise RuntimeError("solve() called before setup()")
        t0 = time.perf_counter()
        if self._contradiction is not None:
            return self._result(
                None, QpStatus.INFEASIBLE, 0, t0, f"contradictory bounds: {self._contradiction}"
            )
        try:
            return self._solve_backend(t0)
        except Exception as exc:  # a solver error must not escape into a simulation
            return self._result(None, QpStatus.FAILED, 0, t0, f"{type(exc).__name__}: {exc}")

    # -- backend hooks --------------------------------------------------------------------
    def _setup_backend(self) -> None:
        raise NotImplementedError

    def _update_backend(self, changed: dict) -> None:
        raise NotImplementedError

    def _solve_backend(self, t0: float) -> QpResult:
        raise NotImplementedError


class OsqpBackend(QpBackend):
    """The ``osqp`` 1.x package, one workspace kept across solves (warm start, polishing).

    Args:
        eps_abs: Absolute tolerance.
        eps_rel: Relative tolerance.
        max_iter: Iteration limit.
        polishing: Run OSQP's solution polishing (active-set refinement).
        warm_starting: Start from the previous primal/dual solution.
        **settings: Further OSQP 1.x settings (e.g. ``adaptive_rho_interval``, ``rho``).
    """

    name = "osqp"

    def __init__(
        self,
        *,
        eps_abs: float = 1e-7,
        eps_rel: float = 1e-7,
        max_iter: int = 20000,
        polishing: bool = True,
        warm_starting: bool = True,
        **settings: Any,
    ) -> None:
        super().__init__()
        self._settings = dict(
            eps_abs=eps_abs,
            eps_rel=eps_rel,
            max_iter=max_iter,
            polishing=polishing,
            warm_starting=warm_starting,
            verbose=False,
            **settings,
        )
        self._y_good: np.ndarray | None = None
        self._reset_warm = False

    def _setup_backend(self) -> None:
        import osqp

        self._osqp = osqp
        self._solver = osqp.OSQP()
        self._solver.setup(
            self._P_triu(),
            self._q,
            self._A,
            np.clip(self._l, -INF_BOUND, INF_BOUND),
            np.clip(self._u, -INF_BOUND, INF_BOUND),
            **self._settings,
        )
        self._y_good = None

    def _update_backend(self, changed: dict) -> None:
        kw = {}
        if "q" in changed:
            kw["q"] = self._q
        if "l" in changed or "u" in changed:
            kw["l"] = np.clip(self._l, -INF_BOUND, INF_BOUND)
            kw["u"] = np.clip(self._u, -INF_BOUND, INF_BOUND)
        if "P" in changed:
            kw["Px"] = self._P.data[self._triu_mask]
        if "A" in changed:
            kw["Ax"] = self._A.data
        if kw:
            self._solver.update(**kw)

    def _solve_backend(self, t0: float) -> QpResult:
        st = self._osqp.SolverStatus
        if self._reset_warm and self._settings["warm_starting"]:
            # after a failed solve the internal iterate is garbage: restart from the last
            # good solution (or cold).
            if self._x_good is not None and self._y_good is not None:
                self._solver.warm_start(x=self._x_good, y=self._y_good)
            else:
                self._solver.warm_start(x=np.zeros(self._n), y=np.zeros(self._m))
            self._reset_warm = False
        res = self._solver.solve(raise_error=False)
        code = res.info.status_val
        status = {
            st.OSQP_SOLVED: QpStatus.SOLVED,
            st.OSQP_SOLVED_INACCURATE: QpStatus.SOLVED_INACCURATE,
            st.OSQP_PRIMAL_INFEASIBLE: QpStatus.INFEASIBLE,
            st.OSQP_PRIMAL_INFEASIBLE_INACCURATE: QpStatus.INFEASIBLE,
            st.OSQP_MAX_ITER_REACHED: QpStatus.MAX_ITER,
            st.OSQP_TIME_LIMIT_REACHED: QpStatus.MAX_ITER,
        }.get(code, QpStatus.FAILED)
        out = self._result(res.x, status, res.info.iter, t0, str(res.info.status))
        if out.ok:
            self._y_good = np.array(res.y, dtype=float)
        else:
            self._reset_warm = True
        return out


class DaqpBackend(QpBackend):
    """DAQP (dense dual active-set), workspace and active set kept across solves.

    Requires ``P`` positive definite (DAQP regularises a singular ``P`` proximally, see
    ``eps_prox``). Dense: meant for small problems (tens of variables). A solve of the kept
    model that fails from the working set of an earlier solve is repeated once, cold and
    one-shot (``daqp.solve``), before a failure is reported (``raw_status`` then says both
    exit flags).

    Args:
        primal_tol: Primal feasibility tolerance.
        iter_limit: Iteration limit.
        **settings: Further DAQP settings (``dual_tol``, ``eps_prox``, ...).
    """

    name = "daqp"

    def __init__(self, *, primal_tol: float = 1e-9, iter_limit: int = 10000, **settings: Any):
        super().__init__()
        self._settings = dict(primal_tol=primal_tol, iter_limit=iter_limit, **settings)

    def _sense(self) -> np.ndarray:
        return np.where(self._l == self._u, 5, 0).astype(np.intc)

    def _dense_data(self) -> tuple:
        """``(H, f, A, bupper, blower, sense)`` as DAQP takes them (dense, bounds clipped)."""
        return (
            np.ascontiguousarray(self._P_full().toarray()),
            self._q.copy(),
            np.ascontiguousarray(self._A.toarray()),
            np.clip(self._u, -INF_BOUND, INF_BOUND),
            np.clip(self._l, -INF_BOUND, INF_BOUND),
            self._sense(),
        )

    def _setup_backend(self) -> None:
        import daqp

        self._model = daqp.Model()
        self._eq = self._l == self._u
        flag = self._model.setup(*self._dense_data())
        flag = flag[0] if isinstance(flag, tuple) else flag
        if flag < 0:
            raise ValueError(f"DAQP setup failed with exitflag {flag} (is P positive definite?)")
        s = self._model.settings
        s.update(self._settings)
        self._model.settings = s
        self._needs_reset = False
        self._warm = False  # the first solve starts cold: nothing to retry

    def _update_backend(self, changed: dict) -> None:
        kw = {}
        if "q" in changed:
            kw["f"] = self._q.copy()
        if "l" in changed or "u" in changed:
            kw["bupper"] = np.clip(self._u, -INF_BOUND, INF_BOUND)
            kw["blower"] = np.clip(self._l, -INF_BOUND, INF_BOUND)
            eq = self._l == self._u
            if not np.array_equal(eq, self._eq):
                kw["sense"] = self._sense()
                self._eq = eq
        if "P" in changed:
            kw["H"] = np.ascontiguousarray(self._P_full().toarray())
        if "A" in changed:
            kw["A"] = np.ascontiguousarray(self._A.toarray())
        if kw:
            flag = self._model.update(**kw)
            flag = flag[0] if isinstance(flag, tuple) else flag
            if flag < 0:
                raise ValueError(f"DAQP update failed with exitflag {flag}")

    def _solve_backend(self, t0: float) -> QpResult:
        if self._needs_reset:  # drop a working set left by a failed solve
            self._model.update(sense=self._sense())
            self._needs_reset = False
            self._warm = False
        warm, self._warm = self._warm, True  # does the model start from a kept working set?
        x, _fval, flag, info = self._model.solve()
        iterations, raw = info.get("iterations", 0), f"exitflag {flag}"
        retried = flag not in (1, 2) and warm
        if retried:
            # the kept model failed: solve the same data once more, cold and one-shot. With
            # a singular P DAQP iterates proximally, and from a kept working set it may
            # cycle (exitflag -2) or run out of iterations (-4) on a feasible QP that the
            # cold one-shot solve solves (the sparse MPC QP: 41 of 3636 velocity-limited
            # steps failed so, 0 after the retry; tests/test_mpc_robust_sparse.py)
            import daqp

            x, _fval, flag, info = daqp.solve(*self._dense_data(), **self._settings)
            iterations += info.get("iterations", 0)
            raw = f"{raw}; cold retry: exitflag {flag}"
        status = {1: QpStatus.SOLVED, 2: QpStatus.SOLVED, -1: QpStatus.INFEASIBLE}.get(
            flag, QpStatus.MAX_ITER if flag == -4 else QpStatus.FAILED
        )
        out = self._result(x, status, iterations, t0, raw)
        self._needs_reset = not out.ok or retried  # drop the failed working set
        return out


_BACKENDS: dict[str, type[QpBackend]] = {
    "osqp": OsqpBackend,
    "daqp": DaqpBackend,
}
#: Backends through Drake's ``MathematicalProgram`` (:mod:`drake_dmp.mathprog.qp`), imported
#: when asked for so that this layer does not need pydrake.
DRAKE_BACKENDS = ("mathprog", "clarabel")


def make_qp_solver(name: str, **options: Any) -> QpSolver:
    """Create a backend by name.

    Args:
        name: One of ``"osqp"``, ``"daqp"``, ``"mathprog"``, ``"clarabel"``.
        **options: Keyword-only options of that backend's constructor.

    Returns:
        A fresh backend (call ``setup`` next).

    Raises:
        ValueError: If ``name`` is not a known backend.
    """
    if name in DRAKE_BACKENDS:
        from drake_dmp.mathprog.qp import DRAKE_BACKEND_CLASSES  # optional layer above

        return DRAKE_BACKEND_CLASSES[name](**options)
    if name not in _BACKENDS:
        names = sorted([*_BACKENDS, *DRAKE_BACKENDS])
        raise ValueError(f"name must be one of {names}; got {name!r}")
    return _BACKENDS[name](**options)
