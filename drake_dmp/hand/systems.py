"""The Shadow hand's LeafSystems (composed in :mod:`drake_dmp.diagrams.grasping`).

:class:`HandCommand` (PD reference and gravity feed-forward) and :class:`MeasuredDmpState`
(the plant's state as a DMP state); the closed-loop generalized DMP is
:class:`drake_dmp.hand.banded_dmp.BandedDmp`.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_dmp.hand.names import CONTROLLED_DOF_NAMES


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
