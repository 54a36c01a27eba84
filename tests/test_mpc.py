"""Tests for drake_dmp.online.mpc: prediction matrices, the MPC (14)/(15), obstacles, faults."""

import logging

import numpy as np
import pytest
from planar import GOAL, make_mpc, make_solves_fail, start_state

from drake_dmp.online.generalization import generalize
from drake_dmp.online.mpc import (
    DmpMpc,
    MpcStatus,
    StateConstraint,
    prediction_upsilon,
    prediction_Z,
    state_powers,
)
from drake_dmp.online.obstacles import Polytope
from drake_dmp.online.qp import QpStatus
from drake_dmp.online.references import ReferenceTable

N_STEPS = 150  # 1.5 s at 100 Hz


def test_prediction_matrices_match_simulation():
    rng = np.random.default_rng(0)
    P, D = 6, 4
    A_d = np.array([[0.99, 0.01], [-1.3, 0.77]])
    B_d = np.array([5e-5, 0.01])
    R = rng.standard_normal((P + 1, D, 2))
    u = rng.standard_normal((P + 1, D))
    x0 = rng.standard_normal(2)
    Gam = rng.standard_normal((P + 1, D + 1))
    xs = [x0]
    for p in range(P):
        xs.append(A_d @ xs[-1] + B_d * (u[p] @ Gam[p, :D] + Gam[p, D]))
    xs = np.array(xs)
    dX = xs - np.einsum("pd,pdi->pi", Gam[:, :D], R)
    Z = prediction_Z(R, u, A_d, B_d)
    assert Z.shape == (2 * (P + 1), (D + 1) * (P + 1))
    np.testing.assert_allclose(state_powers(A_d, P) @ x0 + Z @ Gam.ravel(), dX.ravel(), atol=1e-12)
    U = prediction_upsilon(u, A_d, B_d)
    assert U.shape == (2 * P, (D + 1) * (P + 1))
    np.testing.assert_allclose(
        state_powers(A_d, P, start=1) @ x0 + U @ Gam.ravel(), xs[1:].ravel(), atol=1e-12
    )


@pytest.mark.parametrize("d", [0, 3])
def test_unconstrained_equals_projector_ds(primitives, d):
    """The paper's claim: without active constraints the MPC reproduces the DS (8)."""
    x0 = start_state(primitives, d)
    roll = DmpMpc(primitives, dt=0.01, horizon=10, goal=GOAL).run(x0, N_STEPS)
    ds = generalize(primitives, x0[:, 0], x0[:, 1], goal=GOAL, t_end=1.5)
    assert set(roll.statuses) == {MpcStatus.SOLVED}
    np.testing.assert_allclose(roll.trajectory.positions, ds.trajectory.positions, atol=1e-6)
    assert np.abs(roll.aux).max() < 1e-6


def test_outside_hull_close_to_projector_ds(primitives):
    x0 = np.array([[0.6, 0.0], [-0.4, 0.0]])
    roll = DmpMpc(primitives, dt=0.01, horizon=10, goal=GOAL).run(x0, N_STEPS)
    ds = generalize(primitives, x0[:, 0], x0[:, 1], goal=GOAL, t_end=1.5)
    np.testing.assert_allclose(roll.trajectory.positions, ds.trajectory.positions, atol=1e-4)


def test_inactive_coupling_equals_decoupled(primitives):
    x0 = start_state(primitives, 2)
    far = StateConstraint(np.array([1.0, 1.0]), -50.0)  # q_x + q_y <= 50: never binding
    coupled = DmpMpc(primitives, dt=0.01, horizon=10, goal=GOAL, constraints=[far])
    free = DmpMpc(primitives, dt=0.01, horizon=10, goal=GOAL)
    a, b = coupled.run(x0, 80), free.run(x0, 80)
    np.testing.assert_allclose(a.trajectory.positions, b.trajectory.positions, atol=1e-7)


def test_half_plane_holds_then_releases(primitives):
    """Fig. 10 setting: q_y <= 0.55 until t = 0.7 s, then convergence to the goal."""
    x0 = start_state(primitives, 1)
    con = StateConstraint(np.array([0.0, 1.0]), -0.55, t_end=0.7)
    mpc = DmpMpc(primitives, dt=0.01, horizon=10, goal=GOAL, constraints=[con])
    roll = mpc.run(x0, 200)
    t, q = roll.trajectory.times, roll.trajectory.positions
    assert set(roll.statuses) == {MpcStatus.SOLVED}
    assert np.max(q[t < 0.7 - 1e-9, 1] - 0.55) <= 1e-6
    assert np.max(q[:, 1]) > 0.9  # released afterwards
    np.testing.assert_allclose(q[-1], GOAL, atol=1e-2)
    assert np.abs(roll.aux).max() > 1.0  # the auxiliary input did the work


