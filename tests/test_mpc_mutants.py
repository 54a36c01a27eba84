"""MPC behaviours a user relies on that no other test pinned (found by sampled mutation runs).

Each test states what a user's bug report would have said: a status reported, a row or
limit met, a face attached to the right time and place, a result that does not depend on
a warm start. Written against :class:`~drake_dmp.online.mpc.DmpMpc` and its step results.
"""

import logging

import numpy as np
import pytest
from mpc_reference import reference_lexicographic_step
from planar import GOAL, make_solves_fail, start_state

from drake_dmp.online.mpc import DmpMpc, MpcStatus, StateConstraint
from drake_dmp.online.mpc.faces import cast_faces, polygon_vertices
from drake_dmp.online.obstacles import Polytope
from drake_dmp.online.qp import QpStatus

CEILING = StateConstraint(np.array([0.0, 1.0]), -0.55, t_end=0.7)  # q_y <= 0.55 until 0.7 s


def test_loose_solver_plan_is_reported_inaccurate_and_not_applied(primitives, caplog):
    """OSQP at 1e-2 tolerances says "solved" with a plan off its rows: not SOLVED, row kept."""
    mpc = DmpMpc(
        primitives, dt=0.01, horizon=10, goal=GOAL, constraints=[CEILING],
        formulation="sparse", backend="osqp", backend_options={"eps_abs": 1e-2, "eps_rel": 1e-2},
        robust_backend=None,
    )  # fmt: skip
    with caplog.at_level(logging.WARNING):
        s = mpc.step(0, start_state(primitives, 1))
    assert s.qp_status is QpStatus.SOLVED_INACCURATE
    assert s.status is not MpcStatus.SOLVED
    assert "off its rows" in caplog.text
    # the applied plan is the fallback's: it meets the row and breaks nothing
    assert s.breaches == ()
    assert s.predicted_states[:, 1, 0].max() <= 0.55 + 1e-6


def test_zero_step_rollout_has_empty_histories(primitives):
    x0 = start_state(primitives, 0)
    roll = DmpMpc(primitives, dt=0.01, horizon=4, goal=GOAL).run(x0, 0)
    assert roll.weights.shape == (0, 2, primitives.n_demos)
    assert roll.aux.shape == (0, 2)
    assert roll.statuses == ()
    np.testing.assert_array_equal(roll.trajectory.positions, x0[None, :, 0])


def test_numpy_integer_step_index_is_the_same_step(primitives):
    """A step index from numpy (e.g. ``np.arange``) is accepted and gives the same step."""
    x0 = start_state(primitives, 2)
    a = DmpMpc(primitives, dt=0.01, horizon=5, goal=GOAL).step(7, x0)
    b = DmpMpc(primitives, dt=0.01, horizon=5, goal=GOAL).step(np.int64(7), x0)
    np.testing.assert_array_equal(a.next_state, b.next_state)
    np.testing.assert_array_equal(a.weights, b.weights)


SQUARE = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0], [1.0, 1.0]])


def _moving_box_run(primitives, **options):
    """The free run's position at 0.5 s, crossed by a box moving at (0.4, -0.4).

    Returns the box, its corners at t = 0, the controller and the start state.
    """
    x0 = start_state(primitives, 1)
    free = DmpMpc(primitives, dt=0.01, horizon=5, goal=GOAL).run(x0, 50)
    v = np.array([0.4, -0.4])
    lower = free.trajectory.positions[50] - v * 0.5 - 0.08
    box = Polytope.box(lower, lower + 0.16, velocity=v)
    mpc = DmpMpc(primitives, dt=0.01, horizon=5, goal=GOAL, obstacles=[box], **options)
    return box, lower + 0.16 * SQUARE, mpc, x0


