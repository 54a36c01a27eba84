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
   point *is* its unique solution, the one DAQP returns (to rounding). The last working
   set is tried as it is first (the same step solved again); when that fails, it is
   shifted by one step along the window (the next step of a closed loop: step p takes
   step p+1's bounds and rows), then the worst multiplier of the wrong sign is dropped
   (else the worst violated constraint added) and the check repeated, up to
   ``MAX_CHANGES`` times; DoF still not verified are reported for the caller to solve
   with DAQP.

:func:`~drake_dmp.online.mpc.kernel_loops.kernel_solve` holds both steps as loops
(numba-compiled by :func:`~drake_dmp.compiled.compiled`); step 2 is also in numpy,
:func:`~drake_dmp.online.mpc.working_set.working_set_iterate` (the pure-numpy path the tests
compare with).
"""

from __future__ import annotations

import time

import numpy as np

from drake_dmp.compiled import compiled, read_only, writable
from drake_dmp.online.mpc.kernel_loops import (
    BATCH_HELPERS,
    KERNEL_HELPERS,
    kernel_batch,
    kernel_solve,
)
from drake_dmp.online.mpc.types import MpcSpec
from drake_dmp.online.mpc.working_set import DUAL_TOL, MAX_CHANGES, PRIMAL_TOL, VERIFIED
from drake_dmp.online.qp import INF_BOUND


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
        self.scratch = np.zeros((F, self.ny + m_max + 3, self.ny + m_max + 1))
        self._empty_vlim = np.zeros((F, 2))
        self._kernel = compiled(kernel_solve, KERNEL_HELPERS)
        self._batch = compiled(kernel_batch, BATCH_HELPERS)
        self._cold = {0: np.zeros((0, 0), dtype=np.intc)}  # no rows: all cold (solve_batch)
        self._layout_key = self._layout_val = None  # the last batches' layout (solve_batch)
        self._constants = (
            self.A_d, self.H, self.w, self.Hw, self.K, self.Hreg_y, self.freg_y,
            float(spec.kappa), self.n_sum, PRIMAL_TOL, DUAL_TOL, INF_BOUND, MAX_CHANGES,
        )  # fmt: skip
        self._outputs = (
            self.Hy, self.fy, self.A, self.lo, self.hi, self.scratch, self.Y, self.X,
            self.xfree, self.mu, self.sense_out, self.status,
        )  # fmt: skip
        # compile (or load) the kernel now, not in the first step of a simulation
        self.solve(
            np.zeros((F, 2)), np.zeros((P1, F, D, 2)), np.zeros((P1, F, D)),
            np.zeros(0, dtype=np.int64), np.zeros((F, P)), np.zeros((F, P)), None,
            self.sense_in[:0], with_pos=True, with_vel=False,
        )  # fmt: skip
        if self._batch is not None:
            no, cold = np.zeros(0, dtype=np.int64), self._cold[0]
            self._batch(
                np.zeros((F, 2)), read_only(np.zeros((P1, F, D, 2))),
                read_only(np.zeros((P1, F, D))), no,
                np.zeros((F, P)), np.zeros((F, P)), self._empty_vlim, no, no, no, cold, cold,
                *self._constants, self.sense_in[:0], *self._outputs, self.Y, self.X,
                np.zeros((F, P1, D + 1)), cold, cold,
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
        with_pos: bool | np.ndarray,
        with_vel: bool | np.ndarray,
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
            with_pos: Whether the problems have the position rows (per DoF (n,), or one
                for all).
            with_vel: Whether they have the velocity rows (likewise).

        Row i of :attr:`Y`, :attr:`X` (predicted states (P, 2)), :attr:`status`,
        :attr:`sense_out` (and of the data :attr:`Hy`, :attr:`fy`, :attr:`A`, :attr:`lo`,
        :attr:`hi`) is ``dofs[i]``'s.
        """
        kernel = self._kernel
        if kernel is None:
            return False
        xs, R, u, qlo, qhi = (writable(a) for a in (xs, R, u, qlo, qhi))
        n = dofs.shape[0]
        pos, vel = (
            a if isinstance(a, np.ndarray) and a.shape == (n,) and a.dtype == np.int64
            else np.full(n, int(a), dtype=np.int64)
            for a in (with_pos, with_vel)
        )  # fmt: skip
        kernel(
            xs, R, u, dofs, qlo, qhi, self._empty_vlim if vlim is None else writable(vlim),
            pos, vel, *self._constants, sense, *self._outputs,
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

    def solve_batch(self, batches, xs, R, u, qlo, qhi, vlim, ws, Y, X, G) -> tuple[list, float]:
        """:meth:`solve` for the condensed formulation, several kinds of DoF in one call.

        ``batches``: ``(kind, S, with_pos, with_vel)`` per kind of problem (at most two).
        The incoming working sets are the rows ``ws[("kernel", kind)][f]`` (an (F, nb)
        array per kind; all zeros: cold; absent: all cold); a DoF whose working set is
        verified optimal gets its ``Y[f]``, ``X[f]``, ``G[f]`` (Γ) and its row of a new array
        ``ws[("kernel", kind)]`` (the other rows: the incoming ones). Returns
        ``([(kind, f, batch row, n_rows), ...] of the DoF left for DAQP, ms)``
        (:meth:`daqp_rows`, :meth:`predicted` read the kernel's data of those rows; the
        caller writes their new working sets into the kind's array).
        """
        t0 = time.perf_counter()
        F = self.spec.F
        S_all, pos, vel, part, parts = self._layout(batches)
        n = S_all.size
        prevs, news = [], []
        for kind, _S, _i, nb in parts:
            prev = ws.get(("kernel", kind))
            if prev is None or prev.shape != (F, nb):
                prev = self._cold[nb]
            elif prev.dtype != np.intc or not prev.flags.c_contiguous:
                prev = np.ascontiguousarray(prev, dtype=np.intc)
            prevs.append(prev)
            news.append(np.empty((F, nb), dtype=np.intc))
        while len(prevs) < 2:
            prevs.append(self._cold[0])
            news.append(self._cold[0])
        xs, qlo, qhi = writable(xs), writable(qlo), writable(qhi)
        R, u = read_only(R), read_only(u)  # (the table's windows: views, not copies)
        n_left = self._batch(
            xs, R, u, S_all, qlo, qhi, self._empty_vlim if vlim is None else writable(vlim),
            pos, vel, part, *prevs, *self._constants, self.sense_in[:n], *self._outputs, Y, X,
            G, *news,
        )  # fmt: skip
        left = []
        for (kind, S, i, nb), new in zip(parts, news, strict=False):
            ws[("kernel", kind)] = new
            if n_left:
                bad = np.flatnonzero(self.status[i : i + S.size] != VERIFIED)
                left.extend((kind, int(S[j]), i + j, nb - self.nly) for j in bad)
        return left, (time.perf_counter() - t0) * 1e3

    def _layout(self, batches):
        """``(S_all, with_pos, with_vel, part, [(kind, S, first row, nb), ...])`` of the batches.

        ``part``: the index into the list of each row's batch. Kept while the batches are
        the same (the same S arrays: the caller's are cached while the constraint rows are
        unchanged).
        """
        key = self._layout_key
        if key is batches:
            return self._layout_val
        if (
            key is not None
            and len(key) == len(batches)
            and all(
                a[0] == b[0] and a[1] is b[1] and a[2] == b[2] and a[3] == b[3]
                for a, b in zip(key, batches, strict=True)
            )
        ):
            return self._layout_val
        if len(batches) > 2:
            raise ValueError(f"batches must hold at most 2 kinds of problem; got {len(batches)}")
        S_all = np.concatenate([S for _k, S, _p, _v in batches]).astype(np.int64)
        pos = np.concatenate([np.full(S.size, int(p), dtype=np.int64) for _k, S, p, _v in batches])
        vel = np.concatenate([np.full(S.size, int(v), dtype=np.int64) for _k, S, _p, v in batches])
        part = np.concatenate(
            [np.full(b[1].size, j, dtype=np.int64) for j, b in enumerate(batches)]
        )
        parts, i = [], 0
        for kind, S, with_pos, with_vel in batches:
            nb = self.nly + self.n_rows(with_pos, with_vel)
            parts.append((kind, S, i, nb))
            self._cold.setdefault(nb, np.zeros((0, nb), dtype=np.intc))
            i += S.size
        self._layout_key = batches
        self._layout_val = (S_all, pos, vel, part, parts)
        return self._layout_val
