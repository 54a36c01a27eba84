"""The DMP-based MPC (11)-(15) with polyhedral state constraints and obstacles.

- :mod:`~drake_dmp.online.mpc.types`: constraints, statuses, memory, results, the spec.
- :mod:`~drake_dmp.online.mpc.prediction`: the prediction matrices Z (12) and Υ.
- :mod:`~drake_dmp.online.mpc.controller`: :class:`DmpMpc`, the receding-horizon step,
  obstacle faces (16), fallbacks.
- :mod:`~drake_dmp.online.mpc.condensed`: the condensed QP on DAQP (default, fast).
- :mod:`~drake_dmp.online.mpc.daqp_kernel`: row scaling, kept DAQP models, softening.
- :mod:`~drake_dmp.online.mpc.sparse`: the sparse QP on any QP backend.
"""

from drake_dmp.online.mpc.controller import DmpMpc
from drake_dmp.online.mpc.prediction import prediction_upsilon, prediction_Z, state_powers
from drake_dmp.online.mpc.types import (
    CONDENSED,
    DEFAULT_NU,
    FORMULATIONS,
    SPARSE,
    MpcMemory,
    MpcRollout,
    MpcSpec,
    MpcStatus,
    MpcStep,
    StateConstraint,
)

__all__ = [
    "CONDENSED",
    "DEFAULT_NU",
    "FORMULATIONS",
    "SPARSE",
    "DmpMpc",
    "MpcMemory",
    "MpcRollout",
    "MpcSpec",
    "MpcStatus",
    "MpcStep",
    "StateConstraint",
    "prediction_Z",
    "prediction_upsilon",
    "state_powers",
]