@pytest.mark.parametrize(
    "options", [{}, {"swept": False}, {"obstacle_margin": 0.01, "face_choice": "goal_aware"}]
)
def test_obstacle_rows_support_the_obstacle_where_it_is_at_their_time(primitives, options):
    """Each obstacle row a step reports at k+1+p is a supporting line of the moving box at
    time (k+1+p) dt (the box touches it, all on its far side), pushed out by the margin."""
    box, corners, mpc, x = _moving_box_run(primitives, **options)
    margin = options.get("obstacle_margin", 0.0)
    n_rows = 0
    for k in range(60):
        s = mpc.step(k, x)
        x = s.next_state
        for p, c in zip(*np.nonzero(s.constraint_active), strict=True):
            placed = corners + box.velocity * (k + 1 + p) * 0.01
            n, e = -s.constraint_normals[p, c], s.constraint_offsets[p, c]  # nᵀq ≥ e free
            np.testing.assert_allclose(np.linalg.norm(n), 1.0, atol=1e-9)
            np.testing.assert_allclose((placed @ n).max(), e - margin, atol=1e-9)
            n_rows += 1
    assert n_rows > 20


@pytest.mark.parametrize("formulation", ["condensed", "sparse"])
def test_step_depends_on_its_memory_not_on_the_controller_history(primitives, formulation):
    """A fresh controller given a rollout's memory takes the rollout's next step: solver
    caches and warm starts kept in the object do not change a result (the sparse backend's
    own warm start: within its tolerance, documented by ``step_from_memory``)."""
    tol = 1e-9 if formulation == "condensed" else 1e-6
    box, _corners, _mpc, x = _moving_box_run(primitives)
    options = {"obstacles": [box], "constraints": [CEILING], "formulation": formulation}
    used = DmpMpc(primitives, dt=0.01, horizon=5, goal=GOAL, **options)
    for k in range(25):
        x = used.step(k, x).next_state
    memory = used.memory
    fresh = DmpMpc(primitives, dt=0.01, horizon=5, goal=GOAL, **options)
    a = used.step(25, x)
    b, after = fresh.step_from_memory(memory, 25, x)
    assert a.status is b.status
    np.testing.assert_allclose(b.next_state, a.next_state, atol=tol)
    np.testing.assert_allclose(b.predicted_states, a.predicted_states, atol=10 * tol)
    if formulation == "condensed":  # (the sparse QP's weights are unique only through ρ)
        np.testing.assert_allclose(b.plan, a.plan, atol=1e-7)
    np.testing.assert_array_equal(b.constraint_active, a.constraint_active)
    assert after.faces == used.memory.faces
    assert used.memory is not memory  # the memory was replaced, not modified
    assert memory.faces != used.memory.faces or memory.plan[0] == 24


def _first_blocked(primitives, blocked_time, pace_time=1e9):
    """The first BLOCKED step; ``pace_time`` 1e9 (default): the stall rule alone (a state
    slowing into rest creeps, and ``creeping`` reports it earlier)."""
    wall = StateConstraint(np.array([0.0, 1.0]), -0.55)  # q_y <= 0.55 for ever: goal cut off
    mpc = DmpMpc(
        primitives, dt=0.01, horizon=10, goal=GOAL, constraints=[wall],
        blocked_time=blocked_time, pace_time=pace_time,
    )  # fmt: skip
    roll = mpc.run(start_state(primitives, 1), 200)
    assert roll.trajectory.positions[:, 1].max() <= 0.55 + 1e-6
    assert set(roll.statuses) == {MpcStatus.SOLVED, MpcStatus.BLOCKED}  # never a fallback
    blocked = [s is MpcStatus.BLOCKED for s in roll.statuses]
    first = blocked.index(True)
    assert all(blocked[first:])  # at rest against the wall from then on
    return first


def test_blocked_is_reported_blocked_time_after_the_last_progress(primitives):
    """The state comes to rest under a wall that cuts the goal off: SOLVED while it moves,
    BLOCKED from ``blocked_time`` after it stopped getting closer."""
    early, late = _first_blocked(primitives, 0.3), _first_blocked(primitives, 0.6)
    assert early > 60  # (it moves toward the wall for ~0.9 s)
    assert abs((late - early) - 30) <= 1  # 0.3 s more at dt = 0.01
    # with the default pace_time (3 tau) the creeping state is BLOCKED earlier, not later
    assert 60 < _first_blocked(primitives, 0.3, pace_time=None) < early


