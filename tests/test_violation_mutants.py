"""online.mpc.violation: the softened fallback's violation accounting against its own LPs.

:func:`~drake_dmp.online.mpc.violation.minimal_violation` is compared with LPs written here
from the dynamics (11) with the states as variables (not the controller's condensed
prediction matrices), solved by SciPy/HiGHS: ``V_s*`` (the sample rows and position
limits, the segment rows free), ``V*`` (every row, ``Σ t_sample ≤ V_s*``) and the least
``Σ |λ̃|`` of a plan with those totals. Its reported slacks are checked against an
independent roll-out of its plan: every row and position limit is broken by no more than
its slack, the velocity limits and ``1ᵀλ = 1, λ ≥ 0`` hold. Rows are given with normals of
norm ≠ 1 (the slacks are distances), DoF of which a row does not involve, finite and
infinite position limits, and velocity limits that bind.
"""

import dataclasses

import numpy as np
import pytest
import scipy.optimize as so
from planar import GOAL, start_state

from drake_dmp.online.mpc import DmpMpc
from drake_dmp.online.mpc.violation import TIER_TOL, minimal_violation, sample_mask

P = 8


@pytest.fixture(scope="module")
def planar(primitives):
    """The planar MPC and its state at step 14 (shifted coordinates)."""
    mpc = DmpMpc(primitives, dt=0.01, horizon=P, goal=GOAL)
    traj = mpc.run(start_state(primitives, 1), 14).trajectory
    x = np.stack([traj.positions[14], traj.velocities[14]], axis=-1)
    x[:, 0] -= GOAL
    return mpc, x


def _reference(spec, ref, xs, u, Hc, Ec, act):
    """``(V_s*, V*, least Σ|λ̃|)`` by LPs on (λ, λ̃, states, row slacks, limit slacks)."""
    F, D = spec.F, spec.D
    rows = list(zip(*np.nonzero(act), strict=True))
    segment = set(spec.segment_slots)
    lim, vel = spec.position_limits, spec.velocity_limits
    nl, nw, nx, nt = F * (P + 1) * D, F * (P + 1), F * P * 2, len(rows)
    npos = 0 if lim is None else 2 * F * P
    n = nl + nw + nx + nt + npos + nw  # the last nw: |λ̃| bounds
    il = np.arange(nl).reshape(F, P + 1, D)
    iw = nl + np.arange(nw).reshape(F, P + 1)
    ix = nl + nw + np.arange(nx).reshape(F, P, 2)
    it = nl + nw + nx + np.arange(nt)
    ip = nl + nw + nx + nt + np.arange(npos).reshape(-1, 2, P)
    ia = n - nw + np.arange(nw).reshape(F, P + 1)
    eq, beq, ub, bub = [], [], [], []

    def row():
        return np.zeros(n)

    for f in range(F):
        for p in range(P + 1):
            r = row()
            r[il[f, p]] = 1.0
            eq.append(r)
            beq.append(1.0)
        for p in range(P):
            for i in range(2):  # x[p+1]_i = Ā_i x[p] + B̄_i (u·λ + λ̃)
                r = row()
                r[ix[f, p, i]] = 1.0
                r[il[f, p]] = -ref.B_d[i] * u[p, f]
                r[iw[f, p]] = -ref.B_d[i]
                b = ref.A_d[i] @ xs[f] if p == 0 else 0.0
                if p:
                    r[ix[f, p - 1]] = -ref.A_d[i]
                eq.append(r)
                beq.append(b)
        for p in range(P + 1):  # a ≥ |λ̃|
            for sign in (1.0, -1.0):
                r = row()
                r[iw[f, p]], r[ia[f, p]] = sign, -1.0
                ub.append(r)
                bub.append(0.0)
    sample_cost = row()
    for j, (p, c) in enumerate(rows):  # (H·q + E)/|H| ≤ t
        norm = np.linalg.norm(Hc[p, c])
        r = row()
        r[ix[:, p, 0]] = Hc[p, c] / norm
        r[it[j]] = -1.0
        ub.append(r)
        bub.append(-Ec[p, c] / norm)
        sample_cost[it[j]] = float(c not in segment)
    if lim is not None:
        for f in range(F):
            lo, hi = lim[f] - spec.goal[f]
            for p in range(P):
                for side, sign, b in ((0, 1.0, hi), (1, -1.0, -lo)):
                    if np.isfinite(b):
                        r = row()
                        r[ix[f, p, 0]], r[ip[f, side, p]] = sign, -1.0
                        ub.append(r)
                        bub.append(b)
        sample_cost[ip.ravel()] = 1.0
    if vel is not None:
        for f in range(F):
            for p in range(P):
                for sign, b in ((1.0, vel[f, 1]), (-1.0, -vel[f, 0])):
                    r = row()
                    r[ix[f, p, 1]] = sign
                    ub.append(r)
                    bub.append(b)
    total_cost = row()
    total_cost[it] = 1.0
    total_cost[ip.ravel()] = 1.0
    bounds = (
        [(0, None)] * nl + [(None, None)] * (nw + nx) + [(0, None)] * (nt + npos + nw)
    )  # fmt: skip

    def lp(cost, extra=()):
        A = np.array(ub + [a for a, _ in extra])
        b = np.array(bub + [b for _, b in extra])
        res = so.linprog(cost, A_ub=A, b_ub=b, A_eq=np.array(eq), b_eq=beq, bounds=bounds,
                         method="highs")  # fmt: skip
        assert res.status == 0, res.message
        return res.fun

    v_s = lp(sample_cost)
    v = lp(total_cost, [(sample_cost, v_s + TIER_TOL)])
    aux_cost = row()
    aux_cost[ia.ravel()] = 1.0
    aux = lp(aux_cost, [(sample_cost, v_s + TIER_TOL), (total_cost, v + TIER_TOL)])
    return v_s, v, aux


