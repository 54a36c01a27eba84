"""One benchmark case and how it is scored: the reproduced motion against the raw recording."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from drake_dmp.demonstrations.recordings import ProcessedDemonstrations


@dataclass
class Case:
    """One (shape, N, method) result; see the module docstring for the fields."""

    shape: str
    n_basis: int
    method: str
    position_mse: float
    velocity_mse: float
    fit_seconds: list[float]
    n_parameters: int
    objective: list[float] | None = None
    fixed_objective: list[float] | None = None
    fit_methods: list[str] | None = None
    warnings: list[str] = field(default_factory=list)


def raw_velocity(times: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """Velocity of a raw recording by central differences."""
    return np.gradient(positions, times, axis=0)


def reproduction_errors(
    demos: ProcessedDemonstrations, reproduce: Callable[[int], tuple[np.ndarray, np.ndarray]]
) -> tuple[float, float]:
    """Mean position and velocity MSE over the demonstrations (original units)."""
    pos, vel = [], []
    for d, (t, q) in enumerate(zip(demos.raw_times, demos.raw_positions, strict=True)):
        q_hat, v_hat = reproduce(d)
        pos.append(np.mean((q_hat - q) ** 2))
        vel.append(np.mean((v_hat - raw_velocity(t, q)) ** 2))
    return float(np.mean(pos)), float(np.mean(vel))