def test_shifted_plan_carries_the_run_for_horizon_minus_one_steps(primitives, monkeypatch):
    """Every QP fails after step 0: steps 1..P-1 apply step 0's plan (its predicted states
    are reached exactly); at step P that plan has run out and the softened QP takes over."""
    P = 5
    mpc = DmpMpc(primitives, dt=0.01, horizon=P, goal=GOAL, robust_backend=None)
    first = mpc.step(0, start_state(primitives, 0))
    assert first.status is MpcStatus.SOLVED
    make_solves_fail(mpc, monkeypatch)
    x = first.next_state
    for k in range(1, P):
        s = mpc.step(k, x)
        assert s.status is MpcStatus.FALLBACK_SHIFTED, k
        np.testing.assert_allclose(s.next_state, first.predicted_states[k], atol=1e-9)
        np.testing.assert_allclose(s.weights, first.plan[k, :, :-1], atol=1e-12)
        x = s.next_state
    last = mpc.step(P, x)
    assert last.status not in (MpcStatus.SOLVED, MpcStatus.FALLBACK_SHIFTED)


def test_fixed_constraint_is_imposed_exactly_on_its_interval(primitives):
    """``t_start ≤ t < t_end`` on the step grid: the slot of step k is active at window
    index p iff 5 ≤ k+1+p < 12 (0.05 s, 0.12 s at dt = 0.01), with its absolute row."""
    far = StateConstraint(np.array([0.6, 0.8]), -3.0, t_start=0.05, t_end=0.12)  # never binds
    mpc = DmpMpc(primitives, dt=0.01, horizon=5, goal=GOAL, constraints=[far])
    x = start_state(primitives, 0)
    for k in range(14):
        s = mpc.step(k, x)
        x = s.next_state
        want = [5 <= k + 1 + p < 12 for p in range(5)]
        np.testing.assert_array_equal(s.constraint_active[:, 0], want, err_msg=f"k={k}")
        normals = np.broadcast_to([0.6, 0.8], (sum(want), 2))
        np.testing.assert_allclose(s.constraint_normals[want, 0], normals)
        np.testing.assert_allclose(s.constraint_offsets[want, 0], -3.0)
        assert not s.constraint_offsets[np.logical_not(want), 0].any()


def test_extra_row_binds_only_the_step_it_is_given_for(primitives):
    """An extra row given for window index 2 (time k+3) holds the predicted state at k+3,
    not its neighbours: q_x ≥ (the free plan's q_x there) + 0.005, binding there only."""
    mpc = DmpMpc(primitives, dt=0.01, horizon=5, goal=GOAL, n_extra_constraints=1)
    x0 = start_state(primitives, 4)  # starts at q_x = 0.3, moving toward 1
    free = mpc.step_from_memory(mpc.initial_memory(), 0, x0)[0]
    Hx, Ex = np.zeros((5, 1, 2)), np.zeros((5, 1))
    bound = free.predicted_states[2, 0, 0] + 0.005
    Hx[2, 0], Ex[2, 0] = [-1.0, 0.0], bound  # -q_x + bound <= 0
    s = mpc.step(0, x0, extra_constraints=(Hx, Ex))
    assert s.status is MpcStatus.SOLVED
    np.testing.assert_array_equal(s.constraint_active[:, 0], [False, False, True, False, False])
    np.testing.assert_allclose(s.predicted_states[2, 0, 0], bound, atol=1e-6)  # binding
    assert s.predicted_states[1, 0, 0] < bound - 1e-3  # not imposed the step before


@pytest.mark.parametrize("formulation", ["condensed", "sparse"])
def test_asymmetric_velocity_limits_bound_each_side(primitives, formulation):
    """(F, 2) velocity limits: q̇_x in [-0.05, 0.6] (the free run reaches more than 0.6
    toward the goal), q̇_y in [-1, 1]."""
    x0 = start_state(primitives, 3)
    lim = np.array([[-0.05, 0.6], [-1.0, 1.0]])
    mpc = DmpMpc(
        primitives, dt=0.01, horizon=10, goal=GOAL, velocity_limits=lim, formulation=formulation
    )
    roll = mpc.run(x0, 80)
    v = roll.trajectory.velocities
    assert v[:, 0].max() <= 0.6 + 1e-6
    assert v[:, 0].max() >= 0.6 - 1e-3  # the upper limit binds
    assert v[:, 0].min() >= -0.05 - 1e-6
    assert np.abs(v[:, 1]).max() <= 1.0 + 1e-6
    assert all(s.breaches == () for s in roll.steps)
    # (sparse DAQP failed 2 of these 80 feasible steps before its cold retry; see
    # test_mpc_robust_sparse.py)
    assert set(roll.statuses) == {MpcStatus.SOLVED}


