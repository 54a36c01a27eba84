"""The implicit DS (8) / (11) in discrete time as a Drake system.

``x[k+1] = Ā x[k] + B̄ (u[k]ᵀ λ[k] + λ̃[k])`` per DoF, with the ZOH ``Ā``, ``B̄`` of the
same :class:`~drake_dmp.online.references.ReferenceTable` that gives the references, so
Proposition 1 holds to rounding. λ comes from a
:class:`~drake_dmp.systems.ConvexCombinationProjector` (the implicit DS (8)) or from a
:class:`~drake_dmp.systems.DmpMpcController`, which also gives the auxiliary input λ̃ (11).
"""

from __future__ import annotations

import logging

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from drake_dmp.model import checks
from drake_dmp.model.dynamics import zoh_step
from drake_dmp.online.references import ReferenceTable

logger = logging.getLogger(__name__)


class GeneralizedDmp(LeafSystem):
    """F transformation systems driven by convex combinations of the D forcing terms.

    State (discrete, periodic update every ``dt`` from t = 0): ``x`` (F, 2) flattened in C
    order, ``[q_1 - g_1, q̇_1, q_2 - g_2, q̇_2, ...]`` (shifted coordinates, velocities per
    second). The goal g (F,) is a numeric parameter of the Context; ``position`` gives
    ``q`` and ``task_state`` ``[q_1, q̇_1, ...]`` in the task's units (the input of a
    :class:`~drake_dmp.systems.DmpMpcController`). The outputs depend on the state (and
    the goal) only, so closing the loop through a projector or an MPC controller builds.

    .. pydrake_system::

        name: GeneralizedDmp
        input_ports:
        - weights
        - forcing
        - auxiliary (optional)
        output_ports:
        - state
        - task_state
        - position

    ``weights`` λ (F, D), ``forcing`` u[k] (F, D) (a :class:`DmpBank` ``forcing`` output),
    ``auxiliary`` λ̃ (F,) (zero when unconnected). A non-finite input holds the state
    for that step and logs a warning naming the port, so NaN never enters the state and
    the Simulator does not stop (returning ``EventStatus.Failed`` from a Python periodic
    discrete update segfaults pydrake 1.51.1 here).

    Args:
        references: The table whose ``Ā``, ``B̄``, ``dt``, F and D are used.
        goal: Default goal (F,) in the task's units (default ``primitives.goal``).
    """

    _logger = logger  # where the non-finite input warnings go

    def __init__(self, references: ReferenceTable, *, goal: np.ndarray | None = None) -> None:
        super().__init__()
        self.references = checks.instance("references", references, ReferenceTable)
        prim = references.primitives
        F, D = prim.n_dofs, prim.n_demos
        self.n_dofs, self.n_demos = F, D
        g = prim.goal if goal is None else checks.real_array("goal", goal, finite=False)
        if g.shape != (F,) or not np.all(np.isfinite(g)):
            raise ValueError(f"goal must be a finite array of shape ({F},); got {g.shape}")
        self._goal_index = self.DeclareNumericParameter(BasicVector(g))
        self._weights_input = self.DeclareVectorInputPort("weights", F * D)
        self._forcing_input = self.DeclareVectorInputPort("forcing", F * D)
        self._aux_input = self.DeclareVectorInputPort("auxiliary", F)
        x0 = prim.initial_states[:, 0, :].copy()
        x0[:, 1] /= references.duration
        self._state_index = self.DeclareDiscreteState(x0.ravel())
        self.DeclarePeriodicDiscreteUpdateEvent(references.dt, 0.0, self._update)
        self._state_output = self.DeclareStateOutputPort("state", self._state_index)
        self._position_output = self.DeclareVectorOutputPort(
            "position",
            F,
            self._calc_position,
            {self.xd_ticket(), self.all_parameters_ticket()},
        )

        self._task_state_output = self.DeclareVectorOutputPort(
            "task_state",
            F * 2,
            self._calc_task_state,
            {self.xd_ticket(), self.all_parameters_ticket()},
        )

    @staticmethod
    def AddToBuilder(builder, bank, *, H=None, kappa=None, goal=None):
        """Add the implicit DS (8): a GeneralizedDmp closed through a projector.

        Args:
            builder: A ``DiagramBuilder``.
            bank: The :class:`~drake_dmp.systems.DmpBank` (its table is used).
            H: Weight matrix of (10).
            kappa: κ of (10) (default: the projector's).
            goal: Default goal (F,).

        Returns:
            ``(dmp, projector)``.
        """
        from drake_dmp.systems.projector import ConvexCombinationProjector

        dmp = builder.AddSystem(GeneralizedDmp(bank.references, goal=goal))
        options = {} if kappa is None else {"kappa": kappa}
        projector = ConvexCombinationProjector.AddToBuilder(
            builder, bank, dmp.GetOutputPort("state"), H=H, **options
        )
        builder.Connect(projector.GetOutputPort("weights"), dmp.GetInputPort("weights"))
        builder.Connect(bank.GetOutputPort("forcing"), dmp.GetInputPort("forcing"))
        return dmp, projector

    def goal(self, context) -> np.ndarray:
        """Goal (F,) stored in ``context``."""
        return context.get_numeric_parameter(self._goal_index).CopyToVector()

    def set_goal(self, context, goal: np.ndarray) -> None:
        """Store the goal (F,) in ``context``; the position stays where it is.

        The state is kept relative to the goal (``q - g``), so it is re-expressed relative
        to the new one: position and velocity are unchanged, and from the next step the DS
        moves from where it is toward the new goal (the transformation system's own
        response to a goal change, as :func:`~drake_dmp.online.generalization.generalize`
        from this state would), instead of the whole motion jumping by the goal's change.
        """
        g = np.asarray(goal, dtype=float)
        if g.shape != (self.n_dofs,) or not np.all(np.isfinite(g)):
            raise ValueError(
                f"goal must be a finite array of shape ({self.n_dofs},); got {g.shape}"
            )
        x = self.get_state(context)
        x[:, 0] += self.goal(context) - g
        context.get_mutable_numeric_parameter(self._goal_index).SetFromVector(g)
        context.get_mutable_discrete_state(self._state_index).SetFromVector(x.ravel())

    def set_state(self, context, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        """Set the state from positions q (F,) in task units and velocities qd (F,) per second."""
        F = self.n_dofs
        q = np.asarray(q, dtype=float)
        qd = np.zeros(F) if qd is None else np.asarray(qd, dtype=float)
        for name, v in (("q", q), ("qd", qd)):
            if v.shape != (F,) or not np.all(np.isfinite(v)):
                raise ValueError(f"{name} must be a finite array of shape ({F},); got {v.shape}")
        x = np.column_stack([q - self.goal(context), qd])
        context.get_mutable_discrete_state(self._state_index).SetFromVector(x.ravel())

    def get_state(self, context) -> np.ndarray:
        """State x (F, 2) in shifted coordinates."""
        return context.get_discrete_state(self._state_index).CopyToVector().reshape(self.n_dofs, 2)

    def _calc_position(self, context, output) -> None:
        output.SetFromVector(self.get_state(context)[:, 0] + self.goal(context))

    def _calc_task_state(self, context, output) -> None:
        x = self.get_state(context)
        x[:, 0] += self.goal(context)
        output.SetFromVector(x.ravel())

    def _state_to_step(self, context) -> np.ndarray:
        """The state (F, 2) the next step starts from; subclasses may modify it."""
        return self.get_state(context)

    def _update(self, context, discrete_state):
        F, D = self.n_dofs, self.n_demos
        lam = self._weights_input.Eval(context).reshape(F, D)
        u = self._forcing_input.Eval(context).reshape(F, D)
        aux = self._aux_input.Eval(context) if self._aux_input.HasValue(context) else np.zeros(F)
        for name, value in (("weights", lam), ("forcing", u), ("auxiliary", aux)):
            if not np.all(np.isfinite(value)):
                self._logger.warning(
                    "t=%.4f: input port '%s' is not finite; state held", context.get_time(), name
                )
                return EventStatus.DidNothing()
        x = self._state_to_step(context)
        ref = self.references
        x_next = zoh_step(x, np.sum(u * lam, axis=-1) + aux, ref.A_d, ref.B_d)
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(x_next.ravel())
        return EventStatus.Succeeded()
