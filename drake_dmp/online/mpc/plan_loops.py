"""The compiled loop of the SOLVED check (:func:`~drake_dmp.online.mpc.checks.plan_worst`).

One pass over the plan instead of some twenty numpy calls on arrays of a few dozen
entries (the check runs on every solved step). Numba compiles :func:`plan_worst_loops`
(:func:`~drake_dmp.online.compiled.compiled`); without numba the same quantity is computed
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
