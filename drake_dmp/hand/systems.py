"""The Shadow hand's LeafSystems (composed in :mod:`drake_dmp.diagrams.grasping`).

:class:`HandCommand` (PD reference and gravity feed-forward), :class:`MeasuredDmpState` (the
plant's state as a DMP state) and :class:`BandedDmp` (the closed-loop generalized DMP).
"""

from __future__ import annotations

import logging

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_dmp.hand.names import CONTROLLED_DOF_NAMES
from drake_dmp.online.references import ReferenceTable
from drake_dmp.systems.generalized_dmp import GeneralizedDmp

_log = logging.getLogger(__name__)


class HandCommand(LeafSystem):
    """From the motion generator's state to the hand's PD reference and gravity feed-forward.

    .. pydrake_system::

        name: HandCommand
        input_ports:
        - dmp_state
        - offset (optional)
        output_ports:
        - desired_state
        - feedforward

    ``dmp_state`` (F, 2) flattened in C order, shifted coordinates ``[q_f - g_f, q̇_f]``;
    the goal g (20,) is a numeric parameter. ``desired_state`` = ``[q_d (20), v_d (20)]`` in
    actuator order (the plant's desired-state input); ``feedforward`` (20) = the actuation
    that cancels gravity at ``q_d``: ``-Cᵀ τ_g(C q_d)`` with the coupling C (24 x 20), so the
    gravity torque on each coupled J0 is carried by its J1 actuator. Both outputs depend on
    the input and the parameter only (they are recomputed at the control rate, not at every
    plant step).

    Args:
        hand: The :class:`drake_dmp.hand.plant.ShadowHand` of a finalized plant.
        goal: Default goal (20,).
        gravity: Compensate gravity.
        damping: Compensate the joint damping.
        absolute: The input is ``[q_f, q̇_f]`` in task units (an MPC's ``next_state``), not
            shifted by the goal.
        offset: Declare an ``offset`` input (20), added to the commanded positions (the
            squeeze of :class:`ApproachCommand`).
    """

    def __init__(
        self,
        hand,
        *,
        goal: np.ndarray,
        gravity: bool = True,
        damping: bool = True,
        absolute: bool = False,
        offset: bool = False,
    ) -> None:
        super().__init__()
        self._absolute = bool(absolute)
        self._hand = hand
        self._plant = hand.plant
        self._plant_context = self._plant.CreateDefaultContext()
        self._gravity = bool(gravity)
        names = hand.position_names
        self._damping = (
            np.array([hand.joint(n).default_damping() for n in names])
            if damping
            else np.zeros(len(names))
        )
        F = len(CONTROLLED_DOF_NAMES)
        self._goal_index = self.DeclareNumericParameter(BasicVector(np.asarray(goal, float)))
        self._input = self.DeclareVectorInputPort("dmp_state", 2 * F)
        self._offset = self.DeclareVectorInputPort("offset", F) if offset else None
        deps = {self.all_input_ports_ticket(), self.all_parameters_ticket()}
        self.DeclareVectorOutputPort("desired_state", 2 * F, self._calc_desired, deps)
        self.DeclareVectorOutputPort("feedforward", F, self._calc_feedforward, deps)

    def set_goal(self, context, goal: np.ndarray) -> None:
        """Store the goal (20,) in ``context``."""
        context.get_mutable_numeric_parameter(self._goal_index).SetFromVector(goal)

    def _q_v(self, context) -> tuple[np.ndarray, np.ndarray]:
        x = self._input.Eval(context).reshape(-1, 2)
        q = x[:, 0].copy()
        if not self._absolute:
            q += context.get_numeric_parameter(self._goal_index).value()
        if self._offset is not None:
            q += self._offset.Eval(context)
        return q, x[:, 1]

    def _calc_desired(self, context, output) -> None:
        q, v = self._q_v(context)
        output.SetFromVector(np.concatenate([q, v]))

    def _calc_feedforward(self, context, output) -> None:
        q, v = self._q_v(context)
        C = self._hand.coupling
        tau = self._damping * (C @ v)
        if self._gravity:
            instance = self._hand.model_instance
            self._plant.SetPositions(self._plant_context, instance, C @ q)
            tau_g = self._plant.CalcGravityGeneralizedForces(self._plant_context)
            tau = tau - self._plant.GetVelocitiesFromArray(instance, tau_g)
        output.SetFromVector(C.T @ tau)


class MeasuredDmpState(LeafSystem):
    """The plant's controlled DoF as a motion-generator state ``[q - g, q̇]`` (F, 2) flattened.

    .. pydrake_system::

        name: MeasuredDmpState
        input_ports:
        - hand_state
        output_ports:
        - dmp_state

    ``hand_state`` is the plant's state output of the hand instance (24 positions, 24
    velocities); the goal is a numeric parameter. With ``absolute`` the output is
    ``[q, q̇]`` in task units (the ``state`` input of a DmpMpcController). With ``offset``
    an ``offset`` input (20) is subtracted from q (the finger offset that
    :class:`HandCommand` adds to the reference).
    """

    def __init__(
        self, hand, *, goal: np.ndarray, absolute: bool = False, offset: bool = False
    ) -> None:
        super().__init__()
        self._hand = hand
        self._absolute = bool(absolute)
        F = len(CONTROLLED_DOF_NAMES)
        self._goal_index = self.DeclareNumericParameter(BasicVector(np.asarray(goal, float)))
        self._input = self.DeclareVectorInputPort("hand_state", 2 * hand.selection.shape[1])
        self._offset = self.DeclareVectorInputPort("offset", F) if offset else None
        self.DeclareVectorOutputPort(
            "dmp_state",
            2 * F,
            self._calc,
            {self.all_input_ports_ticket(), self.all_parameters_ticket()},
        )

    def set_goal(self, context, goal: np.ndarray) -> None:
        """Store the goal (20,) in ``context``."""
        context.get_mutable_numeric_parameter(self._goal_index).SetFromVector(goal)

    def _calc(self, context, output) -> None:
        x = self._input.Eval(context)
        n = self._hand.selection.shape[1]
        q = self._hand.selection @ x[:n]
        v = self._hand.selection @ x[n:]
        goal = 0.0 if self._absolute else context.get_numeric_parameter(self._goal_index).value()
        if self._offset is not None:  # the motion generator's own state excludes the offset
            q = q - self._offset.Eval(context)
        output.SetFromVector(np.column_stack([q - goal, v]).ravel())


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

    Args:
        references: The table of the DS.
        goal: Default goal (F,).
        band: Position band, rad (>= 0).
    """

    _logger = _log

    def __init__(
        self, references: ReferenceTable, *, goal: np.ndarray | None = None, band: float
    ) -> None:
        super().__init__(references, goal=goal)
        if not band >= 0:
            raise ValueError(f"band must be >= 0 rad; got {band}")
        self.band = float(band)
        F = self.n_dofs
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

    def feedback_state(self, context) -> np.ndarray:
        """``Π(x, x_m)`` (F, 2) in shifted coordinates."""
        x = self.get_state(context)
        measured = self._measured_input.Eval(context).reshape(self.n_dofs, 2)
        error = x[:, 0] - measured[:, 0]
        out = np.abs(error) > self.band
        x[out, 0] = measured[out, 0] + np.sign(error[out]) * self.band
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