WALL = Polytope.box([0.55, 0.3], [0.65, 1.2])  # tall: its left face cuts the goal off


@pytest.mark.parametrize("choice", ["goal_aware", "release", "silhouette"])
def test_released_face_lets_the_state_round_a_wall(primitives, choice):
    """A wall between start and goal that no face clears: with faces only the state rests
    against it, 0.46 from the goal, BLOCKED; the default ("release": faces until no
    progress for 0.1 s, then the silhouette line) and "silhouette" go round it."""
    mpc = DmpMpc(primitives, dt=0.01, horizon=5, goal=GOAL, obstacles=[WALL], face_choice=choice)
    roll = mpc.run(start_state(primitives, 1), 300)
    q = roll.trajectory.positions
    assert WALL.signed_distance(q).min() >= -1e-6
    if choice == "goal_aware":
        assert np.linalg.norm(q[-1] - GOAL) > 0.4
        assert roll.statuses[-1] is MpcStatus.BLOCKED
    else:
        np.testing.assert_allclose(q[-1], GOAL, atol=1e-3)
        assert set(roll.statuses) == {MpcStatus.SOLVED}


@pytest.mark.parametrize(
    "constraint",
    [StateConstraint(np.array([0.0, 1.0, 0.0]), -0.5), (np.array([0.0, 1.0]), -0.5)],
    ids=["3-D normal", "tuple"],
)
def test_constraint_of_the_wrong_kind_or_dimension_is_refused(primitives, constraint):
    with pytest.raises(
        ValueError, match=r"constraints\[1\] must be a StateConstraint with a \(2,\)"
    ):
        DmpMpc(primitives, dt=0.01, horizon=5, constraints=[CEILING, constraint])


def test_swept_slots_carry_the_next_time_face_on_the_obstacle_at_the_sample(primitives):
    """Two obstacles (a static box at the free run's 0.25 s position and the moving box),
    the re-check off: slot 2o holds obstacle o's face of time k+1+p, slot 2o+1 the face of
    time k+2+p, which is slot 2o of the next sample, on the obstacle where it is at
    k+1+p (offsets n·v dt apart); every row supports its own obstacle at the sample's
    time, and the run clears both at every sample."""
    moving, moving_corners, _mpc, x0 = _moving_box_run(primitives)
    free = DmpMpc(primitives, dt=0.01, horizon=5, goal=GOAL).run(x0, 25)
    lower = free.trajectory.positions[25] - 0.03
    static = Polytope.box(lower, lower + 0.06)
    obstacles = [(static, lower + 0.06 * SQUARE), (moving, moving_corners)]
    mpc = DmpMpc(
        primitives, dt=0.01, horizon=5, goal=GOAL, obstacles=[static, moving], recheck=False
    )
    roll = mpc.run(x0, 80)
    q, t = roll.trajectory.positions, roll.trajectory.times
    assert static.signed_distance(q).min() >= -1e-9
    assert min(moving.at_time(ti).signed_distance(qi) for ti, qi in zip(t, q, strict=True)) >= -1e-9
    used = np.zeros(4, dtype=int)
    for k, s in enumerate(roll.steps):
        H, E, act = s.constraint_normals, s.constraint_offsets, s.constraint_active
        for o, (ob, corners) in enumerate(obstacles):
            now, nxt = 2 * o, 2 * o + 1
            np.testing.assert_array_equal(act[:-1, nxt], act[1:, now], err_msg=f"k={k}")
            for p in np.flatnonzero(act[:-1, nxt]):
                np.testing.assert_allclose(H[p, nxt], H[p + 1, now], atol=1e-12)
                shift = -H[p, nxt] @ ob.velocity * 0.01
                np.testing.assert_allclose(E[p + 1, now] - E[p, nxt], shift, atol=1e-12)
            for p, c in zip(*np.nonzero(act[:, [now, nxt]]), strict=True):
                placed = corners + ob.velocity * (k + 1 + p) * 0.01
                n = -H[p, now + c]
                np.testing.assert_allclose((placed @ n).max(), E[p, now + c], atol=1e-9)
        used += act.sum(axis=0)
    assert np.all(used > 10)  # every slot was used


