"""The canonical system (1): the phase ``s`` with ``ṡ = 1/τ``, shared by all DoF."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_dmp.model import checks


class CanonicalSystem(LeafSystem):
    """Phase ``s(t) = s(0) + t / τ`` of a motion of duration τ (continuous state).

    τ is a numeric parameter of the Context (index 0, one element), so one diagram can
    run motions of several durations; the phase keeps growing past 1 (the forcing terms
    have vanished there and the DS settle at the goal).

    .. pydrake_system::

        name: CanonicalSystem
        output_ports:
        - phase

    The output depends on the state only (no direct feedthrough).

    Args:
        duration: Default τ in seconds (> 0).
        initial_phase: Default s(0).
    """

    def __init__(self, *, duration: float, initial_phase: float = 0.0) -> None:
        super().__init__()
        duration = checks.real_number("duration", duration, what="seconds")
        checks.real_number("initial_phase", initial_phase)
        if not (np.isfinite(duration) and duration > 0):
            raise ValueError(f"duration must be a positive number of seconds; got {duration}")
        if not np.isfinite(initial_phase):
            raise ValueError(f"initial_phase must be finite; got {initial_phase}")
        self._tau_index = self.DeclareNumericParameter(BasicVector([duration]))
        self._state_index = self.DeclareContinuousState(1)
        self._phase_output = self.DeclareStateOutputPort("phase", self._state_index)
        self._initial_phase = float(initial_phase)

    def get_phase_output_port(self):
        """The ``phase`` output port."""
        return self._phase_output

    def SetDefaultState(self, context, state) -> None:
        """Default phase ``initial_phase``."""
        state.get_mutable_continuous_state().get_mutable_vector().SetAtIndex(0, self._initial_phase)

    def DoCalcTimeDerivatives(self, context, derivatives) -> None:
        """``ṡ = 1/τ``."""
        tau = context.get_numeric_parameter(self._tau_index).GetAtIndex(0)
        derivatives.get_mutable_vector().SetAtIndex(0, 1.0 / tau)

    def duration(self, context) -> float:
        """τ (s) stored in ``context``."""
        return float(context.get_numeric_parameter(self._tau_index).GetAtIndex(0))

    def set_duration(self, context, duration: float) -> None:
        """Store τ (s, > 0) in ``context``."""
        duration = checks.real_number("duration", duration, what="seconds")  # a number at all
        if not duration > 0:
            raise ValueError(f"duration must be a positive number of seconds; got {duration}")
        context.get_mutable_numeric_parameter(self._tau_index).SetAtIndex(0, duration)

    def set_phase(self, context, phase: float) -> None:
        """Set the phase s (finite) in ``context``."""
        phase = float(phase)
        if not np.isfinite(phase):
            raise ValueError(f"phase must be finite; got {phase}")
        context.get_mutable_continuous_state_vector().SetAtIndex(0, phase)
