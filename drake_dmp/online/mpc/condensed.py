"""The condensed formulation of the MPC QP (14)/(15) on DAQP (the default, fast path).

See :class:`CondensedFormulation`. Notation and shapes as in
:mod:`drake_dmp.online.mpc.controller`: per DoF the variables are Γ_f ((D+1)(P+1)); xs (F, 2)
the shifted state, R (P+1, F, D, 2) and u (P+1, F, D) the reference window, Hc (P, C, F) /
Ec (P, C) / act (P, C) the coupling rows in shifted coordinates.
"""

from __future__ import annotations

import time

import numpy as np

from drake_dmp.compiled import compiled
from drake_dmp.online.mpc.daqp_kernel import DaqpProblem, normalise_rows, row_classes, soften_rows
from drake_dmp.online.mpc.kernel import CondensedKernel
from drake_dmp.online.mpc.kernel_loops import KERNEL_HELPERS, kernel_solve
from drake_dmp.online.mpc.prediction import state_powers
from drake_dmp.online.mpc.types import CondensedData, MpcSpec
from drake_dmp.online.qp import INF_BOUND, QpStatus


class CondensedFormulation:
    """The condensed QP (14)/(15) over Γ only, solved by DAQP.

    Per DoF the equalities ``1ᵀλ[k+p] = 1`` are eliminated by substitution,
    ``λ_D[k+p] = 1 - Σ_{d<D} λ_d[k+p]``: the variables are ``y = (λ_1..λ_{D-1} per step,
    λ̃ per step)``, ``λ_d ≥ 0`` (d < D) are DAQP simple bounds and ``λ_D ≥ 0`` is the row
    ``Σ_{d<D} λ_d ≤ 1``; ``Γ_f = T y_f + t₀`` (fixed ``T``, ``t₀``), and the condensed data
    ``Z T``, ``Υ T`` are built vectorised over the F DoF.

    The objective (14) is separable per DoF, and so is every constraint row whose normal
    has a single non-zero component (joint limits, ``q_y ≥ 0.4``, axis-aligned obstacle
    faces): such rows become bounds on that DoF's predicted positions. Only DoF joined by
    an active row with several non-zero components go into one joint QP (the connected
    components of these rows); every other DoF is its own small QP. Each group of DoF keeps
    its own ``daqp.Model`` (warm-started working set; the Hessian is refactorised only
    when it changed). A Tikhonov term ``tikhonov ‖λ‖²`` (default 1e-7) makes the Hessian
    positive definite enough for DAQP to solve it without proximal iterations (with 1e-10
    it iterated proximally from the kept model's last iterate, so results depended on the
    model's history by up to 1e-6 per step; with 1e-7 the kept model gives the cold result
    to rounding). A failed solve is retried cold, one-shot, with ``retry_tikhonov``
    (default 1e-10: DAQP's proximal mode, more robust on the badly scaled problems that
    need a large λ̃).

    With ``fast_kernel`` (default, when numba is available) the one-DoF problems go first
    to :class:`~drake_dmp.online.mpc.kernel.CondensedKernel`: their data built without
    matrix products and the last working set verified optimal by a KKT solve; DAQP (with
    all of the above) solves only the DoF whose working set changed, and the groups.
    """

    def __init__(
        self,
        spec: MpcSpec,
        *,
        tikhonov: float = 1e-7,
        retry_tikhonov: float = 1e-10,
        fast_kernel: bool = True,
        **settings,
    ) -> None:
        self.spec = spec
        F, D, P = spec.F, spec.D, spec.P
        P1, D1 = P + 1, D + 1
        self.P1, self.D1 = P1, D1
        self.ng = P1 * D1
        Dm = D - 1
        self.nly = P1 * Dm  # free λ per DoF (simple bounds ≥ 0)
        self.ny = self.nly + P1  # variables per DoF
        self.n_sum = P1 if Dm > 0 else 0  # rows Σ_{d<D} λ_d ≤ 1
        self.has_pos = spec.position_limits is not None
        self.has_vel = spec.velocity_limits is not None
        self.pos_rows = self.has_pos or spec.C > 0  # single-DoF rows tighten these
        settings = DaqpProblem.checked_settings(settings, tikhonov, retry_tikhonov)
        self.tikhonov = float(tikhonov)
        self.settings = {"primal_tol": 1e-9, "iter_limit": 10000, **settings}
        g = np.arange(self.ng).reshape(P1, D1)
        self.col = np.r_[g[:, :Dm].ravel(), g[:, D]].astype(np.intp)  # Γ index of y
        self.lastc = g[:, Dm].copy()  # Γ index of the eliminated λ_D[k+p]
        T = np.zeros((self.ng, self.ny))
        T[self.col, np.arange(self.ny)] = 1.0
        T[np.repeat(self.lastc, Dm), np.arange(self.nly)] -= 1.0
        t0 = np.zeros(self.ng)
        t0[self.lastc] = 1.0
        self.T, self.t0 = T, t0
        lam_g, aux_g = g[:, :D].ravel(), g[:, D]
        Hreg = np.zeros((self.ng, self.ng))
        Hreg[aux_g, aux_g] += 2.0 * spec.nu
        Hreg[lam_g, lam_g] += 2.0 * self.tikhonov
        rho = spec.smoothing
        if rho > 0:
            a, b = g[:-1, :D].ravel(), g[1:, :D].ravel()
            np.add.at(Hreg, (a, a), 2.0 * rho)
            np.add.at(Hreg, (b, b), 2.0 * rho)
            Hreg[a, b] -= 2.0 * rho
            Hreg[b, a] -= 2.0 * rho
        self.Hreg_y = T.T @ Hreg @ T
        self.freg_y = T.T @ (Hreg @ t0)
        dreg = np.zeros((self.ng, self.ng))  # what the retry takes off the Tikhonov term
        dreg[lam_g, lam_g] = 2.0 * (self.tikhonov - float(retry_tikhonov))
        self.dH_y, self.df_y = T.T @ dreg @ T, T.T @ (dreg @ t0)
        S = np.zeros((self.n_sum, self.ny))
        if self.n_sum:
            S[np.repeat(np.arange(P1), Dm), np.arange(self.nly)] = 1.0
        self.S = S
        self.PhiQ = state_powers(spec.A_d, P, start=1)  # (2P, 2)
        self.Phi = state_powers(spec.A_d, P)  # (2(P+1), 2)
        # W[p-1, i, j] = (Ā^{p-1-j} B̄)_i for j < p (zero otherwise): Υ = W ⊗ μ per DoF
        W = np.zeros((P, 2, P1))
        v = np.asarray(spec.B_d, dtype=float).copy()
        for i in range(P):
            for p in range(i + 1, P + 1):
                W[p - 1, :, p - 1 - i] = v
            v = spec.A_d @ v
        self.W = W
        self.W2 = W.reshape(2 * P, P1)
        self.H_identity = bool(np.array_equal(spec.H, np.eye(2)))
        self.unpack_ms = 0.0  # wall time of the last _assemble (MpcStep.unpack_ms)
        self.problems: dict[tuple[int, ...], DaqpProblem] = {}
        self.free_problems: dict[tuple[int, ...], DaqpProblem] = {}  # no state rows
        self._last_HA: dict[str, tuple | None] = {}  # (S, H, A) of the last batch per kind
        self._class_key = self._class_val = None  # last (Hc, Ec, act) and its row classes
        self._split_val = None  # _split of _class_val
        self._batches_key = self._batches_val = None  # _kernel_batches of _split_val
        self._win_key = self._win_val = None  # last (R, u) and _window_data of it
        self._ver = 0  # version of _window_data (H and A of the batches follow it)
        self._S_scaled = None  # the rows S at unit norm and their scales
        self._rows_cache: dict[str, tuple] = {}  # per kind: (S, ver), scaled rows, scales
        self.y_init = np.zeros((F, self.ny))  # placeholder of DoF not solved (discarded)
        if Dm > 0:
            self.y_init[:, : self.nly] = 1.0 / D
        if self.has_pos:
            self.qlim = np.clip(spec.position_limits - spec.goal[:, None], -INF_BOUND, INF_BOUND)
        if self.has_vel:
            self.vlim = spec.velocity_limits
        self.kernel = None  # CondensedKernel when compiled kernels are on (numba)
        if fast_kernel and compiled(kernel_solve, KERNEL_HELPERS) is not None:
            self.kernel = CondensedKernel(spec, self.Hreg_y, self.freg_y)

    def _condense(self, xs, R, u) -> CondensedData:
        """The condensed data of every DoF for this step (see the class)."""
        spec = self.spec
        F, D, P = spec.F, spec.D, spec.P
        Dm = D - 1
        Hy, Uy, Uq, Uv, HZ, Ut0, Zt0 = self._window_data(R, u)
        free = xs @ self.Phi.T + Zt0  # Φ x_f + Z t₀
        fy = 2.0 * np.matmul(free[:, None, :], HZ)[:, 0] + self.freg_y  # (F, ny)
        dist = np.sqrt(np.sum((xs[:, None, :] - R[0]) ** 2, axis=-1))  # κ lᵀλ[k]
        fy[:, :Dm] += spec.kappa * (dist[:, :-1] - dist[:, -1:])
        xfree = (xs @ self.PhiQ.T + Ut0).reshape(F, P, 2)
        return CondensedData(Hy, fy, Uy, Uq, Uv, xfree)

    def _window_data(self, R, u):
        """The part of :meth:`_condense` that depends on the window ``(R, u)`` only.

        Kept while the window's values are unchanged (a pure cache); ``self._ver`` counts
        the recomputations, so that H and A built from it are known unchanged while it is.
        """
        key = self._win_key
        if key is not None and np.array_equal(key[0], R) and np.array_equal(key[1], u):
            return self._win_val
        val = self._compute_window_data(R, u)
        self._win_key = (np.array(R), np.array(u))
        self._win_val = val
        self._ver += 1
        return val

    def _compute_window_data(self, R, u):
        spec = self.spec
        F, D, P = spec.F, spec.D, spec.P
        P1, ny, nly = self.P1, self.ny, self.nly
        Dm = D - 1
        # reduced prediction matrices Υ T (F, 2P, ny), Z T (F, 2(P+1), ny) and Υ t₀, Z t₀
        uT = u.transpose(1, 0, 2)  # (F, P+1, D)
        du = uT[..., :Dm] - uT[..., Dm:]  # μ in the reduced variables
        Uy = np.empty((F, P, 2, ny))
        Uy[..., :nly] = (self.W[None, :, :, :, None] * du[:, None, None]).reshape(F, P, 2, nly)
        Uy[..., nly:] = self.W
        Zy = np.zeros((F, P1, 2, ny))
        Zy[:, 1:] = Uy
        RT = R.transpose(1, 0, 3, 2)  # (F, P+1, 2, D)
        ar = np.arange(P1)
        blk = ar[:, None] * Dm + np.arange(Dm)  # (P+1, D-1): columns of λ_{<D}[k+p]
        Zy[:, ar[:, None], :, blk] = -(RT[..., :Dm] - RT[..., Dm:]).transpose(1, 3, 0, 2)
        Zy = Zy.reshape(F, 2 * P1, ny)
        Uy = Uy.reshape(F, 2 * P, ny)
        Ut0 = uT[..., Dm] @ self.W2.T  # (F, 2P)
        Zt0 = -RT[..., Dm].reshape(F, 2 * P1)
        Zt0[:, 2:] += Ut0
        HZ = (
            Zy if self.H_identity else np.matmul(spec.H, Zy.reshape(F, P1, 2, ny)).reshape(Zy.shape)
        )
        Hy = np.matmul(Zy.transpose(0, 2, 1), HZ)  # (F, ny, ny)
        Hy *= 2.0
        Hy += self.Hreg_y
        return Hy, Uy, Uy[:, 0::2], Uy[:, 1::2], HZ, Ut0, Zt0

    def _row_classes(self, Hc, Ec, act):
        """:func:`row_classes`, reused while the rows are unchanged (a pure cache)."""
        key = self._class_key
        if (
            key is not None
            and (
                (key[3] is Hc and key[4] is Ec and key[5] is act)  # same read-only arrays
                or all(np.array_equal(a, b) for a, b in zip(key[:3], (Hc, Ec, act), strict=True))
            )
        ):
            return self._class_val
        val = row_classes(Hc, Ec, act, self.qlim if self.has_pos else None)
        ro = not (Hc.flags.writeable or Ec.flags.writeable or act.flags.writeable)
        self._class_key = (
            Hc.copy(),
            Ec.copy(),
            act.copy(),
            *((Hc, Ec, act) if ro else (None,) * 3),
        )
        self._class_val = val
        self._split_val = None
        return val

    def _split(self, qlo, qhi, groups):
        """The DoF solved alone, ``(free, bounded)``, of the last :meth:`_row_classes`."""
        if self._split_val is None:
            in_group = np.zeros(self.spec.F, dtype=bool)
            for grp in groups:
                in_group[list(grp)] = True
            S = np.flatnonzero(~in_group)
            if self.pos_rows and not self.has_vel:
                free = np.all(qlo[S] <= -INF_BOUND, axis=1) & np.all(qhi[S] >= INF_BOUND, axis=1)
            else:
                free = np.zeros(S.size, dtype=bool)
            self._split_val = (S[free], S[~free])
        return self._split_val

    def _assemble(self, Y, Uy, xfree):
        t0 = time.perf_counter()
        F, P1 = self.spec.F, self.P1
        G = (Y @ self.T.T + self.t0).reshape(F, P1, self.D1)
        X = xfree + np.matmul(Uy, Y[..., None]).reshape(F, self.spec.P, 2)
        self.unpack_ms = (time.perf_counter() - t0) * 1e3
        return G, X

    def solve(self, xs, R, u, Hc, Ec, act, ws):
        """Return ``(ok, status, raw, Γ (F, P+1, D+1), X (F, P, 2), ms)``; updates ``ws``."""
        # bounds on the predicted positions (shifted), tightened by single-DoF rows, and
        # the groups of DoF coupled by multi-DoF rows
        qlo, qhi, groups, multi = self._row_classes(Hc, Ec, act)
        S_free, S_bounded = self._split(qlo, qhi, groups)
        Y = self.y_init.copy()
        status, raw, total = QpStatus.SOLVED, "", 0.0
        d = None  # the numpy data (_condense): only for DAQP's problems
        X_fast = np.empty((self.spec.F, self.spec.P, 2)) if self.kernel is not None else None

        def fail(flag, what):
            nonlocal status, raw
            if status is QpStatus.SOLVED:
                status = QpStatus.INFEASIBLE if flag == -1 else QpStatus.FAILED
                raw = f"{what}: DAQP exitflag {flag}"

        # ---- one-DoF problems, assembled per kind for all of them at once: DoF without
        # any finite state bound get a model without the position rows. The kernel
        # solves those whose last working set is still optimal; DAQP the others.
        kinds = [(k, S) for k, S in (("free", S_free), ("bounded", S_bounded)) if S.size]
        if self.kernel is not None and kinds:
            G_fast = np.empty((self.spec.F, self.P1, self.D1))
            left, ms = self.kernel.solve_batch(
                self._kernel_batches(), xs, R, u, qlo, qhi, self.vlim if self.has_vel else None,
                ws, Y, X_fast, G_fast,
            )  # fmt: skip
            total += ms
            if not (left or groups):  # every DoF by the kernel: Γ and X from the kernel
                self.unpack_ms = 0.0
                return True, status, raw, G_fast, X_fast, total
            kinds = [(None, self._kernel_daqp(left, ws, X_fast))]
        for kind, Sk in kinds:
            if kind is None:
                results = Sk
            else:
                d = self._condense(xs, R, u) if d is None else d
                results = self._solve_batch(kind, Sk, kind == "bounded", d, qlo, qhi, ws)
            for f, x, flag, ms in results:
                total += ms
                if x is None:
                    fail(flag, f"DoF {f}")
                else:
                    Y[f] = x
        if groups and d is None:
            d = self._condense(xs, R, u)
        # ---- joint problems of coupled DoF
        for grp in groups:
            H, f, A, lo, hi, _soft = self._group_problem(grp, d, qlo, qhi, Hc, Ec, act & multi)
            if np.any(lo > hi):
                x, flag, ms = None, -1, 0.0
            else:
                A, sc = normalise_rows(A, lo, hi, len(grp) * self.nly)
                prob = self.problems.get(grp)
                if prob is None:
                    prob = self.problems[grp] = DaqpProblem(grp, self.settings)
                x, flag, ms = prob.solve(
                    ("group", grp), ws, H, f, A, hi, lo, scale=sc, dHf=self._group_dHf(grp)
                )
            total += ms
            if x is None:
                fail(flag, f"DoF {list(grp)}")
            else:
                Y[list(grp)] = x[self._idx(len(grp))]
        if d is None:  # every DoF by the kernel: Γ from y, X from the kernel
            t0 = time.perf_counter()
            G = (Y @ self.T.T + self.t0).reshape(self.spec.F, self.P1, self.D1)
            self.unpack_ms = (time.perf_counter() - t0) * 1e3
            return status is QpStatus.SOLVED, status, raw, G, X_fast, total
        G, X = self._assemble(Y, d.Uy, d.xfree)
        return status is QpStatus.SOLVED, status, raw, G, X, total

    def _kernel_batches(self):
        """The kernel's batches ``(kind, S, with_pos, with_vel)`` of the last :meth:`_split`.

        The same list while the split is (so that the kernel keeps its layout).
        """
        if self._batches_key is not self._split_val:
            self._batches_key = self._split_val
            self._batches_val = [
                (k, S, k == "bounded" and self.pos_rows, k == "bounded" and self.has_vel)
                for k, S in zip(("free", "bounded"), self._split_val, strict=True)
                if S.size
            ]
        return self._batches_val

    def _kernel_daqp(self, left, ws, X):
        """DAQP's results ``(f, y or None, flag, ms)`` for the DoF the kernel left (a generator).

        DAQP (with its retries) gets the kernel's data of each DoF left; its solutions'
        predicted states go into X as they are yielded (as by :meth:`_solve_batch`).
        """
        kern = self.kernel
        for kind, f, i, m in left:
            H, fv, A, lo, hi = kern.daqp_rows(i, m)
            if np.any(lo[self.nly :] > hi[self.nly :]):
                yield f, None, -1, 0.0  # contradictory bounds: infeasible, not solved
                continue
            A, sc = normalise_rows(A, lo, hi, self.nly)
            # a fresh model: a kept one's factorisation history (updated from another
            # Context's data) changed results in the last digits; these solves are rare
            sets = ws[("kernel", kind)]  # the kind's working sets (new this step)
            one = {(kind, f): sets[f].copy()}  # the incoming one (the kernel's start)
            x, flag, t = DaqpProblem((f,), self.settings).solve(
                (kind, f), one, H, fv, A, hi, lo, scale=sc, dHf=(self.dH_y, self.df_y)
            )
            sets[f] = one.get((kind, f), 0)  # DAQP's working set, or cold after a failure
            if x is not None:
                X[f] = kern.predicted(i, x)
            yield f, x, flag, t

    def solve_soft(self, xs, R, u, Hc, Ec, act):
        """The softened fallback QP (2) on the same per-DoF / per-group split.

        Every finite side of every position row (joint limits and single-DoF rows, as the
        position bounds of :func:`row_classes`, and each multi-DoF row) gets a free slack t
        with the cost ``penalty/2 t²`` (t in the row's units: position units for the
        bounds, ``hᵀq`` for a multi-DoF row); the simplex rows and the velocity limits stay
        hard (velocity limits alone are always feasible, λ̃ being free). Each problem is
        solved cold (one-shot DAQP). Returns ``(ok, Γ, X, ms)``.
        """
        import daqp

        t0 = time.perf_counter()
        F = self.spec.F
        d = self._condense(xs, R, u)
        qlo, qhi, groups, multi = self._row_classes(Hc, Ec, act)
        in_group = np.zeros(F, dtype=bool)
        problems = []
        for grp in groups:
            in_group[list(grp)] = True
            data = self._group_problem(grp, d, qlo, qhi, Hc, Ec, act & multi)
            problems.append((list(grp), self._idx(len(grp)), len(grp) * self.nly, data))
        S = np.flatnonzero(~in_group)
        if S.size:
            As, los, his, Hs, fs, soft = self._batch_problem(S, True, d, qlo, qhi)
            for i, f in enumerate(S.tolist()):
                data = (Hs[i], fs[i], As[i], los[i], his[i], soft)
                problems.append(([f], slice(None), self.nly, data))
        Y = self.y_init.copy()
        for dofs, idx, nb, (H, f, A, lo, hi, soft) in problems:
            H, f, A, lo, hi = soften_rows(H, f, A, lo, hi, nb, soft, self.spec.soft_penalty)
            x, _fv, flag, _info = daqp.solve(
                H, f, A, hi, lo, np.zeros(len(hi), dtype=np.intc), **self.settings
            )
            if flag not in (1, 2) or not np.all(np.isfinite(x)):
                return False, None, None, (time.perf_counter() - t0) * 1e3
            Y[dofs] = x[: len(dofs) * self.ny][idx] if len(dofs) > 1 else x[: self.ny]
        G, X = self._assemble(Y, d.Uy, d.xfree)
        return True, G, X, (time.perf_counter() - t0) * 1e3

    def _batch_problem(self, S, bounded, d: CondensedData, qlo, qhi):
        """One-DoF QP data of the DoF S (same layout), unscaled.

        Returns ``(A, lo, hi, H, f, soft)``: A (|S|, m, ny), bounds (|S|, nly + m) (the
        simple bounds λ ≥ 0 first), H, f, and the mask (m,) of the position rows.
        """
        Hy, fy, Uq, Uv, xfree = d.Hy, d.fy, d.Uq, d.Uv, d.xfree
        F = self.spec.F
        nly, n_sum = self.nly, self.n_sum
        all_dofs = S.size == F

        def pick(a):
            return a if all_dofs else a[S]

        rows = [np.broadcast_to(self.S, (S.size, *self.S.shape))]
        lo_parts = [np.zeros((S.size, nly)), np.full((S.size, n_sum), -INF_BOUND)]
        hi_parts = [np.full((S.size, nly), INF_BOUND), np.ones((S.size, n_sum))]
        soft = [np.zeros(n_sum, dtype=bool)]
        if bounded:
            xf = pick(xfree)
            if self.pos_rows:
                rows.append(pick(Uq))
                lo_parts.append(pick(qlo) - xf[..., 0])
                hi_parts.append(pick(qhi) - xf[..., 0])
                soft.append(np.ones(self.spec.P, dtype=bool))
            if self.has_vel:
                rows.append(pick(Uv))
                lo_parts.append(self.vlim[S, :1] - xf[..., 1])
                hi_parts.append(self.vlim[S, 1:] - xf[..., 1])
                soft.append(np.zeros(self.spec.P, dtype=bool))
        As = np.concatenate(rows, axis=1) if len(rows) > 1 else rows[0].copy()
        los = np.concatenate(lo_parts, axis=1)
        his = np.concatenate(hi_parts, axis=1)
        return As, los, his, pick(Hy), pick(fy), np.concatenate(soft)

    def _solve_batch(self, kind, S, bounded, d: CondensedData, qlo, qhi, ws):
        """One-DoF QPs of the DoF S (same layout), yields ``(f, y or None, flag, ms)``.

        The same data as :meth:`_batch_problem` scaled by :func:`normalise_rows`, with the
        scaled rows kept while ``S`` and the window (``self._ver``) are unchanged.
        """
        Hy, fy, Uq, Uv, xfree = d.Hy, d.fy, d.Uq, d.Uv, d.xfree
        nly, n_sum, P = self.nly, self.n_sum, self.spec.P
        n = S.size
        # rows (scaled) and the row scales: a function of S and (bounded only) the window
        key = (S.tobytes(), self._ver if bounded else None)
        cached = self._rows_cache.get(kind)
        same = cached is not None and cached[0] == key
        if not same:
            # the rows of _batch_problem, scaled as by _normalise_rows
            if self._S_scaled is None:
                Sn = np.sqrt(np.einsum("ij,ij->i", self.S, self.S))
                sS = np.where(Sn > 0, 1.0 / np.where(Sn > 0, Sn, 1.0), 1.0)
                self._S_scaled = (self.S * sS[:, None], sS)
            S_sc, sS = self._S_scaled
            blocks = []
            if bounded:
                if self.pos_rows:
                    blocks.append(Uq if n == self.spec.F else Uq[S])
                if self.has_vel:
                    blocks.append(Uv if n == self.spec.F else Uv[S])
            m = n_sum + P * len(blocks)
            As = np.empty((n, m, self.ny))
            scs = np.empty((n, m))
            As[:, :n_sum] = S_sc
            scs[:, :n_sum] = sS
            if blocks:
                B = blocks[0] if len(blocks) == 1 else np.concatenate(blocks, axis=1)
                norm = np.sqrt(np.einsum("...ij,...ij->...i", B, B))
                sc = np.where(norm > 0, 1.0 / np.where(norm > 0, norm, 1.0), 1.0)
                As[:, n_sum:] = B * sc[..., None]
                scs[:, n_sum:] = sc
            base_lo = np.concatenate([np.zeros(nly), np.full(n_sum, -INF_BOUND)])
            base_hi = np.concatenate([np.full(nly, INF_BOUND), sS])
            cached = self._rows_cache[kind] = (key, As, scs, base_lo, base_hi)
        _key, As, scs, base_lo, base_hi = cached
        m0 = nly + n_sum
        los = np.empty((n, As.shape[1] + nly))
        his = np.empty_like(los)
        los[:, :m0] = base_lo
        his[:, :m0] = base_hi
        if bounded:
            xf = xfree if n == self.spec.F else xfree[S]
            r = m0
            parts = []
            if self.pos_rows:
                q0 = xf[..., 0]
                parts.append((r, qlo[S] - q0, qhi[S] - q0))
                r += P
            if self.has_vel:
                v0 = xf[..., 1]
                parts.append((r, self.vlim[S, :1] - v0, self.vlim[S, 1:] - v0))
                r += P
            for r0, lo_p, hi_p in parts:
                sc = scs[:, r0 - nly : r0 - nly + P]
                los[:, r0 : r0 + P] = np.where(np.abs(lo_p) >= INF_BOUND, lo_p, lo_p * sc)
                his[:, r0 : r0 + P] = np.where(np.abs(hi_p) >= INF_BOUND, hi_p, hi_p * sc)
            bad = np.any(los[:, m0:] > his[:, m0:], axis=1)
        else:
            bad = np.zeros(n, dtype=bool)
        Hs = Hy if n == self.spec.F else Hy[S]
        fs = fy if n == self.spec.F else fy[S]
        # refactorise only if the data changed since the last batch of the same DoF
        # (a refactorisation changes DAQP's result in the last digits: compare the values
        # when they may have changed, so that it happens exactly when the data changed)
        last = self._last_HA.get(kind)
        keep = last is not None and last[0] == key[0] and not bad.any()
        new_H = not (keep and (last[1] == self._ver or np.array_equal(last[2], Hs)))
        new_A = not (keep and (same or np.array_equal(last[3], As)))
        self._last_HA[kind] = None if bad.any() else (key[0], self._ver, Hs, As)
        problems = self.problems if bounded else self.free_problems
        for i, f in enumerate(S.tolist()):
            if bad[i]:
                yield f, None, -1, 0.0  # contradictory bounds: infeasible, not solved
                continue
            prob = problems.get((f,))
            if prob is None:
                prob = problems[(f,)] = DaqpProblem((f,), self.settings)
            x, flag, ms = prob.solve(
                (kind, f), ws, Hs[i], fs[i], As[i], his[i], los[i],
                new_H=new_H, new_A=new_A, scale=scs[i], dHf=(self.dH_y, self.df_y),
            )  # fmt: skip
            yield f, x, flag, ms

    def _group_dHf(self, grp):
        """The retry's change of H and f (:meth:`DaqpProblem.solve`) for a joint QP over ``grp``."""
        idx = self._idx(len(grp))
        n = len(grp) * self.ny
        dH, df = np.zeros((n, n)), np.zeros(n)
        for i in range(len(grp)):
            dH[np.ix_(idx[i], idx[i])] = self.dH_y
            df[idx[i]] = self.df_y
        return dH, df

    def _idx(self, Fp: int) -> np.ndarray:
        """Group variable index of each DoF's y entries, (Fp, ny)."""
        i = np.arange(Fp)[:, None]
        return np.concatenate(
            [i * self.nly + np.arange(self.nly), Fp * self.nly + i * self.P1 + np.arange(self.P1)],
            axis=1,
        )

    def _group_problem(self, grp, d: CondensedData, qlo, qhi, Hc, Ec, act):
        """Data ``(H, f, A, lo, hi, soft)`` of one joint QP over the DoF ``grp``, unscaled.

        ``act``: the multi-DoF rows; ``soft``: mask of the position and multi-DoF rows.
        """
        Hy, fy, Uq, Uv, xfree = d.Hy, d.fy, d.Uq, d.Uv, d.xfree
        spec = self.spec
        P, C = spec.P, spec.C
        Fp = len(grp)
        gl = list(grp)
        idx = self._idx(Fp)
        n = Fp * self.ny
        H = np.zeros((n, n))
        f = np.zeros(n)
        for i, d in enumerate(gl):
            H[np.ix_(idx[i], idx[i])] = Hy[d]
            f[idx[i]] = fy[d]
        blocks, lo, hi = [], [np.zeros(Fp * self.nly)], [np.full(Fp * self.nly, INF_BOUND)]
        soft = [np.zeros(Fp * self.n_sum, dtype=bool)]
        for i in range(Fp):
            A = np.zeros((self.n_sum, n))
            A[:, idx[i]] = self.S
            blocks.append(A)
            lo.append(np.full(self.n_sum, -INF_BOUND))
            hi.append(np.ones(self.n_sum))
        for use, Uc, col, blo, bhi in (
            (self.pos_rows, Uq, 0, qlo, qhi),
            (
                self.has_vel,
                Uv,
                1,
                self.vlim[:, :1] if self.has_vel else None,
                self.vlim[:, 1:] if self.has_vel else None,
            ),
        ):
            if not use:
                continue
            for i, d in enumerate(gl):
                A = np.zeros((P, n))
                A[:, idx[i]] = Uc[d]
                blocks.append(A)
                lo.append(np.broadcast_to(blo[d], (P,)) - xfree[d, :, col])
                hi.append(np.broadcast_to(bhi[d], (P,)) - xfree[d, :, col])
                soft.append(np.full(P, col == 0))
        # coupling rows (p, c): Σ_f h_pcf (Uq_f[p] y_f) ≤ -e - Σ_f h_pcf xfree_f[p]
        Hz = np.where(act[..., None], Hc, 0.0)[..., gl]  # (P, C, Fp)
        A = np.zeros((P, C, n))
        for i, d in enumerate(gl):
            A[..., idx[i]] += Hz[:, :, i, None] * Uq[d][:, None, :]
        blocks.append(A.reshape(P * C, n))
        bound = -Ec - np.einsum("pcf,fp->pc", Hz, xfree[gl, :, 0])
        lo.append(np.full(P * C, -INF_BOUND))
        hi.append(np.where(act, bound, INF_BOUND).ravel())
        soft.append(np.ones(P * C, dtype=bool))
        return (
            H,
            f,
            np.concatenate(blocks),
            np.concatenate(lo),
            np.concatenate(hi),
            np.concatenate(soft),
        )
