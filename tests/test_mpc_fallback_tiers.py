"""The softened fallback keeps the samples out first: sample rows before segment rows.

A step whose rows cannot all be met is softened (issue 8). The rows are in two tiers
(:mod:`drake_dmp.online.mpc.violation`): the *sample rows* (every row but the swept
obstacle faces, and the position limits) and the *segment rows* (the swept faces: the face
of t+1 on the sample at t, ``MpcSpec.segment_slots``). The least violation of the sample
rows comes first; a sample row is never broken to spare a segment row.

Two recorded steps of the 10k campaign of session 4 (main f5133b0), in
tests/data/unavoidable_breach.npz (state and rows as ``MpcStep`` reports them): trial 2785
step 52 and trial 3136 step 77. In both, the face of t and the swept face of t+1 of one
obstacle leave no point at one predicted step, and the least *total* violation put
5.3 mm (2785) and 1.37e-6 (3136) on the sample row: the robot then entered the obstacle
at that sample. The reference here is independent of the controller: Clarabel
(:func:`~drake_dmp.campaign.feasibility.hard_step_feasibility`) for feasibility and a
SciPy/HiGHS LP on the states-as-variables formulation of the dynamics (11) for the least
segment violation.
"""

import dataclasses
import logging
from pathlib import Path

import numpy as np
import pytest
import scipy.optimize as so
from campaign_steps import recorded_step
from planar import GOAL, start_state

from drake_dmp.campaign.feasibility import hard_step_feasibility
from drake_dmp.online.mpc import DmpMpc, MpcStatus
from drake_dmp.online.mpc.condensed import CondensedFormulation
from drake_dmp.online.mpc.fallbacks import RobustSolve, fallback
from drake_dmp.online.mpc.violation import minimal_violation

DATA = np.load(Path(__file__).parent / "data" / "unavoidable_breach.npz")
RECORDED = [(2785, 52), (3136, 77)]


def _recorded(trial, k):
    return recorded_step(DATA, trial, k)


def _rows_rolled_out(mpc, x, u, G, Hc, Ec, act):
    """(P, C) distance of each active row (absolute rows) by an independent roll-out.

    The dynamics (11) act on the state relative to the goal (Ā holds the spring).
    """
    ref, D = mpc.references, mpc.D
    lam, aux = G[..., :D], G[..., D]
    state, out = x - np.c_[mpc.goal, np.zeros(mpc.F)], np.full(act.shape, -np.inf)
    for p in range(mpc.P):
        drive = np.sum(u[p] * lam[:, p], axis=1) + aux[:, p]
        state = state @ ref.A_d.T + drive[:, None] * ref.B_d
        q = state[:, 0] + mpc.goal
        for c in np.flatnonzero(act[p]):
            out[p, c] = (Hc[p, c] @ q + Ec[p, c]) / np.linalg.norm(Hc[p, c])
    return out


def _least_segment_violation(mpc, x, u, Hc, Ec, act, segment):
    """min Σ t over the segment rows with every sample row hard: an LP on (λ, λ̃, states).

    Written from the dynamics (11) with the states (relative to the goal) as variables,
    not the controller's condensed prediction matrices; solved by HiGHS.
    """
    ref, F, D, P = mpc.references, mpc.F, mpc.D, mpc.P
    nl, nw, nx = F * (P + 1) * D, F * (P + 1), F * P * 2
    rows_seg = [(p, c) for p, c in zip(*np.nonzero(act), strict=True) if c in segment]
    nt = len(rows_seg)
    n = nl + nw + nx + nt
    il = np.arange(nl).reshape(F, P + 1, D)
    iw = nl + np.arange(nw).reshape(F, P + 1)
    ix = nl + nw + np.arange(nx).reshape(F, P, 2)
    eq, beq, ub, bub = [], [], [], []
    for f in range(F):
        for p in range(P + 1):
            r = np.zeros(n)
            r[il[f, p]] = 1.0
            eq.append(r)
            beq.append(1.0)
        for p in range(P):
            for i in range(2):  # x[p+1]_i - Ā_i x[p] - B̄_i (u·λ + λ̃) = 0
                r = np.zeros(n)
                r[ix[f, p, i]] = 1.0
                r[il[f, p]] = -ref.B_d[i] * u[p, f]
                r[iw[f, p]] = -ref.B_d[i]
                rhs = 0.0
                if p == 0:
                    rhs = ref.A_d[i] @ (x[f] - [mpc.goal[f], 0.0])
                else:
                    r[ix[f, p - 1]] = -ref.A_d[i]
                eq.append(r)
                beq.append(rhs)
    for p, c in zip(*np.nonzero(act), strict=True):
        h = Hc[p, c] / np.linalg.norm(Hc[p, c])
        r = np.zeros(n)
        r[ix[:, p, 0]] = h
        if (p, c) in rows_seg:
            r[nl + nw + nx + rows_seg.index((p, c))] = -1.0
        ub.append(r)
        bub.append(-(Ec[p, c] + Hc[p, c] @ mpc.goal) / np.linalg.norm(Hc[p, c]))
    bounds = [(0, None)] * nl + [(None, None)] * (nw + nx) + [(0, None)] * nt
    cost = np.r_[np.zeros(n - nt), np.ones(nt)]
    res = so.linprog(cost, A_ub=ub, b_ub=bub, A_eq=eq, b_eq=beq, bounds=bounds, method="highs")
    assert res.status == 0, res.message
    return res.fun