def test_softened_step_names_what_it_breaks_in_its_warning(primitives, caplog):
    """Contradictory extra rows (q_x ≤ 0.5 and q_x ≥ 0.7 on every step): the warning lists
    each breach as "row i at step s by amount", comma-separated, as ``breaches`` has them."""
    mpc = DmpMpc(primitives, dt=0.01, horizon=5, goal=GOAL, n_extra_constraints=2)
    Hx, Ex = np.zeros((5, 2, 2)), np.zeros((5, 2))
    Hx[:, 0], Ex[:, 0] = [1.0, 0.0], -0.5
    Hx[:, 1], Ex[:, 1] = [-1.0, 0.0], 0.7
    with caplog.at_level(logging.WARNING, logger="drake_dmp.online.mpc"):
        s = mpc.step(0, start_state(primitives, 0), extra_constraints=(Hx, Ex))
    assert s.status is MpcStatus.FALLBACK_SOFT
    listed = ", ".join(f"row {b.index} at step {b.step} by {b.amount:.3g}" for b in s.breaches)
    assert len(s.breaches) >= 5
    assert f"breaking {listed}" in caplog.text


def test_polygon_vertices_are_the_corners():
    box = Polytope.box([0.2, -0.3], [1.5, 0.7])
    corners = {(0.2, -0.3), (0.2, 0.7), (1.5, -0.3), (1.5, 0.7)}
    got = {tuple(np.round(v, 12)) for v in polygon_vertices(box)}
    assert got == corners
    triangle = np.array([[0.5, 0.25], [2.0, 0.5], [0.75, 1.75]])
    V = polygon_vertices(Polytope.from_vertices_2d(triangle))
    assert len(V) == 3
    for corner in triangle:
        assert np.min(np.linalg.norm(V - corner, axis=1)) < 1e-12


def test_cast_face_is_dropped_when_the_ray_misses():
    """A time whose ray now misses the obstacle loses the face it had; a hit sets it."""
    box = Polytope.box([1.0, -0.5], [2.0, 0.5])
    faces = [{7: 0, 8: 1}]
    x_away = np.array([[0.0, -1.0], [0.0, 0.0]])  # at the origin, moving away (-x)
    cast_faces([box], 7, 0.01, x_away, None, faces)
    assert faces == [{8: 1}]
    x_toward = np.array([[0.0, 1.0], [0.0, 0.0]])  # moving toward the box's left face
    cast_faces([box], 9, 0.01, x_toward, None, faces)
    left = int(np.argmax(box.normals @ [-1.0, 0.0]))
    assert faces == [{8: 1, 9: left}]


def test_wall_whose_top_way_is_shut_is_rounded_below(primitives):
    """The wall with a lid over its top end: the default turns back from the top and goes
    round the bottom end instead. (Before the merge of s5miss it came to rest at
    (0.541, 0.280), 0.02 below-left of the vertex (0.55, 0.3), BLOCKED for ever, as
    ``"silhouette"`` did with the wall alone.)"""
    lid = Polytope.box([0.5, 1.15], [0.7, 1.4])
    mpc = DmpMpc(primitives, dt=0.01, horizon=5, goal=GOAL, obstacles=[WALL, lid])
    roll = mpc.run(start_state(primitives, 1), 300)
    q = roll.trajectory.positions
    assert min(WALL.signed_distance(q).min(), lid.signed_distance(q).min()) >= -1e-6
    np.testing.assert_allclose(q[-1], GOAL, atol=1e-3)


