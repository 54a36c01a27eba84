"""The working-set solve of one convex QP and its KKT check (step 2 of :mod:`.kernel`).

For ``min ½ yᵀH y + fᵀy  s.t.  y_b ≥ 0 (the first n_b variables), lo ≤ A y ≤ hi`` (bounds
laid out as DAQP takes them: the n_b simple bounds first), a working set ``sense`` (1
upper active, 3 lower active, 0 inactive) fixes the active bounds at 0 and the active
rows at their bound. The equality-constrained QP is solved by the Cholesky factor of the
free block of H and the Schur complement of the active rows; the point is accepted only
if every inactive bound and row holds within ``primal_tol`` (rows at unit norm) and every
multiplier has its sign up to rounding (``dual_tol`` relative to the gradient's terms).
For a strictly convex QP that point is the unique solution.

:func:`~drake_dmp.online.mpc.kernel_loops.working_set_kkt` is the loop version (compiled
with the kernel), :func:`working_set_solve` the same in numpy.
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
