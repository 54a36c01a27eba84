"""SLSQP under linear inequalities ``G p <= g``, driven without SciPy's per-iteration wrapper.

``scipy.optimize.minimize(method="SLSQP")`` runs Kraft's reverse-communication SLSQP
(``scipy.optimize._slsqplib.slsqp``) in a Python loop that wraps the objective in a
``ScalarFunction`` (copies, counters, a memoised Jacobian), evaluates the constraints
through lists of dicts and builds an ``OptimizeResult`` for every callback. For the
basis fits of :mod:`~drake_dmp.learning.fit` (14 variables, ~60 iterations, an objective
of ~30 µs) that wrapper cost more than the objective itself (the profile of issue 11).
:func:`minimize_linear` is the same loop for our case only (constant linear constraints,
no bounds, objective and gradient from one call): the same calls of the same solver
with the same arrays, so the iterates are those of :func:`scipy.optimize.minimize`
bit for bit (``tests/test_slsqp.py`` compares). The SLSQP entry point is private to
SciPy; with a SciPy whose ``slsqp`` has another signature (before 1.16) the call goes
to :func:`scipy.optimize.minimize` instead.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.optimize

#: SciPy's exit modes of SLSQP (``scipy.optimize._slsqp_py``).
EXIT_MODES = {
    0: "Optimization terminated successfully",
    2: "More equality constraints than independent variables",
    3: "More than 3*n iterations in LSQ subproblem",
    4: "Inequality constraints incompatible",
    5: "Singular matrix E in LSQ subproblem",
    6: "Singular matrix C in LSQ subproblem",
    7: "Rank-deficient equality constraint subproblem HFTI",
    8: "Positive directional derivative for linesearch",
    9: "Iteration limit reached",
}


@dataclass(frozen=True)
class SlsqpResult:
    """The fields of ``scipy.optimize.OptimizeResult`` that the fits use."""

    x: np.ndarray
    fun: float
    nit: int
    status: int
    message: str
    success: bool


def _direct_slsqp() -> Callable | None:
    """SciPy's reverse-communication ``slsqp`` with the state-dict signature (>= 1.16)."""
    try:
        from scipy.optimize._slsqplib import slsqp
    except ImportError:  # pragma: no cover - depends on the SciPy version
        return None
    major, minor = (int(x) for x in scipy.__version__.split(".")[:2])
    return slsqp if (major, minor) >= (1, 16) else None


def minimize_linear(
    fun: Callable[[np.ndarray], tuple[float, np.ndarray]],
    x0: np.ndarray,
    G: np.ndarray,
    g: np.ndarray,
    *,
    maxiter: int,
    ftol: float,
    callback: Callable[[np.ndarray], None] | None = None,
    direct: bool = True,
) -> SlsqpResult:
    """``minimize(fun, x0, jac=True, method="SLSQP")`` subject to ``G x <= g``.

    Args:
        fun: Objective and gradient at ``x`` (n,).
        x0: Start (n,).
        G: Constraint matrix (m, n).
        g: Right-hand side (m,).
        maxiter: Iteration limit.
        ftol: SLSQP's accuracy ``acc``.
        callback: Called with a copy of the iterate after every major iteration.
        direct: Use the direct loop when this SciPy has it; False: always
            :func:`scipy.optimize.minimize` (the reference the tests compare with).

    Returns:
        The result; ``x`` is SLSQP's last iterate.
    """
    slsqp = _direct_slsqp() if direct else None
    if slsqp is None:
        res = scipy.optimize.minimize(
            fun,
            x0,
            jac=True,
            method="SLSQP",
            constraints=[{"type": "ineq", "fun": lambda p: g - G @ p, "jac": lambda p: -G}],
            options={"maxiter": maxiter, "ftol": ftol},
            callback=None if callback is None else (lambda p: callback(p)),
        )
        return SlsqpResult(
            res.x, float(res.fun), int(res.nit), int(res.status), str(res.message), res.success
        )
    x = np.array(x0, dtype=float).reshape(-1)
    n, m = len(x), len(g)
    state = {
        "acc": ftol,
        "alpha": 0.0,
        "f0": 0.0,
        "gs": 0.0,
        "h1": 0.0,
        "h2": 0.0,
        "h3": 0.0,
        "h4": 0.0,
        "t": 0.0,
        "t0": 0.0,
        "tol": 10.0 * ftol,
        "exact": 0,
        "inconsistent": 0,
        "reset": 0,
        "iter": 0,
        "itermax": int(maxiter),
        "line": 0,
        "m": m,
        "meq": 0,
        "mode": 0,
        "n": n,
    }
    indices = np.zeros(max(m + 2 * n + 2, 1), dtype=np.int32)
    size = n * (n + 1) // 2 + 3 * m * n + 9 * m + 8 * n * n + 35 * n + 28  # SciPy's, meq = 0
    buffer = np.zeros(max(size, 1))
    bounds = np.full(n, np.nan)  # no bounds (NaN: unbounded for the C code)
    lower, upper = bounds.copy(), bounds.copy()
    mult = np.zeros(max(1, m + 2 * n + 2))
    C = np.asfortranarray(-np.asarray(G, dtype=float))
    d = np.asarray(g, dtype=float) - G @ x
    fx, grad = fun(x.copy())
    fx = float(fx)
    at = x.copy()  # where grad was computed
    previous = 0
    while True:
        slsqp(state, fx, grad, C, d, x, mult, lower, upper, buffer, indices)
        mode = state["mode"]
        if mode == 1:  # objective and constraints at the new x
            fx, grad = fun(x.copy())
            fx = float(fx)
            at = x.copy()
            d = np.asarray(g, dtype=float) - G @ x
        elif mode == -1 and not np.array_equal(at, x):  # pragma: no cover - SLSQP asks at x
            fx, grad = fun(x.copy())
            fx = float(fx)
            at = x.copy()
        if state["iter"] > previous and callback is not None:
            callback(x.copy())
        if abs(mode) != 1:
            break
        previous = state["iter"]
    mode = state["mode"]
    return SlsqpResult(
        x, fx, int(state["iter"]), int(mode), EXIT_MODES.get(mode, f"mode {mode}"), mode == 0
    )
