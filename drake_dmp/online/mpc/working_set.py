"""The working-set solve of one convex QP and its KKT check (step 2 of :mod:`.kernel`).

For ``min ½ yᵀH y + fᵀy  s.t.  y_b ≥ 0 (the first n_b variables), lo ≤ A y ≤ hi`` (bounds
laid out as DAQP takes them: the n_b simple bounds first), a working set ``sense`` (1
upper active, 3 lower active, 0 inactive) fixes the active bounds at 0 and the active
rows at their bound. The equality-constrained QP is solved by the Cholesky factor of the
free block of H and the Schur complement of the active rows; the point is accepted only
if every inactive bound and row holds within ``primal_tol`` (rows at unit norm) and every
multiplier has its sign up to rounding (``dual_tol`` relative to the gradient's terms).
For a strictly convex QP that point is the unique solution.

:func:`working_set_kkt` is the loop version (compiled with the kernel),
:func:`working_set_solve` the same in numpy.
"""

from __future__ import annotations

import numpy as np

from drake_dmp.online.qp import INF_BOUND

#: Primal tolerance of the verification (rows at unit norm), DAQP's ``primal_tol`` here.
PRIMAL_TOL = 1e-9
#: Relative tolerance on a multiplier of the wrong sign (rounding of the KKT solve).
DUAL_TOL = 1e-10

# verification outcome per problem
VERIFIED, NOT_VERIFIED, SINGULAR = 1, 0, -1


def working_set_kkt(
    Hf, fv, Af, lo, hi, nly, m, sense, primal_tol, dual_tol, inf_bound, scratch, y, sense_out
):
    """Equality-constrained solve on ``sense`` and its KKT check (see the module)."""
    ny = Hf.shape[0]
    nb = nly + m
    # free variables and active rows
    idx = np.empty(ny, dtype=np.int64)
    nf = 0
    for c in range(ny):
        if c >= nly or sense[c] == 0:
            idx[nf] = c
            nf += 1
    act = np.empty(m, dtype=np.int64)
    bval = np.empty(m)
    g = 0
    for r in range(m):
        s = sense[nly + r]
        if s == 1 and hi[nly + r] < inf_bound:
            act[g] = r
            bval[g] = hi[nly + r]
            g += 1
        elif s == 3 and lo[nly + r] > -inf_bound:
            act[g] = r
            bval[g] = lo[nly + r]
            g += 1
    L = scratch[:, :ny]
    # Cholesky of the free block
    for a in range(nf):
        for b in range(a + 1):
            v = Hf[idx[a], idx[b]]
            for k in range(b):
                v -= L[a, k] * L[b, k]
            if a == b:
                if v <= 0.0:
                    return -1
                L[a, a] = np.sqrt(v)
            else:
                L[a, b] = v / L[b, b]
    # Z = L⁻¹ A_Gᵀ (nf, g) and r = L⁻¹ (-f)
    Z = scratch[:, ny : ny + m]
    rv = scratch[:, ny + m]
    for a in range(nf):
        v = -fv[idx[a]]
        for k in range(a):
            v -= L[a, k] * rv[k]
        rv[a] = v / L[a, a]
        for q in range(g):
            v = Af[act[q], idx[a]]
            for k in range(a):
                v -= L[a, k] * Z[k, q]
            Z[a, q] = v / L[a, a]
    mu = np.zeros(max(g, 1))
    if g > 0:
        Sg = np.empty((g, g))
        rhs = np.empty(g)
        for q in range(g):
            v = -bval[q]
            for k in range(nf):
                v += Z[k, q] * rv[k]
            rhs[q] = v
            for q2 in range(q + 1):
                v = 0.0
                for k in range(nf):
                    v += Z[k, q] * Z[k, q2]
                Sg[q, q2] = v
        # Cholesky of the Schur complement, then μ
        for a in range(g):
            for b in range(a + 1):
                v = Sg[a, b]
                for k in range(b):
                    v -= Sg[a, k] * Sg[b, k]
                if a == b:
                    if v <= 1e-14 * (1.0 + abs(Sg[a, a])):
                        return -1
                    Sg[a, a] = np.sqrt(v)
                else:
                    Sg[a, b] = v / Sg[b, b]
        for a in range(g):
            v = rhs[a]
            for k in range(a):
                v -= Sg[a, k] * mu[k]
            mu[a] = v / Sg[a, a]
        for a in range(g - 1, -1, -1):
            v = mu[a]
            for k in range(a + 1, g):
                v -= Sg[k, a] * mu[k]
            mu[a] = v / Sg[a, a]
    # y_F = L⁻ᵀ (r - Z μ)
    t = scratch[:, ny + m + 1]
    for a in range(nf):
        v = rv[a]
        for q in range(g):
            v -= Z[a, q] * mu[q]
        t[a] = v
    for a in range(nf - 1, -1, -1):
        v = t[a]
        for k in range(a + 1, nf):
            v -= L[k, a] * t[k]
        t[a] = v / L[a, a]
    for c in range(ny):
        y[c] = 0.0
    for a in range(nf):
        y[idx[a]] = t[a]
    # ---- KKT check; the new working set
    for c in range(nb):
        sense_out[c] = 0
    for c in range(nly):
        if sense[c] == 0 and y[c] < -primal_tol:
            return 0
    is_act = np.zeros(m, dtype=np.bool_)
    for q in range(g):
        r = act[q]
        is_act[r] = True
        s = sense[nly + r]
        if (s == 1 and mu[q] < 0.0) or (s == 3 and mu[q] > 0.0):
            # a multiplier of the wrong sign: only rounding may excuse it
            mag = 0.0
            for c in range(ny):
                mag += abs(Af[r, c])
            if abs(mu[q]) * mag > dual_tol * (1.0 + gradient_scale(Hf, fv, y)):
                return 0
        elif mu[q] != 0.0:
            sense_out[nly + r] = s
    for r in range(m):
        if is_act[r]:
            continue
        v = 0.0
        nrm = 0.0
        for c in range(ny):
            v += Af[r, c] * y[c]
            nrm += Af[r, c] * Af[r, c]
        nrm = np.sqrt(nrm) if nrm > 0.0 else 1.0
        if hi[nly + r] < inf_bound and (v - hi[nly + r]) / nrm > primal_tol:
            return 0
        if lo[nly + r] > -inf_bound and (lo[nly + r] - v) / nrm > primal_tol:
            return 0
    # multipliers of the fixed bounds: the gradient there, ≥ 0
    scale = -1.0
    for c in range(nly):
        if sense[c] == 0:
            continue
        v = fv[c]
        mag = abs(fv[c])
        for k in range(ny):
            v += Hf[c, k] * y[k]
            mag += abs(Hf[c, k] * y[k])
        for q in range(g):
            v += Af[act[q], c] * mu[q]
            mag += abs(Af[act[q], c] * mu[q])
        if v < 0.0:
            if scale < 0.0:
                scale = gradient_scale(Hf, fv, y)
            if -v > dual_tol * (mag + scale):
                return 0
        elif v > 0.0:
            sense_out[c] = 3
    return 1