def _rolled_out(ref, xs, u, G):
    """(F, P, 2) the states of plan Γ (F, P+1, D+1), step by step."""
    D = u.shape[-1]
    state, out = xs.copy(), []
    for p in range(P):
        drive = np.sum(u[p] * G[:, p, :D], axis=1) + G[:, p, D]
        state = state @ ref.A_d.T + drive[:, None] * ref.B_d
        out.append(state)
    return np.stack(out, axis=1)


def _check(mpc, x, spec, Hc, Ec, act):
    """minimal_violation against the reference LPs and the roll-out of its plan."""
    ref = mpc.references
    _R, u = ref.window(14, P)
    mv = minimal_violation(spec, x, u, Hc, Ec, act)
    assert mv is not None
    v_s, v, aux = _reference(spec, ref, x, u, Hc, Ec, act)
    np.testing.assert_allclose(mv.sample_total, v_s, rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(mv.total, v, rtol=1e-7, atol=1e-8)
    np.testing.assert_array_equal(mv.sample_rows, sample_mask(spec, act))
    G = mv.plan
    assert G.shape == (spec.F, P + 1, spec.D + 1)
    np.testing.assert_allclose(G[..., : spec.D].sum(axis=-1), 1.0, atol=1e-9)
    assert G[..., : spec.D].min() >= -1e-9
    np.testing.assert_allclose(np.abs(G[..., spec.D]).sum(), aux, rtol=1e-6, atol=1e-7)
    X = _rolled_out(ref, x, u, G)
    dist = (np.einsum("pcf,fp->pc", Hc, X[..., 0]) + Ec) / np.linalg.norm(Hc, axis=-1)
    assert np.all(dist[act] <= mv.t_rows[act] + 1e-7)  # each row within its slack
    assert np.all(mv.t_rows[~act] == 0.0)
    assert mv.t_rows.min() >= -1e-9
    if spec.position_limits is not None:
        lo, hi = (spec.position_limits - spec.goal[:, None]).T
        over = np.maximum(X[..., 0] - hi[:, None], lo[:, None] - X[..., 0])  # (F, P)
        assert np.all(over <= mv.t_pos + 1e-7)
    else:
        np.testing.assert_array_equal(mv.t_pos, np.zeros((spec.F, P)))
    if spec.velocity_limits is not None:
        vl = spec.velocity_limits
        assert np.all(X[..., 1] <= vl[:, 1:] + 1e-7)
        assert np.all(X[..., 1] >= vl[:, :1] - 1e-7)
    # the slacks add up to the totals (the LP's own split)
    on_sample = mv.t_rows[mv.sample_rows].sum() + mv.t_pos.sum()
    np.testing.assert_allclose(mv.t_rows.sum() + mv.t_pos.sum(), mv.total, rtol=1e-6, atol=1e-8)
    assert on_sample <= mv.sample_total + 1e-7
    return mv


def _rows(c=2):
    Hc = np.zeros((P, c, 2))
    Ec = np.zeros((P, c))
    return Hc, Ec, np.ones((P, c), dtype=bool)


@pytest.mark.parametrize("segment_slots", [(), (1,)])
def test_conflicting_rows_with_scaled_normals(planar, segment_slots):
    """3 q_x ≤ 3·0.2 and -2 q_x ≤ -2·0.3 (shifted): 0.1 of distance to break at each step,
    not 0.3 or 0.2; with slot 1 a segment row the whole 0.1 goes to it."""
    mpc, x = planar
    spec = dataclasses.replace(mpc.spec, C=2, segment_slots=segment_slots)
    Hc, Ec, act = _rows()
    Hc[:, 0], Ec[:, 0] = (3.0, 0.0), -0.6
    Hc[:, 1], Ec[:, 1] = (-2.0, 0.0), 0.6
    mv = _check(mpc, x, spec, Hc, Ec, act)
    np.testing.assert_allclose(mv.total, P * 0.1, rtol=1e-7)
    if segment_slots:
        assert mv.sample_total <= 1e-9
        np.testing.assert_allclose(mv.t_rows[:, 1], 0.1, atol=1e-7)
        np.testing.assert_allclose(mv.t_rows[:, 0], 0.0, atol=1e-7)
    else:
        np.testing.assert_allclose(mv.sample_total, mv.total)


@pytest.mark.parametrize("segment_slots", [(), (0,)])
def test_a_row_against_a_position_limit(planar, segment_slots):
    """q_y ≥ 0.35 (shifted, a row on the second DoF only) against the limit q_y ≤ 0.25 + g:
    0.1 per step; a limit is a sample row, so a segment row takes it all."""
    mpc, x = planar
    limits = np.array([[-np.inf, np.inf], [-np.inf, GOAL[1] + 0.25]])
    spec = dataclasses.replace(mpc.spec, C=1, segment_slots=segment_slots,
                               position_limits=limits)  # fmt: skip
    Hc, Ec, act = _rows(1)
    Hc[:, 0], Ec[:, 0] = (0.0, -1.0), 0.35
    mv = _check(mpc, x, spec, Hc, Ec, act)
    np.testing.assert_allclose(mv.total, P * 0.1, rtol=1e-7)
    assert mv.t_pos.shape == (2, P)
    np.testing.assert_allclose(mv.t_pos[0], 0.0, atol=1e-9)  # the first DoF is free
    if segment_slots:
        assert mv.sample_total <= 1e-9
        np.testing.assert_allclose(mv.t_pos, 0.0, atol=1e-7)
        np.testing.assert_allclose(mv.t_rows[:, 0], 0.1, atol=1e-7)


def test_a_row_against_a_lower_position_limit(planar):
    """q_x ≤ -0.5 (a row, shifted) against the lower limit q_x ≥ g - 0.4: 0.1 per step."""
    mpc, x = planar
    limits = np.array([[GOAL[0] - 0.4, np.inf], [-np.inf, np.inf]])
    spec = dataclasses.replace(mpc.spec, C=1, position_limits=limits)
    Hc, Ec, act = _rows(1)
    Hc[:, 0], Ec[:, 0] = (1.0, 0.0), 0.5
    mv = _check(mpc, x, spec, Hc, Ec, act)
    np.testing.assert_allclose(mv.total, P * 0.1, rtol=1e-7)


def test_velocity_limits_stay_hard(planar):
    """q_x ≥ x₀ + 0.05 (shifted) at every step, reachable only fast; with |q̇_x| ≤ 0.2 the
    first steps must break the row by more than without the limit."""
    mpc, x = planar
    Hc, Ec, act = _rows(1)
    Hc[:, 0], Ec[:, 0] = (-1.0, 0.0), x[0, 0] + 0.05
    free = _check(mpc, x, dataclasses.replace(mpc.spec, C=1), Hc, Ec, act)
    vel = np.array([[-0.2, 0.2], [-5.0, 5.0]])
    capped = _check(mpc, x, dataclasses.replace(mpc.spec, C=1, velocity_limits=vel), Hc, Ec, act)
    assert capped.total > free.total + 1e-3


def test_only_some_slots_active(planar):
    """An inactive slot of a conflicting pair is not a row: nothing to break there."""
    mpc, x = planar
    spec = dataclasses.replace(mpc.spec, C=2)
    Hc, Ec, act = _rows()
    Hc[:, 0], Ec[:, 0] = (1.0, 1.0), -0.2
    Hc[:, 1], Ec[:, 1] = (-1.0, -1.0), 0.5
    act[::2, 1] = False  # slot 1 on every other step
    mv = _check(mpc, x, spec, Hc, Ec, act)
    # |(1, 1)| = √2: the distance between the two faces is 0.3 / √2 at each active pair
    np.testing.assert_allclose(mv.total, (P // 2) * 0.3 / np.sqrt(2), rtol=1e-7)
