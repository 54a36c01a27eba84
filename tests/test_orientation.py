"""Tests for drake_dmp.model.orientation: quaternion checks, sign continuity, log/exp, charts."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from drake_dmp.model.orientation import (
    angle_between,
    check_quaternions,
    conjugate,
    exp_map,
    from_tangent,
    log_map,
    make_continuous,
    mean_quaternion,
    multiply,
    slerp,
    to_tangent,
)


def _wxyz(rot: Rotation) -> np.ndarray:
    return np.roll(rot.as_quat(), 1, axis=-1)  # scipy is [x, y, z, w]


def test_exp_log_agree_with_scipy():
    r = np.random.default_rng(0).normal(0, 1.0, (200, 3))
    r = r[np.linalg.norm(r, axis=1) < np.pi - 1e-3]
    q = exp_map(r)
    ref = _wxyz(Rotation.from_rotvec(r))
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", q, ref)), 1.0, atol=1e-12)
    np.testing.assert_allclose(log_map(q), r, atol=1e-12)
    np.testing.assert_allclose(log_map(-q), r, atol=1e-12)  # sign-blind


def test_small_angles_are_exact_to_rounding():
    r = np.array([[1e-10, -2e-10, 3e-11], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(log_map(exp_map(r)), r, rtol=1e-9, atol=1e-24)
    np.testing.assert_allclose(np.linalg.norm(exp_map(r), axis=1), 1.0, atol=1e-15)


def test_product_matches_scipy_composition():
    rng = np.random.default_rng(1)
    a, b = Rotation.random(20, random_state=rng), Rotation.random(20, random_state=rng)
    q = multiply(_wxyz(a), _wxyz(b))
    ref = _wxyz(a * b)
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", q, ref)), 1.0, atol=1e-12)
    np.testing.assert_allclose(multiply(q, conjugate(q))[:, 0], 1.0, atol=1e-12)


def test_tangent_chart_roundtrip_and_goal_at_zero():
    rng = np.random.default_rng(2)
    goal = _wxyz(Rotation.random(random_state=rng))
    q = _wxyz(Rotation.random(50, random_state=rng))
    r = to_tangent(q, goal)
    np.testing.assert_allclose(angle_between(from_tangent(r, goal), q), 0.0, atol=1e-7)
    np.testing.assert_allclose(to_tangent(goal, goal), 0.0, atol=1e-15)
    # |r| is the angle still to go to the goal
    np.testing.assert_allclose(np.linalg.norm(r, axis=1), angle_between(q, goal), atol=1e-12)


def test_angle_between_matches_scipy():
    rng = np.random.default_rng(3)
    a, b = Rotation.random(30, random_state=rng), Rotation.random(30, random_state=rng)
    np.testing.assert_allclose(
        angle_between(_wxyz(a), -_wxyz(b)), (a.inv() * b).magnitude(), atol=1e-12
    )


def test_make_continuous_removes_sign_flips():
    s = np.linspace(0, 1, 40)
    q = slerp(np.array([1.0, 0, 0, 0]), exp_map(np.array([0, 0, 2.5])), s)
    flipped = q * np.where(np.random.default_rng(4).random(40) < 0.5, -1.0, 1.0)[:, None]
    out = make_continuous(flipped)
    assert np.all(np.einsum("ij,ij->i", out[1:], out[:-1]) > 0)
    np.testing.assert_allclose(np.abs(out), np.abs(q))


def test_slerp_constant_speed_shortest_arc():
    q0 = exp_map(np.array([0.3, 0.0, 0.0]))
    q1 = -exp_map(np.array([0.3, 0.0, 1.2]))  # the sign must not matter
    s = np.linspace(0, 1, 11)
    q = slerp(q0, q1, s)
    total = angle_between(q0, q1)
    np.testing.assert_allclose(angle_between(q0, q), s * total, atol=1e-12)
    np.testing.assert_allclose(angle_between(q[-1], q1), 0.0, atol=1e-7)


def test_mean_quaternion_sign_blind():
    g = exp_map(np.array([0.1, 0.2, 0.3]))
    qs = multiply(g, exp_map(np.array([[0.05, 0, 0], [-0.05, 0, 0], [0, 0.05, 0], [0, -0.05, 0]])))
    qs[1] *= -1
    assert angle_between(mean_quaternion(qs), g) < 1e-12


def test_check_quaternions_normalises():
    np.testing.assert_allclose(
        check_quaternions([[2.0, 0, 0, 0], [0, 0, 3.0, 4.0]])[1], [0, 0, 0.6, 0.8]
    )


@pytest.mark.parametrize(
    ("value", "match"),
    [
        ([[1.0, 0, 0, 0], [0.0, 0, 0, 0]], r"quaternions\[1\] is \[0.0, 0.0, 0.0, 0.0\].*non-zero"),
        ([[1.0, 0, np.nan, 0]], r"quaternions\[0\] .*expected finite"),
        ([[1.0, 0, np.inf, 0]], r"quaternions\[0\] .*expected finite"),
        ([1.0, 0, 0], r"quaternions must have shape \(\.\.\., 4\)"),
    ],
)
def test_check_quaternions_errors(value, match):
    with pytest.raises(ValueError, match=match):
        check_quaternions(value)


def test_shape_errors():
    with pytest.raises(ValueError, match=r"r must have shape \(\.\.\., 3\)"):
        exp_map(np.zeros(4))
    with pytest.raises(ValueError, match=r"q must have shape \(\.\.\., 4\)"):
        log_map(np.zeros(3))
    with pytest.raises(ValueError, match=r"quaternions must have shape \(T, 4\)"):
        make_continuous(np.zeros(4))
