"""The compiled loop of the SOLVED check (:func:`~drake_dmp.online.mpc.checks.plan_worst`).

One pass over the plan instead of some twenty numpy calls on arrays of a few dozen
entries (the check runs on every solved step). Numba compiles :func:`plan_worst_loops`
(:func:`~drake_dmp.compiled.compiled`); without numba the same quantity is computed
in numpy (:func:`~drake_dmp.online.mpc.checks.plan_worst_numpy`), and the tests compare
the two. Shapes as in :mod:`drake_dmp.online.mpc.controller` (shifted positions).
"""

from __future__ import annotations

import numpy as np


def plan_worst_loops(Hc, Ec, act, G, X, goal, plim, vlim, D):
    """Largest violation of plan G with states X (see ``plan_worst``); inf if any is NaN.

    Like :func:`~drake_dmp.online.mpc.checks.plan_breaches`: the coupling rows at unit
    normals, the position and velocity limits, ``|1ᵀλ - 1|`` and ``-min λ``.

    ``plim``/``vlim``: position/velocity limits (F, 2), or (0, 2) when absent.
    """
    F = G.shape[0]
    P = X.shape[1]
    C = Hc.shape[1]
    worst = 0.0
    nan = False
    for p in range(P):
        for c in range(C):
            if not act[p, c]:
                continue
            s = 0.0
            n2 = 0.0
            for f in range(F):
                h = Hc[p, c, f]
                s += h * X[f, p, 0]
                n2 += h * h
            v = (s + Ec[p, c]) / (np.sqrt(n2) if n2 > 0.0 else 1.0)
            nan = nan or v != v
            worst = max(worst, v)
    if plim.shape[0] > 0:
        for f in range(F):
            for p in range(P):
                q = X[f, p, 0] + goal[f]
                v = max(plim[f, 0] - q, q - plim[f, 1])
                nan = nan or q != q
                worst = max(worst, v)
    if vlim.shape[0] > 0:
        for f in range(F):
            for p in range(P):
                qd = X[f, p, 1]
                v = max(vlim[f, 0] - qd, qd - vlim[f, 1])
                nan = nan or qd != qd
                worst = max(worst, v)
    for f in range(F):
        for p in range(P):
            nan = nan or X[f, p, 0] != X[f, p, 0] or X[f, p, 1] != X[f, p, 1]
        for p in range(G.shape[1]):
            nan = nan or G[f, p, D] != G[f, p, D]
            s = 0.0
            low = np.inf
            for d in range(D):
                lam = G[f, p, d]
                s += lam
                low = min(low, lam)
                nan = nan or lam != lam
            worst = max(worst, max(abs(s - 1.0), -low))
    return np.inf if nan else worst


#: The module-level functions :func:`step_outputs_loops` calls (compiled along).
OUTPUT_HELPERS = ("plan_worst_loops",)


def step_outputs_loops(
    Hc, Ec, act, G, X, goal, plim, vlim, D, xs, u, A_d, B_d,
    weights, aux, x_next, x_end, pred, plan,
):  # fmt: skip
    """The SOLVED check and a step's outputs from plan G in one pass: ``(worst, min λ)``.

    ``worst`` as :func:`plan_worst_loops`; the outputs (absolute positions) as
    :func:`~drake_dmp.online.mpc.step_outputs.step_outputs_numpy` computes them: the
    applied ``weights`` (F, D) and ``aux`` (F,), the next state and the planned
    ``x[k+1+P]`` (F, 2) (exact zero-order hold with the held drives ``u[k]ᵀλ[k] + λ̃[k]``
    and ``u[k+P]ᵀλ[k+P] + λ̃[k+P]``), ``pred`` (P, F, 2) and ``plan`` (P+1, F, D+1).
    """
    worst = plan_worst_loops(Hc, Ec, act, G, X, goal, plim, vlim, D)
    F = G.shape[0]
    P = X.shape[1]
    low = np.inf
    a00, a01, a10, a11 = A_d[0, 0], A_d[0, 1], A_d[1, 0], A_d[1, 1]
    b0, b1 = B_d[0], B_d[1]
    for f in range(F):
        for p in range(P + 1):
            for d in range(D + 1):
                plan[p, f, d] = G[f, p, d]
            for d in range(D):
                low = min(low, G[f, p, d])
        for p in range(P):
            pred[p, f, 0] = X[f, p, 0] + goal[f]
            pred[p, f, 1] = X[f, p, 1]
        s = u[0, f, 0] * G[f, 0, 0]
        weights[f, 0] = G[f, 0, 0]
        for d in range(1, D):
            weights[f, d] = G[f, 0, d]
            s += u[0, f, d] * G[f, 0, d]
        aux[f] = G[f, 0, D]
        s += G[f, 0, D]
        q, v = xs[f, 0], xs[f, 1]
        x_next[f, 0] = (q * a00 + v * a01) + s * b0 + goal[f]
        x_next[f, 1] = (q * a10 + v * a11) + s * b1
        s = u[P, f, 0] * G[f, P, 0]
        for d in range(1, D):
            s += u[P, f, d] * G[f, P, d]
        s += G[f, P, D]
        q, v = X[f, P - 1, 0], X[f, P - 1, 1]
        x_end[f, 0] = (q * a00 + v * a01) + s * b0 + goal[f]
        x_end[f, 1] = (q * a10 + v * a11) + s * b1
    return worst, low
