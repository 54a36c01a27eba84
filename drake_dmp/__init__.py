"""Generalized dynamical movement primitives and DMP-based MPC on Drake.

Implements Krug & Dimitrov, "Model Predictive Motion Control based on Generalized
Dynamical Movement Primitives", J. Intelligent & Robotic Systems, 2015.

The top-level names are imported lazily, so ``import drake_dmp`` stays cheap and does
not import pydrake.
"""

from importlib import import_module
from typing import Any

__version__ = "0.1.0"

_EXPORTS = {
    "DmpConfig": "drake_dmp.model.config",
    "Demonstration": "drake_dmp.demonstrations.recordings",
    "DemonstrationSet": "drake_dmp.demonstrations.recordings",
    "DemonstrationWarning": "drake_dmp.demonstrations.recordings",
    "ProcessedDemonstrations": "drake_dmp.demonstrations.recordings",
    "learn": "drake_dmp.learning.learn",
    "generalize": "drake_dmp.online.generalization",
    "DmpMpc": "drake_dmp.online.mpc",
    "StateConstraint": "drake_dmp.online.mpc",
    "Polytope": "drake_dmp.online.obstacles",
    "PrimitiveSet": "drake_dmp.model.primitives",
    "Trajectory": "drake_dmp.model.primitives",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'drake_dmp' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS])
