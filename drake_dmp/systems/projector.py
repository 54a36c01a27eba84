"""The projector QP (10) as a Drake system (exact solver of :mod:`drake_dmp.online.projector`)."""

from __future__ import annotations

import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from drake_dmp.online.projector import (
    DEFAULT_KAPPA,
    ProjectionResult,
    check_weight_matrix,
    project,
    warm_up,
)


class ConvexCombinationProjector(LeafSystem):
    """Projects each DoF's state onto the convex hull of its reference states (QP 10).

    Shapes (flattened in C order): ``state`` (F, 2) = ``[q_f - goal_f, q̇_f]`` per DoF,
    ``reference_states`` (F, D, 2), ``weights`` λ (F, D), ``residual`` Δx (F, 2) (9).
    Both outputs share one solve (a cache entry).

    .. pydrake_system::

        name: ConvexCombinationProjector
        input_ports:
        - state
        - reference_states
        output_ports:
        - weights
        - residual

    Args:
        n_dofs: F.
        n_demos: D.
        H: Weight matrix (2, 2) of (10), symmetric PSD (default identity).
        kappa: κ ≥ 0 of (10) (default 1e-6, Table 3).
    """

    def __init__(
        self,
        n_dofs: int,
        n_demos: int,
        *,
        H: np.ndarray | None = None,
        kappa: float = DEFAULT_KAPPA,
    ) -> None:
        super().__init__()
        if n_dofs < 1 or n_demos < 1:
            raise ValueError(f"n_dofs and n_demos must be >= 1; got {n_dofs} and {n_demos}")
        self.n_dofs, self.n_demos = int(n_dofs), int(n_demos)
        self.H = check_weight_matrix(H)
        warm_up()  # the compiled kernel loads here, not in the first step
        if not (np.isfinite(kappa) and kappa >= 0):
            raise ValueError(f"kappa must be a finite number >= 0; got {kappa}")
        self.kappa = float(kappa)
        F, D = self.n_dofs, self.n_demos
        self._state_input = self.DeclareVectorInputPort("state", F * 2)
        self._R_input = self.DeclareVectorInputPort("reference_states", F * D * 2)
        self._solution = self.DeclareCacheEntry(
            "projection",
            ValueProducer(allocate=lambda: AbstractValue.Make(None), calc=self._calc_projection),
            {self.all_input_ports_ticket()},
        )
        self._weights_output = self.DeclareVectorOutputPort(
            "weights", F * D, self._calc_weights, {self._solution.ticket()}
        )
        self._residual_output = self.DeclareVectorOutputPort(
            "residual", F * 2, self._calc_residual, {self._solution.ticket()}
        )

    @staticmethod
    def AddToBuilder(builder, bank, state_port, *, H=None, kappa=DEFAULT_KAPPA):
        """Add a projector fed by ``bank``'s ``reference_states`` and ``state_port``.

        Args:
            builder: A ``DiagramBuilder``.
            bank: The :class:`~drake_dmp.systems.DmpBank` giving the references.
            state_port: An output port with the (F, 2) states.
            H: Weight matrix of (10).
            kappa: κ of (10).

        Returns:
            The projector.
        """
        projector = builder.AddSystem(
            ConvexCombinationProjector(bank.n_dofs, bank.n_demos, H=H, kappa=kappa)
        )
        builder.Connect(
            bank.GetOutputPort("reference_states"), projector.GetInputPort("reference_states")
        )
        builder.Connect(state_port, projector.GetInputPort("state"))
        return projector

    def _calc_projection(self, context, value) -> None:
        x = self._state_input.Eval(context).reshape(self.n_dofs, 2)
        R = self._R_input.Eval(context).reshape(self.n_dofs, self.n_demos, 2)
        t0 = time.perf_counter()
        result = project(x, R, H=self.H, kappa=self.kappa)
        value.set_value((result, 1e3 * (time.perf_counter() - t0)))

    def projection(self, context) -> ProjectionResult:
        """The solution of (10) for the inputs in ``context`` (cached)."""
        return self._solution.Eval(context)[0]

    def solve_ms(self, context) -> float:
        """Wall time (ms) of the solve that produced the cached solution (diagnostics)."""
        return float(self._solution.Eval(context)[1])

    def _calc_weights(self, context, output) -> None:
        output.SetFromVector(self.projection(context).weights.ravel())

    def _calc_residual(self, context, output) -> None:
        output.SetFromVector(self.projection(context).residual.ravel())
