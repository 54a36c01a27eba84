import math

import numpy as np
import pytest

from drake_dmp.model.basis import (
    constraint_violation,
    fixed_basis,
    gaussian_basis,
    linear_constraints,
    max_centers,
)
from drake_dmp.model.config import DmpConfig


def test_sigma_hat_bounds_basis_at_phase_one():
    cfg = DmpConfig()
    assert cfg.sigma_hat == pytest.approx(math.sqrt(0.5 / math.log(1e4)))
    # A basis centred at 0 with width sigma_hat is exactly epsilon at s = 1.
    assert gaussian_basis(np.array([1.0]), np.array([0.0]), np.array([cfg.sigma_hat]))[0, 0] == (
        pytest.approx(cfg.epsilon)
    )


@pytest.mark.parametrize("n", [1, 3, 5, 7, 15])
def test_fixed_basis_is_feasible_and_on_the_width_constraint(n):
    cfg = DmpConfig()
    c, s = fixed_basis(n, cfg, 100)
    assert constraint_violation(c, s, cfg, 100) <= 1e-15
    np.testing.assert_allclose(s, cfg.sigma_hat * (1 - c))
    # Every basis function is at most epsilon at the end of the motion (GAS).
    assert np.all(gaussian_basis(np.array([1.0]), c, s) <= cfg.epsilon * (1 + 1e-12))
    if n > 1:
        np.testing.assert_allclose(np.diff(c), max_centers(cfg, 100) / (n - 1))


def test_constraint_violation_detects_each_constraint():
    cfg = DmpConfig()
    c, s = fixed_basis(3, cfg, 100)
    assert constraint_violation(c, s * 1.1, cfg, 100) > 0  # width above sigma_hat (1 - c)
    assert constraint_violation(np.array([0.0, 0.02, 0.5]), np.full(3, 0.05), cfg, 100) == (
        pytest.approx(0.03)
    )  # centres closer than delta_c
    assert constraint_violation(np.array([-0.1, 0.3, 0.6]), np.full(3, 0.05), cfg, 100) > 0
    assert constraint_violation(c, np.full(3, 1e-4), cfg, 100) > 0  # below the width floor


def test_linear_constraints_shape():
    G, g = linear_constraints(4, DmpConfig(), 100)
    assert G.shape == (4 * 4 + 3, 8)
    assert g.shape == (19,)


@pytest.mark.parametrize("n", [0, -1, 2.5])
def test_fixed_basis_rejects_bad_counts(n):
    with pytest.raises(ValueError, match="n_basis must be a positive integer"):
        fixed_basis(n, DmpConfig())


def test_fixed_basis_rejects_too_many_for_delta_c():
    with pytest.raises(ValueError, match=r"cannot be delta_c=0.05 apart.*n_basis <= 20"):
        fixed_basis(25, DmpConfig())


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"alpha": 1.0}, "alpha must be a finite negative"),
        ({"beta": float("nan")}, "beta must be a finite negative"),
        ({"epsilon": 1.5}, "epsilon must be in"),
        ({"delta_c": -0.1}, "delta_c must be in"),
        ({"min_width": 0.5}, "min_width must be in"),
    ],
)
def test_config_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        DmpConfig(**kwargs)


def test_config_round_trip_and_unknown_keys():
    cfg = DmpConfig(alpha=-100.0, min_width=0.02)
    assert DmpConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ValueError, match="unknown DmpConfig keys"):
        DmpConfig.from_dict({"alpha": -1.0, "gamma": 2})
