"""A fast kernel for the one-DoF condensed QPs of :mod:`~drake_dmp.online.mpc.condensed`.

Per DoF the condensed QP in the reduced variables ``y`` (``ny = (P+1)(D-1) + (P+1)``:
``λ_1..λ_{D-1}`` per step, then ``λ̃`` per step) is

    minimise ½ yᵀ H y + fᵀ y   s.t.  y_λ ≥ 0,  S y ≤ 1,  lo ≤ U y ≤ hi

(simple bounds first, then the ``P+1`` rows ``Σ_{d<D} λ_d ≤ 1``, then the P position rows
and the P velocity rows, as :meth:`CondensedFormulation._solve_batch` lays them out).
This module solves many of them in one call, in two steps per DoF:

1. **Data without matrix products.** The predicted states depend on Γ only through the
   scalar drives ``s_j = μ_jᵀ γ_j``, so ``Z`` and ``Υ`` have the blocks
   ``w_{p,j} μ̂_c`` (``w_{p,j} = Ā^{p-1-j} B̄``, ``μ̂`` the column's forcing value, 1 for
   λ̃) and ``-R_p`` on the diagonal. With the constants ``K[j, j'] = Σ_p w_{p,j}ᵀ H
   w_{p,j'}`` and ``Hw_{p,j} = H w_{p,j}`` computed at construction, every entry of
   ``H = 2 ZᵀHZ + H_reg`` is a handful of flops: ``O(ny²)`` per DoF instead of the
   ``O(P ny²)`` product.
2. **The working set of the last step, verified.** The working set (``sense``, as DAQP
   reports it: 1 upper active, 3 lower active, 0 inactive) fixes which bounds and rows
   hold with equality; the equality-constrained QP is solved by a Cholesky factor of the
   free block of H and the Schur complement of the active rows, and the result is
   accepted only if it satisfies the KKT conditions of the whole problem: every bound
   and row within ``primal_tol`` (rows at unit norm, as DAQP sees them) and every
   multiplier of the right sign (up to rounding). The QP being strictly convex, such a
   point *is* its unique solution, the one DAQP returns (to rounding). DoF whose guess
   fails verification are reported (``ok`` False) for the caller to solve with DAQP.

:func:`kernel_solve` holds both steps as loops (numba-compiled by
:func:`~drake_dmp.online.compiled.compiled`); step 2 is in
:mod:`~drake_dmp.online.mpc.working_set`, as loops and in numpy
(:func:`~drake_dmp.online.mpc.working_set.working_set_solve`, the pure-numpy path the
tests compare with).
"""

from __future__ import annotations

import time

import numpy as np

from drake_dmp.online.compiled import compiled, writable
from drake_dmp.online.mpc.types import MpcSpec
from drake_dmp.online.mpc.working_set import (  # noqa: F401 (helpers of the compiled kernel)
    DUAL_TOL,
    PRIMAL_TOL,
    VERIFIED,
    gradient_scale,
    working_set_kkt,
)
from drake_dmp.online.qp import INF_BOUND

#: The module-level functions :func:`kernel_solve` calls (compiled along).
KERNEL_HELPERS = ("working_set_kkt", "gradient_scale")


