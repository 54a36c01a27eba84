"""Orientation maps at their edges: tiny angles, half turns, extreme lengths, sign flips.

References: SciPy's ``Rotation`` (scalar-last quaternions) and Drake's ``AngleAxis``.
"""

import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RotationMatrix
from scipy.spatial.transform import Rotation

from drake_dmp.model.orientation import (
    angle_between,
    check_quaternion,
    check_quaternions,
    exp_map,
    log_map,
    make_continuous,
    slerp,
    to_tangent,
    unwrap_tangent,
)

RNG = np.random.default_rng(20261215)
AXES = RNG.normal(size=(8, 3))
AXES /= np.linalg.norm(AXES, axis=1, keepdims=True)


def _scipy_quat(r: np.ndarray) -> np.ndarray:
    x = Rotation.from_rotvec(r).as_quat()
    return np.r_[x[3], x[:3]]


def _scipy_log(q: np.ndarray) -> np.ndarray:
    return Rotation.from_quat(np.r_[q[1:], q[0]]).as_rotvec()


@pytest.mark.parametrize("theta", [1e-4, 1e-7, 1e-8, 1.0001e-8, 1e-10, 1e-12, 1e-15, 1e-300])
def test_tiny_angles_match_scipy_to_rounding(theta):
    for a in AXES:
        r = theta * a
        with np.errstate(divide="raise", invalid="raise", over="raise"):  # no 0/0, no overflow
            q, back = exp_map(r), log_map(_scipy_quat(r))
        np.testing.assert_allclose(q, _scipy_quat(r), rtol=0, atol=2e-16)
        np.testing.assert_allclose(back, r, rtol=1e-15, atol=0)  # relative, not absolute
        np.testing.assert_allclose(log_map(q), r, rtol=1e-15, atol=0)


def test_zero_rotation_and_zero_quaternion():
    np.testing.assert_array_equal(exp_map(np.zeros(3)), [1.0, 0.0, 0.0, 0.0])
    with np.errstate(divide="raise", invalid="raise", over="raise"):
        np.testing.assert_array_equal(log_map(np.array([1.0, 0.0, 0.0, 0.0])), np.zeros(3))
        np.testing.assert_array_equal(log_map(np.zeros((2, 4))), np.zeros((2, 3)))


@pytest.mark.parametrize("eps", [1e-2, 1e-6, 1e-9, 1e-12, 1e-15])
def test_near_half_turn_both_signs_agree_with_scipy(eps):
    for a in AXES:
        r = (np.pi - eps) * a
        q = exp_map(r)
        np.testing.assert_array_equal(log_map(q), log_map(-q))
        np.testing.assert_allclose(log_map(q), r, rtol=0, atol=1e-14)
        np.testing.assert_allclose(log_map(-q), _scipy_log(-q), rtol=0, atol=1e-14)


@pytest.mark.parametrize(
    "q", [[0.0, 1.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0], [-0.0, 0.0, 0.0, 1.0], [0.0, 0.0, -0.6, 0.8]]
)
def test_exact_half_turn_has_one_branch_for_q_and_minus_q(q):
    q = np.array(q)
    r = log_map(q)
    np.testing.assert_array_equal(r, log_map(-q))  # before: [-π, 0, 0] and [π, 0, 0]
    assert np.linalg.norm(r) == pytest.approx(np.pi, abs=1e-15)
    assert r[np.flatnonzero(r)[0]] > 0  # the documented branch
    assert angle_between(exp_map(r), q) < 1e-15
    ref = _scipy_log(q)  # SciPy may pick -r: the same rotation
    assert min(np.abs(r - ref).max(), np.abs(r + ref).max()) < 1e-15


@pytest.mark.parametrize("scale", [1e-300, 1e-200, 1e-100, 1e-10, 1.0, 1e10, 1e100, 1e200, 1e300])
def test_log_does_not_depend_on_the_length(scale):
    for a in AXES[:4]:
        r = 1.3 * a
        q = exp_map(r)
        with np.errstate(divide="raise", invalid="raise", over="raise"):
            np.testing.assert_allclose(log_map(scale * q), r, rtol=0, atol=1e-15)
    # before: 1e-200 * [1, 1, 0, 0] (a quarter turn) gave r = [2, 0, 0], 1e200 * it gave 0
    np.testing.assert_allclose(log_map(1e-200 * np.array([1.0, 1.0, 0, 0])), [np.pi / 2, 0, 0])


@pytest.mark.parametrize("scale", [1e-11, 1.0, 1e150, 1e200, 1e300])
def test_check_quaternions_normalises_any_finite_length(scale):
    q = exp_map(np.array([0.3, -0.2, 0.9]))
    with np.errstate(
        divide="raise", invalid="raise", over="raise"
    ):  # no overflow in the norm (1e200 gave zeros)
        np.testing.assert_allclose(check_quaternions(scale * q), q, rtol=0, atol=4e-16)
        np.testing.assert_allclose(check_quaternions([scale * q, q]), [q, q], atol=4e-16)
    unit = check_quaternions(q)
    np.testing.assert_array_equal(check_quaternions(unit), unit)  # idempotent, bit for bit


