"""The bank of F x D learned DS: reference states (7) and forcing terms over a window.

Flattening (C order of the core arrays of :mod:`drake_dmp.online.references`): reference states
``R`` (P+1, F, D, 2) and forcing values ``u`` (P+1, F, D); the current step's outputs are
the first slice, (F, D, 2) and (F, D).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_dmp.model import checks
from drake_dmp.model.primitives import PrimitiveSet
from drake_dmp.online.references import ReferenceTable


class DmpBank(LeafSystem):
    """Reference states and forcing values of every learned DS, looked up from the phase.

    The phase s is mapped to the step ``k = round(s τ / dt)`` of a
    :class:`~drake_dmp.online.references.ReferenceTable` (the core precomputes the ZOH
    references once; later steps are added on demand).

    .. pydrake_system::

        name: DmpBank
        input_ports:
        - phase
        output_ports:
        - reference_states
        - forcing
        - reference_window
        - forcing_window

    Args:
        primitives: The learned primitives (F DoF x D demonstrations).
        dt: Control period in seconds.
        duration: τ in seconds (default ``primitives.duration``); use the same τ as the
            :class:`~drake_dmp.systems.CanonicalSystem` that drives the phase.
        horizon: Preview window P (steps) of the ``*_window`` outputs.
        references: A prebuilt table (then ``dt`` and ``duration`` are taken from it).
    """

    def __init__(
        self,
        primitives: PrimitiveSet,
        *,
        dt: float | None = None,
        duration: float | None = None,
        horizon: int = 0,
        references: ReferenceTable | None = None,
    ) -> None:
        super().__init__()
        checks.instance("primitives", primitives, PrimitiveSet)
        horizon = checks.integer("horizon", horizon, minimum=0)
        if references is None:
            if dt is None:
                raise ValueError("dt must be given (seconds) when references is None")
            references = ReferenceTable(primitives, dt=dt, duration=duration)
        elif references.primitives is not primitives:
            raise ValueError("references must be a ReferenceTable built from primitives")
        self.references = references
        self.horizon = int(horizon)
        F, D = primitives.n_dofs, primitives.n_demos
        self.n_dofs, self.n_demos = F, D
        P1 = self.horizon + 1
        self._phase_input = self.DeclareVectorInputPort("phase", 1)
        self._R_output = self.DeclareVectorOutputPort(
            "reference_states", F * D * 2, self._calc_R, {self.all_input_ports_ticket()}
        )
        self._u_output = self.DeclareVectorOutputPort(
            "forcing", F * D, self._calc_u, {self.all_input_ports_ticket()}
        )
        self._R_window_output = self.DeclareVectorOutputPort(
            "reference_window", P1 * F * D * 2, self._calc_R_window, {self.all_input_ports_ticket()}
        )
        self._u_window_output = self.DeclareVectorOutputPort(
            "forcing_window", P1 * F * D, self._calc_u_window, {self.all_input_ports_ticket()}
        )

    def get_phase_input_port(self):
        """The ``phase`` input port."""
        return self._phase_input

    def step_index(self, context) -> int:
        """Step k of the phase at the input (``round(s τ / dt)``, at least 0)."""
        s = float(self._phase_input.Eval(context)[0])
        k = round(s * self.references.duration / self.references.dt)
        return max(0, int(k))

    def window(self, context) -> tuple[np.ndarray, np.ndarray]:
        """``(R, u)`` of shapes (P+1, F, D, 2) and (P+1, F, D) for the current phase."""
        return self.references.window(self.step_index(context), self.horizon)

    def _calc_R(self, context, output) -> None:
        R, _ = self.references.window(self.step_index(context), 0)
        output.SetFromVector(R[0].ravel())

    def _calc_u(self, context, output) -> None:
        _, u = self.references.window(self.step_index(context), 0)
        output.SetFromVector(u[0].ravel())

    def _calc_R_window(self, context, output) -> None:
        output.SetFromVector(self.window(context)[0].ravel())

    def _calc_u_window(self, context, output) -> None:
        output.SetFromVector(self.window(context)[1].ravel())