class CondensedKernel:
    """The constants of :func:`kernel_solve` for one :class:`MpcSpec` and its workspaces.

    Args:
        spec: The controller's spec.
        Hreg_y: The constant part of H in the reduced variables (ny, ny) (ν, Tikhonov, ρ).
        freg_y: Its linear term (ny,).
    """

    def __init__(self, spec: MpcSpec, Hreg_y: np.ndarray, freg_y: np.ndarray) -> None:
        F, D, P = spec.F, spec.D, spec.P
        P1 = P + 1
        self.spec = spec
        self.Dm = D - 1
        self.nly = P1 * self.Dm
        self.ny = self.nly + P1
        self.n_sum = P1 if self.Dm > 0 else 0
        A_d = np.asarray(spec.A_d, dtype=float)
        H = np.asarray(spec.H, dtype=float)
        # w[p, j] = Ā^{p-1-j} B̄ for j < p (zero otherwise), p, j = 0..P
        w = np.zeros((P1, P1, 2))
        v = np.asarray(spec.B_d, dtype=float).copy()
        for i in range(P):
            for p in range(i + 1, P1):
                w[p, p - 1 - i] = v
            v = A_d @ v
        self.w = w
        self.Hw = np.einsum("ij,pkj->pki", H, w)
        self.K = np.einsum("pji,pki->jk", w, self.Hw)
        self.A_d = A_d
        self.H = H
        self.Hreg_y = np.ascontiguousarray(Hreg_y, dtype=float)
        self.freg_y = np.ascontiguousarray(freg_y, dtype=float)
        m_max = self.n_sum + 2 * P
        nb = self.nly + m_max
        # workspaces (rows of the batch; written by every call, never reallocated)
        self.Hy = np.zeros((F, self.ny, self.ny))
        self.fy = np.zeros((F, self.ny))
        self.A = np.zeros((F, m_max, self.ny))
        self.lo = np.zeros((F, nb))
        self.hi = np.zeros((F, nb))
        self.Y = np.zeros((F, self.ny))
        self.X = np.zeros((F, P, 2))
        self.xfree = np.zeros((F, P1, 2))  # free response x[k..k+P] (y = 0)
        self.mu = np.zeros((F, self.ny))  # μ̂ of each column
        step = np.r_[np.repeat(np.arange(P1), self.Dm), np.arange(P1)]
        self._w_col = w[1:, step, :]  # (P, ny, 2): w_{p, step(c)} (zero unless step(c) < p)
        self.sense_out = np.zeros((F, nb), dtype=np.intc)
        self.sense_in = np.zeros((F, nb), dtype=np.intc)  # the caller's staging area
        self.status = np.zeros(F, dtype=np.int64)
        self.scratch = np.zeros((F, self.ny, self.ny + m_max + 4))
        self._empty_vlim = np.zeros((F, 2))
        # compile (or load) the kernel now, not in the first step of a simulation
        self.solve(
            np.zeros((F, 2)), np.zeros((P1, F, D, 2)), np.zeros((P1, F, D)),
            np.zeros(0, dtype=np.int64), np.zeros((F, P)), np.zeros((F, P)), None,
            self.sense_in[:0], with_pos=True, with_vel=False,
        )  # fmt: skip

    def n_rows(self, with_pos: bool, with_vel: bool) -> int:
        """General rows of a problem: the sums, then P position and P velocity rows."""
        return self.n_sum + self.spec.P * (int(with_pos) + int(with_vel))

    def solve(
        self,
        xs: np.ndarray,
        R: np.ndarray,
        u: np.ndarray,
        dofs: np.ndarray,
        qlo: np.ndarray,
        qhi: np.ndarray,
        vlim: np.ndarray | None,
        sense: np.ndarray,
        *,
        with_pos: bool,
        with_vel: bool,
    ) -> bool:
        """Build and solve the one-DoF QPs of ``dofs``; False without numba (nothing done).

        Args:
            xs: Shifted states (F, 2).
            R: Reference window (P+1, F, D, 2), shifted.
            u: Forcing window (P+1, F, D).
            dofs: The DoF to solve (n,), int64.
            qlo: Lower position bounds (F, P), shifted (≤ -INF_BOUND: none).
            qhi: Upper position bounds (F, P).
            vlim: Velocity limits (F, 2), or None.
            sense: Incoming working sets (n, ny_bounds + m) (row i for ``dofs[i]``).
            with_pos: Whether the problems have the position rows.
            with_vel: Whether they have the velocity rows.

        Row i of :attr:`Y`, :attr:`X` (predicted states (P, 2)), :attr:`status`,
        :attr:`sense_out` (and of the data :attr:`Hy`, :attr:`fy`, :attr:`A`, :attr:`lo`,
        :attr:`hi`) is ``dofs[i]``'s.
        """
        kernel = compiled(kernel_solve, KERNEL_HELPERS)
        if kernel is None:
            return False
        xs, R, u, qlo, qhi = (writable(a) for a in (xs, R, u, qlo, qhi))
        kernel(
            xs, R, u, dofs, qlo, qhi, self._empty_vlim if vlim is None else writable(vlim),
            with_pos, with_vel, self.A_d, self.H, self.w, self.Hw, self.K,
            self.Hreg_y, self.freg_y, self.spec.kappa, self.n_sum, PRIMAL_TOL, DUAL_TOL,
            INF_BOUND, sense, self.Hy, self.fy, self.A, self.lo, self.hi, self.scratch,
            self.Y, self.X, self.xfree, self.mu, self.sense_out, self.status,
        )  # fmt: skip
        return True

    def predicted(self, i: int, y: np.ndarray) -> np.ndarray:
        """Predicted states x[k+1..k+P] (P, 2) of batch row i for another solution y."""
        return self.xfree[i, 1:] + np.einsum("pci,c->pi", self._w_col, self.mu[i] * y)

    def daqp_rows(self, i: int, m: int) -> tuple[np.ndarray, ...]:
        """Copies of batch row i's data ``(H, f, A, lo, hi)`` (m rows) for DAQP."""
        nb = self.nly + m
        return (
            self.Hy[i].copy(),
            self.fy[i].copy(),
            self.A[i, :m].copy(),
            self.lo[i, :nb].copy(),
            self.hi[i, :nb].copy(),
        )

    def solve_batch(
        self, kind, S, xs, R, u, qlo, qhi, vlim, ws, Y, X, *, with_pos, with_vel
    ) -> tuple[np.ndarray, float]:
        """:meth:`solve` for the condensed formulation: ``(rows left for DAQP, ms)``.

        The incoming working sets are ``ws[(kind, f)]`` (cold when absent); a DoF whose
        working set is verified optimal gets its ``Y[f]``, ``X[f]`` and new ``ws`` entry;
        the batch rows of the others are returned, untouched, for DAQP
        (:meth:`daqp_rows`, :meth:`predicted`).
        """
        t0 = time.perf_counter()
        nb = self.nly + self.n_rows(with_pos, with_vel)
        n = S.size
        sense = self.sense_in[:n, :nb]
        sense[:] = 0
        for i, f in enumerate(S.tolist()):
            w = ws.get((kind, f))
            if w is not None and len(w) == nb:
                sense[i] = w
        self.solve(xs, R, u, S, qlo, qhi, vlim, sense, with_pos=with_pos, with_vel=with_vel)
        ok = self.status[:n] == VERIFIED
        done = S[ok]
        Y[done] = self.Y[:n][ok]
        X[done] = self.X[:n][ok]
        for i in np.flatnonzero(ok).tolist():
            ws[(kind, int(S[i]))] = self.sense_out[i, :nb].copy()
        return np.flatnonzero(~ok), (time.perf_counter() - t0) * 1e3