@pytest.mark.parametrize(("trial", "k"), RECORDED, ids=[f"trial{t}-k{k}" for t, k in RECORDED])
def test_recorded_step_keeps_the_samples_out(trial, k, caplog):
    """The breach goes to the segment rows, by the least amount, and no sample enters.

    The plan is stage 2's (the best for (14) among those), solved by Clarabel without
    equilibration where DAQP fails (``lexicographic.STAGE2_BACKEND``; both steps).
    """
    mpc, x, Hc, Ec, act = _recorded(trial, k)
    spec, ref = mpc.spec, mpc.references
    R, u = ref.window(k, mpc.P)
    segment = set(spec.segment_slots)
    assert segment == {1, 3, 5}  # three obstacles, swept faces (the default)
    samples = act.copy()
    samples[:, sorted(segment)] = False
    # preconditions, by Clarabel: the step is infeasible, its sample rows alone are not
    feas = hard_step_feasibility(ref.A_d, ref.B_d, x, R, u, mpc.goal, Hc, Ec, act)
    assert feas.verdict == "infeasible"
    feas = hard_step_feasibility(ref.A_d, ref.B_d, x, R, u, mpc.goal, Hc, Ec, samples)
    assert feas.verdict == "feasible"
    v_ref = _least_segment_violation(mpc, x, u, Hc, Ec, act, segment)
    assert v_ref > 5e-3  # a real breach (10.2 mm + 7.5 mm on 2785, 11.1 mm on 3136)

    xs = x.copy()
    xs[:, 0] -= mpc.goal
    Es = np.where(act, Ec + Hc @ mpc.goal, 0.0)
    mv = minimal_violation(spec, xs, u, Hc, Es, act)
    assert mv.sample_total <= 1e-9
    np.testing.assert_allclose(mv.total, v_ref, rtol=1e-6, atol=1e-9)

    cf = CondensedFormulation(spec)
    caplog.set_level(logging.WARNING, logger="drake_dmp.online.mpc.fallbacks")
    G, _X, status, _plan, _ms, breaches = fallback(
        spec, cf, True, None, k, xs, R, u, Hc, Es, act, "test",
        robust=RobustSolve(spec, "clarabel"), condensed=cf,
    )  # fmt: skip
    assert status is MpcStatus.FALLBACK_SOFT
    assert "constraints softened (lexicographic)" in caplog.text
    g = _rows_rolled_out(mpc, x, u, G, Hc, Ec, act)
    assert g[samples].max() <= 1e-6  # every sample on the free side of its faces
    broken = np.maximum(g[act & ~samples], 0.0).sum()
    assert broken <= v_ref + 1e-6  # the segment rows broken by no more than they must be
    assert breaches
    assert all(b.kind == "row" and b.index in segment for b in breaches)


@pytest.fixture(scope="module")
def planar(primitives):
    """The planar MPC (no obstacle) and its state at step 14 (as test_mpc_lexicographic)."""
    mpc = DmpMpc(primitives, dt=0.01, horizon=10, goal=GOAL)
    traj = mpc.run(start_state(primitives, 1), 14).trajectory
    return mpc, np.stack([traj.positions[14], traj.velocities[14]], axis=-1)


@pytest.mark.parametrize("segment_slots", [(), (1,)])
def test_conflicting_rows_break_the_segment_row(planar, segment_slots):
    """q_x ≤ 0.2 (slot 0) and q_x ≥ 0.3 (slot 1) at every step: 0.1 to break at each.

    One tier: V* = P x 0.1 however it is split. Slot 1 a segment row: V_s* = 0, and the
    plan keeps q_x ≤ 0.2 (analytic: the whole 0.1 on slot 1 at every step).
    """
    mpc, x = planar
    spec = dataclasses.replace(mpc.spec, C=2, segment_slots=segment_slots)
    P, k = spec.P, 14
    R, u = mpc.references.window(k, P)
    Hc = np.zeros((P, 2, 2))
    Hc[:, 0] = (1.0, 0.0)
    Hc[:, 1] = (-1.0, 0.0)
    Ec = np.zeros((P, 2))
    Ec[:, 0], Ec[:, 1] = -0.2, 0.3  # absolute: q_x - 0.2 ≤ 0, 0.3 - q_x ≤ 0
    act = np.ones((P, 2), dtype=bool)
    xs = x.copy()
    xs[:, 0] -= mpc.goal
    Es = Ec + Hc @ mpc.goal
    mv = minimal_violation(spec, xs, u, Hc, Es, act)
    np.testing.assert_allclose(mv.total, P * 0.1, rtol=1e-7)
    cf = CondensedFormulation(spec)
    G, _X, status, *_ = fallback(
        spec, cf, True, None, k, xs, R, u, Hc, Es, act, "test", condensed=cf
    )
    assert status is MpcStatus.FALLBACK_SOFT
    g = _rows_rolled_out(mpc, x, u, G, Hc, Ec, act)
    assert np.maximum(g, 0.0).sum() <= P * 0.1 + 1e-6
    if segment_slots:
        assert mv.sample_total <= 1e-9
        assert g[:, 0].max() <= 1e-6  # the sample row kept at every step
        np.testing.assert_allclose(g[:, 1], 0.1, atol=1e-6)
