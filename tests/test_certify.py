"""The active-set polish and its certificate (drake_dmp.mathprog.certify) on QPs solved by hand."""

import numpy as np
import pytest

from drake_dmp.mathprog.certify import dot2, polish


def _simplex_projection(c):
    """Euclidean projection of c onto {z ≥ 0, Σz = 1} (the sort algorithm)."""
    u = np.sort(c)[::-1]
    css = np.cumsum(u) - 1.0
    k = np.flatnonzero(u - css / np.arange(1, len(c) + 1) > 0)[-1]
    return np.maximum(c - css[k] / (k + 1), 0.0)


def test_projection_onto_the_simplex_is_polished_to_the_exact_point():
    """min ½‖z - c‖², Σz = 1, z ≥ 0 from a point 1e-4 off: the exact projection, certified."""
    rng = np.random.default_rng(3)
    c = rng.normal(size=8)
    exact = _simplex_projection(c)
    n = len(c)
    z0 = exact + 1e-4 * rng.normal(size=n)
    cert = polish(
        np.eye(n), -c, np.ones((1, n)) / np.sqrt(n), np.array([1.0 / np.sqrt(n)]),
        -np.eye(n), np.zeros(n), z0,
        strong=np.ones(n, dtype=bool), strong_modulus=0.5, other_diameter=0.0,
    )  # fmt: skip
    assert cert.certified
    assert np.linalg.norm(cert.z - exact) <= max(cert.strong_bound, 1e-15)
    assert cert.strong_bound <= 1e-13
    assert cert.n_active == int(np.sum(exact == 0.0))


def test_singular_hessian_bound_on_the_strongly_convex_coordinate():
    """J = (aᵀλ + w - 10)² + ν w² over λ in the simplex (Q singular in λ): the target is out
    of reach, so λ = e₃ (aᵀλ = 3) and w = 7/(1 + ν); w within the certified bound."""
    a, nu = np.array([1.0, 2.0, 3.0]), 1.0
    row = np.concatenate([a, [1.0]])  # residual row over z = (λ, w)
    Q = 2.0 * np.outer(row, row)
    Q[3, 3] += 2.0 * nu
    b = -2.0 * 10.0 * row
    cert = polish(
        Q, b, np.array([[1.0, 1.0, 1.0, 0.0]]) / np.sqrt(3), np.array([1.0 / np.sqrt(3)]),
        -np.eye(4)[:3], np.zeros(3), np.array([0.3, 0.3, 0.4, 1.0]),
        strong=np.array([False, False, False, True]), strong_modulus=nu,
        other_diameter=np.sqrt(2.0),
    )  # fmt: skip
    assert cert.certified
    w = 7.0 / (1.0 + nu)
    assert abs(cert.z[3] - w) <= max(cert.strong_bound, 1e-15)
    assert cert.strong_bound <= 1e-12
    np.testing.assert_allclose(cert.z[:3], [0.0, 0.0, 1.0], atol=1e-12)


def test_an_infeasible_start_that_cannot_be_fixed_is_not_certified():
    """Contradictory rows (z ≤ -1 and z ≥ 1): never feasible, so never certified."""
    cert = polish(
        np.eye(1), np.zeros(1), np.zeros((0, 1)), np.zeros(0),
        np.array([[1.0], [-1.0]]), np.array([-1.0, -1.0]), np.zeros(1),
        strong=np.ones(1, dtype=bool), strong_modulus=0.5, other_diameter=0.0,
    )  # fmt: skip
    assert not cert.certified
    assert cert.strong_bound == np.inf


def test_dot2_is_exact_where_plain_products_cancel():
    """1e16 + 1 - 1e16 = 1 (summed left to right in double it is 0); Dot2 gives the exact 1."""
    M = np.array([[1e16, 1.0, -1e16]])
    v = np.ones(3)
    value, bound = dot2(M, v)
    assert value[0] == 1.0
    assert bound[0] < 1e-10


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"strong_modulus": 0.0}, "strong_modulus must be > 0"),
        ({"z0": np.zeros(3)}, r"z0 must have shape \(2,\)"),
    ],
)
def test_polish_errors(kwargs, match):
    args = {"strong_modulus": 1.0, "z0": np.zeros(2)} | kwargs
    with pytest.raises(ValueError, match=match):
        polish(
            np.eye(2), np.zeros(2), np.zeros((0, 2)), np.zeros(0), np.zeros((0, 2)),
            np.zeros(0), args["z0"], strong=np.ones(2, dtype=bool),
            strong_modulus=args["strong_modulus"], other_diameter=0.0,
        )  # fmt: skip
