"""When a face that cuts the goal off gives way to a silhouette line (``face_choice="release"``).

Trial ids are those of the packaged ``obstacle_2d_10k`` campaign (its seed 2026); the
numbers in the comments were measured on main 5e3db45 (before the hold release) by
replaying the trial with :func:`drake_dmp.campaign.engine.run_trial`.
"""

import numpy as np
import pytest

from drake_dmp.campaign import example_config, load_config
from drake_dmp.campaign.engine import run_trial
from drake_dmp.online.mpc.faces import HOLD, Support, choose_face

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
