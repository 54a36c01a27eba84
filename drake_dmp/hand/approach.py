"""The hand's approach along the cylinder axis and its squeeze after arrival (common phase)."""

from __future__ import annotations

import logging

import numpy as np
from pydrake.systems.framework import LeafSystem

_log = logging.getLogger(__name__)


def _min_jerk(u: float) -> tuple[float, float, float]:
    """Minimum-jerk profile on [0, 1] (clipped) and its first two derivatives in u."""
    if u <= 0.0:
        return 0.0, 0.0, 0.0
    if u >= 1.0:
        return 1.0, 0.0, 0.0
    return (
        u**3 * (10 - 15 * u + 6 * u**2),
        30 * u**2 * (1 - u) ** 2,
        60 * u * (1 - u) * (1 - 2 * u),
    )


class ApproachCommand(LeafSystem):
    """The arm's approach and the squeeze, both on the common phase s.

    .. pydrake_system::

        name: ApproachCommand
        input_ports:
        - phase
        output_ports:
        - arm_desired_state
        - arm_feedforward
        - finger_offset

    ``arm_desired_state`` = ``[z, ż]`` of the approach arm: ``z = h (1 - m(u))`` with the
    minimum-jerk profile m and ``u = (s - s_0) / (s_1 - s_0)``, so the hand descends by the
    retreat height h between the phases s_0 and s_1 (ṡ = 1 / τ). ``arm_feedforward`` is the
    force that carries the hand's weight and its commanded acceleration. ``finger_offset``
    (20) is the squeeze increment Δq ramped in with m((s - s_1) / Δs) after the arrival.

    Args:
        duration: τ, s.
        height: Retreat height h, m.
        start: s_0.
        end: s_1.
        mass: Carried mass, kg.
        gravity: Magnitude of gravity, m/s².
        squeeze: Δq (20,), rad.
        squeeze_phase: Δs.
    """

    def __init__(
        self,
        *,
        duration: float,
        height: float,
        start: float,
        end: float,
        mass: float,
        gravity: float,
        squeeze: np.ndarray,
        squeeze_phase: float,
    ) -> None:
        super().__init__()
        self._tau, self._h = float(duration), float(height)
        self._s0, self._s1 = float(start), float(end)
        self._mass, self._g = float(mass), float(gravity)
        self._squeeze = np.asarray(squeeze, dtype=float).copy()
        self._opening = np.zeros_like(self._squeeze)
        self._ds = float(squeeze_phase)
        self._phase = self.DeclareVectorInputPort("phase", 1)
        deps = {self.all_input_ports_ticket()}
        self.DeclareVectorOutputPort("arm_desired_state", 2, self._calc_arm, deps)
        self.DeclareVectorOutputPort("arm_feedforward", 1, self._calc_force, deps)
        self.DeclareVectorOutputPort("finger_offset", len(self._squeeze), self._calc_offset, deps)

    @property
    def squeeze(self) -> np.ndarray:
        """The squeeze increment Δq (20,), rad."""
        return self._squeeze.copy()

    @property
    def opening(self) -> np.ndarray:
        """The pre-grasp clearance offset (20,), rad, held during the approach."""
        return self._opening.copy()

    def set_offsets(self, opening: np.ndarray, squeeze: np.ndarray) -> None:
        """Replace the clearance offset and Δq (20,); call before creating contexts."""
        for name, value in (("opening", opening), ("squeeze", squeeze)):
            value = np.asarray(value, dtype=float)
            if value.shape != self._squeeze.shape or not np.all(np.isfinite(value)):
                raise ValueError(
                    f"{name} must be finite with shape {self._squeeze.shape}; got {value.shape}"
                )
        self._opening = np.asarray(opening, dtype=float).copy()
        self._squeeze = np.asarray(squeeze, dtype=float).copy()

    def arm_height(self, phase: float) -> tuple[float, float, float]:
        """``(z, ż, z̈)`` of the arm at phase s, m, m/s, m/s²."""
        span = (self._s1 - self._s0) * self._tau
        m, dm, ddm = _min_jerk((phase - self._s0) / (self._s1 - self._s0))
        return self._h * (1 - m), -self._h * dm / span, -self._h * ddm / span**2

    def _s(self, context) -> float:
        return float(self._phase.Eval(context)[0])

    def _calc_arm(self, context, output) -> None:
        z, zd, _ = self.arm_height(self._s(context))
        output.SetFromVector([z, zd])

    def _calc_force(self, context, output) -> None:
        _, _, zdd = self.arm_height(self._s(context))
        output.SetFromVector([self._mass * (self._g + zdd)])

    def offset(self, phase: float) -> np.ndarray:
        """Finger offset (20,) at phase s.

        The clearance is ramped in before the descent and out after the arrival, the
        squeeze ramped in after the arrival.
        """
        ramp_in = _min_jerk(phase / self._s0)[0] if self._s0 > 0 else 1.0
        close = _min_jerk((phase - self._s1) / self._ds)[0]
        return (ramp_in - close) * self._opening + close * self._squeeze

    def _calc_offset(self, context, output) -> None:
        output.SetFromVector(self.offset(self._s(context)))
