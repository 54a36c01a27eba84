"""Runs that cannot reach the goal in time: the side kept inside a thin obstacle, creeping.

Trial ids are those of the packaged ``obstacle_2d_10k`` campaign (its seed 2026), replayed
here without Drake (:class:`~drake_dmp.online.mpc.DmpMpc` in closed loop from the trial's
scenario: the campaign's rows to 1e-9); the numbers in the comments were measured on
main 9cf6cf6, before these changes.
"""

import numpy as np
import pytest

from drake_dmp.campaign import example_config, load_config
from drake_dmp.campaign.config import trial_seed
from drake_dmp.online.clusters import HullFace
from drake_dmp.online.mpc import DmpMpc, MpcStatus
from drake_dmp.online.mpc.checks import creeping, is_blocked, recent_ways
from drake_dmp.online.mpc.faces import cast_faces
from drake_dmp.online.mpc.scenarios import family_paths, family_primitives, sample_scenario
from drake_dmp.online.mpc.stress import scenario_mpc
from drake_dmp.online.obstacles import Polytope

SLIVER = ((0.0, 0.0), (1.0, 0.02))  # faces +x, +y, -x, -y; 2 cm thick
BELOW = np.array([0.5, -1.0])


def _face(poly, direction):
    """The face whose outward normal is closest to ``direction``."""
    return int(np.argmax(poly.normals @ np.asarray(direction)))


def _cast(q, qdot, before):
    faces = [{4: before}]
    x = np.column_stack([q, qdot])
    cast_faces([Polytope.box(*SLIVER)], 5, 0.01, x, BELOW, faces)
    return faces[0][5]


def test_a_state_inside_a_thin_obstacle_keeps_the_side_it_came_from():
    """From above (+y at t-1), a plan's end 5 mm above the bottom: the ray cast from inside
    gave the nearest face, the bottom (-y), whose line faces away from the top's; both on
    one sample met only where the lines cross (trial 7311: 2.7 units away)."""
    assert _cast([0.5, 0.005], [0.0, -1.7], before=1) == 1
    # an adjacent nearest face (+x, normals 90 degrees apart) is the ray cast's as before
    assert _cast([0.995, 0.012], [0.0, -1.7], before=1) == 0
    # the row before a line or a cluster's hull face (offsets at t = 0; here static)
    assert _cast([0.5, 0.005], [0.0, -1.7], before=HullFace((0.0, 1.0), 0.02)) == HullFace(
        (0.0, 1.0), 0.02
    )
    # a triangle's acute vertex: the faces meeting there are > 90 degrees apart, but their
    # lines meet at the vertex, so the ray cast's nearest face is kept
    tri = Polytope.from_vertices_2d(np.array([[0.0, 0.0], [1.0, 0.1], [0.0, 0.2]]))
    faces, x = [{4: _face(tri, [0.1, 1.0])}], np.array([[0.95, 0.0], [0.098, -1.0]])
    cast_faces([tri], 5, 0.01, x, BELOW, faces)
    assert faces[0][5] == _face(tri, [0.1, -1.0])
    # without a row at t-1 the nearest face, as before
    faces, x = [{}], np.array([[0.5, 0.0], [0.005, -1.7]])
    cast_faces([Polytope.box(*SLIVER)], 5, 0.01, x, BELOW, faces)
    assert faces[0][5] == 3


def test_recent_ways_keep_the_last_steps():
    h = ()
    for i in range(40):
        h = recent_ways(h, 1.0 - i, ((0, 1),), 2.0 - i, keep=31)
    assert len(h) == 31
    assert h[0] == (1.0 - 9, ((0, 1),), 2.0 - 9)
    assert h[-1] == (1.0 - 39, ((0, 1),), 2.0 - 39)
    assert recent_ways((), 0.5, (), 0.5, keep=31) == ((0.5, (), 0.5),)


def _history(ways, plains=None, keys=None):
    plains = ways if plains is None else plains
    keys = [()] * len(ways) if keys is None else keys
    return tuple(zip(ways, keys, plains, strict=True))


