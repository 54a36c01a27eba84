"""The implicit DS (8) in discrete time: motion from any start state by convex combination.

At every step k the weights λ[k] solve the projector QP (10) for the current state and the
reference states R[k]; the state then advances with the exact ZOH of (2),

    x[k+1] = Ā x[k] + B̄ u[k]ᵀ λ[k]     (18),

with the references, ``Ā``, ``B̄`` and ``u[k]`` of one
:class:`~drake_dmp.online.references.ReferenceTable`,
so the projection residual obeys ``Δx[k+1] = Ā Δx[k]`` (Proposition 1) up to rounding.

Units: positions in the task's units (the goal is a parameter: internally positions are
``q - goal``), velocities per second, time in seconds. Shapes: F DoF, D demonstrations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_dmp.model import checks
from drake_dmp.model.dynamics import zoh_step
from drake_dmp.model.primitives import PrimitiveSet, Trajectory
from drake_dmp.online.projector import (
    DEFAULT_KAPPA,
    ProjectionResult,
    check_weight_matrix,
    project,
)
from drake_dmp.online.references import ReferenceTable


@dataclass(frozen=True)
class GeneralizationResult:
    """A motion of the implicit DS (8).

    Attributes:
        trajectory: Positions (goal added) and velocities at the K+1 step times.
        weights: λ[k] (K+1, F, D) applied over step k (the last one for completeness).
        residuals: Projection residuals Δx[k] (K+1, F, 2) in shifted coordinates.
        states: States x[k] (K+1, F, 2) in shifted coordinates.
        goal: The goal (F,) used.
        duration: The duration τ used (s).
    """

    trajectory: Trajectory
    weights: np.ndarray
    residuals: np.ndarray
    states: np.ndarray
    goal: np.ndarray
    duration: float

    def __repr__(self) -> str:
        K1, F, D = self.weights.shape
        error = float(np.max(np.abs(self.trajectory.positions[-1] - self.goal)))
        residual = float(np.max(np.abs(self.residuals)))
        return (
            f"GeneralizationResult({K1} steps over {self.trajectory.times[-1]:.3g} s, F={F} "
            f"DoF, D={D} demonstrations, duration={self.duration:.3g} s, final |q - goal|="
            f"{error:.3g}, max |residual|={residual:.3g})"
        )


def generalized_step(
    x: np.ndarray,
    R: np.ndarray,
    u: np.ndarray,
    A_d: np.ndarray,
    B_d: np.ndarray,
    *,
    H: np.ndarray | None = None,
    kappa: float = DEFAULT_KAPPA,
) -> tuple[np.ndarray, ProjectionResult]:
    """One step of (8)/(18) for F DoF.

    Args:
        x: States (F, 2) in shifted coordinates.
        R: Reference states at this step (F, D, 2).
        u: Forcing values held over this step (F, D).
        A_d: Ā (2, 2).
        B_d: B̄ (2,).
        H: Weight matrix of (10) (default identity).
        kappa: κ of (10).

    Returns:
        ``(x_next, projection)``: next states (F, 2) and the solution of (10).
    """
    proj = project(x, R, H=H, kappa=kappa)
    drive = np.sum(u * proj.weights, axis=-1)  # (F,)
    return zoh_step(x, drive, A_d, B_d), proj


def generalize(
    primitives: PrimitiveSet,
    q0: np.ndarray,
    qd0: np.ndarray | None = None,
    *,
    duration: float | None = None,
    goal: np.ndarray | None = None,
    dt: float = 0.01,
    t_end: float | None = None,
    H: np.ndarray | None = None,
    kappa: float = DEFAULT_KAPPA,
    references: ReferenceTable | None = None,
) -> GeneralizationResult:
    """Run the implicit DS (8) from ``(q0, qd0)`` until it has settled at the goal.

    Args:
        primitives: Learned primitives (F DoF x D demonstrations).
        q0: Start positions (F,) in the task's units.
        qd0: Start velocities (F,) per second (default zero).
        duration: Motion duration τ in seconds (default ``primitives.duration``).
        goal: Goal positions (F,) (default ``primitives.goal``).
        dt: Control period in seconds.
        t_end: Final time in seconds (default ``1.5 τ``: the forcing has vanished at
            ``τ`` and the transformation system settles within ≈ 0.5 τ).
        H: Weight matrix (2, 2) of (10), symmetric PSD (default identity).
        kappa: κ ≥ 0 of (10), in the task's units (the residual term of (10) is a squared
            distance, the κ term a distance): positions scaled by s blend exactly as
            before with κ scaled by s too (the default is the paper's, for its units).
        references: A prebuilt table (its ``dt``/``duration`` are used; it must belong to
            ``primitives``).

    Returns:
        The motion with its weight and residual histories.
    """
    checks.instance("primitives", primitives, PrimitiveSet)
    F = primitives.n_dofs
    for name, value in (("dt", dt), ("duration", duration), ("t_end", t_end)):
        if value is not None:
            checks.real_number(name, value, minimum=0.0, strict=True, what="seconds")
    checks.real_number("kappa", kappa, minimum=0.0)
    if references is None:
        references = ReferenceTable(primitives, dt=dt, duration=duration)
    elif not isinstance(references, ReferenceTable) or references.primitives is not primitives:
        raise ValueError("references must be a ReferenceTable built from primitives")
    tau, dt = references.duration, references.dt
    q0 = checks.real_array("q0", q0, shape=(F,))
    qd0 = np.zeros(F) if qd0 is None else checks.real_array("qd0", qd0, shape=(F,))
    g = primitives.goal if goal is None else checks.real_array("goal", goal, shape=(F,))
    H = check_weight_matrix(H)
    t_end = 1.5 * tau if t_end is None else float(t_end)
    K = int(np.ceil(t_end / dt - 1e-9))
    R_all = references.states(K)
    u_all = references.inputs(K)
    D = primitives.n_demos
    x = np.empty((K + 1, F, 2))
    lam = np.empty((K + 1, F, D))
    res = np.empty((K + 1, F, 2))
    x[0] = np.column_stack([q0 - g, qd0])
    for k in range(K + 1):
        x_next, proj = generalized_step(
            x[k], R_all[k], u_all[k], references.A_d, references.B_d, H=H, kappa=kappa
        )
        lam[k], res[k] = proj.weights, proj.residual
        if k < K:
            x[k + 1] = x_next
    traj = Trajectory(
        times=np.arange(K + 1) * dt,
        positions=x[..., 0] + g,
        velocities=x[..., 1].copy(),
        dof_names=primitives.dof_names,
    )
    return GeneralizationResult(traj, lam, res, x, g.copy(), tau)