@pytest.mark.parametrize(
    ("value", "error", "match"),
    [
        ("wxyz", TypeError, "quaternions must be an array of real numbers; got str"),
        ([1j, 0, 0, 0], TypeError, "quaternions must be an array of real numbers; got complex"),
        ([1.0, 0.0, 0.0, None], TypeError, "got an entry NoneType"),
        ([1e-13, 0.0, 0.0, 0.0], ValueError, r"quaternions is \[1e-13, 0.0, 0.0, 0.0\] \(norm"),
        ([1e-200, 1e-200, 0, 0], ValueError, r"norm 1.41e-200\); expected a non-zero"),
        ([[1, 0, 0, 0], [0, 0, 0, 0]], ValueError, r"quaternions\[1\] is \[0.0, 0.0, 0.0, 0.0\]"),
    ],
)
def test_check_quaternions_errors(value, error, match):
    with pytest.raises(error, match=match):
        check_quaternions(value)


def test_check_quaternion_wants_exactly_one():
    np.testing.assert_array_equal(check_quaternion([2.0, 0, 0, 0]), [1.0, 0, 0, 0])
    with pytest.raises(
        ValueError, match=r"goal must have shape \(4,\) = \[w, x, y, z\]; got \(1, 4\)"
    ):
        check_quaternion([[1.0, 0, 0, 0]], name="goal")


def test_random_maps_match_scipy_and_drake():
    q = RNG.normal(size=(2000, 4)) * 10.0 ** RNG.uniform(-5, 5, (2000, 1))
    r = log_map(q)
    unit = check_quaternions(q)
    for k in range(len(q)):
        ref = _scipy_log(unit[k])
        if np.linalg.norm(ref) < np.pi - 1e-6:  # away from the branch cut
            np.testing.assert_allclose(r[k], ref, rtol=0, atol=1e-12)
            aa = RotationMatrix(Quaternion(unit[k])).ToAngleAxis()
            np.testing.assert_allclose(r[k], aa.angle() * aa.axis(), rtol=0, atol=1e-12)
    v = RNG.normal(size=(500, 3)) * RNG.uniform(0, 12, (500, 1))  # beyond a full turn
    for k in range(len(v)):
        p, ref = exp_map(v[k]), _scipy_quat(v[k])
        assert min(np.abs(p - ref).max(), np.abs(p + ref).max()) < 1e-12


def test_make_continuous_repairs_one_flipped_sample():
    q = slerp(np.array([1.0, 0, 0, 0]), exp_map(np.array([0.0, 0.0, 2.0])), np.linspace(0, 1, 11))
    for k in (0, 5, 10):
        flipped = q.copy()
        flipped[k] *= -1
        fixed = make_continuous(flipped)
        np.testing.assert_array_equal(fixed, q if k != 0 else -q)  # the first sign is kept
        assert np.all(np.einsum("ij,ij->i", fixed[1:], fixed[:-1]) > 0)


def _turn_through_half_turn():
    """A rotation about an axis from 3.8 rad still to go down to 0: it crosses π."""
    axis = AXES[0]
    angles = np.linspace(3.8, 0.0, 77)
    return angles, axis, exp_map(angles[:, None] * axis)


def test_unwrap_makes_a_half_turn_crossing_continuous():
    angles, axis, q = _turn_through_half_turn()
    raw = to_tangent(make_continuous(q), np.array([1.0, 0, 0, 0]))
    assert np.max(np.linalg.norm(np.diff(raw, axis=0), axis=1)) > 6.0  # the jump at π
    r = unwrap_tangent(raw)
    np.testing.assert_allclose(r, angles[:, None] * axis, rtol=0, atol=1e-13)
    assert np.max(angle_between(exp_map(r), q)) < 1e-14  # the same rotations


def test_unwrap_leaves_short_motions_alone_and_checks_shape():
    r = 0.9 * AXES[:5] * np.linspace(1, 0.1, 5)[:, None]
    np.testing.assert_array_equal(unwrap_tangent(r), r)
    np.testing.assert_array_equal(unwrap_tangent(np.zeros((4, 3))), np.zeros((4, 3)))
    # more than a full turn, through r = 0 and 2π, ending at the chart's centre
    angles = np.linspace(7.5, 0.0, 151)
    q = exp_map(angles[:, None] * AXES[1])
    r = unwrap_tangent(to_tangent(make_continuous(q), np.array([1.0, 0, 0, 0])))
    np.testing.assert_allclose(r, angles[:, None] * AXES[1], atol=1e-7)  # the axis near 2π
    with pytest.raises(ValueError, match=r"r must have shape \(T, 3\); got \(3,\)"):
        unwrap_tangent(np.zeros(3))


def test_product_and_exp_match_drake():
    from pydrake.common.eigen_geometry import AngleAxis

    from drake_dmp.model.orientation import multiply

    for _ in range(200):
        a, b = check_quaternions(RNG.normal(size=(2, 4)))
        ref = (Quaternion(a).multiply(Quaternion(b))).wxyz()
        np.testing.assert_allclose(multiply(a, b), ref, rtol=0, atol=1e-15)
        r = RNG.normal(size=3) * RNG.uniform(0.0, 10.0)
        theta = np.linalg.norm(r)
        drake = Quaternion(AngleAxis(theta, r / theta).rotation()).wxyz()
        p = exp_map(r)
        assert min(np.abs(p - drake).max(), np.abs(p + drake).max()) < 1e-12
