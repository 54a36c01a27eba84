"""Types of the MPC: constraints, statuses, memory, step results, the frozen problem spec.

Shapes use the notation of :mod:`drake_dmp.online.mpc.controller`: F DoF, D demonstrations
per DoF, a window of P steps, C coupling-constraint slots per step.
"""

from __future__ import annotations

import enum
import math
import numbers
import time
from dataclasses import dataclass, field

import numpy as np

from drake_dmp.model import checks
from drake_dmp.model.primitives import Trajectory
from drake_dmp.online.qp import QpStatus

#: Penalty ν on the auxiliary input λ̃ (the paper's Table 3).
DEFAULT_NU = 1e4

#: The default QP formulation: condensed over Γ, per DoF, solved by DAQP.
CONDENSED = "condensed"
#: The sparse formulation (predicted states as variables) on any :mod:`drake_dmp.online.qp`
#: backend.
SPARSE = "sparse"
FORMULATIONS = (CONDENSED, SPARSE)


@dataclass(frozen=True)
class MpcSpec:
    """What a QP formulation needs to know of the controller (fixed at construction).

    Attributes:
        F: DoF.
        D: Demonstrations per DoF.
        P: Preview window (steps).
        C: Coupling-constraint slots per step.
        H: (2, 2) weight of the residuals.
        kappa: κ of the distance term on λ[k].
        nu: Penalty ν on λ̃.
        smoothing: ρ of the weight-smoothing term.
        soft_penalty: Quadratic slack penalty of the softened fallback QP.
        goal: (F,) goal (positions inside are shifted by it).
        position_limits: (F, 2) absolute position limits, or None.
        velocity_limits: (F, 2) velocity limits, or None.
        A_d: Ā (2, 2) of the exact zero-order-hold step.
        B_d: B̄ (2,).
        segment_slots: The slots of the swept obstacle faces (the face of t+1 on the
            sample at t: they keep the segment between samples clear); the softened
            fallback breaks them before the others
            (:mod:`~drake_dmp.online.mpc.violation`).
    """

    F: int
    D: int
    P: int
    C: int
    H: np.ndarray
    kappa: float
    nu: float
    smoothing: float
    soft_penalty: float
    goal: np.ndarray
    position_limits: np.ndarray | None
    velocity_limits: np.ndarray | None
    A_d: np.ndarray
    B_d: np.ndarray
    segment_slots: tuple[int, ...] = ()


@dataclass(frozen=True)
class StateConstraint:
    """A half-space ``normalᵀ q + offset ≤ 0`` on the absolute positions (15).

    Attributes:
        normal: (F,) normal h (any length; the constraint is used as given).
        offset: Offset e.
        t_start: Active for times ``t_start ≤ t < t_end`` (seconds of the step grid).
        t_end: End of the active interval.
    """

    normal: np.ndarray
    offset: float
    t_start: float = 0.0
    t_end: float = math.inf

    def __post_init__(self) -> None:
        """Validate and freeze the normal."""
        h = checks.real_array("normal", self.normal, finite=False).reshape(-1)
        if not (np.all(np.isfinite(h)) and np.any(h != 0)):
            raise ValueError(f"normal must be finite and non-zero; got {h}")
        offset = checks.real_number("offset", self.offset)
        t_start = checks.real_number("t_start", self.t_start, what="seconds")
        if isinstance(self.t_end, bool | np.bool_) or not isinstance(self.t_end, numbers.Real):
            raise TypeError(f"t_end must be a number of seconds or inf; got {self.t_end!r}")
        if not t_start < self.t_end:  # NaN fails too
            raise ValueError(f"t_start must be < t_end; got {self.t_start} and {self.t_end}")
        h.setflags(write=False)
        object.__setattr__(self, "normal", h)
        object.__setattr__(self, "offset", offset)
        object.__setattr__(self, "t_start", t_start)
        object.__setattr__(self, "t_end", float(self.t_end))


