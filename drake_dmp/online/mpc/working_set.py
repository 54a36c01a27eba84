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
with the kernel), :func:`working_set_solve` the same in numpy and :func:`working_set_iterate`
the kernel's loop of changes.
"""

from __future__ import annotations

import numpy as np

from drake_dmp.online.mpc.kernel_loops import shift_working_set
from drake_dmp.online.qp import INF_BOUND

#: Primal tolerance of the verification (rows at unit norm), DAQP's ``primal_tol`` here.
PRIMAL_TOL = 1e-9
#: Relative tolerance on a multiplier of the wrong sign (rounding of the KKT solve).
DUAL_TOL = 1e-10

# verification outcome per problem
VERIFIED, NOT_VERIFIED, SINGULAR = 1, 0, -1
#: Changes of the shifted working set tried (one constraint dropped or added each) before
#: the caller falls back to DAQP (closed-loop benchmark steps, one-DoF problems verified:
#: fig10 253 -> 269 of 280 and hand 4742 -> 4789 of 4800 with the shifted start and 8
#: changes, against the unshifted start and 4).
MAX_CHANGES = 8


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
) -> tuple[int, np.ndarray, np.ndarray, tuple[int, int] | None]:
    """One working-set solve in numpy: ``(status, y, new sense, change to try)``.

    ``lo``/``hi`` hold the ``n_b = len(lo) - len(A)`` simple bounds (lower 0 only) first;
    ``status`` is :data:`VERIFIED`, :data:`NOT_VERIFIED` or :data:`SINGULAR`. When not
    verified, the change is ``(index into sense, new value)``: the worst multiplier of the
    wrong sign dropped, else the worst violated bound or row added (as
    :func:`~drake_dmp.online.mpc.kernel_loops.working_set_kkt`).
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
    singular = SINGULAR, np.zeros(ny), np.zeros_like(sense), None
    try:
        L = np.linalg.cholesky(H[np.ix_(F_, F_)])
    except np.linalg.LinAlgError:
        return singular
    AF = A[np.ix_(act, F_)]
    Z = np.linalg.solve(L, AF.T)
    r = np.linalg.solve(L, -f[F_])
    mu = np.zeros(len(act))
    if len(act):
        Sg = Z.T @ Z
        try:
            Ls = np.linalg.cholesky(Sg)
        except np.linalg.LinAlgError:
            return singular
        if np.any(np.diag(Ls) ** 2 <= 1e-14 * (1.0 + np.abs(np.diag(Sg)))):
            return singular
        mu = np.linalg.solve(Ls.T, np.linalg.solve(Ls, Z.T @ r - b))
    y = np.zeros(ny)
    y[F_] = np.linalg.solve(L.T, r - Z @ mu)
    new = np.zeros_like(sense)
    scale = (np.abs(H * y).sum(axis=1) + np.abs(f)).max(initial=0.0)
    # dual: multipliers of the wrong sign (rows, then fixed bounds), worst one dropped
    side = gs[act]
    wrong = ((side == 1) & (mu < 0)) | ((side == 3) & (mu > 0))
    bad_rows = np.where(wrong, np.abs(mu) * np.abs(A[act]).sum(axis=1), 0.0) / (
        dual_tol * (1.0 + scale)
    )
    new[nly + act] = np.where(~wrong & (mu != 0), side, 0)
    c = np.flatnonzero(fixed[:nly])
    grad = f[c] + H[c] @ y + A[act][:, c].T @ mu
    mag_c = np.abs(f[c]) + np.abs(H[c] * y).sum(axis=1) + np.abs(A[act][:, c].T * mu).sum(axis=1)
    bad_bounds = np.where(grad < 0, -grad, 0.0) / (dual_tol * (mag_c + scale))
    new[c[grad > 0]] = 3
    bad = np.r_[bad_rows, bad_bounds]
    if np.any(bad > 1.0):
        return NOT_VERIFIED, y, np.zeros_like(sense), (int(np.r_[nly + act, c][np.argmax(bad)]), 0)
    # primal: violated bounds, then rows (upper, lower), worst one added
    free_b = np.flatnonzero(~fixed[:nly])
    inactive = np.setdiff1d(np.arange(m), act)
    v = A[inactive] @ y
    nrm = np.linalg.norm(A[inactive], axis=1)
    nrm = np.where(nrm > 0, nrm, 1.0)
    hi_g, lo_g = hi[nly:][inactive], lo[nly:][inactive]
    over = np.where(hi_g < INF_BOUND, (v - hi_g) / nrm, -np.inf)
    under = np.where(lo_g > -INF_BOUND, (lo_g - v) / nrm, -np.inf)
    viol = np.r_[-y[free_b], np.column_stack([over, under]).ravel()]
    where = np.r_[free_b, np.repeat(nly + inactive, 2)]
    sides = np.r_[np.full(free_b.size, 3), np.tile([1, 3], inactive.size)]
    if viol.size and viol.max() > primal_tol:
        i = int(np.argmax(viol))
        return NOT_VERIFIED, y, np.zeros_like(sense), (int(where[i]), int(sides[i]))
    return VERIFIED, y, new, None


def working_set_iterate(
    H: np.ndarray,
    f: np.ndarray,
    A: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    sense: np.ndarray,
    *,
    max_changes: int = MAX_CHANGES,
    layout: tuple[int, int, int] | None = None,
) -> tuple[int, np.ndarray, np.ndarray]:
    """The kernel's loop of :func:`working_set_solve`, in numpy: ``(status, y, new sense)``.

    ``sense`` as it is first; when that is not verified and ``layout = (Dm, n_sum, P)``
    (the kernel's rows, :func:`~drake_dmp.online.mpc.kernel_loops.shift_working_set`) is
    given, ``sense`` shifted by one step, with up to ``max_changes`` changes applied (without
    ``layout``: ``sense`` itself with the changes). Returns the last solve's result.
    """
    status, y, new, change = working_set_solve(H, f, A, lo, hi, np.asarray(sense))
    if status == VERIFIED:
        return status, y, new
    trial = np.array(sense, copy=True)
    if layout is not None:
        Dm, n_sum, P = layout
        nly = len(lo) - A.shape[0]
        shift_working_set(np.asarray(sense), trial, nly, Dm, n_sum, P, A.shape[0])
    for _ in range(max_changes + 1):
        status, y, new, change = working_set_solve(H, f, A, lo, hi, trial)
        if status != NOT_VERIFIED:
            break
        trial[change[0]] = change[1]
    return status, y, new