def _contradicted_step(primitives, position_limits):
    """One softened step: extra rows q_x ≤ 0.5 (and, with no limit on q_x, q_x ≥ 0.7)."""
    mpc = DmpMpc(
        primitives, dt=0.01, horizon=5, goal=GOAL, n_extra_constraints=2,
        position_limits=position_limits,
    )  # fmt: skip
    x0 = start_state(primitives, 0)
    x0[:, 0] = [0.45, 0.5]
    Hx, Ex = np.zeros((5, 2, 2)), np.zeros((5, 2))
    Hx[:, 0], Ex[:, 0] = [1.0, 0.0], -0.5
    if position_limits[0][0] == -np.inf:
        Hx[:, 1], Ex[:, 1] = [-1.0, 0.0], 0.7
    s = mpc.step(0, x0, extra_constraints=(Hx, Ex))
    assert s.status is MpcStatus.FALLBACK_SOFT
    per_step = {}
    for b in s.breaches:
        per_step[b.step] = per_step.get(b.step, 0.0) + b.amount
    return s, per_step


def test_softened_step_keeps_finite_position_limits_it_need_not_break(primitives):
    """Contradictory rows 0.2 apart with both DoF boxed in [-1, 2]: the least violation
    breaks only the rows, by the gap at every step, and no limit."""
    s, per_step = _contradicted_step(primitives, [[-np.inf, 2.0], [-1.0, 2.0]])
    assert {b.kind for b in s.breaches} == {"row"}
    assert {b.index for b in s.breaches} <= {0, 1}  # the two extra slots
    assert set(per_step) == set(range(1, 6))
    np.testing.assert_allclose(list(per_step.values()), 0.2, atol=1e-6)
    assert s.predicted_states[..., 0].min() >= -1.0 - 1e-9


def test_softened_step_splits_a_row_against_a_lower_position_limit(primitives):
    """q_x ≤ 0.5 (a row) against the lower limit q_x ≥ 0.7: 0.2 broken per step in total,
    between the row and the limit, and q_x stays in [0.5, 0.7]."""
    s, per_step = _contradicted_step(primitives, [[0.7, 2.0], [-1.0, 2.0]])
    assert {(b.kind, b.index) for b in s.breaches} <= {("row", 0), ("position_limit", 0)}
    assert set(per_step) == set(range(1, 6))
    np.testing.assert_allclose(list(per_step.values()), 0.2, atol=1e-6)
    q = s.predicted_states[:, 0, 0]
    assert np.all((q >= 0.5 - 1e-6) & (q <= 0.7 + 1e-6))


def test_silhouette_takes_the_way_another_obstacle_leaves_open(primitives):
    """Silhouette lines from the start take the wall's shorter, bottom way; with a second
    box shutting it they go over the top and reach the goal, clear of both."""
    lid = Polytope.box([0.5, 0.1], [0.7, 0.35])
    mpc = DmpMpc(
        primitives, dt=0.01, horizon=5, goal=GOAL, obstacles=[WALL, lid], face_choice="silhouette"
    )
    roll = mpc.run(start_state(primitives, 1), 300)
    q = roll.trajectory.positions
    assert min(WALL.signed_distance(q).min(), lid.signed_distance(q).min()) >= -1e-6
    assert q[:, 1].max() > 1.2  # over the top
    np.testing.assert_allclose(q[-1], GOAL, atol=1e-3)


def test_constraint_activity_is_right_at_any_step_index_in_any_order(primitives):
    """Steps taken out of order and across the activity blocks (256 steps): a half-plane
    active on 2.5 s ≤ t < 5.13 s is imposed at window index p of step k iff
    250 ≤ k+1+p < 513."""
    far = StateConstraint(np.array([0.6, 0.8]), -3.0, t_start=2.5, t_end=5.13)
    mpc = DmpMpc(primitives, dt=0.01, horizon=5, goal=GOAL, constraints=[far])
    x = start_state(primitives, 0)
    for k in [0, 255, 256, 250, 248, 511, 512, 509, 1000, 3, 507, 244]:
        s = mpc.step_from_memory(mpc.initial_memory(), k, x)[0]
        want = [250 <= k + 1 + p < 513 for p in range(5)]
        np.testing.assert_array_equal(s.constraint_active[:, 0], want, err_msg=f"k={k}")


