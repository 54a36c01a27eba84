"""The DMP-based MPC (13)-(15) as a Drake system (a thin :class:`~drake_dmp.online.mpc.DmpMpc`).

Status codes on the ``status`` output: :mod:`drake_dmp.systems.status`.
"""

from __future__ import annotations

import logging

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import EventStatus, LeafSystem, ValueProducer

from drake_dmp.model import checks
from drake_dmp.online.mpc import DmpMpc, MpcMemory
from drake_dmp.systems.status import INVALID_INPUT, QP_CODES, STATUS_CODES
from drake_dmp.systems.step_record import StepRecord

logger = logging.getLogger(__name__)


class DmpMpcController(LeafSystem):
    """Receding-horizon MPC (14)/(15) over learned primitives, solved at every step.

    Ports (flattened in C order; F DoF, D demonstrations, P = horizon, C = constraint
    slots): ``state`` x[k] (F, 2) = ``[q_f, q̇_f]`` in the task's units;
    ``reference_window`` (P+1, F, D, 2) and ``forcing_window`` (P+1, F, D) from a
    :class:`~drake_dmp.systems.DmpBank` with the same horizon; optional ``constraints``
    ``[H (P, C, F), E (P, C)]`` for steps k+1..k+P, ``Hᵀq + E ≤ 0`` on task positions,
    all-zero rows inactive (e.g. from an :class:`ObstacleConstraintExtractor`, the paper's
    ray cast (16) alone). Obstacles given to the core ``mpc`` (``DmpMpc(obstacles=...)``,
    the default path of the diagrams) are handled inside the step, with the core's
    swept faces, goal-aware face choice and re-check of the solved plan
    (:mod:`drake_dmp.online.mpc.faces`); a step that makes no progress while a row binds
    reports BLOCKED (status 5). Outputs: ``weights`` λ[k] (F, D), ``auxiliary`` λ̃[k]
    (F,), ``next_state`` x[k+1] (F, 2), ``predicted_states`` x[k+1..k+P+1] ((P+1), F, 2)
    (the last one continues the plan by its last input, for the ray cast (16)),
    ``status`` (2,) (module docstring).

    .. pydrake_system::

        name: DmpMpcController
        input_ports:
        - state
        - reference_window
        - forcing_window
        - constraints (optional)
        output_ports:
        - weights
        - auxiliary
        - next_state
        - predicted_states
        - status

    All outputs share one solve per step (a cache entry); they depend on the inputs, so
    the plant (e.g. a :class:`GeneralizedDmp`) and the extractor must not feed through
    (they do not). The step index is ``round(t / dt)`` of the Context time (constraint
    activity times of ``mpc.constraints`` refer to it). Solver failures never raise: see
    the status codes.

    State: everything that can change a step's result is the abstract state ``memory``, a
    :class:`~drake_dmp.systems.step_record.StepRecord` of the last update: the
    :class:`~drake_dmp.online.mpc.MpcMemory` (previous plan, DAQP warm-start working sets,
    the core's obstacle faces per step, the progress toward the goal) that step k started
    from and the one it left, replaced by a periodic unrestricted update at ``dt``. Drake
    runs unrestricted updates before discrete ones, so the plant's update at t_k
    sees the record the update at t_k wrote: step k is then taken again from the memory
    it started from (its outputs reused when its inputs are unchanged), never from the
    memory it left. The outputs are therefore a function of the Context alone: several
    Contexts or Simulators of one diagram run independently and give identical results.
    The core object keeps only pure caches (DAQP factorisations, reused for identical
    matrices; the classification of unchanged rows); a sparse backend's (``"osqp"``, ...)
    own warm start changes results within its tolerance only.

    Args:
        mpc: The core controller, with its obstacles (if any) and ``n_extra_constraints``
            slots for the ``constraints`` port.
    """

    def __init__(self, mpc: DmpMpc) -> None:
        super().__init__()
        checks.instance("mpc", mpc, DmpMpc)
        self.mpc = mpc
        F, D, P, C = mpc.F, mpc.D, mpc.P, mpc.n_extra
        self.n_dofs, self.n_demos, self.horizon, self.n_constraints = F, D, P, C
        self._state_input = self.DeclareVectorInputPort("state", F * 2)
        self._R_input = self.DeclareVectorInputPort("reference_window", (P + 1) * F * D * 2)
        self._u_input = self.DeclareVectorInputPort("forcing_window", (P + 1) * F * D)
        self._constraints_input = (
            self.DeclareVectorInputPort("constraints", P * C * (F + 1)) if C > 0 else None
        )
        self._memory_index = self.DeclareAbstractState(
            AbstractValue.Make(StepRecord(after=mpc.initial_memory()))
        )
        self._solution = self.DeclareCacheEntry(
            "mpc_step",
            ValueProducer(allocate=lambda: AbstractValue.Make(None), calc=self._calc_step),
            {
                self.all_input_ports_ticket(),
                self.time_ticket(),
                self.abstract_state_ticket(self._memory_index),
            },
        )
        dep = {self._solution.ticket()}
        self._weights_output = self.DeclareVectorOutputPort(
            "weights", F * D, lambda c, o: o.SetFromVector(self._get(c)["weights"]), dep
        )
        self._aux_output = self.DeclareVectorOutputPort(
            "auxiliary", F, lambda c, o: o.SetFromVector(self._get(c)["aux"]), dep
        )
        self._next_output = self.DeclareVectorOutputPort(
            "next_state", F * 2, lambda c, o: o.SetFromVector(self._get(c)["next"]), dep
        )
        self._pred_output = self.DeclareVectorOutputPort(
            "predicted_states",
            (P + 1) * F * 2,
            lambda c, o: o.SetFromVector(self._get(c)["predicted"]),
            dep,
        )
        self._status_output = self.DeclareVectorOutputPort(
            "status", 2, lambda c, o: o.SetFromVector(self._get(c)["status"]), dep
        )
        self.DeclarePeriodicUnrestrictedUpdateEvent(mpc.dt, 0.0, self._update)

    @staticmethod
    def AddToBuilder(builder, mpc, bank, plant, *, extractor=None):
        """Close the loop ``bank -> controller <-> plant`` (and ``<-> extractor``).

        Args:
            builder: A ``DiagramBuilder``.
            mpc: The core controller (see the class).
            bank: A :class:`DmpBank` with ``horizon == mpc.P``.
            plant: A :class:`GeneralizedDmp` driven by the controller's λ and λ̃.
            extractor: Optional :class:`ObstacleConstraintExtractor` (then ``mpc`` needs
                ``n_extra_constraints == extractor.n_constraints``).

        Returns:
            The controller.
        """
        if bank.horizon != mpc.P:
            raise ValueError(f"bank.horizon must equal mpc.P={mpc.P}; got {bank.horizon}")
        ctrl = builder.AddSystem(DmpMpcController(mpc))
        builder.Connect(plant.GetOutputPort("task_state"), ctrl.GetInputPort("state"))
        for name in ("reference_window", "forcing_window"):
            builder.Connect(bank.GetOutputPort(name), ctrl.GetInputPort(name))
        builder.Connect(ctrl.GetOutputPort("weights"), plant.GetInputPort("weights"))
        builder.Connect(ctrl.GetOutputPort("auxiliary"), plant.GetInputPort("auxiliary"))
        builder.Connect(bank.GetOutputPort("forcing"), plant.GetInputPort("forcing"))
        if extractor is not None:
            builder.Connect(
                ctrl.GetOutputPort("predicted_states"), extractor.GetInputPort("predicted_states")
            )
            builder.Connect(
                extractor.GetOutputPort("constraints"), ctrl.GetInputPort("constraints")
            )
        return ctrl

    # -- queries --------------------------------------------------------------------------
    def step_result(self, context):
        """The core :class:`~drake_dmp.online.mpc.MpcStep` of this context (None: invalid input)."""
        return self._get(context)["step"]

    def solve_ms(self, context) -> float:
        """Wall time (ms) of the QP solve(s) of this context's step (diagnostics)."""
        return float(self._get(context)["solve_ms"])

    def memory(self, context) -> MpcMemory:
        """The controller's memory in this context: what the next step starts from."""
        return self._record(context).after

    def reset(self, context) -> None:
        """Forget the previous plan and the warm starts in this (mutable) context.

        For a new motion started mid-simulation; a new Context starts reset.
        """
        context.SetAbstractState(self._memory_index, StepRecord(after=self.mpc.initial_memory()))

    # -- internals ------------------------------------------------------------------------
    def _get(self, context) -> dict:
        return self._solution.Eval(context)

    def _record(self, context) -> StepRecord:
        return context.get_abstract_state(self._memory_index).get_value()

    def _update(self, context, state) -> EventStatus:
        value = self._get(context)
        if value["memory"] is None:  # invalid input: keep the memory
            return EventStatus.DidNothing()
        record = StepRecord(value["k"], value["memory_in"], value["memory"], value["key"], value)
        state.get_mutable_abstract_state(self._memory_index).set_value(record)
        return EventStatus.Succeeded()

    def _calc_step(self, context, value) -> None:
        F, D, P, C = self.n_dofs, self.n_demos, self.horizon, self.n_constraints
        k = max(0, round(context.get_time() / self.mpc.dt))
        x = self._state_input.Eval(context).reshape(F, 2)
        R = self._R_input.Eval(context).reshape(P + 1, F, D, 2)
        u = self._u_input.Eval(context).reshape(P + 1, F, D)
        extra = c = None
        if self._constraints_input is not None and self._constraints_input.HasValue(context):
            c = self._constraints_input.Eval(context)
            Hc = c[: P * C * F].reshape(P, C, F).copy()
            Ec = c[P * C * F :].reshape(P, C).copy()
            bad = ~(np.all(np.isfinite(Hc), axis=-1) & np.isfinite(Ec))
            if np.any(bad):
                logger.warning("MPC step %d: %d non-finite constraint rows ignored", k, bad.sum())
                Hc[bad], Ec[bad] = 0.0, 0.0
            extra = (Hc, Ec)
        record = self._record(context)
        key = tuple(np.array(a, copy=True) for a in (x, R, u, () if c is None else c))
        if record.k == k and all(map(np.array_equal, key, record.key)):
            value.set_value(record.value)  # this step, seen again after its own update
            return
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(R)) and np.all(np.isfinite(u))):
            logger.warning("MPC step %d: non-finite input; holding the state", k)
            hold = np.nan_to_num(x, nan=0.0, posinf=0.0, neginf=0.0)
            value.set_value(
                {
                    "step": None,
                    "weights": np.full(F * D, 1.0 / D),
                    "aux": np.zeros(F),
                    "next": hold.ravel(),
                    "predicted": np.tile(hold.ravel(), P + 1),
                    "status": np.array([INVALID_INPUT, -1.0]),
                    "solve_ms": 0.0,
                    "memory": None,
                }
            )
            return
        memory_in = record.before if record.k == k else record.after
        step, memory = self.mpc.step_from_memory(
            memory_in, k, x, references=(R, u), extra_constraints=extra
        )
        predicted = np.concatenate([step.predicted_states, step.end_state[None]])
        value.set_value(
            {
                "step": step,
                "weights": step.weights.ravel(),
                "aux": step.aux.copy(),
                "next": step.next_state.ravel(),
                "predicted": predicted.ravel(),
                "status": np.array([STATUS_CODES[step.status], QP_CODES[step.qp_status]], float),
                "solve_ms": step.solve_ms,
                "memory": memory,
                "memory_in": memory_in,
                "k": k,
                "key": key,
            }
        )