class MpcStatus(enum.Enum):
    """What produced the applied input."""

    SOLVED = "solved"
    FALLBACK_SHIFTED = "fallback_shifted"  # previous plan, shifted
    FALLBACK_SOFT = "fallback_soft"  # constraints softened with penalised slacks
    FALLBACK_PROJECTOR = "fallback_projector"  # the projector DS (8)
    BLOCKED = "blocked"  # solved, but no progress toward the goal while a row/limit binds


@dataclass(frozen=True)
class MpcMemory:
    """What one :meth:`DmpMpc.step` leaves for the next one and that can change its result.

    Everything here is state: a Drake system keeps it in its Context
    (:class:`~drake_dmp.systems.DmpMpcController`), so two Contexts on one diagram run
    independently. It is treated as immutable (each step returns a new one).

    Attributes:
        plan: ``(k, Γ (F, P+1, D+1), X (F, P, 2), hard)`` of the last step that solved a
            QP (shifted fallback (1) uses it only when ``hard``), or None.
        faces: Per core obstacle, ``{absolute step index: face}`` of the ray cast (16).
        first: No step taken yet (the first step casts from a whole unconstrained plan).
        working_sets: DAQP warm-start working sets of the fast path, per problem key
            (``sense`` arrays: 1 active upper, 3 active lower, 0 inactive; the compiled
            kernel's as one (F, nb) array per kind of problem, key ``("kernel", kind)``,
            a row of zeros being a cold start). DAQP is an
            exact active-set method, but on the badly scaled problems that need a large
            λ̃ whether it succeeds can depend on where it starts (measured: cold starts
            on the hand benchmark failed 32 of 480 steps that warm starts solve), so the
            working set is state too.
        progress: What :func:`~drake_dmp.online.mpc.checks.goal_progress` keeps: the
            last step that made progress toward the goal (BLOCKED; along the way around
            the obstacles being detoured) and the best plain distance (the release of
            ``face_choice="release"``).
        ways: The last distances ``(way, key, plain)`` of
            :func:`~drake_dmp.online.mpc.checks.recent_ways` (the pace of progress,
            :func:`~drake_dmp.online.mpc.checks.creeping`).
    """

    plan: tuple[int, np.ndarray, np.ndarray, bool] | None = None
    faces: tuple[dict[int, int], ...] = ()
    first: bool = True
    working_sets: dict[tuple, np.ndarray] = field(default_factory=dict)
    progress: tuple | None = None
    ways: tuple = ()

    def __deepcopy__(self, memo: dict) -> MpcMemory:
        """The memory itself: nothing in it is ever modified (each step makes a new one).

        Drake copies abstract state (``copy.deepcopy``) whenever it stores it; copying the
        plan and twenty working sets cost ~1 ms per step of the Shadow hand simulation.
        """
        return self


@dataclass(frozen=True)
class MpcStep:
    """Result of one :meth:`DmpMpc.step` (absolute coordinates, seconds).

    Attributes:
        weights: λ[k] (F, D) applied over this step.
        aux: λ̃[k] (F,).
        next_state: x[k+1] (F, 2) = [q, q̇] under the applied input.
        predicted_states: Planned x[k+1..k+P] (P, F, 2).
        end_state: Planned x[k+1+P] (F, 2): the plan's last input applied once more (the
            ray cast (16) starts there).
        plan: Planned γ[k..k+P] (P+1, F, D+1).
        status: Which path produced the input.
        qp_status: Status of the main QP solve.
        solve_ms: Wall time of the QP solve(s) in ms: the calls of the QP solver (DAQP:
            with its update and factorisation of the new data; sparse backends: the solve
            call), and the fallback solves.
        step_ms: Wall time of the whole step in ms (``setup_ms + solve_ms + unpack_ms``).
        setup_ms: Wall time before and around the solver calls: checks, window,
            constraint slots, ray casts, QP data.
        unpack_ms: Wall time after the solves: Γ and the predicted states from the
            solution, the applied input, the next state and this result.
        constraint_normals: (P, C, F) normals h of the coupling slots at k+1..k+P.
        constraint_offsets: (P, C) offsets e (``hᵀq + e ≤ 0``).
        constraint_active: (P, C) which slots were imposed.
        breaches: What the applied plan breaks, by how much
            (:class:`~drake_dmp.online.mpc.checks.Breach`; empty when SOLVED).
    """

    weights: np.ndarray
    aux: np.ndarray
    next_state: np.ndarray
    predicted_states: np.ndarray
    end_state: np.ndarray
    plan: np.ndarray
    status: MpcStatus
    qp_status: QpStatus
    solve_ms: float
    step_ms: float
    constraint_normals: np.ndarray
    constraint_offsets: np.ndarray
    constraint_active: np.ndarray
    breaches: tuple = ()
    setup_ms: float = 0.0
    unpack_ms: float = 0.0


