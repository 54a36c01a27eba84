"""model.orientation behaviours test_orientation.py left open (sampled mutation run)."""

import warnings

import numpy as np
import pytest

from drake_dmp.model.orientation import check_quaternions, exp_map, mean_quaternion


def test_exp_map_of_zero_rotations_is_the_identity_without_warnings():
    """θ = 0 takes the series branch: no division by zero is even evaluated."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        q = exp_map(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1e-12], [np.pi, 0.0, 0.0]]))
    np.testing.assert_allclose(q[0], [1.0, 0.0, 0.0, 0.0], atol=0.0)
    np.testing.assert_allclose(q[1], [1.0, 0.0, 0.0, 5e-13], atol=1e-18)
    np.testing.assert_allclose(q[2], [0.0, 1.0, 0.0, 0.0], atol=1e-15)


def test_mean_of_quaternions_with_negative_w_is_returned_with_w_positive():
    """Rotations of ~170° about z given with w < 0: the mean is the same rotation, w ≥ 0."""
    angles = np.deg2rad([168.0, 170.0, 172.0])
    q = -np.stack([np.cos(angles / 2), 0 * angles, 0 * angles, np.sin(angles / 2)], axis=1)
    mean = mean_quaternion(q)
    assert mean[0] >= 0.0
    np.testing.assert_allclose(
        mean, [np.cos(np.deg2rad(85)), 0, 0, np.sin(np.deg2rad(85))], atol=1e-4
    )


def test_zero_quaternion_is_refused_with_its_index():
    q = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]])
    with pytest.raises(
        ValueError, match=r"\[1\] is \[0.0, 0.0, 0.0, 0.0\] .*expected a non-zero quaternion"
    ):
        check_quaternions(q)
