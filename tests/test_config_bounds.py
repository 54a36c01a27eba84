"""DmpConfig's validation at the edges of each interval (found by mutation testing)."""

import math

import pytest

from drake_dmp.model.config import DmpConfig

SIGMA_HAT = math.sqrt(-0.5 / math.log(1e-4))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"alpha": 0.0}, "alpha must be a finite negative number; got 0.0"),
        ({"alpha": 0.5}, "alpha must be a finite negative number; got 0.5"),
        ({"beta": 0.0}, "beta must be a finite negative number; got 0.0"),
        ({"beta": -math.inf}, "beta must be a finite negative number; got -inf"),
        ({"epsilon": 0.0}, r"epsilon must be in \(0, 1\); got 0.0"),
        ({"epsilon": 1.0}, r"epsilon must be in \(0, 1\); got 1.0"),
        ({"delta_c": 1.0}, r"delta_c must be in \[0, 1\); got 1.0"),
        ({"delta_c": 1.5}, r"delta_c must be in \[0, 1\); got 1.5"),
        ({"delta_c": -0.01}, r"delta_c must be in \[0, 1\); got -0.01"),
        ({"min_width": 0.0}, r"min_width must be in \(0, sigma_hat=0.233\); got 0.0"),
        ({"min_width": SIGMA_HAT}, r"min_width must be in \(0, sigma_hat=0.233\)"),
    ],
)
def test_rejected_at_the_edges(kwargs, match):
    with pytest.raises(ValueError, match=match):
        DmpConfig(**kwargs)


@pytest.mark.parametrize(
    "kwargs",
    [{"alpha": -1e-9}, {"epsilon": 1e-12}, {"epsilon": 0.999}, {"delta_c": 0.0},
     {"delta_c": 0.999}, {"min_width": 1e-9}, {"min_width": 0.99 * SIGMA_HAT}],
)  # fmt: skip
def test_accepted_just_inside(kwargs):
    config = DmpConfig(**kwargs)
    for key, value in kwargs.items():
        assert getattr(config, key) == value


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"ridge": -1e-9}, ValueError, r"^DmpConfig.ridge must be in \[0, 1\); got -1e-09$"),
        ({"ridge": 1.0}, ValueError, r"^DmpConfig.ridge must be in \[0, 1\); got 1.0$"),
        ({"ridge": math.nan}, ValueError, r"^DmpConfig.ridge must be in \[0, 1\); got nan$"),
        ({"ridge": "x"}, TypeError, r"^DmpConfig.ridge must be a real number; got str 'x'$"),
        ({"alpha": True}, TypeError, r"^DmpConfig.alpha must be a real number; got bool True$"),
        ({"alpha": None}, TypeError, r"^DmpConfig.alpha must be a real number; got NoneType None$"),
    ],
)
def test_ridge_range_and_field_types(kwargs, error, match):
    with pytest.raises(error, match=match):
        DmpConfig(**kwargs)


def test_ridge_zero_is_allowed():
    """Files written before the ridge term load with ridge = 0 (PrimitiveSet.load)."""
    assert DmpConfig(ridge=0.0).ridge == 0.0