def gradient_scale(Hf, fv, y):
    """Largest magnitude of the terms of the gradient ``H y + f`` (the rounding's scale)."""
    out = 0.0
    for c in range(Hf.shape[0]):
        v = abs(fv[c])
        for k in range(Hf.shape[0]):
            v += abs(Hf[c, k] * y[k])
        out = max(out, v)
    return out


def working_set_solve(
    H: np.ndarray,
    f: np.ndarray,
    A: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    sense: np.ndarray,
    *,
    primal_tol: float = PRIMAL_TOL,
    dual_tol: float = DUAL_TOL,
) -> tuple[int, np.ndarray, np.ndarray]:
    """Step 2 of the module for one problem in numpy: ``(status, y, new sense)``.

    ``lo``/``hi`` hold the ``n_b = len(lo) - len(A)`` simple bounds (lower 0 only) first;
    ``status`` is :data:`VERIFIED`, :data:`NOT_VERIFIED` or :data:`SINGULAR`.
    """
    m, ny = A.shape
    nly = len(lo) - m
    sense = np.asarray(sense)
    fixed = np.zeros(ny, dtype=bool)
    fixed[:nly] = sense[:nly] != 0
    gs = sense[nly:]
    up = (gs == 1) & (hi[nly:] < INF_BOUND)
    dn = (gs == 3) & (lo[nly:] > -INF_BOUND)
    act = np.flatnonzero(up | dn)
    b = np.where(up, hi[nly:], lo[nly:])[act]
    F_ = np.flatnonzero(~fixed)
    try:
        L = np.linalg.cholesky(H[np.ix_(F_, F_)])
    except np.linalg.LinAlgError:
        return SINGULAR, np.zeros(ny), np.zeros_like(sense)
    AF = A[np.ix_(act, F_)]
    Z = np.linalg.solve(L, AF.T)
    r = np.linalg.solve(L, -f[F_])
    mu = np.zeros(len(act))
    if len(act):
        Sg = Z.T @ Z
        try:
            Ls = np.linalg.cholesky(Sg)
        except np.linalg.LinAlgError:
            return SINGULAR, np.zeros(ny), np.zeros_like(sense)
        if np.any(np.diag(Ls) ** 2 <= 1e-14 * (1.0 + np.abs(np.diag(Sg)))):
            return SINGULAR, np.zeros(ny), np.zeros_like(sense)
        mu = np.linalg.solve(Ls.T, np.linalg.solve(Ls, Z.T @ r - b))
    y = np.zeros(ny)
    y[F_] = np.linalg.solve(L.T, r - Z @ mu)
    new = np.zeros_like(sense)
    grad_terms = np.abs(H * y).sum(axis=1) + np.abs(f)
    scale = grad_terms.max(initial=0.0)
    if np.any(y[:nly][~fixed[:nly]] < -primal_tol):
        return NOT_VERIFIED, y, new
    side = gs[act]
    wrong = ((side == 1) & (mu < 0)) | ((side == 3) & (mu > 0))
    mag = np.abs(A[act]).sum(axis=1)
    if np.any(wrong & (np.abs(mu) * mag > dual_tol * (1.0 + scale))):
        return NOT_VERIFIED, y, new
    new[nly + act] = np.where(~wrong & (mu != 0), side, 0)
    inactive = np.setdiff1d(np.arange(m), act)
    v = A[inactive] @ y
    nrm = np.linalg.norm(A[inactive], axis=1)
    nrm = np.where(nrm > 0, nrm, 1.0)
    hi_g, lo_g = hi[nly:][inactive], lo[nly:][inactive]
    if np.any((hi_g < INF_BOUND) & ((v - hi_g) / nrm > primal_tol)) or np.any(
        (lo_g > -INF_BOUND) & ((lo_g - v) / nrm > primal_tol)
    ):
        return NOT_VERIFIED, y, new
    c = np.flatnonzero(fixed[:nly])
    grad = f[c] + H[c] @ y + A[act][:, c].T @ mu
    mag_c = np.abs(f[c]) + np.abs(H[c] * y).sum(axis=1) + np.abs(A[act][:, c].T * mu).sum(axis=1)
    if np.any((grad < 0) & (-grad > dual_tol * (mag_c + scale))):
        return NOT_VERIFIED, y, new
    new[c[grad > 0]] = 3
    return VERIFIED, y, new
