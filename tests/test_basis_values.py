"""The basis (3)/(5) against hand-computed values (found wanting by mutation testing)."""

import math

import numpy as np
import pytest

from drake_dmp.model.basis import (
    basis_jacobians,
    constraint_violation,
    fixed_basis,
    gaussian_basis,
    linear_constraints,
)
from drake_dmp.model.config import DmpConfig

C_MAX = 0.9566471509840536  # 1 - (1/99)/σ̂ for ε = 1e-4, M = 100


def test_gaussian_basis_values():
    phi = gaussian_basis([0.3, 0.9], np.array([0.1, 0.5]), np.array([0.2, 0.4]))
    expected = [
        [math.exp(-0.5), math.exp(-0.5 * 0.25)],  # (0.3-0.1)/0.2 = 1, (0.3-0.5)/0.4 = -0.5
        [math.exp(-0.5 * 16), math.exp(-0.5)],  # (0.9-0.1)/0.2 = 4, (0.9-0.5)/0.4 = 1
    ]
    np.testing.assert_allclose(phi, expected, rtol=1e-14)
    assert gaussian_basis(0.5, np.array([0.5]), np.array([0.1])).shape == (1,)


def test_basis_jacobians_match_finite_differences():
    s = np.linspace(0, 1, 7)
    c, w = np.array([0.2, 0.55, 0.8]), np.array([0.15, 0.1, 0.05])
    phi, d_c, d_w = basis_jacobians(s, c, w)
    np.testing.assert_array_equal(phi, gaussian_basis(s, c, w))
    h = 1e-7
    for i in range(3):
        dc = np.zeros(3)
        dc[i] = h
        fd_c = (gaussian_basis(s, c + dc, w) - gaussian_basis(s, c - dc, w))[:, i] / (2 * h)
        fd_w = (gaussian_basis(s, c, w + dc) - gaussian_basis(s, c, w - dc))[:, i] / (2 * h)
        np.testing.assert_allclose(d_c[:, i], fd_c, atol=1e-6)
        np.testing.assert_allclose(d_w[:, i], fd_w, atol=1e-6)


def test_fixed_basis_defaults_to_100_samples_and_one_basis_sits_mid_range():
    c, s = fixed_basis(5, DmpConfig())  # default n_samples = 100: the floor 1/99
    assert c[-1] == pytest.approx(C_MAX, rel=1e-12)
    assert s[-1] == pytest.approx(1 / 99, rel=1e-12)
    c1, s1 = fixed_basis(1, DmpConfig(), 100)
    assert c1 == pytest.approx([0.5 * C_MAX], rel=1e-12)
    assert s1 == pytest.approx([0.2329953009 * (1 - 0.5 * C_MAX)], rel=1e-9)


def test_fixed_basis_spacing_limit_is_exact():
    cfg = DmpConfig()  # Δc = 0.05 on [0, 0.9567]: at most 20 centres
    assert len(fixed_basis(20, cfg)[0]) == 20
    with pytest.raises(ValueError, match=r"n_basis=21 .* use n_basis <= 20"):
        fixed_basis(21, cfg)
    tight = DmpConfig(delta_c=C_MAX / 4)  # exactly the spacing of 5 centres: allowed
    assert np.diff(fixed_basis(5, tight)[0]) == pytest.approx(np.full(4, C_MAX / 4))


def test_linear_constraints_rows():
    cfg = DmpConfig()
    for n, rows in ((1, 4), (2, 9), (3, 14)):  # 4 per basis function + n-1 ordering rows
        G, g = linear_constraints(n, cfg)
        assert G.shape == (rows, 2 * n)
        assert g.shape == (rows,)
    G, g = linear_constraints(2, cfg)
    np.testing.assert_allclose(G[-1], [1.0, -1.0, 0.0, 0.0])
    assert g[-1] == -0.05
    assert np.isclose(g, -1 / 99, rtol=1e-12, atol=0).sum() == 2  # default floor 1/99


def test_constraint_violation_uses_the_given_sample_count():
    cfg = DmpConfig()
    c = np.array([0.2, 0.6])
    w = np.full(2, 0.006)  # above the floor 1/199 of M = 200, below 1/99 of the default
    assert constraint_violation(c, w, cfg, 200) == 0.0
    assert constraint_violation(c, w, cfg) == pytest.approx(1 / 99 - 0.006, rel=1e-12)
    w = np.full(2, 1 / 99)  # on the default floor, below the floor 1/98 of M = 99
    assert constraint_violation(c, w, cfg) == 0.0
    assert constraint_violation(c, w, cfg, 99) == pytest.approx(1 / 98 - 1 / 99, rel=1e-9)


def test_fixed_basis_with_no_room_raises_value_error_even_without_delta_c():
    """M = 2 puts the floor (1) above σ̂: no admissible centre; an error, not a ZeroDivision."""
    with pytest.raises(ValueError, match=r"n_basis=3 basis functions cannot be delta_c=0\.0 apart"):
        fixed_basis(3, DmpConfig(delta_c=0.0), 2)
