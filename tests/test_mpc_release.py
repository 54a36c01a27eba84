"""When a face that cuts the goal off gives way to a silhouette line (``face_choice="release"``).

Trial ids are those of the packaged ``obstacle_2d_10k`` campaign (its seed 2026); the
numbers in the comments were measured on main 5e3db45 (before the hold release) by
replaying the trial with :func:`drake_dmp.campaign.engine.run_trial`.
"""

import numpy as np
import pytest

from drake_dmp.campaign import example_config, load_config
from drake_dmp.campaign.engine import run_trial
from drake_dmp.online.mpc.checks import is_blocked
from drake_dmp.online.mpc.faces import HOLD, LEAD, Support, choose_face, silhouette

BOX = ((0.0, 0.0), (1.0, 1.0))  # faces +x, +y, -x, -y
GOAL = np.array([2.0, 0.5])  # behind the box seen from the left: no face has q and goal free


@pytest.fixture(scope="module")
def campaign():
    return load_config(example_config("obstacle_2d_10k"))


def _box():
    from drake_dmp.online.obstacles import Polytope

    return Polytope.box(*BOX)


def test_a_face_that_holds_the_state_gives_its_line_at_once():
    """On the left face (within HOLD) the release choice gives the silhouette line with no
    previous line and no stall; farther away it keeps the face, as before."""
    box, qdot = _box(), np.array([1.0, 0.0])
    held = choose_face(box, np.array([-0.5 * HOLD, 0.4]), qdot, GOAL, choice="release")
    assert isinstance(held, Support)
    assert held.vertex in ((0.0, 0.0), (0.0, 1.0))
    far = np.array([-10 * HOLD, 0.4])
    assert choose_face(box, far, qdot, GOAL, choice="release") == 2
    assert isinstance(choose_face(box, far, qdot, GOAL, choice="silhouette"), Support)
    # a face that does not cut the goal off is kept however close q is
    free = np.array([-1.0, 0.5])
    assert choose_face(box, np.array([-0.5 * HOLD, 0.4]), qdot, free, choice="release") == 2
    assert choose_face(box, np.array([-0.5 * HOLD, 0.4]), qdot, GOAL, choice="goal_aware") == 2


def test_a_face_that_sliding_passes_or_that_pushes_does_not_hold():
    """The goal (2, 1.5) projects onto the left face's line at (0, 1.5), past the top-left
    vertex: sliding up the face takes the state round, so the face is kept. A face that
    moves toward the state (pushes it) is kept too (measured on the 600 other trials:
    lines at pushing faces lost 2 runs that the faces had brought to the goal, 4090 and
    8575); one that moves along itself or away holds."""
    from drake_dmp.online.obstacles import Polytope

    q, qdot = np.array([-0.5 * HOLD, 0.4]), np.array([1.0, 0.0])
    assert choose_face(_box(), q, qdot, np.array([2.0, 1.5]), choice="release") == 2
    pushing = Polytope.box(*BOX, velocity=np.array([-0.1, 0.0]))
    assert choose_face(pushing, q, qdot, GOAL, choice="release") == 2
    assert isinstance(choose_face(pushing, q, qdot, GOAL, choice="silhouette"), Support)
    for v in ([0.0, 0.1], [0.1, 0.0]):
        moving = Polytope.box(*BOX, velocity=np.array(v))
        assert isinstance(choose_face(moving, q, qdot, GOAL, choice="release"), Support)


@pytest.mark.parametrize("trial", [11, 514])
def test_held_detours_finish_in_time(campaign, trial):
    """Trials still arriving at t_end with the stall release: 11 was 0.338 from the goal,
    moving at 1.73 /s; 514 was 0.045 away. Released where the face holds the state, both
    reach the goal: no BLOCKED, no penetration, no clipping, no fallback."""
    row = run_trial(campaign, trial)
    assert row["free_path"]
    assert row["reached"]
    assert row["steps_blocked"] == 0
    assert row["n_penetrating_samples"] == 0
    assert row["n_clipping_segments"] == 0
    assert row["fallback_steps"] == 0


def _binding_row(P=3):
    """One row ``-q_x ≤ 0`` on every predicted state, binding at the plan X (q_x = 0)."""
    Hc = np.zeros((P, 1, 2))
    Hc[:, 0, 0] = -1.0
    return Hc, np.zeros((P, 1)), np.ones((P, 1), dtype=bool), np.zeros((2, P, 2))


def test_closing_in_on_the_goal_is_not_blocked():
    """A detour whose measured length stalls while the plain distance keeps falling (trial
    1962 with the hold release: BLOCKED for 12 steps at 0.6 /s, then reached the goal)."""
    xs = np.array([[0.5, 0.0], [0.0, 0.0]])
    key = ((0, 1),)
    # detour progress last at step 10, a new best plain distance at step 38
    progress = (0.9, 10, ((key, 0.9),), (0.5, 38))
    assert not is_blocked(progress, 40, xs, *_binding_row(), n_steps=30, eps=1e-3)
    stalled = (0.9, 10, ((key, 0.9),), (0.5, 5))  # neither since step 10
    assert is_blocked(stalled, 40, xs, *_binding_row(), n_steps=30, eps=1e-3)
    Hc, Ec, act, X = _binding_row()
    assert not is_blocked(stalled, 40, xs, Hc, Ec - 1.0, act, X, n_steps=30, eps=1e-3)  # slack


def test_turned_line_puts_the_goal_lead_past_the_vertex(monkeypatch):
    """With room to turn (a previous push of 1), the line through the top-left vertex is
    turned until the goal's foot on it is LEAD past the vertex (not just past it), and it
    stays a supporting line."""
    import drake_dmp.online.mpc.faces as faces

    box = _box()
    q, goal = np.array([-1e-9, 0.6]), GOAL
    V = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])

    def foot(line):
        n, b, _, a = line
        d = np.array([n[1], -n[0]])
        d = d if d @ (a - q) > 0 else -d
        return float(d @ (goal - a)), V @ n - b

    first = silhouette(box, q, goal)
    roomy = (first[0], float(first[0] @ q) + 1.0, first[2])
    lead, residuals = foot(silhouette(box, q, goal, roomy))
    assert LEAD <= lead <= LEAD + 0.01  # the least 0.25-degree step that reaches LEAD
    assert np.all(residuals <= 1e-12)
    monkeypatch.setattr(faces, "LEAD", 0.0)
    just, _ = foot(silhouette(box, q, goal, roomy))
    assert 0.0 < just < 0.01