@pytest.mark.parametrize(
    "options",
    [{}, {"constraints": [CEILING]}, {"obstacles": [WALL]}, {"formulation": "sparse"}],
    ids=["free", "constraint", "obstacle", "sparse"],
)
def test_step_outputs_are_the_exact_zoh_of_the_reported_plan(primitives, options):
    """next_state = Ā x + B̄ (u[k]ᵀλ[k] + λ̃[k]) with the reported λ, λ̃ (the plan's first
    column); predicted_states[0] = next_state; end_state = the plan's last input applied
    once more to predicted_states[-1]; positions absolute."""
    mpc = DmpMpc(primitives, dt=0.01, horizon=5, goal=GOAL, **options)
    table = mpc.references
    A_d, B_d = table.A_d, table.B_d
    x = start_state(primitives, 1)
    x[:, 1] = [0.3, -0.2]
    for k in range(40):
        s = mpc.step(k, x)
        _R, u = table.window(k, 5)
        np.testing.assert_array_equal(s.weights, s.plan[0, :, :-1])
        np.testing.assert_array_equal(s.aux, s.plan[0, :, -1])
        xs = x - np.c_[GOAL, np.zeros(2)]
        want = xs @ A_d.T + np.outer((u[0] * s.weights).sum(-1) + s.aux, B_d)
        np.testing.assert_allclose(s.next_state, want + np.c_[GOAL, np.zeros(2)], atol=1e-12)
        np.testing.assert_allclose(s.predicted_states[0], s.next_state, atol=1e-9)
        last = s.predicted_states[-1] - np.c_[GOAL, np.zeros(2)]
        drive = (u[5] * s.plan[5, :, :-1]).sum(-1) + s.plan[5, :, -1]
        end = last @ A_d.T + np.outer(drive, B_d) + np.c_[GOAL, np.zeros(2)]
        np.testing.assert_allclose(s.end_state, end, atol=1e-12)
        x = s.next_state


def _failing_hard_qp(mpc, monkeypatch):
    """Every hard solve of ``mpc``'s formulation fails (its plan kept), the LP of the
    softened step too: no input makes them fail."""
    from drake_dmp.online.mpc import fallbacks

    make_solves_fail(mpc, monkeypatch)
    monkeypatch.setattr(fallbacks, "minimal_violation", lambda *a: None)


def _far_row(normal=(1.0, 0.0)):
    Hx, Ex = np.zeros((5, 1, 2)), np.zeros((5, 1))
    Hx[:, 0], Ex[:, 0] = normal, 5.0  # nᵀq + 5 ≤ 0: far off
    return Hx, Ex


@pytest.mark.parametrize("normal", [(1.0, 0.0), (0.6, 0.8)], ids=["one DoF", "coupled"])
def test_penalty_fallback_when_the_lp_fails(primitives, monkeypatch, caplog, normal):
    """Without the LP, the softened step is the quadratic slack penalty QP: it moves toward
    the row it cannot meet (a row on q_x, or on both DoF: one joint QP), and says which
    rows it breaks."""
    x = start_state(primitives, 0)
    mpc = DmpMpc(
        primitives, dt=0.01, horizon=5, goal=GOAL, n_extra_constraints=1, robust_backend=None
    )
    _failing_hard_qp(mpc, monkeypatch)
    with caplog.at_level(logging.WARNING, logger="drake_dmp.online.mpc"):
        s = mpc.step(0, x, extra_constraints=_far_row(normal))
    free = DmpMpc(primitives, dt=0.01, horizon=5, goal=GOAL).step(0, x)
    assert s.status is MpcStatus.FALLBACK_SOFT
    assert "quadratic slack penalty" in caplog.text
    assert {(b.kind, b.index) for b in s.breaches} == {("row", 0)}
    n = np.array(normal)
    assert np.all(s.aux * n <= 0.0)  # pushed toward the row's side
    assert s.predicted_states[-1, :, 0] @ n < free.predicted_states[-1, :, 0] @ n - 1e-3


