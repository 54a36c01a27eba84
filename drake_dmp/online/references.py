"""Reference states R[k] (7) and forcing values u[k] of all F x D learned systems.

Notation: control period ``dt`` (s), motion duration ``τ`` (s), step index k at time
``t_k = k dt`` and phase ``s_k = t_k / τ``. Every learned DS (2) of DoF f and
demonstration d is integrated once from its own demonstration's initial state with the
exact zero-order hold (ZOH) of (2) in real time,

    x_fd[k+1] = Ā x_fd[k] + B̄ u_fd[k],   (Ā, B̄) = zoh(A(τ), B(τ), dt),

which is the same discretisation as integrating in normalised time with step ``dt / τ``
and scaling the velocities by ``1 / τ``. The controllers (:mod:`drake_dmp.online.generalization`,
:mod:`drake_dmp.online.mpc`) use exactly these ``Ā, B̄`` and ``u[k]``, so Proposition 1 (19),
``Δx[k+1] = Ā Δx[k]``, holds to rounding.

Units: positions are shifted coordinates ``q - goal``, velocities per second, and ``u`` is
the forcing value as it enters ``B(τ) = [0, 1/τ²]``. The forcing is held over each step at
its value at ``input_phase`` within the step (default the midpoint, which makes the ZOH
references second-order accurate against the continuous ones; ``"start"`` samples at
``s_k``).

Shapes: ``states`` (K+1, F, D, 2), ``inputs`` (K+1, F, D); a window from step k holds
``R`` (P+1, F, D, 2) and ``u`` (P+1, F, D) for steps k .. k+P. Beyond the precomputed grid
the table is extended on demand with the same recursion (the forcing has decayed below ε
after ``s = 1``, so the references stay settled at the goal).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from drake_dmp.model import checks
from drake_dmp.model.basis import gaussian_basis
from drake_dmp.model.dynamics import system_matrices, zoh
from drake_dmp.model.primitives import PrimitiveSet

InputPhase = Literal["start", "midpoint"]


class ReferenceTable:
    """Reference states and forcing values of a :class:`PrimitiveSet` on a step grid.

    Args:
        primitives: The learned primitives.
        dt: Control period in seconds (> 0).
        duration: Motion duration τ in seconds (default: ``primitives.duration``).
        t_end: Precompute up to this time in seconds (default ``2 τ``); later steps are
            added on demand.
        input_phase: Where in each step the held forcing value is sampled.

    Attributes:
        A_d: Discrete state matrix Ā (2, 2).
        B_d: Discrete input vector B̄ (2,).
    """

    def __init__(
        self,
        primitives: PrimitiveSet,
        *,
        dt: float,
        duration: float | None = None,
        t_end: float | None = None,
        input_phase: InputPhase = "midpoint",
    ) -> None:
        checks.instance("primitives", primitives, PrimitiveSet)
        checks.real_number("dt", dt, what="seconds")
        if duration is not None:
            checks.real_number("duration", duration, what="seconds")
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive number of seconds; got {dt}")
        tau = primitives.duration if duration is None else float(duration)
        if not (np.isfinite(tau) and tau > 0):
            raise ValueError(f"duration must be a positive number of seconds; got {duration}")
        if input_phase not in ("start", "midpoint"):
            raise ValueError(f"input_phase must be 'start' or 'midpoint'; got {input_phase!r}")
        self.primitives = primitives
        self.dt = float(dt)
        self.duration = tau
        self.input_phase = input_phase
        A, B = system_matrices(primitives.config, tau)
        self.A_d, self.B_d = zoh(A, B, self.dt)
        self.A_d.setflags(write=False)
        self.B_d.setflags(write=False)
        x0 = primitives.initial_states.copy()
        x0[..., 1] /= tau  # normalised-time velocity -> per second
        self._states = x0[None]  # (1, F, D, 2)
        self._inputs = np.empty((0, primitives.n_dofs, primitives.n_demos))
        self._zero_input = np.zeros((primitives.n_dofs, primitives.n_demos))
        self._zero_input.setflags(write=False)
        self._rest: int | None = None
        t_end = 2.0 * tau if t_end is None else float(t_end)
        self._extend(int(np.ceil(t_end / self.dt)))

    @property
    def n_dofs(self) -> int:
        """Number F of DoF."""
        return self.primitives.n_dofs

    @property
    def n_demos(self) -> int:
        """Number D of demonstrations per DoF."""
        return self.primitives.n_demos

    @property
    def n_steps(self) -> int:
        """Number of steps currently stored (states 0 .. n_steps are available)."""
        return self._inputs.shape[0]

    def phase(self, k: np.ndarray | int) -> np.ndarray:
        """Phase ``s_k = k dt / τ`` of step(s) k."""
        return np.asarray(k, dtype=float) * self.dt / self.duration

    def input_phases(self, k: np.ndarray | int) -> np.ndarray:
        """Phases at which the forcing held over step(s) k is evaluated."""
        offset = 0.5 if self.input_phase == "midpoint" else 0.0
        return (np.asarray(k, dtype=float) + offset) * self.dt / self.duration

    def forcing_at(self, k: np.ndarray | int) -> np.ndarray:
        """Forcing values held over step(s) k, shape (..., F, D), computed directly."""
        return self.primitives.forcing(self.input_phases(k))

    def _extend(self, n: int) -> None:
        """Make states and inputs 0 .. n available (grows geometrically, until at rest).

        Once the table is at rest (:attr:`rest_step`), nothing more is stored: the later
        steps are the last state and zero inputs, exactly, and are served from them.
        """
        target = max(n + 1, 2 * self.n_steps)  # geometric growth
        while self.n_steps < target and self._rest is None:
            have = self.n_steps
            new = min(target - have, max(have, 256))  # in chunks, to stop at rest
            u = self.forcing_at(np.arange(have, have + new))  # (new, F, D)
            x = np.empty((new, *self._states.shape[1:]))
            prev = self._states[-1]
            A_T = self.A_d.T
            for i in range(new):
                prev = prev @ A_T + u[i][..., None] * self.B_d
                x[i] = prev
            # states[j] is defined for j <= have + new; inputs for j < have + new
            self._states = np.concatenate([self._states, x])
            self._inputs = np.concatenate([self._inputs, u])
            for arr in (self._states, self._inputs):
                arr.setflags(write=False)
            self._rest = self._at_rest()

    def _at_rest(self) -> int | None:
        """The last stored step if the table is at an exact fixed point there, else None.

        At rest: the last state equals the one before it bit for bit, and every basis
        function is exactly zero at the last input's phase and past all centres (so it
        stays zero: a Gaussian falls monotonically beyond its centre). Then
        ``x[j+1] = Ā x[j] + B̄ 0 = x[j]`` for every later j, computed exactly as here.
        """
        last = self.n_steps - 1
        if last < 1 or not np.array_equal(self._states[-1], self._states[-2]):
            return None
        if np.any(self._inputs[-1] != 0.0):
            return None
        s = self.input_phases(last)
        prims = self.primitives
        if not s > prims.centers.max():
            return None
        psi = gaussian_basis(np.asarray(s)[..., None], prims.centers, prims.widths)
        return last if not np.any(psi) else None

    @property
    def rest_step(self) -> int | None:
        """Step from which the references are at rest (an exact fixed point), if reached.

        From this step on every state is the last stored state and every forcing value is
        zero, so the table stops growing: a controller can run for any number of steps in
        bounded memory (without it, 4e6 steps of a 1 s motion at 100 Hz took 1.3 GB).
        """
        return self._rest

    def _rows(self, table: np.ndarray, fill: np.ndarray, start: int, stop: int) -> np.ndarray:
        """Rows start .. stop - 1 of a table at rest, beyond its end from ``fill``."""
        have = table.shape[0]
        if stop <= have:
            return table[start:stop]
        if start >= have:
            return np.broadcast_to(fill, (stop - start, *fill.shape))
        rows = np.concatenate([table[start:], np.broadcast_to(fill, (stop - have, *fill.shape))])
        rows.setflags(write=False)
        return rows

    def states(self, k_end: int | None = None) -> np.ndarray:
        """Reference states for steps 0 .. k_end (default: all stored), (K+1, F, D, 2)."""
        if k_end is None:
            return self._states[: self.n_steps + 1]
        k_end = _index("k_end", k_end)
        self._extend(k_end)
        return self._rows(self._states, self._states[-1], 0, k_end + 1)

    def inputs(self, k_end: int | None = None) -> np.ndarray:
        """Forcing values for steps 0 .. k_end (default: all stored), (K+1, F, D)."""
        if k_end is None:
            return self._inputs
        k_end = _index("k_end", k_end)
        self._extend(k_end)
        return self._rows(self._inputs, self._zero_input, 0, k_end + 1)

    def window(self, k: int, horizon: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Reference states and forcing values for steps k .. k + horizon.

        Args:
            k: First step index (≥ 0).
            horizon: Number P of steps after k (≥ 0).

        Returns:
            ``(R, u)`` of shapes (P+1, F, D, 2) and (P+1, F, D) (read-only views).
        """
        if type(k) is not int or k < 0:  # (the MPC's fast path passes plain ints)
            k = _index("k", k)
        if type(horizon) is not int or horizon < 0:
            horizon = checks.integer("horizon", horizon)
            if horizon < 0:
                raise ValueError(f"horizon must be >= 0; got {horizon}")
        end = k + horizon + 1
        if end <= self._inputs.shape[0]:
            return self._states[k:end], self._inputs[k:end]
        self._extend(k + horizon)
        return (
            self._rows(self._states, self._states[-1], k, end),
            self._rows(self._inputs, self._zero_input, k, end),
        )

    def reference_trajectory(self, d: int, k_end: int, *, goal: np.ndarray | None = None):
        """Demonstration d's reference as a :class:`~drake_dmp.model.primitives.Trajectory`.

        Args:
            d: Demonstration index.
            k_end: Last step.
            goal: Goal (F,) added to the positions (default: the primitives' mean goal).
        """
        from drake_dmp.model.primitives import Trajectory

        d = checks.integer("d", d, minimum=0)
        if not d < self.n_demos:
            raise ValueError(f"d must be in [0, {self.n_demos}); got {d}")
        k_end = _index("k_end", k_end)
        x = self.states(k_end)[:, :, d, :]
        F = self.primitives.n_dofs
        g = self.primitives.goal if goal is None else checks.real_array("goal", goal, shape=(F,))
        return Trajectory(
            times=np.arange(k_end + 1) * self.dt,
            positions=x[..., 0] + g,
            velocities=x[..., 1].copy(),
            dof_names=self.primitives.dof_names,
        )


def _index(name: str, value) -> int:
    """A step index: an integer >= 0 (an integral float too), named in the error."""
    value = checks.integer(name, value)  # a string, a fraction, None: named TypeError/ValueError
    if value < 0:
        raise ValueError(f"{name} must be a non-negative step index; got {value}")
    return value


def reference_window(
    primitives: PrimitiveSet,
    k: int,
    horizon: int,
    *,
    dt: float,
    duration: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """One-off ``(R, u)`` window (see :meth:`ReferenceTable.window`); builds a table each call.

    For repeated calls keep a :class:`ReferenceTable`.
    """
    table = ReferenceTable(primitives, dt=dt, duration=duration, t_end=(int(k) + int(horizon)) * dt)
    return table.window(k, horizon)
