"""model.primitives input checks the other tests left open (sampled mutation run)."""

import numpy as np
import pytest

from drake_dmp.model.basis import fixed_basis
from drake_dmp.model.config import DmpConfig
from drake_dmp.model.primitives import PrimitiveSet, Trajectory


def _primitives():
    c, s = fixed_basis(3, DmpConfig())
    return PrimitiveSet(
        centers=c[None],
        widths=s[None],
        weights=np.ones((1, 1, 3)),
        initial_states=np.array([[[1.0, 0.0]]]),
        durations=np.array([2.0]),
        goals=np.zeros((1, 1)),
        dof_names=("a",),
    )


@pytest.mark.parametrize("t_end", [0.0, -0.5])
def test_simulate_references_rejects_a_phase_end_that_is_not_positive(t_end):
    with pytest.raises(
        ValueError, match=rf"^t_end must be a finite number > 0 \(phase\); got {t_end}$"
    ):
        _primitives().simulate_references(t_end)


@pytest.mark.parametrize("step", [0.0, -1e-3])
def test_simulate_references_rejects_a_step_that_is_not_positive(step):
    with pytest.raises(
        ValueError, match=rf"^step must be a finite number > 0 \(phase\); got {step}$"
    ):
        _primitives().simulate_references(step=step)


def test_trajectory_rejects_repeated_times():
    """Two samples at the same time (a duplicated log line): not a trajectory."""
    with pytest.raises(ValueError, match=r"^Trajectory times must be strictly increasing$"):
        Trajectory(
            times=np.array([0.0, 0.5, 0.5, 1.0]), positions=np.zeros((4, 1)),
            velocities=np.zeros((4, 1)),
        )  # fmt: skip