def test_obstacle_avoided(primitives):
    box = Polytope.box([0.45, 0.55], [0.7, 0.8])
    x0 = start_state(primitives, 1)
    free = DmpMpc(primitives, dt=0.01, horizon=5, goal=GOAL).run(x0, N_STEPS)
    assert np.min(box.signed_distance(free.trajectory.positions)) < 0  # would collide
    mpc = DmpMpc(primitives, dt=0.01, horizon=5, goal=GOAL, obstacles=[box])
    roll = mpc.run(x0, N_STEPS)
    assert np.min(box.signed_distance(roll.trajectory.positions)) >= -1e-6
    np.testing.assert_allclose(roll.trajectory.positions[-1], GOAL, atol=1e-2)
    assert any(s.constraint_active.any() for s in roll.steps)


def test_moving_obstacle_avoided(primitives):
    box = Polytope.box([0.45, 1.1], [0.7, 1.35], velocity=[0.0, -0.5])
    x0 = start_state(primitives, 1)
    roll = DmpMpc(primitives, dt=0.01, horizon=5, goal=GOAL, obstacles=[box]).run(x0, N_STEPS)
    t = roll.trajectory.times
    dist = [
        box.at_time(ti).signed_distance(q)
        for ti, q in zip(t, roll.trajectory.positions, strict=True)
    ]
    assert min(dist) >= -1e-6


@pytest.mark.parametrize("coupled", [False, True])
def test_limits_hold(primitives, coupled):
    x0 = start_state(primitives, 3)  # starts at q_x = -0.2
    free = DmpMpc(primitives, dt=0.01, horizon=10, goal=GOAL).run(x0, N_STEPS)
    v_free = np.abs(free.trajectory.velocities).max()
    lim = np.array([[-0.3, 0.9], [-np.inf, np.inf]])
    vmax = 0.8 * v_free
    mpc = DmpMpc(
        primitives,
        dt=0.01,
        horizon=10,
        goal=[0.9, 1.0],
        position_limits=lim,
        velocity_limits=[vmax, vmax],
        constraints=[StateConstraint(np.array([1.0, 1.0]), -50.0)] if coupled else (),
    )
    roll = mpc.run(x0, N_STEPS)
    q, v = roll.trajectory.positions, roll.trajectory.velocities
    assert q[:, 0].max() <= 0.9 + 1e-6
    assert np.abs(v).max() <= vmax + 1e-6
    assert set(roll.statuses) == {MpcStatus.SOLVED}


def test_start_inside_obstacle_escapes(primitives):
    """Unbounded λ̃ makes leaving the obstacle feasible: one large auxiliary input."""
    box = Polytope.box([-0.5, -0.5], [0.5, 0.5])
    x0 = np.array([[0.2, 0.0], [0.1, 0.0]])  # inside
    roll = DmpMpc(primitives, dt=0.01, horizon=5, goal=GOAL, obstacles=[box]).run(x0, N_STEPS)
    assert np.all(np.isfinite(roll.trajectory.positions))
    assert np.all(box.signed_distance(roll.trajectory.positions[1:]) >= -1e-6)
    np.testing.assert_allclose(roll.trajectory.positions[-1], GOAL, atol=1e-2)


def test_start_inside_obstacle_with_velocity_limits_falls_back(primitives, caplog):
    """Leaving within the horizon is impossible at 0.5/s: softened constraints, warned."""
    box = Polytope.box([-0.5, -0.5], [0.5, 0.5])
    x0 = np.array([[0.2, 0.0], [0.1, 0.0]])  # inside
    mpc = DmpMpc(
        primitives, dt=0.01, horizon=5, goal=GOAL, obstacles=[box], velocity_limits=[3.0, 3.0]
    )
    with caplog.at_level(logging.WARNING, logger="drake_dmp.online.mpc"):
        roll = mpc.run(x0, 200)
    assert np.all(np.isfinite(roll.trajectory.positions))
    assert roll.statuses[0] is MpcStatus.FALLBACK_SOFT
    assert roll.steps[0].qp_status is not QpStatus.SOLVED
    assert "softened" in caplog.text
    assert box.signed_distance(roll.trajectory.positions[-1]) > 0
    np.testing.assert_allclose(roll.trajectory.positions[-1], GOAL, atol=2e-2)


