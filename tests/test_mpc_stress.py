"""The MPC under seeded stress: one-step optimality against Clarabel, and each failure class.

Seeds are those of :mod:`drake_dmp.online.mpc.stress`; the numbers in the comments were
measured before the fixes (issue: false infeasible, SOLVED off its rows, corner clipping,
resting against a face without saying so).
"""

import numpy as np
import pytest

from drake_dmp.mathprog.mpc_check import check_step, solve_reference, violation
from drake_dmp.online.mpc import DmpMpc, MpcStatus
from drake_dmp.online.mpc.checks import clip_weights, goal_progress
from drake_dmp.online.mpc.faces import (
    PUSH,
    Support,
    choose_face,
    detour_distance,
    segments_to_guard,
    silhouette,
)
from drake_dmp.online.mpc.stress import (
    family_primitives,
    random_one_step,
    random_scenario,
    run_scenario,
    solve_one_step,
)
from drake_dmp.online.obstacles import Polytope, segment_depths
from drake_dmp.online.qp import QpStatus

TOL = 1e-6


def _agrees(ch):
    assert ch.solved
    assert ch.reference_solved
    assert ch.violation <= TOL
    # J within 1e-6 relative (floor 1, see OBJECTIVE_FLOOR) of the reference, both ways
    # (a certified J_ref is within objective_bound of J*)
    assert abs(ch.relative_excess) <= TOL


@pytest.mark.parametrize("seed", [87, 262, 60])
def test_ill_conditioned_steps_solved_on_their_rows(seed):
    """Before: seed 87 SOLVED with λ = -3.8e-3, 60 with -6e-4; 262 "infeasible" (|λ̃*| 1.1e3)."""
    prob = random_one_step(seed)
    step = solve_one_step(prob)
    assert step.status is MpcStatus.SOLVED
    assert step.plan[..., :-1].min() >= -1e-12  # clip_weights: rounding left alone
    ch = check_step(prob, step)
    _agrees(ch)
    assert ch.reference_certified  # polished to the exact active-set solution (certify.py)
    assert ch.aux_error <= TOL


def test_false_infeasible_fallback_keeps_the_constraint(monkeypatch):
    """A feasible step whose QP "fails": the softened step keeps every row (lexicographic).

    The old quadratic slack penalty (1e6 t²) was cheaper than ν λ̃² at the |λ̃| ≈ 1.1e3 that
    seed 262 needs: it broke the face by 0.12. (The robust re-solve is off: it would solve
    the step.)
    """
    prob = random_one_step(262)
    from drake_dmp.online.mpc.stress import problem_mpc

    mpc = problem_mpc(prob, robust_backend=None)
    solve = mpc._formulation.solve
    calls = []

    def fail_first(*args):
        out = solve(*args)
        calls.append(1)
        if len(calls) == 1:
            return (False, QpStatus.INFEASIBLE, "made to fail", *out[3:])
        return out

    monkeypatch.setattr(mpc._formulation, "solve", fail_first)
    step = solve_one_step(prob, mpc)
    assert step.status is MpcStatus.FALLBACK_SOFT
    assert step.breaches == ()
    assert violation(prob, step.plan.transpose(1, 0, 2)) <= TOL
    assert np.abs(step.plan[..., -1]).max() > 1e3  # it paid for λ̃ instead


def test_sparse_clarabel_solved_means_on_the_rows():
    """Before: "clarabel" plans reported solved broke a row by 1.39 and Σλ = 1 by 0.078."""
    for seed in range(12):
        prob = random_one_step(seed)
        step = solve_one_step(prob, formulation="sparse", backend="clarabel")
        if step.status is MpcStatus.SOLVED:
            assert violation(prob, step.plan.transpose(1, 0, 2)) <= TOL, seed


def test_weights_clipped_within_tolerance():
    G = np.array([[[0.5, 0.5 + 5e-9, -5e-9, 3.0]]])
    out = clip_weights(G, 3)
    assert out[..., :3].min() >= 0.0
    np.testing.assert_allclose(out[..., :3].sum(-1), 1.0)
    assert out[0, 0, 3] == 3.0
    same = np.array([[[1.0, -1e-20, 0.0]]])
    assert clip_weights(same, 2) is same  # rounding-level: untouched


