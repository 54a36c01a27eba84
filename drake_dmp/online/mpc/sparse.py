"""The sparse formulation of the MPC QP (14)/(15), on any :mod:`drake_dmp.online.qp` backend.

The predicted states are extra variables tied by the dynamics (11) as equality rows
(banded KKT); values are updated in a sparsity pattern fixed at construction. Without
coupling slots (C = 0) the F DoF are independent and are solved as F small QPs. Shapes as
in :mod:`drake_dmp.online.mpc.condensed`.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from drake_dmp.online.mpc.prediction import mu_vectors
from drake_dmp.online.mpc.types import MpcSpec
from drake_dmp.online.qp import QpStatus, make_qp_solver


class _SparseQp:
    """Index bookkeeping and value assembly of the sparse form of (14)/(15)."""

    def __init__(self, F, D, P, C, *, has_pos, has_vel, smoothing, nu, soft_penalty=None):
        self.F, self.D, self.P, self.C = F, D, P, C
        self.D1 = D + 1
        self.ng = (P + 1) * self.D1
        self.nf = self.ng + 2 * P
        self.soft = soft_penalty is not None
        self.smoothing, self.nu = smoothing, nu
        f = np.arange(F)
        # variable indices
        base = f[:, None, None] * self.nf
        self.i_gam = base + np.arange(P + 1)[None, :, None] * self.D1 + np.arange(self.D1)
        self.i_x = base + self.ng + np.arange(P)[None, :, None] * 2 + np.arange(2)
        n = F * self.nf
        lam = self.i_gam[..., :D]
        # ---- P pattern (upper triangle), in value order
        iu, ju = np.triu_indices(D)
        self._iu, self._ju = iu, ju
        rows = [lam[:, :, iu].ravel(), self.i_gam[..., D].ravel()]
        cols = [lam[:, :, ju].ravel(), self.i_gam[..., D].ravel()]
        hu, hv = np.triu_indices(2)
        self._hu, self._hv = hu, hv
        if P > 0:
            rows += [self.i_x[:, :, hu].ravel(), np.repeat(lam[:, 1:, :, None], 2, axis=3).ravel()]
            cols += [
                self.i_x[:, :, hv].ravel(),
                np.repeat(self.i_x[:, :, None, :], D, axis=2).ravel(),
            ]
            if smoothing > 0:
                rows.append(lam[:, :-1, :].ravel())
                cols.append(lam[:, 1:, :].ravel())
        # ---- A pattern, rows in blocks
        arows, acols = [], []
        r = 0
        # dynamics: x[p+1] - Ā x[p] - B̄ μ[p]ᵀ γ[p] = rhs, rows (F, P, 2)
        self.r_dyn = r + np.arange(F * P * 2).reshape(F, P, 2)
        r += F * P * 2
        if P > 0:
            arows.append(self.r_dyn.ravel())
            acols.append(self.i_x.ravel())  # identity on x[p+1]
            ar = np.repeat(self.r_dyn[:, 1:, :, None], 2, axis=3)  # (F, P-1, 2, 2)
            ac = np.repeat(self.i_x[:, :-1, None, :], 2, axis=2)
            arows.append(ar.ravel())
            acols.append(ac.ravel())
            arows.append(np.repeat(self.r_dyn[..., None], self.D1, axis=3).ravel())
            acols.append(np.repeat(self.i_gam[:, :-1, None, :], 2, axis=2).ravel())
        # simplex sums (F, P+1), non-negativity (F, P+1, D)
        self.r_sum = r + np.arange(F * (P + 1)).reshape(F, P + 1)
        r += F * (P + 1)
        arows.append(np.repeat(self.r_sum[..., None], D, axis=2).ravel())
        acols.append(lam.ravel())
        self.r_pos = r + np.arange(F * (P + 1) * D).reshape(F, P + 1, D)
        r += F * (P + 1) * D
        arows.append(self.r_pos.ravel())
        acols.append(lam.ravel())
        # limits (F, P) each
        soft_rows = []
        self.r_qlim = self.r_vlim = None
        if has_pos:
            self.r_qlim = r + np.arange(F * P).reshape(F, P)
            r += F * P
            arows.append(self.r_qlim.ravel())
            acols.append(self.i_x[..., 0].ravel())
            soft_rows.append(self.r_qlim.ravel())
        if has_vel:
            self.r_vlim = r + np.arange(F * P).reshape(F, P)
            r += F * P
            arows.append(self.r_vlim.ravel())
            acols.append(self.i_x[..., 1].ravel())  # velocity limits stay hard when soft
        # coupling (P, C) rows with F entries each
        self.r_cpl = r + np.arange(P * C).reshape(P, C)
        r += P * C
        if C > 0 and P > 0:
            arows.append(np.repeat(self.r_cpl[..., None], F, axis=2).ravel())
            acols.append(np.broadcast_to(self.i_x[:, :, 0].T[:, None, :], (P, C, F)).ravel())
            soft_rows.append(self.r_cpl.ravel())
        # soft slacks: one free variable per softened row, penalty soft_penalty/2 s²
        self.n_slack = 0
        if self.soft:
            srows = np.concatenate(soft_rows) if soft_rows else np.zeros(0, dtype=int)
            self.n_slack = len(srows)
            self.i_slack = n + np.arange(self.n_slack)
            arows.append(srows)
            acols.append(self.i_slack)
            rows.append(self.i_slack)
            cols.append(self.i_slack)
            self.soft_penalty = float(soft_penalty)
        self.n = n + self.n_slack
        self.m = r
        self._P_perm, self.P_indptr, self.P_indices = _pattern(rows, cols, self.n, self.n)
        self._A_perm, self.A_indptr, self.A_indices = _pattern(arows, acols, self.m, self.n)

    # -- values -----------------------------------------------------------------------
    def P_values(self, R, H):
        """Hessian values for references R (P+1, F, D, 2) and weight H."""
        F, D, P = self.F, self.D, self.P
        HR = R @ H  # (P+1, F, D, 2)
        M = 2.0 * np.einsum("pfdi,pfei->fpde", HR, R)  # (F, P+1, D, D)
        if self.smoothing > 0 and P > 0:
            mult = np.full(P + 1, 2.0)
            mult[[0, -1]] = 1.0
            idx = np.arange(D)
            M[:, :, idx, idx] += 2.0 * self.smoothing * mult[None, :, None]
        vals = [
            M[:, :, self._iu, self._ju].ravel(),
            np.full(F * (P + 1), 2.0 * self.nu),
        ]
        if P > 0:
            vals.append(np.broadcast_to(2.0 * H[self._hu, self._hv], (F, P, 3)).ravel())
            vals.append((-2.0 * HR[1:].transpose(1, 0, 2, 3)).ravel())  # (F, P, D, 2)
            if self.smoothing > 0:
                vals.append(np.full(F * P * D, -2.0 * self.smoothing))
        if self.soft:
            vals.append(np.full(self.n_slack, self.soft_penalty))
        return np.concatenate(vals)[self._P_perm]

    def A_values(self, u, A_d, B_d, Hc):
        """Constraint values: forcing u (P+1, F, D), coupling normals Hc (P, C, F)."""
        F, P = self.F, self.P
        vals = []
        if P > 0:
            vals.append(np.ones(F * P * 2))
            vals.append(np.broadcast_to(-A_d, (F, P - 1, 2, 2)).ravel())
            mu = mu_vectors(u[:P].transpose(1, 0, 2))  # (F, P, D+1)
            vals.append((-B_d[None, None, :, None] * mu[:, :, None, :]).ravel())
        vals.append(np.ones(F * (P + 1) * self.D * 2))
        if self.r_qlim is not None:
            vals.append(np.ones(F * P))
        if self.r_vlim is not None:
            vals.append(np.ones(F * P))
        if self.C > 0 and P > 0:
            vals.append(Hc.ravel())
        if self.soft:
            vals.append(np.ones(self.n_slack))
        return np.concatenate(vals)[self._A_perm]

    def P_matrix(self, values):
        return sp.csc_matrix((values, self.P_indices, self.P_indptr), shape=(self.n, self.n))

    def A_matrix(self, values):
        return sp.csc_matrix((values, self.A_indices, self.A_indptr), shape=(self.m, self.n))


def _pattern(rows, cols, m, n):
    """CSC pattern of the triplets and the permutation from triplet order to CSC data."""
    r = np.concatenate(rows).astype(np.int64)
    c = np.concatenate(cols).astype(np.int64)
    order = np.lexsort((r, c))
    key = c[order] * m + r[order]
    if np.any(np.diff(key) == 0):
        raise AssertionError("duplicate entries in the QP pattern")  # internal invariant
    indptr = np.concatenate([[0], np.cumsum(np.bincount(c, minlength=n))])
    return order, indptr, r[order]


class SparseFormulation:
    """The sparse QP of every step, solved by one kept backend workspace per QP.

    Args:
        spec: The controller's problem.
        backend: :func:`~drake_dmp.online.qp.make_qp_solver` name.
        options: That backend's options.
    """

    def __init__(self, spec: MpcSpec, backend: str, options: dict) -> None:
        self.spec = spec
        self._backend, self._options = backend, dict(options)
        self._layout = dict(
            has_pos=spec.position_limits is not None,
            has_vel=spec.velocity_limits is not None,
            smoothing=spec.smoothing,
            nu=spec.nu,
        )
        self.decoupled = spec.C == 0
        F = 1 if self.decoupled else spec.F
        self._qp = _SparseQp(F, spec.D, spec.P, spec.C, **self._layout)
        n_solvers = spec.F if self.decoupled else 1
        self._solvers = [make_qp_solver(backend, **self._options) for _ in range(n_solvers)]
        self._setup_done = [False] * n_solvers
        self._soft_qp: _SparseQp | None = None
        self._soft_solver = None
        self._soft_setup = False
        self.unpack_ms = 0.0  # wall time of the last solve's _unpack (MpcStep.unpack_ms)

    def solve(self, xs, R, u, Hc, Ec, act, ws):
        """Solve the hard QP: ``(ok, status, raw_status, Γ, X, ms)`` (``ws`` unused)."""
        qp = self._qp
        self.unpack_ms = 0.0
        if not self.decoupled:
            res = self._run_solver(
                self._solvers[0], self._values(qp, xs, R, u, Hc, Ec, act), self._setup_done[0]
            )
            self._setup_done[0] = True
            G, X = self._unpack(qp, res.x)
            return res.ok, res.status, res.raw_status, G, X, res.solve_ms
        Gs, Xs, ms = [], [], 0.0
        status, raw, ok = QpStatus.SOLVED, "", True
        for f, solver in enumerate(self._solvers):
            sl = slice(f, f + 1)
            res = self._run_solver(
                solver, self._values(qp, xs, R, u, Hc, Ec, act, sl), self._setup_done[f]
            )
            self._setup_done[f] = True
            ms += res.solve_ms
            G, X = self._unpack(qp, res.x)
            Gs.append(G)
            Xs.append(X)
            if not res.ok and ok:
                ok, status, raw = False, res.status, f"DoF {f}: {res.raw_status}"
        return ok, status, raw, np.concatenate(Gs), np.concatenate(Xs), ms

    def solve_soft(self, xs, R, u, Hc, Ec, act):
        """The softened QP (every position and coupling row with a slack): ``(ok, Γ, X, ms)``."""
        s = self.spec
        if self._soft_qp is None:
            self._soft_qp = _SparseQp(
                s.F, s.D, s.P, s.C, soft_penalty=s.soft_penalty, **self._layout
            )
            self._soft_solver = make_qp_solver(self._backend, **self._options)
        qp = self._soft_qp
        res = self._run_solver(
            self._soft_solver, self._values(qp, xs, R, u, Hc, Ec, act), self._soft_setup
        )
        self._soft_setup = True
        if not res.ok:
            return False, None, None, res.solve_ms
        G, X = self._unpack(qp, res.x)
        return True, G, X, res.solve_ms

    # -- internals --------------------------------------------------------------------
    def _bounds(self, qp: _SparseQp, xs, Ec, act, sl=slice(None)):
        s = self.spec
        lo = np.empty(qp.m)
        hi = np.empty(qp.m)
        F, P = qp.F, s.P
        dyn = np.zeros((F, P, 2))
        dyn[:, 0] = xs @ s.A_d.T
        lo[qp.r_dyn] = hi[qp.r_dyn] = dyn
        lo[qp.r_sum] = hi[qp.r_sum] = 1.0
        lo[qp.r_pos] = 0.0
        hi[qp.r_pos] = np.inf
        if qp.r_qlim is not None:
            lim = s.position_limits[sl] - s.goal[sl, None]
            lo[qp.r_qlim] = lim[:, :1]
            hi[qp.r_qlim] = lim[:, 1:]
        if qp.r_vlim is not None:
            lo[qp.r_vlim] = s.velocity_limits[sl, :1]
            hi[qp.r_vlim] = s.velocity_limits[sl, 1:]
        lo[qp.r_cpl] = -np.inf
        hi[qp.r_cpl] = np.where(act, -Ec, np.inf)
        return lo, hi

    def _values(self, qp, xs, R, u, Hc, Ec, act, sl=slice(None)):
        """QP data ``(P, q, A, l, u)`` for the DoF ``sl``."""
        s = self.spec
        R, u, xs = R[:, sl], u[:, sl], xs[sl]
        Pv = qp.P_values(R, s.H)
        Hz = np.where(act[..., None], Hc, 0.0)
        Av = qp.A_values(u, s.A_d, s.B_d, Hz)
        qv = np.zeros(qp.n)
        dist = np.linalg.norm(xs[:, None, :] - R[0], axis=-1)
        lin = -2.0 * np.einsum("fdi,fi->fd", R[0] @ s.H, xs) + s.kappa * dist
        qv[qp.i_gam[:, 0, : s.D]] = lin
        lo, hi = self._bounds(qp, xs, Ec, act, sl)
        return qp.P_matrix(Pv), qv, qp.A_matrix(Av), lo, hi

    @staticmethod
    def _run_solver(solver, data, done):
        P, q, A, lo, hi = data
        if not done:
            solver.setup(P, q, A, lo, hi)
        else:
            solver.update(q=q, l=lo, u=hi, P=P, A=A)
        return solver.solve()

    def _unpack(self, qp, z):
        t0 = time.perf_counter()
        G, X = z[qp.i_gam], z[qp.i_x]  # (F, P+1, D+1), (F, P, 2)
        self.unpack_ms += (time.perf_counter() - t0) * 1e3
        return G, X
