"""The compiled loops of the condensed MPC kernel (:mod:`~drake_dmp.online.mpc.kernel`).

Everything numba compiles for the kernel lives in this one module: numba's on-disk cache
is keyed on the source file of the compiled function, so a helper in another file could
change without invalidating it. :func:`kernel_solve` builds the one-DoF QP data and calls
:func:`working_set_kkt` (the working-set solve and KKT check of
:mod:`~drake_dmp.online.mpc.working_set`, as loops) per DoF.
"""

from __future__ import annotations

import numpy as np

#: The module-level functions :func:`kernel_solve` calls (compiled along).
KERNEL_HELPERS = ("working_set_kkt", "gradient_scale", "shift_working_set")
#: Those :func:`kernel_batch` calls.
BATCH_HELPERS = ("kernel_solve", *KERNEL_HELPERS)


def kernel_solve(
    xs, R, u, dofs, qlo, qhi, vlim, pos_rows, vel_rows, A_d, H, w, Hw, K, Hreg, freg,
    kappa, n_sum, primal_tol, dual_tol, inf_bound, max_changes, sense, Hy, fy, A, lo, hi, scratch,
    Y, X, xfree_out, mu_out, sense_out, status,
):  # fmt: skip
    """Data and working-set solve of the one-DoF condensed QPs (loops; see the module)."""
    P1 = R.shape[0]
    P = P1 - 1
    D = R.shape[2]
    Dm = D - 1
    nly = P1 * Dm
    ny = nly + P1
    h00, h01, h10, h11 = H[0, 0], H[0, 1], H[1, 0], H[1, 1]
    mu = np.empty(ny)  # μ̂ of each column
    step = np.empty(ny, dtype=np.int64)
    for j in range(P1):
        for d in range(Dm):
            step[j * Dm + d] = j
        step[nly + j] = j
    trial = np.empty(sense.shape[1], dtype=sense.dtype)  # the working set being tried
    fix = np.zeros(2, dtype=np.int64)
    Mx = np.empty((P1, max(Dm, 1), 2))  # R_p[d] - R_p[D-1]
    ej = np.zeros((P1, max(nly, 1)))  # ej[j, c]: e[p, j, d] of the column c = λ_{p,d}
    Kc = np.empty((P1, max(nly, 1)))  # Kc[j, c] = K[j, step(c)]
    for j in range(P1):
        for c in range(nly):
            Kc[j, c] = K[j, c // Dm]
    MHM = np.zeros((P1, max(Dm, 1), max(Dm, 1)))
    free = np.empty((P1, 2))  # residual with y = 0
    xfree = np.empty((P1, 2))  # predicted state with y = 0
    for i in range(dofs.shape[0]):
        f = dofs[i]
        with_pos, with_vel = pos_rows[i] != 0, vel_rows[i] != 0
        m = n_sum + P * (pos_rows[i] + vel_rows[i])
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
                    ej[j, p * Dm + d] = Mx[p, d, 0] * Hw[p, j, 0] + Mx[p, d, 1] * Hw[p, j, 1]
            for d in range(Dm):
                m0, m1 = Mx[p, d, 0], Mx[p, d, 1]
                for d2 in range(d, Dm):
                    n0, n1 = Mx[p, d2, 0], Mx[p, d2, 1]
                    MHM[p, d, d2] = m0 * (h00 * n0 + h01 * n1) + m1 * (h10 * n0 + h11 * n1)
        # H row by row: the entries of λ_{j,d} with the later steps' λ are one contiguous,
        # branch-free loop over the columns (the same operations per entry as by blocks)
        Hf = Hy[i]
        for j in range(P1):
            for d in range(Dm):
                c = j * Dm + d
                muc = mu[c]
                kc = K[j, j] * muc
                for d2 in range(d, Dm):  # λ_{j,d} × λ_{j,d2}
                    c2 = j * Dm + d2
                    v = kc * mu[c2]
                    v += MHM[j, d, d2]
                    v = 2.0 * v + Hreg[c, c2]
                    Hf[c, c2] = v
                    Hf[c2, c] = v
                for c2 in range((j + 1) * Dm, nly):  # λ_{j,d} × λ_{j2,d2}, j2 > j
                    v = (Kc[j, c2] * muc) * mu[c2]
                    v -= ej[j, c2] * muc
                    v = 2.0 * v + Hreg[c, c2]
                    Hf[c, c2] = v
                    Hf[c2, c] = v
                for j2 in range(P1):  # λ_{j,d} × λ̃_{j2}
                    c2 = nly + j2
                    v = K[j, j2] * muc
                    if j > j2:
                        v -= ej[j2, c]
                    v = 2.0 * v + Hreg[c, c2]
                    Hf[c, c2] = v
                    Hf[c2, c] = v
            for j2 in range(j, P1):  # λ̃_j × λ̃_{j2}
                c2 = nly + j2
                v = 2.0 * K[j, j2] + Hreg[nly + j, c2]
                Hf[nly + j, c2] = v
                Hf[c2, nly + j] = v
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
        # ---- step 2: the working set of the last solve as it is (the same step solved
        # again), else shifted by one step (the next step of a closed loop), verified
        for c in range(nly + m):
            trial[c] = sense[i, c]
        status[i] = working_set_kkt(
            Hf, fy[i], Af, lo[i], hi[i], nly, m, trial, primal_tol, dual_tol, inf_bound,
            scratch[i], Y[i], sense_out[i], fix,
        )  # fmt: skip
        if status[i] != 1:
            shift_working_set(sense[i], trial, nly, Dm, n_sum, P, m)
            for _ in range(max_changes + 1):
                status[i] = working_set_kkt(
                    Hf, fy[i], Af, lo[i], hi[i], nly, m, trial, primal_tol, dual_tol,
                    inf_bound, scratch[i], Y[i], sense_out[i], fix,
                )  # fmt: skip
                if status[i] != 0:
                    break
                trial[fix[0]] = fix[1]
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


def kernel_batch(
    xs, R, u, dofs, qlo, qhi, vlim, pos_rows, vel_rows, part, prev0, prev1, A_d, H, w, Hw, K,
    Hreg, freg, kappa, n_sum, primal_tol, dual_tol, inf_bound, max_changes, sense, Hy, fy, A,
    lo, hi, scratch, Y, X, xfree_out, mu_out, sense_out, status, Y_dof, X_dof, G_dof, new0,
    new1,
):  # fmt: skip
    """:func:`kernel_solve` of up to two parts of a batch, staged and collected per DoF.

    Row i (DoF ``dofs[i]``) belongs to part ``part[i]`` (0 or 1), whose working sets of
    the last step are the rows of ``prev0`` / ``prev1`` (F, nb) (no rows: all cold). The
    new working sets ``new0`` / ``new1`` (F, nb) start as copies of those (zeros when
    cold) and get the verified DoF's rows, as ``Y_dof`` (F, ny), ``X_dof`` (F, P, 2) and
    ``G_dof`` (F, P+1, D+1) get their solutions: Γ = T y + t₀, i.e. y's λ_1..λ_{D-1} and
    λ̃ of each step with ``λ_D = 1 - Σ_{d<D} λ_d``. Returns the number of DoF not verified.
    """
    n = dofs.shape[0]
    for i in range(n):
        src = prev0 if part[i] == 0 else prev1
        nb = new0.shape[1] if part[i] == 0 else new1.shape[1]
        for c in range(nb):
            sense[i, c] = src[dofs[i], c] if src.shape[0] > 0 else 0
    for new, prev in ((new0, prev0), (new1, prev1)):
        for f in range(new.shape[0]):
            for c in range(new.shape[1]):
                new[f, c] = prev[f, c] if prev.shape[0] > 0 else 0
    kernel_solve(
        xs, R, u, dofs, qlo, qhi, vlim, pos_rows, vel_rows, A_d, H, w, Hw, K, Hreg, freg,
        kappa, n_sum, primal_tol, dual_tol, inf_bound, max_changes, sense, Hy, fy, A, lo, hi,
        scratch, Y, X, xfree_out, mu_out, sense_out, status,
    )  # fmt: skip
    left = 0
    for i in range(n):
        if status[i] != 1:
            left += 1
            continue
        f = dofs[i]
        new = new0 if part[i] == 0 else new1
        for c in range(new.shape[1]):
            new[f, c] = sense_out[i, c]
        for c in range(Y.shape[1]):
            Y_dof[f, c] = Y[i, c]
        Dm = G_dof.shape[2] - 2
        nly = Dm * G_dof.shape[1]
        for p in range(G_dof.shape[1]):
            acc = 0.0
            for d in range(Dm):
                v = Y[i, p * Dm + d]
                G_dof[f, p, d] = v
                acc -= v
            G_dof[f, p, Dm] = acc + 1.0
            G_dof[f, p, Dm + 1] = Y[i, nly + p]
        for p in range(X.shape[1]):
            X_dof[f, p, 0], X_dof[f, p, 1] = X[i, p, 0], X[i, p, 1]
    return left


def working_set_kkt(
    Hf, fv, Af, lo, hi, nly, m, sense, primal_tol, dual_tol, inf_bound, scratch, y, sense_out,
    fix,
):  # fmt: skip
    """Equality-constrained solve on ``sense`` and its KKT check.

    Returns 1 (verified; ``y``, ``sense_out`` set), -1 (singular) or 0 with the change of
    the working set to try in ``fix`` = (index into ``sense``, new value): the worst
    multiplier of the wrong sign dropped, else the worst violated bound or row added.
    See :mod:`~drake_dmp.online.mpc.working_set`.
    """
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
    # The factor is stored by columns, L[b, a] = L_ab (a ≥ b; column b is row b of
    # scratch, of width W ≥ nf + 1 + m), and the triangular solves run column by column:
    # every inner loop is then an update of contiguous entries (vectorised by the
    # compiler) instead of a chain of dependent additions, with each entry receiving the
    # same operations in the same order as the row-by-row (dot-product) form, so the
    # results are the same to the last bit. (Flat, with unsigned offsets: numba then
    # omits the negative-index wraparound that keeps LLVM from vectorising.)
    # r = L⁻¹(-f) and the rows of Zᵀ = (L⁻¹ A_Gᵀ)ᵀ are the border of the factor of
    # [H_FF; -fᵀ; A_G] (rows nf, nf+1..nf+g of each column): the forward substitutions'
    # operations in their order, done in the Cholesky's column updates (the same bits;
    # recorded fig10 steps: the kernel 68 -> 51 µs median, hand 251 -> 234 µs).
    W = scratch.shape[1]
    end = nf + 1 + g
    L = scratch
    Lf = scratch.ravel()
    for b in range(nf):
        ib = idx[b]
        for a in range(b, nf):
            L[b, a] = Hf[idx[a], ib]
        L[b, nf] = -fv[ib]
        for q in range(g):
            L[b, nf + 1 + q] = Af[act[q], ib]
    # Cholesky of the free block, column by column (left-looking), four earlier columns
    # per pass over column j (fewer loops and stores; each entry still subtracts the
    # products in the order of k)
    for j in range(nf):
        ojj = np.uint64(j * W + j)
        mj = np.uint64(end - j)
        k = 0
        while k + 4 <= j:
            c0, c1, c2, c3 = L[k, j], L[k + 1, j], L[k + 2, j], L[k + 3, j]
            o0 = np.uint64(k * W + j)
            o1 = o0 + np.uint64(W)
            o2 = o1 + np.uint64(W)
            o3 = o2 + np.uint64(W)
            for a in range(mj):
                v = Lf[ojj + a]
                v -= Lf[o0 + a] * c0
                v -= Lf[o1 + a] * c1
                v -= Lf[o2 + a] * c2
                v -= Lf[o3 + a] * c3
                Lf[ojj + a] = v
            k += 4
        while k < j:
            c0 = L[k, j]
            o0 = np.uint64(k * W + j)
            for a in range(mj):
                Lf[ojj + a] -= Lf[o0 + a] * c0
            k += 1
        v = L[j, j]
        if v <= 0.0:
            return -1
        dj = np.sqrt(v)
        L[j, j] = dj
        for a in range(j + 1, end):
            L[j, a] = L[j, a] / dj
    # r and the rows of Zᵀ, contiguous
    rv = scratch[ny]
    for q in range(g):
        Zq = scratch[ny + 2 + q]
        for k in range(nf):
            Zq[k] = L[k, nf + 1 + q]
    for k in range(nf):
        rv[k] = L[k, nf]
    mu = np.zeros(max(g, 1))
    if g > 0:
        Sg = np.empty((g, g))
        rhs = np.empty(g)
        for q in range(g):
            Zq = scratch[ny + 2 + q]
            v = -bval[q]
            for k in range(nf):
                v += Zq[k] * rv[k]
            rhs[q] = v
            for q2 in range(q + 1):
                Zq2 = scratch[ny + 2 + q2]
                v = 0.0
                for k in range(nf):
                    v += Zq[k] * Zq2[k]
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
    t = scratch[ny + 1]
    for a in range(nf):
        v = rv[a]
        for q in range(g):
            v -= scratch[ny + 2 + q, a] * mu[q]
        t[a] = v
    for a in range(nf - 1, -1, -1):
        La = L[a]
        v = t[a]
        for k in range(a + 1, nf):
            v -= La[k] * t[k]
        t[a] = v / La[a]
    for c in range(ny):
        y[c] = 0.0
    for a in range(nf):
        y[idx[a]] = t[a]
    # ---- KKT check; the new working set, or the change to try (fix) when it fails:
    # drop the worst multiplier of the wrong sign, else add the worst violated constraint
    for c in range(nb):
        sense_out[c] = 0
    scale = gradient_scale(Hf, fv, y, scratch[ny + 2 + m])
    drop, drop_val = -1, 0.0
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
            bad = abs(mu[q]) * mag / (dual_tol * (1.0 + scale))
            if bad > 1.0 and bad > drop_val:
                drop, drop_val = nly + r, bad
        elif mu[q] != 0.0:
            sense_out[nly + r] = s
    # multipliers of the fixed bounds: the gradient there, ≥ 0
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
            bad = -v / (dual_tol * (mag + scale))
            if bad > 1.0 and bad > drop_val:
                drop, drop_val = c, bad
        elif v > 0.0:
            sense_out[c] = 3
    if drop >= 0:
        fix[0], fix[1] = drop, 0
        return 0
    add, add_side, add_val = -1, 0, primal_tol
    for c in range(nly):
        if sense[c] == 0 and -y[c] > add_val:
            add, add_side, add_val = c, 3, -y[c]
    for r in range(m):
        if is_act[r]:
            continue
        v = 0.0
        nrm = 0.0
        for c in range(ny):
            v += Af[r, c] * y[c]
            nrm += Af[r, c] * Af[r, c]
        nrm = np.sqrt(nrm) if nrm > 0.0 else 1.0
        if hi[nly + r] < inf_bound and (v - hi[nly + r]) / nrm > add_val:
            add, add_side, add_val = nly + r, 1, (v - hi[nly + r]) / nrm
        if lo[nly + r] > -inf_bound and (lo[nly + r] - v) / nrm > add_val:
            add, add_side, add_val = nly + r, 3, (lo[nly + r] - v) / nrm
    if add >= 0:
        fix[0], fix[1] = add, add_side
        return 0
    return 1


def gradient_scale(Hf, fv, y, acc):
    """Largest magnitude of the terms of the gradient ``H y + f`` (the rounding's scale).

    ``H`` is symmetric: the terms ``|H_ck y_k|`` are added for every c at once, k by k
    (``acc``: workspace of length n), in the order of the row sums ``Σ_k |H_ck y_k|``.
    """
    n = Hf.shape[0]
    for c in range(n):
        acc[c] = abs(fv[c])
    Hflat = Hf.ravel()
    for k in range(n):
        yk = y[k]
        ok = np.uint64(k * n)
        for c in range(np.uint64(n)):
            acc[c] += abs(Hflat[ok + c] * yk)
    out = 0.0
    for c in range(n):
        out = max(out, acc[c])
    return out


def shift_working_set(sense, out, nly, Dm, n_sum, P, m):
    """``sense`` moved one step earlier along the window, into ``out`` (first nly + m entries).

    The layout of :mod:`~drake_dmp.online.mpc.kernel`: the bounds of λ[k+p] (Dm per step,
    p = 0..P), the P+1 sums, then blocks of P state rows (p = 1..P). Step p gets step
    p+1's entries and the last step keeps its own: the working set of step k's solve as a
    start for step k+1 (plain slices: the numpy path calls it uncompiled).
    """
    out[: nly - Dm] = sense[Dm:nly]
    out[nly - Dm : nly] = sense[nly - Dm : nly]
    r = nly
    if n_sum > 0:
        out[r : r + n_sum - 1] = sense[r + 1 : r + n_sum]
        out[r + n_sum - 1] = sense[r + n_sum - 1]
        r += n_sum
    while r + P <= nly + m:
        out[r : r + P - 1] = sense[r + 1 : r + P]
        out[r + P - 1] = sense[r + P - 1]
        r += P