def test_segment_tests_agree_with_dense_sampling():
    rng = np.random.default_rng(3)
    ob = Polytope.from_vertices_2d(rng.normal(size=(6, 2)))
    Q = rng.normal(scale=1.5, size=(200, 2))
    guard = segments_to_guard(ob, Q)
    tau = np.linspace(0, 1, 2001)
    for i in range(len(Q) - 1):
        pts = Q[i] + tau[:, None] * (Q[i + 1] - Q[i])
        dense = max(0.0, float(np.max(-np.max(pts @ ob.normals.T - ob.offsets, axis=1))))
        exact = max(0.0, float(segment_depths(ob, Q[i : i + 2], np.zeros(2))[0]))
        assert exact >= dense - 1e-12
        assert exact <= dense + 2e-3 * np.linalg.norm(Q[i + 1] - Q[i])
        assert guard[i] == (exact > 1e-9)


def test_goal_aware_face():
    box = Polytope.box([0.0, 0.0], [1.0, 1.0])  # faces +x, +y, -x, -y
    q, qdot = np.array([-0.5, -0.1]), np.array([1.0, 0.3])  # enters through the left face
    assert choose_face(box, q, qdot, np.array([2.0, 0.5])) == 2  # no other separating face
    assert choose_face(box, q, qdot, np.array([2.0, -0.5])) == 3  # bottom: q and goal free
    assert choose_face(box, q, -qdot, np.array([2.0, -0.5])) is None  # the ray misses


@pytest.mark.parametrize("seed", [17, 2])
def test_swept_faces_clear_the_segments(seed):
    """Without swept faces and re-check (the paper): every sample outside, segments clipping
    corners by 11 mm (17), 1.7 mm (2)."""
    sc = random_scenario(seed)
    paper = run_scenario(sc, swept=False, recheck=False)
    fig = run_scenario(sc)
    assert paper.penetration_at_samples <= TOL
    assert paper.penetration_between_samples > 1e-3
    assert fig.penetration_at_samples <= TOL
    assert fig.penetration_between_samples <= TOL
    assert fig.final_goal_distance <= 0.01 * fig.extent


def test_resting_against_a_face_is_blocked():
    """Seed 47 with faces only: comes to rest 15 % of the extent from the goal (before
    BLOCKED existed, every such step said SOLVED)."""
    fig = run_scenario(random_scenario(47), face_choice="goal_aware")
    assert fig.final_goal_distance > 0.05 * fig.extent
    assert fig.blocked_steps > 0
    assert fig.penetration_at_samples <= TOL


@pytest.mark.parametrize("choice", ["release", "silhouette"])
def test_silhouette_lines_leave_the_face_that_holds_the_state(choice):
    """Seed 47 (resting 15 % of the extent away with faces only): the released face gives
    way to the silhouette line and the run reaches the goal, never BLOCKED, clear at and
    between samples."""
    fig = run_scenario(random_scenario(47), face_choice=choice)
    assert fig.final_goal_distance <= 0.01 * fig.extent
    assert fig.blocked_steps == 0
    assert fig.penetration_at_samples <= TOL
    assert fig.penetration_between_samples <= TOL
    assert not fig.fallback_steps


def _line_residuals(line, points):
    n, b = line[0], line[1]
    return np.asarray(points) @ n - b


def test_silhouette_line_is_a_supporting_line_through_a_vertex():
    box = Polytope.box([0.0, 0.0], [1.0, 1.0])
    V = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    goal = np.array([2.0, 0.6])  # behind the box seen from the left
    # far: the tangent from q (the goal already projects past the vertex): q on the line
    q = np.array([-0.5, 0.6])
    line = silhouette(box, q, goal)
    assert np.all(_line_residuals(line, V) <= 1e-12)  # the box on the -n side
    assert np.min(np.abs(_line_residuals(line, V))) <= 1e-12  # through a vertex
    assert abs(_line_residuals(line, q)) <= 1e-12
    assert np.allclose(line[3], [0.0, 1.0])  # the top way is shorter from y = 0.6
    assert _line_residuals(line, goal) < 0  # the goal is behind the line: a detour
    # at rest on the left face: the tangent is the face's line, turned by at most PUSH
    q = np.array([-1e-9, 0.6])
    first = silhouette(box, q, goal)
    assert np.all(_line_residuals(first, V) <= 1e-12)
    assert -PUSH - 1e-12 <= _line_residuals(first, q) < -0.5 * PUSH
    # the next time's line (side and push kept) is turned further
    second = silhouette(box, q, goal, first[:3])
    assert second[2] == first[2]
    assert -2 * PUSH - 1e-12 <= _line_residuals(second, q) < _line_residuals(first, q)
    assert abs(_line_residuals(silhouette(box, q, goal, turn=False), q)) <= 1e-9