def test_projector_fallback_when_every_qp_and_the_lp_fail(primitives, monkeypatch):
    """The last fallback (3): the projector DS (8), λ̃ = 0; from a demonstration's start
    that is the unconstrained MPC's step (the paper's claim, to 1e-6); the rows it breaks
    are reported. (The solves and the LP are made to fail: no input makes them.)"""
    x = start_state(primitives, 0)
    mpc = DmpMpc(
        primitives, dt=0.01, horizon=5, goal=GOAL, n_extra_constraints=1, robust_backend=None
    )
    _failing_hard_qp(mpc, monkeypatch)
    monkeypatch.setattr(mpc._formulation, "solve_soft", lambda *a: (False, None, None, 0.0))
    s = mpc.step(0, x, extra_constraints=_far_row())
    free = DmpMpc(primitives, dt=0.01, horizon=5, goal=GOAL).step(0, x)
    assert s.status is MpcStatus.FALLBACK_PROJECTOR
    assert s.plan.shape == (6, 2, primitives.n_demos + 1)
    np.testing.assert_array_equal(s.aux, 0.0)
    np.testing.assert_allclose(s.weights.sum(axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(s.next_state, free.next_state, atol=1e-6)
    assert {(b.kind, b.index) for b in s.breaches} == {("row", 0)}
    assert {b.step for b in s.breaches} == set(range(1, 6))
    assert mpc.memory.plan is None  # nothing to shift from at the next step


def test_condensed_path_itself_solves_position_limited_steps(primitives):
    """Without the robust re-solve (which would hide a failing fast path behind Clarabel):
    position limits the run presses against are solved by the condensed QP, and held."""
    lim = np.array([[-0.3, 0.9], [-np.inf, np.inf]])
    mpc = DmpMpc(
        primitives, dt=0.01, horizon=10, goal=[0.9, 1.0], position_limits=lim,
        robust_backend=None,
    )  # fmt: skip
    roll = mpc.run(start_state(primitives, 3), 120)
    q = roll.trajectory.positions
    assert set(roll.statuses) == {MpcStatus.SOLVED}
    assert q[:, 0].min() >= -0.3 - 1e-6
    assert q[:, 0].max() <= 0.9 + 1e-6
    assert q[:, 0].max() >= 0.9 - 1e-3  # the upper limit is reached


def test_contradictory_rows_are_reported_infeasible_by_the_condensed_qp(primitives):
    a = StateConstraint(np.array([1.0, 0.0]), -0.5)  # q_x <= 0.5
    b = StateConstraint(np.array([-1.0, 0.0]), 0.7)  # q_x >= 0.7
    mpc = DmpMpc(primitives, dt=0.01, horizon=5, goal=GOAL, constraints=[a, b], robust_backend=None)
    s = mpc.step(0, start_state(primitives, 0))
    assert s.qp_status is QpStatus.INFEASIBLE
    assert s.status is MpcStatus.FALLBACK_SOFT


def test_softened_step_with_a_position_limit_is_the_lexicographic_optimum(primitives):
    """0.3 ≤ q_x ≤ 0.2 (0.1 broken per step however split) with q_x in [-5, 0.25] as a
    position limit: the step is the two-stage optimum of the independent reference
    (Clarabel, DAQP), the limit kept although the objective wants q_x at 0.3."""
    x0 = start_state(primitives, 1)
    traj = DmpMpc(primitives, dt=0.01, horizon=10, goal=GOAL).run(x0, 14).trajectory
    x = np.stack([traj.positions[14], traj.velocities[14]], axis=-1)
    rows = [
        StateConstraint(np.array([1.0, 0.0]), -0.2),
        StateConstraint(np.array([-1.0, 0.0]), 0.3),
    ]
    limits = [[-5.0, 0.25], [-np.inf, np.inf]]
    mpc = DmpMpc(
        primitives, dt=0.01, horizon=10, goal=GOAL, constraints=rows, position_limits=limits
    )
    v_star, ref = reference_lexicographic_step(mpc, 14, x)
    s = mpc.step(14, x)
    assert s.status is MpcStatus.FALLBACK_SOFT
    np.testing.assert_allclose(sum(b.amount for b in s.breaches), v_star, atol=1e-6)
    assert ref.predicted_states[:, 0, 0].max() > 0.25 - 1e-6  # the limit binds
    np.testing.assert_allclose(s.next_state, ref.next_state, atol=2e-5)
    np.testing.assert_allclose(s.predicted_states, ref.predicted_states, atol=2e-5)
