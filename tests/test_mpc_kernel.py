"""The condensed MPC kernel (drake_dmp.online.mpc.kernel) against independent paths.

Recorded closed-loop steps of the Fig. 10 and the hand-sized benchmark problems; the
kernel's QP data against the numpy data of :class:`CondensedFormulation`, its compiled
solve against the numpy path (:func:`working_set_solve`) and a 30-digit KKT solution, and
whole rollouts against the DAQP path (``fast_kernel=False``).

The weights λ of these QPs lie in directions of curvature ``2 tikhonov = 2e-7`` next to
``2 ν = 2e4`` (condition ~1e11): two double-precision solves of the same KKT system agree
there to ~1e-7 only, and DAQP's λ is up to 3e-3 from the exact solution (measured on the
hand benchmark: 50 digits) while the kernel's is within ~2e-8. The predicted states and
the auxiliary inputs are well conditioned: those are compared at 1e-8 and tighter.
"""

from functools import cache

import numpy as np
import pytest

from drake_dmp.bench import mpc as bench_mpc
from drake_dmp.compiled import numba_enabled
from drake_dmp.online.mpc import DmpMpc
from drake_dmp.online.mpc.daqp_kernel import row_classes
from drake_dmp.online.mpc.working_set import VERIFIED, working_set_iterate

pytestmark = pytest.mark.skipif(not numba_enabled(), reason="numba off: the kernel is not used")


def _problem(case):
    if case == "fig10":
        prims, con, starts = bench_mpc.fig10_problem()
        return prims, {"constraints": [con]}, starts
    prims, limits, starts = bench_mpc.hand_problem()
    return prims, {"position_limits": limits}, starts


def _mpc(case, **options):
    prims, kw, _ = _problem(case)
    return DmpMpc(prims, dt=bench_mpc.DT, horizon=bench_mpc.HORIZON, backend_options=options, **kw)


@cache
def _recorded(case, n_steps=40):
    """Inputs of the one-DoF solves of ``n_steps`` closed-loop steps: one per (step, kind)."""
    mpc = _mpc(case)
    form = mpc._formulation
    x = _problem(case)[2][0].copy()
    out = []
    for k in range(n_steps):
        xs = x.copy()
        xs[:, 0] -= mpc.goal
        R, u = mpc.references.window(k, mpc.P)
        Hc, Ec, act = mpc._constraints(k, None, [])
        qlo, qhi, groups, _ = row_classes(Hc, Ec, act, form.qlim if form.has_pos else None)
        S_free, S_bounded = form._split(qlo, qhi, groups)
        ws = dict(mpc.memory.working_sets)
        for kind, S in (("free", S_free), ("bounded", S_bounded)):
            if S.size:
                out.append((xs, R, u, qlo, qhi, kind, S.copy(), ws))
        x = mpc.step(k, x).next_state
    return mpc, out


def _run_kernel(mpc, rec):
    """Kernel solve of a recorded batch; ``(kernel, sense in, with_pos, with_vel, nb, m)``."""
    form = mpc._formulation
    kern = form.kernel
    xs, R, u, qlo, qhi, kind, S, ws = rec
    bounded = kind == "bounded"
    pos, vel = bounded and form.pos_rows, bounded and form.has_vel
    m = kern.n_rows(pos, vel)
    nb = kern.nly + m
    sense = np.zeros((S.size, nb), dtype=np.intc)
    sets = ws.get(("kernel", kind))  # the kind's working sets, one row per DoF
    if sets is not None:
        sense[:] = sets[S]
    vlim = form.vlim if vel else None
    assert kern.solve(xs, R, u, S, qlo, qhi, vlim, sense, with_pos=pos, with_vel=vel)
    return kern, sense, nb, m