def test_silhouette_avoids_a_way_shut_by_another_obstacle():
    box = Polytope.box([0.0, 0.0], [1.0, 1.0])
    q, goal = np.array([-0.5, 0.6]), np.array([2.0, 0.6])
    lid = Polytope.box([-0.2, 0.9], [0.6, 1.6])  # overlaps the top-left corner
    line = silhouette(box, q, goal, others=[lid])
    assert np.allclose(line[3], [0.0, 0.0])  # the bottom way
    floor = Polytope.box([-0.2, -0.6], [0.6, 0.1])
    assert silhouette(box, q, goal, others=[lid, floor]) is None  # both shut
    # choose_face then keeps the goal-aware face; with a free way it gives the line
    qdot = np.array([1.0, 0.0])
    row = choose_face(box, q, qdot, goal, choice="silhouette")
    n, b, side, a = silhouette(box, q, goal)
    assert isinstance(row, Support)
    assert (row.normal, row.offset, row.side, row.vertex) == (tuple(n), b, side, tuple(a))
    assert choose_face(box, q, qdot, goal, choice="goal_aware") == 2
    assert choose_face(box, q, qdot, goal, choice="paper") == 2


def test_progress_is_measured_along_the_detour():
    box = Polytope.box([0.0, 0.0], [1.0, 1.0])
    goal = np.array([2.0, 0.6])
    line = Support((-1.0, 0.0), 0.0, 1, (0.0, 1.0))
    faces = [{5: line}]
    length, key = detour_distance([box], faces, 5, 0.01, np.array([-0.5, 0.6]), goal)
    assert length == pytest.approx(np.hypot(0.5, 0.4) + np.hypot(2.0, 0.4))
    assert key == ((0, 1),)
    assert detour_distance([box], faces, 6, 0.01, np.array([-0.5, 0.6]), goal) == (2.5, ())
    first = goal_progress(None, 3, np.array([[1.0, 0.0], [0.0, 0.0]]), 1e-3)
    assert first == (1.0, 3, (((), 1.0),), (1.0, 3))
    closer = goal_progress(first, 9, np.array([[0.5, 0.0], [0.0, 0.0]]), 1e-3)
    assert (closer[1], closer[3]) == (9, (0.5, 9))
    stalled = goal_progress(first, 9, np.array([[0.9995, 0.0], [0, 0]]), 1e-3)
    assert stalled[1:] == first[1:]  # closer by less than eps
    # a detour starts: a new key makes progress (the plain best stays where it was) ...
    detour = goal_progress(first, 9, np.array([[1.0, 0.0], [0, 0]]), 1e-3, (3.0, key))
    assert (detour[1], detour[3]) == (9, (1.0, 3))
    # ... the same key again without getting shorter does not, nor the old key again
    again = goal_progress(detour, 12, np.array([[1.0, 0.0], [0, 0]]), 1e-3, (3.0, key))
    assert again[1] == 9
    back = goal_progress(again, 14, np.array([[1.0, 0.0], [0, 0]]), 1e-3)
    assert back[1] == 9


def test_free_runs_are_not_blocked():
    mpc = DmpMpc(family_primitives(0), dt=0.01, horizon=5)
    x0 = family_primitives(0).initial_states[:, 0].copy()
    x0[:, 0] += mpc.goal
    roll = mpc.run(x0, 150)
    assert set(roll.statuses) == {MpcStatus.SOLVED}


def test_held_at_a_position_limit_short_of_the_goal_is_blocked():
    """A goal outside the position limits: the state comes to rest at the limit. Before,
    every step said SOLVED (only rows counted as binding, not limits)."""
    prims = family_primitives(0)
    goal = prims.goal
    x0 = prims.initial_states[:, 0].copy()
    x0[:, 0] += goal
    lo = np.minimum(x0[:, 0], goal) - 1.0
    hi = np.maximum(x0[:, 0], goal) + 1.0
    d = int(np.argmax(np.abs(x0[:, 0] - goal)))  # the DoF that moves most
    cut = goal[d] + 0.3 * (x0[d, 0] - goal[d])  # its limit cuts the goal off
    if x0[d, 0] > goal[d]:
        lo[d] = cut
    else:
        hi[d] = cut
    mpc = DmpMpc(prims, dt=0.01, horizon=5, position_limits=np.c_[lo, hi])
    roll = mpc.run(x0, 200)
    q = roll.trajectory.positions
    assert np.all(q >= lo - 1e-6)
    assert np.all(q <= hi + 1e-6)
    assert abs(q[-1, d] - cut) < 0.1 * abs(x0[d, 0] - goal[d])  # held near the limit
    assert roll.statuses[-1] is MpcStatus.BLOCKED
    assert MpcStatus.SOLVED in roll.statuses[:50]  # not before the state is held
    # limits that do not cut the goal off: never BLOCKED
    wide = DmpMpc(prims, dt=0.01, horizon=5, position_limits=np.c_[lo - 5.0, hi + 5.0])
    assert MpcStatus.BLOCKED not in wide.run(x0, 200).statuses


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"blocked_time": 0.0}, "blocked_time must be a finite number > 0"),
        ({"blocked_progress": -1.0}, "blocked_progress must be a finite number > 0"),
        ({"face_choice": "nearest"}, "face_choice must be one of"),
        ({"release_time": -0.1}, "release_time must be a finite number > 0"),
    ],
)
def test_blocked_option_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        DmpMpc(family_primitives(0), dt=0.01, horizon=5, **kwargs)