def test_creeping_is_progress_too_slow_for_the_pace_time():
    """Over 30 steps, at a pace of 300 steps (3 s at 10 ms): the distance must fall by a
    tenth of what is left."""
    slow = np.linspace(0.41, 0.38, 31)  # 3 cm of 0.38 in 0.3 s (trial 2785: 1 mm per step)
    assert creeping(_history(slow), 30, 300.0)
    fast = np.linspace(0.45, 0.38, 31)
    assert not creeping(_history(fast), 30, 300.0)
    # the plain distance falling fast enough is progress too
    assert not creeping(_history(slow, plains=fast), 30, 300.0)
    # too few steps known, or the detour changed: not creeping
    assert not creeping(_history(slow[1:]), 30, 300.0)
    keys = [((0, 1),)] + [((0, -1),)] * 30
    assert not creeping(_history(slow, keys=keys), 30, 300.0)
    # gathering speed out of a slow start (3 cm in 0.3 s, 2.5 of them in the last 0.1 s,
    # trial 7535 at 1.7 /s) is not creeping; slowing into rest is
    start = np.r_[np.linspace(0.41, 0.405, 21), np.linspace(0.405, 0.38, 11)[1:]]
    assert not creeping(_history(start), 30, 300.0)
    stop = np.r_[np.linspace(0.41, 0.385, 21), np.linspace(0.385, 0.38, 11)[1:]]
    assert creeping(_history(stop), 30, 300.0)


def test_creeping_while_a_row_binds_is_blocked():
    Hc = np.zeros((3, 1, 2))
    Hc[:, 0, 0] = -1.0  # -q_x <= 0, binding at X (q_x = 0)
    Ec, act, X = np.zeros((3, 1)), np.ones((3, 1), dtype=bool), np.zeros((2, 3, 2))
    xs = np.array([[0.0, 0.0], [0.4, 0.0]])
    progress = (0.4, 38, (((), 0.4),), (0.4, 38))  # progress 2 steps ago
    assert not is_blocked(progress, 40, xs, Hc, Ec, act, X, n_steps=30, eps=1e-3)
    assert is_blocked(progress, 40, xs, Hc, Ec, act, X, n_steps=30, eps=1e-3, creep=True)
    # not while the row is slack, nor at the goal
    assert not is_blocked(progress, 40, xs, Hc, Ec - 1.0, act, X, 30, 1e-3, creep=True)
    at_goal = np.zeros((2, 2))
    assert not is_blocked(progress, 40, at_goal, Hc, Ec, act, X, 30, 1e-3, creep=True)


def test_pace_time_must_be_positive():
    with pytest.raises(ValueError, match="pace_time"):
        DmpMpc(family_primitives(0), dt=0.01, horizon=5, pace_time=0.0)


@pytest.fixture(scope="module")
def campaign():
    return load_config(example_config("obstacle_2d_10k"))


def _closed_loop(campaign, trial):
    scenario = sample_scenario(campaign.params, trial_seed(campaign.seed, trial))
    mpc = scenario_mpc(scenario)
    x = scenario.start_state
    statuses, speeds = [], []
    for k in range(round(scenario.t_end / scenario.dt) + 1):
        step = mpc.step(k, x)
        statuses.append(step.status)
        speeds.append(float(np.linalg.norm(x[:, 1])))
        x = step.next_state
    distance = float(np.linalg.norm(x[:, 0] - mpc.goal))
    return distance, 0.01 * family_paths(scenario.family)[1], statuses, max(speeds)


def test_a_plan_end_inside_a_sliver_no_longer_throws_the_state_away(campaign):
    """Trial 7311: a plan with |λ̃| 5.8e4 threw the state to (-59, -17) at 1,077 units/s; it
    came back 0.074 from the goal at 1.5 s, every step SOLVED."""
    distance, tolerance, statuses, speed = _closed_loop(campaign, 7311)
    assert distance <= tolerance
    assert speed < 5.0  # the demonstrations' speeds are below 2.2 units/s
    assert set(statuses) == {MpcStatus.SOLVED}


@pytest.mark.parametrize("trial", [700, 3761])
def test_resting_short_of_the_goal_while_creeping_along_a_detour_is_blocked(campaign, trial):
    """700 came to rest 0.34 from the goal, 3761 0.15, next to a silhouette line that binds
    at the end of the plan; the detour shortened by 1-2 mm per 0.3 s, so neither was ever
    BLOCKED (0 of 151 steps)."""
    distance, tolerance, statuses, _ = _closed_loop(campaign, trial)
    assert distance > tolerance
    assert MpcStatus.BLOCKED in statuses
    assert statuses[-1] is MpcStatus.BLOCKED