@pytest.mark.parametrize("case", ["fig10", "hand"])
def test_kernel_data_equals_condensed_numpy_data(case):
    """H, f, the rows and bounds without matrix products = the vectorised numpy data."""
    mpc, recs = _recorded(case)
    form = mpc._formulation
    for rec in recs:
        xs, R, u, qlo, qhi, kind, S, _ = rec
        kern, _, nb, m = _run_kernel(mpc, rec)
        d = form._condense(xs, R, u)
        A, lo, hi, H, f, _soft = form._batch_problem(S, kind == "bounded", d, qlo, qhi)
        n = S.size
        scale = np.abs(H).max()
        np.testing.assert_allclose(kern.Hy[:n], H, rtol=0, atol=1e-13 * scale)
        np.testing.assert_allclose(kern.fy[:n], f, rtol=0, atol=1e-12 * (1 + np.abs(f).max()))
        np.testing.assert_allclose(kern.A[:n, :m], A, rtol=0, atol=1e-15)
        np.testing.assert_allclose(kern.lo[:n, :nb], lo, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(kern.hi[:n, :nb], hi, rtol=1e-13, atol=1e-13)
        # the predicted states of the kernel's y: the free response plus Υ y
        X = d.xfree[S] + np.einsum("fij,fj->fi", d.Uy[S], kern.Y[:n]).reshape(n, -1, 2)
        np.testing.assert_allclose(kern.X[:n], X, rtol=0, atol=1e-12)


@pytest.mark.parametrize("case", ["fig10", "hand"])
def test_compiled_solve_matches_numpy_path(case):
    mpc, recs = _recorded(case)
    n_verified = n_total = n_differ = 0
    for rec in recs:
        kern, sense, nb, m = _run_kernel(mpc, rec)
        for i in range(rec[6].size):
            n_total += 1
            st, y, new = working_set_iterate(
                kern.Hy[i], kern.fy[i], kern.A[i, :m], kern.lo[i, :nb], kern.hi[i, :nb],
                sense[i], layout=(kern.Dm, kern.n_sum, mpc.P),
            )  # fmt: skip
            if st != kern.status[i]:  # a borderline acceptance, decided by rounding
                n_differ += 1
            if st != VERIFIED or kern.status[i] != VERIFIED:
                continue
            n_verified += 1
            # the same working set, unless a borderline decision on the way differed: the
            # λ of these QPs are unique only to the conditioning (module docstring), and
            # two verified working sets then give λ apart by up to 0.26 at the same
            # objective (measured: 2 of 800 on the hand recording, shifted starts)
            same_set = np.array_equal(new, kern.sense_out[i, :nb])
            n_differ += int(not same_set)
            nly = kern.nly
            # λ̃ and the state rows are well conditioned; λ (and its sums) to the conditioning
            # λ̃ reaches 300 here, the gradient terms 1e7: 1e-7 relative (measured 1.6e-8)
            aux_scale = max(1.0, np.abs(y[nly:]).max())
            np.testing.assert_allclose(y[nly:], kern.Y[i, nly:], rtol=0, atol=1e-7 * aux_scale)
            rows = kern.A[i, kern.n_sum : m]
            np.testing.assert_allclose(rows @ y, rows @ kern.Y[i], rtol=0, atol=1e-7 * aux_scale)
            H, fv = kern.Hy[i], kern.fy[i]
            obj, obj_k = 0.5 * y @ H @ y + fv @ y, 0.5 * kern.Y[i] @ H @ kern.Y[i] + fv @ kern.Y[i]
            assert abs(obj - obj_k) <= 1e-7 * (1.0 + abs(obj_k))  # terms up to 1e9 here
            # λ to the conditioning: the gradient's rounding grows with λ̃
            if same_set and aux_scale <= 10:
                np.testing.assert_allclose(y[:nly], kern.Y[i, :nly], rtol=0, atol=1e-6)
    assert n_verified >= 0.9 * n_total  # most are verified, after at most MAX_CHANGES
    assert n_differ <= 0.01 * n_total


def test_kernel_matches_30_digit_kkt_solution():
    """The kernel's y against the exact KKT point of its working set (30 digits)."""
    mpmath = pytest.importorskip("mpmath")
    mpmath.mp.dps = 30
    mpc, recs = _recorded("hand", 12)
    checked = 0
    for rec in recs[4::3]:
        kern, sense, nb, m = _run_kernel(mpc, rec)
        i = 0
        if kern.status[i] != VERIFIED:
            continue
        H, f, A = kern.Hy[i], kern.fy[i], kern.A[i, :m]
        lo, hi, s = kern.lo[i, :nb], kern.hi[i, :nb], sense[i]
        nly = kern.nly
        free = np.flatnonzero(np.r_[s[:nly] == 0, np.ones(kern.ny - nly, dtype=bool)])
        act = np.flatnonzero(np.isin(s[nly:], (1, 3)))
        b = np.where(s[nly:] == 1, hi[nly:], lo[nly:])[act]
        nf, g = free.size, act.size
        K = mpmath.zeros(nf + g, nf + g)
        rhs = mpmath.zeros(nf + g, 1)
        for a in range(nf):
            rhs[a] = -mpmath.mpf(f[free[a]])
            for c in range(nf):
                K[a, c] = mpmath.mpf(H[free[a], free[c]])
            for q in range(g):
                K[a, nf + q] = K[nf + q, a] = mpmath.mpf(A[act[q], free[a]])
        for q in range(g):
            rhs[nf + q] = mpmath.mpf(b[q])
        sol = mpmath.lu_solve(K, rhs)
        exact = np.zeros(kern.ny)
        exact[free] = [float(sol[a]) for a in range(nf)]
        err = kern.Y[i] - exact
        assert np.abs(err[kern.nly :]).max() < 1e-12  # λ̃
        assert np.abs(A[kern.n_sum :] @ err).max() < 1e-12  # predicted states (rows)
        assert np.abs(err[: kern.nly]).max() < 1e-7  # λ: measured ≤ 1.6e-8
        checked += 1
    assert checked >= 2


@pytest.mark.parametrize(("case", "n_steps"), [("fig10", 100), ("hand", 60)])
def test_rollouts_match_daqp_path(case, n_steps):
    """Closed loops with and without the kernel: same statuses, states and aux inputs.

    Measured: fig10 positions 6e-9, velocities 5e-8, aux 2e-6 of 47 (4e-8 relative); hand
    (main f5133b0) aux 3.4e-5 of 495 at step 0 (6.8e-8 relative), which moves x[1]'s
    velocity by B̄ Δλ̃ = 3.0e-7. The kernel's solutions are the exact ones to rounding (the
    30-digit test); the DAQP path's λ̃ are this far from them, hence 1e-7 relative of λ̃,
    and for the states 1e-7 of the larger of their own scale and what that λ̃ error moves
    them by in one step (|B̄| max |λ̃|).
    """
    start = _problem(case)[2][1]
    mpc = _mpc(case)
    fast = mpc.run(start, n_steps)
    ref = _mpc(case, fast_kernel=False).run(start, n_steps)
    assert fast.statuses == ref.statuses
    moved = np.abs(mpc.references.B_d).max() * np.abs(ref.aux).max()
    for a, b in (
        (fast.trajectory.positions, ref.trajectory.positions),
        (fast.trajectory.velocities, ref.trajectory.velocities),
        (fast.aux, ref.aux),
    ):
        scale = max(1.0, np.abs(b).max(), moved if b is not ref.aux else 0.0)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-7 * scale)
    # the weights agree as well as DAQP's flat directions allow (see the module)
    np.testing.assert_allclose(fast.weights.sum(axis=-1), 1.0, atol=1e-9)
    assert np.abs(fast.weights - ref.weights).max() < 1e-2


@pytest.mark.parametrize("case", ["fig10", "hand"])
def test_kernel_plan_equals_the_substitution(case):
    """Γ of an all-kernel step = T y + t₀ of its y (the substitution λ_D = 1 - Σ λ_d)."""
    mpc, recs = _recorded(case)
    form = mpc._formulation
    Hc, Ec, act = mpc._constraints(0, None, [])  # single-DoF rows only: no joint QP
    n_kernel = 0
    for xs, R, u, _qlo, _qhi, _kind, _S, ws in recs:
        ok, _st, _raw, G, _X, _ms = form.solve(xs, R, u, Hc, Ec, act, dict(ws))
        assert ok
        y = G.reshape(mpc.F, -1)[:, form.col]
        np.testing.assert_allclose(G.reshape(mpc.F, -1), y @ form.T.T + form.t0, rtol=0, atol=1e-15)
        n_kernel += bool(np.all(form.kernel.status[: mpc.F] == VERIFIED))  # Γ by the kernel
    assert n_kernel >= 0.5 * len(recs)