def test_generator_errors_and_determinism():
    with pytest.raises(ValueError, match="seed must be a non-negative integer"):
        random_scenario(-1)
    with pytest.raises(ValueError, match="seed must be a non-negative integer"):
        random_one_step(1.5)
    with pytest.raises(ValueError, match="family must be an integer in"):
        family_primitives(99)
    a, b = random_scenario(5), random_scenario(5)
    np.testing.assert_array_equal(a.start, b.start)
    assert [o.offsets.tolist() for o in a.obstacles] == [o.offsets.tolist() for o in b.obstacles]
    p = random_one_step(5)
    np.testing.assert_array_equal(p.E, random_one_step(5).E)


def test_reference_is_independent_and_feasible():
    """The Clarabel formulation meets its rows and matches the fast path on a plain step."""
    prob = random_one_step(1)
    ref = solve_reference(prob)
    assert ref.solved
    assert ref.max_violation <= 1e-7
    assert ref.certified
    assert ref.aux_bound <= 1e-8  # ‖λ̃_ref - λ̃*‖ (|λ̃| up to 560 here); measured 8.6e-11
    ch = check_step(prob, solve_one_step(prob), ref)
    assert abs(ch.relative_excess) <= TOL
    assert ch.aux_error <= TOL


@pytest.mark.slow
def test_hundred_random_steps_against_clarabel():
    """100 seeded one-step problems: every step SOLVED, on its rows, optimal within 1e-6.

    The reference is Clarabel's solution polished to the exact active-set one and certified
    (:func:`drake_dmp.mathprog.certify.polish`). Objective: ``|J_step - J_ref| / max(|J_ref|,
    1) ≤ 1e-6``; λ̃: within 1e-6 relative to ``max(1, |λ̃_ref|)`` (before the polish the
    interior point's own error reached 2.3e-6 on these 100, 6.9e-5 on 1,000; after it, the
    worst over 1,000 is 8.5e-7). Where the certificate is tight, the step's λ̃ is within
    1e-6 of the optimum λ̃* itself (``aux_error + aux_bound ≤ 1e-6``).
    """
    decided = certified = 0
    for seed in range(100):
        prob = random_one_step(seed)
        step = solve_one_step(prob)
        ch = check_step(prob, step)
        _agrees(ch)
        assert ch.aux_error <= TOL
        certified += ch.reference_certified
        decided += ch.aux_error + ch.aux_bound <= TOL  # within 1e-6 of λ̃* itself
    assert certified >= 98  # measured 99 (991 of 1,000)
    assert decided >= 94  # measured 96 (916 of 1,000: see the README)


def test_blocking_wall_reports_blocked_on_the_status_port():
    """Fig. 10's wall kept for ever cuts the goal off: the status port says BLOCKED (5)."""
    from drake_dmp.diagrams import obstacle_2d as o2
    from drake_dmp.online.mpc import StateConstraint
    from drake_dmp.systems.status import STATUS_CODES

    wall = StateConstraint(np.array([0.0, -1.0]), 0.4)  # y >= 0.4, no end
    md = o2.build_mpc_diagram(o2.planar_primitives(), horizon=10, constraints=(wall,))
    run, _ = o2.simulate_mpc(md, o2.FIG10_STARTS[0], t_end=1.5)
    blocked = run.status == STATUS_CODES[MpcStatus.BLOCKED]
    assert blocked[-1]
    assert not blocked[:30].any()  # not while it still moves toward the goal
    assert run.positions[:, 1].min() >= 0.4 - TOL
