"""model.checks, learning.poses, demonstrations.poses: input checks left open (mutation run)."""

import numpy as np
import pytest

from drake_dmp.demonstrations.synthetic import minimum_jerk_pose_set
from drake_dmp.learning.poses import learn_poses
from drake_dmp.model import checks


@pytest.fixture(scope="module")
def poses():
    goal = np.array([1.0, 0.0, 0.0, 0.0])
    starts = np.array([[np.cos(0.3), np.sin(0.3), 0.0, 0.0], [np.cos(0.5), 0.0, np.sin(0.5), 0.0]])
    return minimum_jerk_pose_set(
        [[0.1, 0.0, 0.2], [0.0, 0.2, 0.1]], [0.5, 0.5, 0.5], starts, goal,
        duration=1.0, n_samples=60,
    )  # fmt: skip


@pytest.mark.parametrize("value", [-1.0, 2.0, float("nan")])
def test_real_number_with_both_bounds_rejects_either_side_and_nan(value):
    """A lower bound is not forgotten when an upper one is given (nor NaN let through)."""
    with pytest.raises(ValueError, match=r"^x must be a finite number >= 0 and <= 1; got "):
        checks.real_number("x", value, minimum=0.0, maximum=1.0)


def test_demonstration_start_refuses_a_negative_index(poses):
    """d = -1 is not the last demonstration (numpy's indexing): an error naming d."""
    learned = learn_poses(poses, 3)
    with pytest.raises(ValueError, match=r"^d must be an integer >= 0; got -1$"):
        learned.demonstration_start(-1)


NOT_A_DICT = r"^preprocess_options must be a dict of keyword options; got list$"
N_SAMPLES = r"^preprocess_options must not hold 'n_samples'; pass n_samples=\.\.\. itself$"


@pytest.mark.parametrize(
    ("options", "match"), [([("window_length", 5)], NOT_A_DICT), ({"n_samples": 50}, N_SAMPLES)]
)
def test_learn_poses_names_bad_preprocess_options(poses, options, match):
    with pytest.raises(TypeError, match=match):
        learn_poses(poses, 3, preprocess_options=options)


def test_zero_quaternions_are_named_by_their_argument(poses):
    """A zero goal orientation or chart centre: the error names that argument."""
    from drake_dmp.demonstrations.poses import pose_from_tangent

    zero = np.zeros(4)
    with pytest.raises(ValueError, match=r"^goal_orientation is \[0\.0, 0\.0, 0\.0, 0\.0\]"):
        pose_from_tangent(np.zeros(6), zero)
    with pytest.raises(ValueError, match=r"^center is \[0\.0, 0\.0, 0\.0, 0\.0\]"):
        poses[0].tangent(zero)


def test_an_undersampled_step_is_named_where_it_is():
    """Steps of 10, 10, 120 and 10 deg about z: the warning names samples 2 and 3."""
    from drake_dmp.demonstrations.poses import PoseDemonstration
    from drake_dmp.demonstrations.recordings import DemonstrationWarning
    from drake_dmp.model.orientation import exp_map

    angles = np.radians(np.cumsum([0.0, 10.0, 10.0, 120.0, 10.0]))
    quaternions = exp_map(np.outer(angles, [0.0, 0.0, 1.0]))
    with pytest.warns(
        DemonstrationWarning, match=r"^quaternions\[2\] and quaternions\[3\] are 120 deg apart"
    ):
        PoseDemonstration(np.linspace(0.0, 1.0, 5), np.zeros((5, 3)), quaternions)