def kernel_solve(
    xs, R, u, dofs, qlo, qhi, vlim, with_pos, with_vel, A_d, H, w, Hw, K, Hreg, freg,
    kappa, n_sum, primal_tol, dual_tol, inf_bound, sense, Hy, fy, A, lo, hi, scratch,
    Y, X, xfree_out, mu_out, sense_out, status,
):  # fmt: skip
    """Data and working-set solve of the one-DoF condensed QPs (loops; see the module)."""
    P1 = R.shape[0]
    P = P1 - 1
    D = R.shape[2]
    Dm = D - 1
    nly = P1 * Dm
    ny = nly + P1
    m = n_sum + P * (int(with_pos) + int(with_vel))
    h00, h01, h10, h11 = H[0, 0], H[0, 1], H[1, 0], H[1, 1]
    mu = np.empty(ny)  # μ̂ of each column
    step = np.empty(ny, dtype=np.int64)
    for j in range(P1):
        for d in range(Dm):
            step[j * Dm + d] = j
        step[nly + j] = j
    Mx = np.empty((P1, max(Dm, 1), 2))  # R_p[d] - R_p[D-1]
    e = np.zeros((P1, P1, max(Dm, 1)))
    MHM = np.zeros((P1, max(Dm, 1), max(Dm, 1)))
    free = np.empty((P1, 2))  # residual with y = 0
    xfree = np.empty((P1, 2))  # predicted state with y = 0
    for i in range(dofs.shape[0]):
        f = dofs[i]
        # ---- step 1: data
        z0, z1 = xs[f, 0], xs[f, 1]
        for p in range(P1):
            if p > 0:
                z0, z1 = A_d[0, 0] * z0 + A_d[0, 1] * z1, A_d[1, 0] * z0 + A_d[1, 1] * z1
            a0, a1 = z0, z1
            for j in range(p):
                a0 += w[p, j, 0] * u[j, f, Dm]
                a1 += w[p, j, 1] * u[j, f, Dm]
            xfree[p, 0], xfree[p, 1] = a0, a1
            free[p, 0], free[p, 1] = a0 - R[p, f, Dm, 0], a1 - R[p, f, Dm, 1]
            for d in range(Dm):
                Mx[p, d, 0] = R[p, f, d, 0] - R[p, f, Dm, 0]
                Mx[p, d, 1] = R[p, f, d, 1] - R[p, f, Dm, 1]
        for j in range(P1):
            for d in range(Dm):
                mu[j * Dm + d] = u[j, f, d] - u[j, f, Dm]
            mu[nly + j] = 1.0
        # e[p, j, d] = (R_p[d] - R_p[D-1])ᵀ H w_{p,j} (j < p), MHM[p] = MᵀHM of step p
        for p in range(P1):
            for j in range(p):
                for d in range(Dm):
                    e[p, j, d] = Mx[p, d, 0] * Hw[p, j, 0] + Mx[p, d, 1] * Hw[p, j, 1]
            for d in range(Dm):
                m0, m1 = Mx[p, d, 0], Mx[p, d, 1]
                for d2 in range(d, Dm):
                    n0, n1 = Mx[p, d2, 0], Mx[p, d2, 1]
                    MHM[p, d, d2] = m0 * (h00 * n0 + h01 * n1) + m1 * (h10 * n0 + h11 * n1)
        Hf = Hy[i]
        for j in range(P1):
            for j2 in range(j, P1):
                kj = K[j, j2]
                for d in range(Dm):  # λ_{j,d} × λ_{j2,d2}
                    c = j * Dm + d
                    kc = kj * mu[c]
                    for d2 in range(d if j2 == j else 0, Dm):
                        c2 = j2 * Dm + d2
                        v = kc * mu[c2]
                        if j2 > j:
                            v -= e[j2, j, d2] * mu[c]
                        else:
                            v += MHM[j, d, d2]
                        v = 2.0 * v + Hreg[c, c2]
                        Hf[c, c2] = v
                        Hf[c2, c] = v
                c2 = nly + j2  # λ̃_j × λ̃_{j2}
                v = 2.0 * kj + Hreg[nly + j, c2]
                Hf[nly + j, c2] = v
                Hf[c2, nly + j] = v
            for j2 in range(P1):  # λ_{j,d} × λ̃_{j2}
                c2 = nly + j2
                for d in range(Dm):
                    c = j * Dm + d
                    v = K[j, j2] * mu[c]
                    if j > j2:
                        v -= e[j, j2, d]
                    v = 2.0 * v + Hreg[c, c2]
                    Hf[c, c2] = v
                    Hf[c2, c] = v
        # linear term: 2 Σ_p freeᵀ H Z[p, c] + freg (+ κ on λ[k])
        for c in range(ny):
            j = step[c]
            g = 0.0
            for p in range(j + 1, P1):
                g += free[p, 0] * Hw[p, j, 0] + free[p, 1] * Hw[p, j, 1]
            v = g * mu[c]
            if c < nly:
                d = c - j * Dm
                m0, m1 = Mx[j, d, 0], Mx[j, d, 1]
                v -= free[j, 0] * (h00 * m0 + h01 * m1) + free[j, 1] * (h10 * m0 + h11 * m1)
            fy[i, c] = 2.0 * v + freg[c]
        if kappa != 0.0 and Dm > 0:
            a, b = xs[f, 0] - R[0, f, Dm, 0], xs[f, 1] - R[0, f, Dm, 1]
            dl = np.sqrt(a * a + b * b)
            for d in range(Dm):
                a, b = xs[f, 0] - R[0, f, d, 0], xs[f, 1] - R[0, f, d, 1]
                fy[i, d] += kappa * (np.sqrt(a * a + b * b) - dl)
        # rows: sums, positions, velocities; bounds (simple bounds first)
        Af = A[i]
        for r in range(m):
            for c in range(ny):
                Af[r, c] = 0.0
        for c in range(nly):
            lo[i, c] = 0.0
            hi[i, c] = inf_bound
        for r in range(n_sum):
            for d in range(Dm):
                Af[r, r * Dm + d] = 1.0
            lo[i, nly + r] = -inf_bound
            hi[i, nly + r] = 1.0
        r0 = n_sum
        for kind in range(2):
            if (kind == 0 and not with_pos) or (kind == 1 and not with_vel):
                continue
            for p in range(1, P1):
                r = r0 + p - 1
                for c in range(ny):
                    j = step[c]
                    if j < p:
                        Af[r, c] = w[p, j, kind] * mu[c]
                if kind == 0:
                    bl, bh = qlo[f, p - 1], qhi[f, p - 1]
                else:
                    bl, bh = vlim[f, 0], vlim[f, 1]
                lo[i, nly + r] = bl - xfree[p, kind]
                hi[i, nly + r] = bh - xfree[p, kind]
            r0 += P
        # ---- step 2: the working set of the last step, verified
        status[i] = working_set_kkt(
            Hf, fy[i], Af, lo[i], hi[i], nly, m, sense[i], primal_tol, dual_tol, inf_bound,
            scratch[i], Y[i], sense_out[i],
        )  # fmt: skip
        for p in range(P1):
            xfree_out[i, p, 0], xfree_out[i, p, 1] = xfree[p, 0], xfree[p, 1]
        for c in range(ny):
            mu_out[i, c] = mu[c]
        # predicted states x[k+1..k+P] = free response + Υ y
        for p in range(1, P1):
            a0, a1 = xfree[p, 0], xfree[p, 1]
            for c in range(ny):
                j = step[c]
                if j < p:
                    a0 += w[p, j, 0] * mu[c] * Y[i, c]
                    a1 += w[p, j, 1] * mu[c] * Y[i, c]
            X[i, p - 1, 0], X[i, p - 1, 1] = a0, a1
