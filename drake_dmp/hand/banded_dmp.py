"""The Shadow hand's closed-loop generalized DMP (:class:`BandedDmp`).

Composed in :mod:`drake_dmp.diagrams.grasping`: the DS's state is kept within a band
around the (filtered) measured one.
"""

from __future__ import annotations

import logging

import numpy as np

from drake_dmp.online.references import ReferenceTable
from drake_dmp.systems.generalized_dmp import GeneralizedDmp

_log = logging.getLogger(__name__)


class BandedDmp(GeneralizedDmp):
    """A :class:`GeneralizedDmp` whose state is kept within a band around the measured one.

    .. pydrake_system::

        name: BandedDmp
        input_ports:
        - weights
        - forcing
        - auxiliary (optional)
        - measured
        output_ports:
        - state
        - task_state
        - position
        - feedback_state
        - feedback_task_state

    ``measured`` (F, 2) flattened: the plant's state in shifted coordinates (a
    :class:`MeasuredDmpState`). Every step the DS continues from the feedback state
    ``x̂ = Π(x, x_m)`` (outputs ``feedback_state``, shifted, for a projector, and
    ``feedback_task_state``, task units, for an MPC): each DoF whose position is within
    ``band`` of the measured one keeps its own state; a DoF further away restarts from the
    band's edge ``q_m ± band`` with the DS's own velocity (not the measured one: after a push
    the servo's transient velocity would be integrated into the command, measured on the
    tripod push test: commanded MFJ2 velocity 28.9 rad/s with the measured velocity, 12.0
    rad/s with the DS's own, 0.83 rad/s open loop). ``state`` (the PD reference) is the
    DS's own x. ``band = 0`` restarts every DoF from the measurement at every step (pure
    state feedback; the PD then sees only a one-step error and the hand loses its
    stiffness), ``band = inf`` is the open-loop DS.

    ``q_m`` is the measured position through a first-order filter of time constant
    ``filter_time`` T (discrete state, ``q_f ← q_f + dt/(T + dt) (q_meas - q_f)`` every
    step, starting at the DS's position; T = 0: the raw measurement). The servo's rebound
    after a push overshoots the reference by more than the band for a few tens of ms; on
    the raw measurement the band then drags the DS along with the rebounding joint (tripod,
    MFJ2 pushed by 0.4 rad: commanded jump 0.118 rad per 10 ms sample, the command 0.5 rad
    above the open-loop one; T = 0.05 s: 0.008 rad, as open loop). A sustained deviation
    still restarts the DS, its band's edge moving by at most ``dt/(T + dt)`` of the
    deviation per step.

    Args:
        references: The table of the DS.
        goal: Default goal (F,).
        band: Position band, rad (>= 0).
        filter_time: Time constant T of the measurement's filter, s (>= 0).
    """

    _logger = _log

    def __init__(
        self,
        references: ReferenceTable,
        *,
        goal: np.ndarray | None = None,
        band: float,
        filter_time: float = 0.0,
    ) -> None:
        super().__init__(references, goal=goal)
        if not band >= 0:
            raise ValueError(f"band must be >= 0 rad; got {band}")
        if not (np.isfinite(filter_time) and filter_time >= 0):
            raise ValueError(f"filter_time must be a finite number >= 0 s; got {filter_time}")
        self.band = float(band)
        self.filter_time = float(filter_time)
        self._alpha = references.dt / (self.filter_time + references.dt)
        F = self.n_dofs
        # the filtered measured position (shifted), starting at the DS's own
        self._filtered_index = self.DeclareDiscreteState(
            references.primitives.initial_states[:, 0, 0].copy()
        )
        self._measured_input = self.DeclareVectorInputPort("measured", 2 * F)
        # the outputs depend on the state, the goal and the measurement only (not on λ)
        deps = {self.xd_ticket(), self.all_parameters_ticket(), self._measured_input.ticket()}
        self.DeclareVectorOutputPort(
            "feedback_state",
            2 * F,
            lambda c, o: o.SetFromVector(self.feedback_state(c).ravel()),
            deps,
        )
        self.DeclareVectorOutputPort("feedback_task_state", 2 * F, self._calc_feedback_task, deps)
        self.clamped_steps = 0  # diagnostics: DoF-steps restarted from the band's edge

    def filtered_measurement(self, context) -> np.ndarray:
        """The measured positions (F,) through the first-order filter, shifted."""
        previous = context.get_discrete_state(self._filtered_index).CopyToVector()
        measured = self._measured_input.Eval(context).reshape(self.n_dofs, 2)[:, 0]
        return previous + self._alpha * (measured - previous)

    def feedback_state(self, context) -> np.ndarray:
        """``Π(x, x_m)`` (F, 2) in shifted coordinates."""
        x = self.get_state(context)
        measured = self.filtered_measurement(context)
        error = x[:, 0] - measured
        out = np.abs(error) > self.band
        x[out, 0] = measured[out] + np.sign(error[out]) * self.band
        # the velocity stays the DS's own: the measured one after a push or a contact is a
        # servo transient (tens of rad/s) that the DS would integrate into its command
        return x

    def _calc_feedback_task(self, context, output) -> None:
        x = self.feedback_state(context)
        x[:, 0] += self.goal(context)
        output.SetFromVector(x.ravel())

    def _state_to_step(self, context) -> np.ndarray:
        """The state clamped into the band around a finite measurement (else unchanged)."""
        x = self.get_state(context)
        if np.all(np.isfinite(self._measured_input.Eval(context))):
            x_hat = self.feedback_state(context)
            self.clamped_steps += int(np.sum(x_hat[:, 0] != x[:, 0]))
            x = x_hat
        return x

    def set_state(self, context, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        """See :meth:`GeneralizedDmp.set_state`; the filtered measurement starts at q."""
        super().set_state(context, q, qd)
        context.get_mutable_discrete_state(self._filtered_index).SetFromVector(
            self.get_state(context)[:, 0]
        )

    def set_goal(self, context, goal: np.ndarray) -> None:
        """See :meth:`GeneralizedDmp.set_goal`; the filtered measurement keeps its position."""
        old = self.goal(context)
        super().set_goal(context, goal)
        shift = old - self.goal(context)
        filtered = context.get_mutable_discrete_state(self._filtered_index)
        filtered.SetFromVector(filtered.CopyToVector() + shift)

    def _update(self, context, discrete_state):
        status = super()._update(context, discrete_state)
        if np.all(np.isfinite(self._measured_input.Eval(context))):
            vector = discrete_state.get_mutable_vector(self._filtered_index)
            vector.SetFromVector(self.filtered_measurement(context))
        return status
