"""Moving obstacles in the MPC: a run that needs avoiding, and the ray cast (16) in the
obstacle's frame checked against the motions themselves."""

import numpy as np
import pytest
from planar import GOAL, start_state

from drake_dmp.online.mpc import DmpMpc, MpcStatus
from drake_dmp.online.obstacles import Polytope

DT = 0.01


def _min_distance(box, trajectory):
    return min(
        box.at_time(t).signed_distance(q)
        for t, q in zip(trajectory.times, trajectory.positions, strict=True)
    )


@pytest.mark.parametrize("velocity", [[0.0, -0.5], [0.5, 0.0], [0.4, -0.4]])
def test_moving_obstacle_on_the_free_path_is_avoided(primitives, velocity):
    """A box that crosses the free run's position at t = 0.5 s (it would collide)."""
    x0 = start_state(primitives, 1)
    free = DmpMpc(primitives, dt=DT, horizon=5, goal=GOAL).run(x0, 150)
    v = np.asarray(velocity)
    at_half = free.trajectory.positions[50] - v * 0.5  # the box's centre at t = 0
    box = Polytope.box(at_half - 0.08, at_half + 0.08, velocity=v)
    assert _min_distance(box, free.trajectory) < -0.05  # the free run goes through it
    roll = DmpMpc(primitives, dt=DT, horizon=5, goal=GOAL, obstacles=[box]).run(x0, 150)
    assert _min_distance(box, roll.trajectory) >= -1e-6
    assert np.abs(roll.trajectory.positions - free.trajectory.positions).max() > 0.05
    assert any(s.constraint_active.any() for s in roll.steps)
    np.testing.assert_allclose(roll.trajectory.positions[-1], GOAL, atol=1e-3)
    assert set(roll.statuses) == {MpcStatus.SOLVED}


def _first_contact(box, q, qdot, t0, s_max=5.0, n=200001):
    """Where the point ``q + s q̇`` first enters the box at time ``t0 + s`` (sampled).

    Returns ``(s, face)``: the face is the one whose residual becomes ≤ 0 last (the one
    crossed on entry), or ``(None, None)`` when they never meet for ``s ≤ s_max``.
    """
    s = np.linspace(0.0, s_max, n)
    points = q + s[:, None] * qdot
    offsets = box.offsets + box.normals @ box.velocity * (t0 + s[:, None])  # (n, faces)
    residual = points @ box.normals.T - offsets
    inside = np.all(residual <= 0.0, axis=1)
    if not inside.any():
        return None, None
    i = int(np.argmax(inside))
    if i == 0:
        return 0.0, int(np.argmax(residual[0]))
    return s[i], int(np.argmax(residual[i - 1]))


# side -1 is not used: there the face hit cuts the goal off, and the MPC's goal-aware rule
# (drake_dmp.online.mpc.faces) replaces it by another separating face
@pytest.mark.parametrize("side", [1.0])
def test_cast_face_is_where_the_motions_meet(primitives, side):
    """The face kept for time k+1+P is where the planned end state, moving on, meets the
    moving box (16): a box coming across the path from one side is hit on the face
    facing the path, although the end state's own velocity points past it."""
    x0 = start_state(primitives, 1)
    mpc = DmpMpc(primitives, dt=DT, horizon=5, goal=GOAL)
    first, _ = mpc.step_from_memory(mpc.initial_memory(), 0, x0)
    q_end, v_end = first.end_state[:, 0], first.end_state[:, 1]
    speed = np.linalg.norm(v_end)
    across = side * np.array([-v_end[1], v_end[0]]) / speed  # perpendicular to the path
    v = -speed * across  # the box moves across the path as fast as the point moves
    t_end = (1 + 5) * DT
    meet = 0.1 / speed  # the box is 0.1 from the path at t_end; they meet "meet" s later
    centre = q_end + meet * v_end - v * (t_end + meet)  # the box's centre at t = 0
    box = Polytope.box(centre - 0.03, centre + 0.03, velocity=v)
    s, face = _first_contact(box, q_end, v_end, t_end)
    assert s is not None
    assert 0.0 < s < meet
    # the point alone (a static box where the moving one is at t_end) would pass it by
    static = Polytope.box(centre + v * t_end - 0.03, centre + v * t_end + 0.03)
    assert _first_contact(static, q_end, v_end, 0.0)[0] is None
    # swept=False: the paper's rule, one face per sampled time (the default also imposes
    # each face on the sample before it)
    mpc = DmpMpc(primitives, dt=DT, horizon=5, goal=GOAL, obstacles=[box], swept=False)
    step, memory = mpc.step_from_memory(mpc.initial_memory(), 0, x0)
    np.testing.assert_allclose(step.end_state, first.end_state, atol=1e-9)  # not binding yet
    assert memory.faces[0].get(1 + 5) == face
    assert box.normals[face] @ across < 0  # a face turned towards the path, which it crosses