def test_contradictory_constraints_fall_back(primitives):
    a = StateConstraint(np.array([1.0, 0.0]), -0.5)  # q_x <= 0.5
    b = StateConstraint(np.array([-1.0, 0.0]), 0.7)  # q_x >= 0.7
    mpc = DmpMpc(primitives, dt=0.01, horizon=5, goal=GOAL, constraints=[a, b])
    roll = mpc.run(start_state(primitives, 0), 30)
    assert np.all(np.isfinite(roll.trajectory.positions))
    assert MpcStatus.SOLVED not in roll.statuses
    assert all(s.qp_status.name in ("INFEASIBLE", "MAX_ITER", "FAILED") for s in roll.steps)


def test_infeasible_rows_break_least_and_report_it(primitives):
    """Contradictory rows: the softened step breaks them by exactly the gap, and says so."""
    mpc = DmpMpc(primitives, dt=0.01, horizon=5, goal=GOAL, n_extra_constraints=2)
    x0 = start_state(primitives, 0)
    first = mpc.step(0, x0)
    Hx = np.zeros((5, 2, 2))
    Ex = np.zeros((5, 2))
    Hx[:, 0], Ex[:, 0] = [1.0, 0.0], -0.5  # q_x <= 0.5
    Hx[:, 1], Ex[:, 1] = [-1.0, 0.0], 0.7  # q_x >= 0.7
    bad = mpc.step(1, first.next_state, extra_constraints=(Hx, Ex))
    # the previous plan breaks this step's rows too: no shifted plan, the least violation
    assert bad.status is MpcStatus.FALLBACK_SOFT
    assert {b.step for b in bad.breaches} == set(range(2, 7))
    per_step = {}
    for b in bad.breaches:
        assert b.kind == "row"
        per_step[b.step] = per_step.get(b.step, 0.0) + b.amount
    np.testing.assert_allclose(list(per_step.values()), 0.2, atol=1e-6)  # the gap, no more
    good = mpc.step(2, bad.next_state)
    assert good.status is MpcStatus.SOLVED
    assert good.breaches == ()


def test_failed_solve_uses_shifted_plan(primitives, monkeypatch):
    """A numerical failure on a feasible QP: the previous plan, which still meets the rows.

    (Without the robust re-solve, which would solve this step: see the next test.)
    """
    mpc = DmpMpc(primitives, dt=0.01, horizon=5, goal=GOAL, robust_backend=None)
    first = mpc.step(0, start_state(primitives, 0))
    make_solves_fail(mpc, monkeypatch, QpStatus.FAILED)
    bad = mpc.step(1, first.next_state)
    assert bad.status is MpcStatus.FALLBACK_SHIFTED
    np.testing.assert_allclose(bad.plan[0], first.plan[1])
    np.testing.assert_allclose(bad.next_state, first.predicted_states[1], atol=1e-9)


def test_failed_condensed_solve_is_re_solved_robustly(primitives, monkeypatch):
    """A step DAQP does not solve is re-solved on Clarabel (sparse): SOLVED, the same plan."""
    mpc = DmpMpc(primitives, dt=0.01, horizon=5, goal=GOAL)
    first = mpc.step(0, start_state(primitives, 0))
    want = mpc.step_from_memory(mpc.memory, 1, first.next_state)[0]
    make_solves_fail(mpc, monkeypatch, QpStatus.INFEASIBLE)
    got = mpc.step(1, first.next_state)
    assert got.status is MpcStatus.SOLVED
    np.testing.assert_allclose(got.next_state, want.next_state, atol=1e-6)
    np.testing.assert_allclose(got.predicted_states, want.predicted_states, atol=1e-5)


def test_robust_backend_is_checked(primitives):
    with pytest.raises(ValueError, match="robust_backend must be None or one of"):
        DmpMpc(primitives, dt=0.01, horizon=5, goal=GOAL, robust_backend="cvxopt")


@pytest.mark.parametrize("backend", ["daqp", "osqp", "mathprog"])
def test_backends_agree_with_clarabel(primitives, backend):
    x0 = start_state(primitives, 1)
    con = StateConstraint(np.array([0.0, 1.0]), -0.55)
    steps = {}
    for name in ("clarabel", "condensed", backend):
        mpc = make_mpc(name, primitives, dt=0.01, horizon=10, goal=GOAL, constraints=[con])
        x = x0
        for k in range(15):  # the constraint becomes active on the way
            s = mpc.step(k, x)
            x = s.next_state
        steps[name] = s
    ref = steps["clarabel"]
    assert ref.status is MpcStatus.SOLVED
    for name in ("condensed", backend):
        s = steps[name]
        assert s.status is MpcStatus.SOLVED, name
        np.testing.assert_allclose(s.next_state, ref.next_state, atol=1e-5)
        np.testing.assert_allclose(s.predicted_states, ref.predicted_states, atol=1e-4)