@dataclass(frozen=True)
class MpcRollout:
    """A closed-loop run of :meth:`DmpMpc.run`.

    Attributes:
        trajectory: Positions and velocities at the K+1 step times.
        weights: (K, F, D) applied λ.
        aux: (K, F) applied λ̃.
        statuses: K statuses.
        solve_ms: (K,) QP solve times.
        step_ms: (K,) step times.
        steps: The K :class:`MpcStep` results.
    """

    trajectory: Trajectory
    weights: np.ndarray
    aux: np.ndarray
    statuses: tuple[MpcStatus, ...]
    solve_ms: np.ndarray
    step_ms: np.ndarray
    steps: tuple[MpcStep, ...] = field(repr=False)


def as_limits(value, F: int, name: str, *, symmetric: bool) -> np.ndarray | None:
    """Validated (F, 2) lower/upper limits (``symmetric``: (F,) positive allowed), or None."""
    if value is None:
        return None
    a = checks.real_array(name, value, finite=False)
    if symmetric and a.shape == (F,):
        if np.any(~(a > 0)):
            raise ValueError(f"{name} must be positive; got {a}")
        a = np.column_stack([-a, a])
    if a.shape != (F, 2) or np.isnan(a).any() or np.any(a[:, 0] >= a[:, 1]):
        shape = f"({F},) or ({F}, 2)" if symmetric else f"({F}, 2)"
        raise ValueError(f"{name} must have shape {shape} with lower < upper; got {a.tolist()}")
    return a


@dataclass(frozen=True)
class CondensedData:
    """One step's condensed QP data of every DoF, in the reduced variables y (``ny`` per DoF).

    Attributes:
        Hy: Hessians (F, ny, ny).
        fy: Linear terms (F, ny).
        Uy: Predicted states' map Υ T (F, 2P, ny).
        Uq: Its position rows (F, P, ny).
        Uv: Its velocity rows (F, P, ny).
        xfree: Predicted states with y = 0, (F, P, 2).
    """

    Hy: np.ndarray
    fy: np.ndarray
    Uy: np.ndarray
    Uq: np.ndarray
    Uv: np.ndarray
    xfree: np.ndarray


class StepClock:
    """Wall-time sections of one :meth:`DmpMpc.step` (``perf_counter`` marks, in ms).

    ``solve``: the QP solver calls; ``unpack``: what the formulations report for turning a
    solution into Γ and X, plus everything after :meth:`unpacking`; ``setup``: the rest.
    """

    def __init__(self) -> None:
        self.t0 = time.perf_counter()
        self.solve_ms = self.unpack_ms = 0.0
        self.t_unpack: float | None = None

    def solved(self, ms: float, unpack_ms: float = 0.0) -> None:
        """Count a solve of ``ms`` and its formulation's unpacking."""
        self.solve_ms += ms
        self.unpack_ms += unpack_ms

    def unpacking(self) -> None:
        """Mark the start of the step's own unpacking (after the last solve)."""
        self.t_unpack = time.perf_counter()

    def times(self) -> dict[str, float]:
        """The :class:`MpcStep` fields ``solve_ms``, ``step_ms``, ``setup_ms``, ``unpack_ms``."""
        now = time.perf_counter()
        step = (now - self.t0) * 1e3
        unpack = self.unpack_ms + (0.0 if self.t_unpack is None else (now - self.t_unpack) * 1e3)
        return {
            "solve_ms": self.solve_ms,
            "step_ms": step,
            "setup_ms": step - self.solve_ms - unpack,
            "unpack_ms": unpack,
        }
