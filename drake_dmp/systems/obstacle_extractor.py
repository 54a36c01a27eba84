"""Constraint extraction for obstacles by the ray cast (16), as a Drake system."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem

from drake_dmp.model import checks
from drake_dmp.online.mpc.faces import cast_faces, face_rows
from drake_dmp.online.obstacles import Polytope, checked_obstacles


class ObstacleConstraintExtractor(LeafSystem):
    """Picks, per obstacle, the face hit by the ray from the planned end of the window (16).

    The paper's extraction alone, as a system of its own (e.g. to feed another controller
    or to compare with the paper): no swept faces, no goal-aware choice and no re-check
    of the solved plan, so segments between samples can clip obstacle corners and a later
    plan can move a predicted state into an obstacle at a time that carries no face. The
    diagrams give their obstacles to the controller's core ``DmpMpc`` instead, which
    keeps those promises (:mod:`drake_dmp.online.mpc.faces`; both use its functions).

    At every step k (periodic update at ``dt``) the ray ``q + ξ q̇`` from the last
    predicted state x[k+1+P] (relative to the obstacle's velocity) is cast at every
    obstacle with :func:`drake_dmp.online.obstacles.ray_cast`; a hit face becomes that obstacle's
    constraint for the absolute step k+1+P, a miss leaves that step free. The faces are
    remembered per step in the discrete state (a ring of P+1 steps), so a constraint stays
    attached to its time as the window slides. At initialization the rays are cast from
    every predicted state of the controller's first (unconstrained) plan, so obstacles near
    the start are covered from step 0 (the controller then re-plans with them).

    ``constraints`` holds ``[H (P, C, F), E (P, C)]`` for steps k+1..k+P with C = number
    of obstacles, in the paper's form ``hᵀq + e ≤ 0`` (``h = -n_face``, ``e = b_face`` at
    that step's time for a moving obstacle); inactive rows are zero. It depends on the
    state and the time only (no direct feedthrough), so the controller loop builds.

    .. pydrake_system::

        name: ObstacleConstraintExtractor
        input_ports:
        - predicted_states
        output_ports:
        - constraints
        - inside

    ``inside`` (C,) is 1 for an obstacle that contained a predicted state of the window
    seen at the last update (e.g. a start inside the obstacle: the ray cast then returns
    ξ = 0 and its nearest face, and the controller pushes the state out through it), else
    0; it also depends on the state only.

    Args:
        obstacles: Convex obstacles of dimension F (static or moving).
        dt: Control period (s).
        horizon: Preview window P.
        margin: Clearance ≥ 0 added to every extracted constraint (``hᵀq + e + margin ≤
            0``), so rounding cannot put q on the wrong side of a face (0: the paper).
    """

    def __init__(
        self, obstacles: Sequence[Polytope], *, dt: float, horizon: int, margin: float = 0.0
    ) -> None:
        super().__init__()
        self.obstacles = checked_obstacles(obstacles)
        if not self.obstacles:
            raise ValueError("obstacles must hold at least one Polytope; got none")
        F = self.obstacles[0].dim
        dt = checks.real_number("dt", dt, minimum=0.0, strict=True, what="seconds")
        self.dt, self.n_dofs = dt, F
        self.horizon = checks.integer("horizon", horizon, minimum=1)
        self.margin = checks.real_number("margin", margin, minimum=0.0)
        self.n_constraints = C = len(self.obstacles)
        P = self.horizon
        self._predicted_input = self.DeclareVectorInputPort("predicted_states", (P + 1) * F * 2)
        # ring[o, j]: step index whose face is stored in face[o, j] (-1: empty)
        self._ring_index = self.DeclareDiscreteState(np.full(C * (P + 1), -1.0))
        self._face_index = self.DeclareDiscreteState(np.full(C * (P + 1), -1.0))
        self._inside_index = self.DeclareDiscreteState(np.zeros(C))
        self.DeclarePeriodicDiscreteUpdateEvent(self.dt, 0.0, self._update)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self._constraints_output = self.DeclareVectorOutputPort(
            "constraints",
            P * C * (F + 1),
            self._calc_constraints,
            {self.xd_ticket(), self.time_ticket()},
        )
        self._inside_output = self.DeclareStateOutputPort("inside", self._inside_index)

    def _memory(self, context) -> tuple[np.ndarray, np.ndarray]:
        shape = (self.n_constraints, self.horizon + 1)
        ring = context.get_discrete_state(self._ring_index).get_value().reshape(shape)
        face = context.get_discrete_state(self._face_index).get_value().reshape(shape)
        return ring.astype(int), face.astype(int)

    def _faces(self, ring, face) -> list[dict[int, int]]:
        return [
            {int(t): int(f) for t, f in zip(ring[o], face[o], strict=True) if t >= 0 and f >= 0}
            for o in range(self.n_constraints)
        ]

    def _calc_constraints(self, context, output) -> None:
        k = max(0, round(context.get_time() / self.dt))
        H, E, _ = face_rows(
            self.obstacles, self._faces(*self._memory(context)), k, self.horizon, self.dt,
            swept=False, margin=self.margin,
        )  # fmt: skip
        output.SetFromVector(np.concatenate([H.ravel(), E.ravel()]))

    def _cast(self, ring, face, t_index: int, x: np.ndarray) -> None:
        j = t_index % (self.horizon + 1)
        faces: list[dict[int, int]] = [{} for _ in self.obstacles]
        cast_faces(self.obstacles, t_index, self.dt, x, None, faces)
        for o in range(self.n_constraints):
            ring[o, j] = t_index
            face[o, j] = faces[o].get(t_index, -1)

    def _store_inside(self, discrete_state, X, k: int) -> None:
        inside = [
            float(any(ob.at_time((k + 1 + p) * self.dt).contains(x[:, 0]) for p, x in enumerate(X)))
            for ob in self.obstacles
        ]
        discrete_state.get_mutable_vector(self._inside_index).SetFromVector(inside)

    def _store(self, discrete_state, ring, face) -> None:
        discrete_state.get_mutable_vector(self._ring_index).SetFromVector(
            ring.ravel().astype(float)
        )
        discrete_state.get_mutable_vector(self._face_index).SetFromVector(
            face.ravel().astype(float)
        )

    def _predicted(self, context) -> np.ndarray | None:
        X = self._predicted_input.Eval(context).reshape(self.horizon + 1, self.n_dofs, 2)
        return X if np.all(np.isfinite(X)) else None

    def _update(self, context, discrete_state) -> EventStatus:
        k = max(0, round(context.get_time() / self.dt))
        ring, face = self._memory(context)
        X = self._predicted(context)
        if X is None:  # keep the memory; the controller reports the fault
            return EventStatus.DidNothing()
        self._cast(ring, face, k + 1 + self.horizon, X[-1])
        self._store(discrete_state, ring, face)
        self._store_inside(discrete_state, X, k)
        return EventStatus.Succeeded()

    def _initialize(self, context, discrete_state) -> EventStatus:
        k = max(0, round(context.get_time() / self.dt))
        ring, face = self._memory(context)
        ring[:], face[:] = -1, -1
        X = self._predicted(context)
        if X is not None:
            for p in range(self.horizon):  # steps k+1..k+P (k+P+1 is cast after step k)
                self._cast(ring, face, k + 1 + p, X[p])
            self._store_inside(discrete_state, X, k)
        self._store(discrete_state, ring, face)
        return EventStatus.Succeeded()