def test_references_override_and_shapes(primitives):
    table = ReferenceTable(primitives, dt=0.01)
    mpc = DmpMpc(primitives, dt=0.01, horizon=4, goal=GOAL, references=table)
    x0 = start_state(primitives, 0)
    a = mpc.step(3, x0)
    b = mpc.step(3, x0, references=table.window(3, 4))
    np.testing.assert_allclose(a.next_state, b.next_state, atol=1e-7)  # warm start
    assert a.weights.shape == (2, 6)
    assert a.aux.shape == (2,)
    assert a.predicted_states.shape == (4, 2, 2)
    assert a.plan.shape == (5, 2, 7)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"horizon": 0}, "horizon must be an integer >= 1"),
        ({"nu": 0.0}, "nu must be a finite number > 0"),
        ({"kappa": -1.0}, "kappa must be a finite number >= 0"),
        ({"position_limits": [[1.0, 0.0], [0.0, 1.0]]}, "position_limits must have shape"),
        ({"velocity_limits": [-1.0, 1.0]}, "velocity_limits must be positive"),
        ({"goal": [1.0]}, r"goal must be a finite array of shape \(2,\)"),
        ({"obstacles": [Polytope.box([0, 0, 0], [1, 1, 1])]}, "obstacles.0. must be a Polytope"),
    ],
)
def test_constructor_errors(primitives, kwargs, match):
    args = {"dt": 0.01, "horizon": 5} | kwargs
    with pytest.raises(ValueError, match=match):
        DmpMpc(primitives, **args)


def test_step_errors(primitives):
    mpc = DmpMpc(primitives, dt=0.01, horizon=5)
    with pytest.raises(ValueError, match=r"x must be a finite array of shape \(2, 2\)"):
        mpc.step(0, np.full((2, 2), np.nan))
    with pytest.raises(ValueError, match="extra_constraints given but n_extra_constraints is 0"):
        mpc.step(0, np.zeros((2, 2)), extra_constraints=(np.zeros((5, 0, 2)), np.zeros((5, 0))))
    with pytest.raises(ValueError, match="normal must be finite and non-zero"):
        StateConstraint(np.zeros(2), 0.0)


def test_coupled_half_plane_agrees_with_clarabel(primitives):
    """A half-plane with two non-zero normal components: the joint (coupled) QP path."""
    x0 = start_state(primitives, 1)
    con = StateConstraint(np.array([0.3, 1.0]), -0.62)  # 0.3 q_x + q_y <= 0.62
    steps = {}
    for name in ("clarabel", "condensed"):
        mpc = make_mpc(name, primitives, dt=0.01, horizon=10, goal=GOAL, constraints=[con])
        x = x0
        for k in range(20):
            s = mpc.step(k, x)
            x = s.next_state
        steps[name] = s
    ref, fast = steps["clarabel"], steps["condensed"]
    assert ref.status is MpcStatus.SOLVED
    assert fast.status is MpcStatus.SOLVED
    assert (fast.predicted_states[..., 0] @ con.normal + con.offset).max() > -1e-3  # binding
    np.testing.assert_allclose(fast.next_state, ref.next_state, atol=1e-5)
    np.testing.assert_allclose(fast.predicted_states, ref.predicted_states, atol=1e-4)


def test_limit_reached_at_speed_is_solved(primitives):
    """Stopping at a limit 1 cm away at 3/s needs λ̃ ~ 1e2: solved (no fallback), held."""
    x0 = start_state(primitives, 0)
    x0[:, 1] = [-3.0, 0.0]  # moving away from the goal in x
    lim = np.array([[x0[0, 0] - 0.01, np.inf], [-np.inf, np.inf]])
    roll = DmpMpc(primitives, dt=0.01, horizon=10, goal=GOAL, position_limits=lim).run(x0, 60)
    assert set(roll.statuses) == {MpcStatus.SOLVED}
    assert roll.trajectory.positions[:, 0].min() >= lim[0, 0] - 1e-6
    assert np.abs(roll.aux).max() > 10.0
