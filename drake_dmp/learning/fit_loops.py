"""Loops of the basis fit (:mod:`~drake_dmp.learning.fit`) for numba, with numpy twins there.

A DoF fit evaluates its reduced objective ~100 times and checks ~60 iterates against
(5); each evaluation in numpy is some fifteen calls on (M, N) = (100, 7) arrays, each
costing more in call overhead than in arithmetic (the profile of issue 11). The kernels
below do the same arithmetic in one compiled call each
(:func:`~drake_dmp.compiled.compiled`); :class:`~drake_dmp.learning.fit._Problem` and
``fit._consider_numpy`` are the numpy paths, which the tests compare with these
(``tests/test_fit_loops.py``) and which run when numba is off.

Notation as in :mod:`~drake_dmp.learning.fit`: phases ``s`` (M,), parameters
``p = [c; σ]`` (2N,), targets ``Y`` (M, D), ridge λ.
"""

from __future__ import annotations

import math

import numpy as np


def reduced_objective_loops(
    s: np.ndarray,
    p: np.ndarray,
    targets_t: np.ndarray,
    ridge: float,
    min_ridge: float,
    grad: np.ndarray,
    with_gradient: bool,
) -> tuple[float, bool]:
    """``(f, ok)``: the reduced objective at ``p``, its gradient written to ``grad`` (2N,).

    ``targets_t`` is Yᵀ (D, M), C-contiguous: every inner loop runs along the samples.
    The weights solve ``(ΦᵀΦ + λI) W = ΦᵀY`` by Cholesky, as ``_Problem._fast_weights``
    does when ``λ >= min_ridge trace(ΦᵀΦ)``. ``ok`` is False (and nothing is computed)
    when that condition fails or the factorisation breaks down: the caller then uses the
    numpy path with its stable least squares.
    """
    D, M = targets_t.shape
    N = len(p) // 2
    phi = np.empty((N, M))  # Φᵀ
    z = np.empty((N, M))
    for n in range(N):
        c, sig = p[n], p[N + n]
        for m in range(M):
            zz = (s[m] - c) / sig
            z[n, m] = zz
            phi[n, m] = math.exp(-0.5 * (zz * zz))
    gram = np.zeros((N, N))
    trace = 0.0
    for i in range(N):
        for j in range(i + 1):
            acc = 0.0
            for m in range(M):
                acc += phi[i, m] * phi[j, m]
            gram[i, j] = acc
        trace += gram[i, i]
    if not ridge >= min_ridge * trace:
        return 0.0, False
    for i in range(N):  # Cholesky, lower, in place
        gram[i, i] += ridge
        for j in range(i + 1):
            acc = gram[i, j]
            for k in range(j):
                acc -= gram[i, k] * gram[j, k]
            if i == j:
                if not acc > 0.0:
                    return 0.0, False
                gram[i, i] = math.sqrt(acc)
            else:
                gram[i, j] = acc / gram[j, j]
    w = np.zeros((D, N))  # Wᵀ
    for d in range(D):
        for n in range(N):
            acc = 0.0
            for m in range(M):
                acc += phi[n, m] * targets_t[d, m]
            w[d, n] = acc
        for i in range(N):  # L y = b, then Lᵀ x = y
            acc = w[d, i]
            for k in range(i):
                acc -= gram[i, k] * w[d, k]
            w[d, i] = acc / gram[i, i]
        for i in range(N - 1, -1, -1):
            acc = w[d, i]
            for k in range(i + 1, N):
                acc -= gram[k, i] * w[d, k]
            w[d, i] = acc / gram[i, i]
    r = np.empty((D, M))  # residual ᵀ
    rss = 0.0
    ww = 0.0
    for d in range(D):
        for m in range(M):
            r[d, m] = -targets_t[d, m]
        for n in range(N):
            wn = w[d, n]
            ww += wn * wn
            for m in range(M):
                r[d, m] += phi[n, m] * wn
        for m in range(M):
            rss += r[d, m] * r[d, m]
    f = 0.5 * (rss + ridge * ww)
    if with_gradient:
        g = np.zeros(M)
        for n in range(N):
            for m in range(M):
                g[m] = 0.0
            for d in range(D):
                wn = w[d, n]
                for m in range(M):
                    g[m] += r[d, m] * wn  # (r Wᵀ)[m, n]
            gc = 0.0
            gs = 0.0
            inv = 1.0 / p[N + n]
            for m in range(M):
                dc = g[m] * phi[n, m] * z[n, m] * inv  # ∂φ/∂c = φ (s - c) / σ²
                gc += dc
                gs += dc * z[n, m]  # ∂φ/∂σ = φ (s - c)² / σ³
            grad[n] = gc
            grad[N + n] = gs
    return f, True


def feasibility_loops(
    p: np.ndarray, sigma_hat: float, delta_c: float, floor: float, repaired: np.ndarray
) -> tuple[float, float, float]:
    """``(violation, repaired violation, moved)`` of ``p`` against (5) and the width floor.

    ``violation``: ``max(G p - g)`` of :func:`~drake_dmp.model.basis.linear_constraints`;
    ``repaired`` receives :func:`~drake_dmp.learning.fit.repair_parameters` of ``p``, with
    its violation and ``max|repaired - p|``. Rows as in ``linear_constraints``:
    ``σ + σ̂ c <= σ̂``, ``0 <= c <= 1``, ``σ >= floor``, ``c_n - c_{n+1} <= -Δc``. A
    non-finite ``p`` gives infinite violations (and leaves ``repaired`` as it was).
    """
    N = len(p) // 2
    for k in range(2 * N):
        if not math.isfinite(p[k]):
            return math.inf, math.inf, math.inf

    def violation(x: np.ndarray) -> float:
        worst = -np.inf
        for n in range(N):
            c, sig = x[n], x[N + n]
            worst = max(worst, sigma_hat * c + sig - sigma_hat, -c, c - 1.0, floor - sig)
            if n + 1 < N:
                worst = max(worst, c - x[n + 1] + delta_c)
        return worst

    for n in range(N):
        c = min(max(p[n], 0.0), 1.0)
        if n > 0:
            c = max(c, repaired[n - 1] + delta_c)
        repaired[n] = c
    moved = 0.0
    for n in range(N):
        repaired[N + n] = min(max(p[N + n], floor), sigma_hat * (1.0 - repaired[n]))
    for k in range(2 * N):
        moved = max(moved, abs(repaired[k] - p[k]))
    return violation(p), violation(repaired), moved
