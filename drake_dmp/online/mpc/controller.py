"""DMP-based model predictive control (11)-(15) with polyhedral state constraints.

Notation (paper Sec. 5.2-5.3): F DoF, D demonstrations per DoF, preview window of P steps.
Per DoF the augmented system (11) is ``x[k+1] = Ā x[k] + B̄ μ[k]ᵀ γ[k]`` with
``μ[k] = [u[k]; 1]`` (D+1) and ``γ[k] = [λ[k]; λ̃[k]]`` (D+1); ``Γ_f`` stacks
``γ_f[k] … γ_f[k+P]`` ((D+1)(P+1)). ``Ā``, ``B̄``, ``u`` and the reference states ``R`` come
from one :class:`~drake_dmp.online.references.ReferenceTable` (exact ZOH), positions are shifted
(``q - goal``) inside, velocities per second; everything the caller sees is in the task's
absolute coordinates.

The QP solved every step is (14)/(15):

    minimise  Σ_f ‖ΔX_f‖²_H + κ l_f[k]ᵀλ_f[k] + ν Σ_p λ̃_f[k+p]² (+ ρ Σ_p ‖λ_f[k+p] - λ_f[k+p-1]‖²)
    s.t.      1ᵀλ_f[k+p] = 1, λ_f[k+p] ≥ 0                     p = 0..P
              Hᵀ[k+p] q[k+p] + E[k+p] ≤ 0                      p = 1..P  (couples the DoF)
              joint position / velocity limits on x_f[k+p]      p = 1..P  (beyond the paper)

``ΔX_f = Φ x_f[k] + Z Γ_f`` (12) and ``X_f = Φ₁ x_f[k] + Υ Γ_f``;
:func:`~drake_dmp.online.mpc.prediction.prediction_Z` and
:func:`~drake_dmp.online.mpc.prediction.prediction_upsilon` build them. Two formulations
of the same QP:

- ``formulation="condensed"`` (default, the fast path,
  :mod:`~drake_dmp.online.mpc.condensed`): the condensed QP over Γ only,
  per DoF, with the equalities ``1ᵀλ = 1`` eliminated by substitution (λ_D = 1 - Σ λ_d),
  prediction matrices built vectorised over the F DoF, unit-norm constraint rows, and
  solved by DAQP (dual active set, exact) with one kept ``daqp.Model`` per problem
  (warm-started working set; H and A are passed again only when they changed). The
  objective (14) is separable per DoF, and every constraint row whose normal has a single
  non-zero component (joint limits, ``q_y ≥ 0.4``, axis-aligned faces) is a bound on one
  DoF's predicted positions; only DoF joined by an active row with several non-zero
  components are solved as one joint QP. A Tikhonov term 1e-7 ‖λ‖² makes the Hessian
  positive definite; a DAQP point counts only if it meets its rows within 1e-8, and a
  failed one is retried cold, first with the objective scaled and DAQP's proximal
  iterations (:mod:`~drake_dmp.online.mpc.daqp_kernel`; with numba, first the kernel).
- ``formulation="sparse"`` (:mod:`~drake_dmp.online.mpc.sparse`) on any
  :mod:`drake_dmp.online.qp` backend (``"daqp"``, ``"osqp"``, ``"mathprog"``, ``"clarabel"``):
  the *sparse* form, with the predicted states as extra variables tied by the dynamics
  (11) as equality rows (banded KKT), values updated in a fixed sparsity pattern.
  OSQP (first order) reaches its iteration limit on constrained problems with ν = 1e4
  (the auxiliary input needs values ~50 to act through B̄ ~ 1e-4): use it only unconstrained.

In the sparse form, without coupling slots (no constraints, obstacles or extra slots) the
F DoF are independent and are solved as F small QPs. The κ term acts on the current weights λ[k]
only, as in (13); ``ρ`` (``smoothing``, default 1e-9) is ours: it makes the otherwise
non-unique future weights inside the hull unique (constant), without changing the
applied input measurably.

Constraint slots: the sparsity pattern is fixed at construction, so every prediction step
has the same number of coupling rows, ``len(constraints) + len(obstacles) +
n_extra_constraints``; an inactive slot has zero coefficients and bounds ±inf.

Obstacles (Sec. 5.3, LP (16)): after each step the ray from the planned ``q[k+1+P]``
along its velocity (relative to the obstacle's) is cast at every obstacle
(:func:`drake_dmp.online.obstacles.ray_cast`); a hit face becomes the constraint for that
obstacle at the absolute time index ``k+1+P``, and constraints stay attached to their
time index as the window slides (one face per obstacle and time; a miss leaves that time
unconstrained). On the first step the faces are cast from every predicted state of an
unconstrained first plan, so obstacles close to the start are covered too. Beyond the
paper (:mod:`~drake_dmp.online.mpc.faces`): a face that cuts the goal off is replaced by
another separating face when one exists, and (``face_choice="release"``, the default;
2-D) where such a face holds the predicted state, or once no progress has been made for
``release_time`` (0.1 s), an obstacle between the state and the goal gets its silhouette
line instead of a face, which draws the state around it (progress, for BLOCKED, is then
measured along that way); with ``swept=True`` (the default) each face is also imposed on
the sample before its time, so the straight segment between two samples is clear, not
only the samples (two slots per obstacle); and after the solve the plan's segments are
re-checked against every obstacle, faces are attached where a segment enters one, and
the step is solved again (at most twice).

Faults (never NaN, never an exception inside :meth:`DmpMpc.step`): a QP counts as solved
only if its plan meets every imposed row, limit and ``1ᵀλ = 1, λ ≥ 0`` within 1e-6
(:mod:`~drake_dmp.online.mpc.checks`, whatever the formulation or backend; otherwise
SOLVED_INACCURATE). A QP that the formulation does not solve is first re-solved on the
sparse formulation with ``robust_backend`` (Clarabel: DAQP called feasible QPs that need
a large λ̃ infeasible; :mod:`~drake_dmp.online.mpc.fallbacks`). Then the fallbacks, in
this order: (1) the previous hard-constrained plan shifted by the steps since it was made
(at most P), if it meets this step's rows from this state, (2) the softened QP,
lexicographic: first the least violation of the rows and position limits (LPs, the
sample rows before the swept faces: :mod:`~drake_dmp.online.mpc.violation`), then the MPC
objective with the violation bounded by that (``Σ t ≤ V*``), so keeping a row
is never traded against ν λ̃² (velocity limits stay hard, which is always feasible since
λ̃ is free; the quadratic slack penalty ``soft_penalty`` only if the LP fails); the step's
``breaches`` say which row it breaks by how much, (3) the projector DS (8) (λ from (10),
λ̃ = 0). :class:`MpcStatus` reports which, and
BLOCKED a solved step that makes no progress toward the goal (or progress too slow to
matter: ``pace_time``) while a row or a position limit binds.
Everything a step leaves for the next that can change its result is an
:class:`MpcMemory`.

A state on the wrong side of a constraint imposed at k+1 (a start inside an obstacle: the
first cast gives its nearest face for every step of the window) is not infeasible as such:
λ̃ is unbounded, so the hard QP leaves in one step at whatever speed that takes (0.13 in
10 ms, ~20 units/s, for the tutorial's start inside the Fig. 11 obstacle; the DS then
brakes over ~8 steps and overshoots by ~0.6). Give ``velocity_limits`` to bound it: the
hard QP is then infeasible and the softened QP leaves through the face at the limit
speed (Fig. 11 start, limits 2/s: 7 softened steps, |q̇| ≤ 2).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence

import numpy as np

from drake_dmp.model import checks
from drake_dmp.model.primitives import PrimitiveSet, Trajectory
from drake_dmp.online.clusters import clusters_outside, obstacle_clusters
from drake_dmp.online.mpc.checks import SOLVED_TOL, creeping, goal_progress, is_blocked, recent_ways
from drake_dmp.online.mpc.cluster_rows import attach_hull_rows, recheck_hulls
from drake_dmp.online.mpc.condensed import CondensedFormulation
from drake_dmp.online.mpc.faces import FACE_CHOICES, cast_faces, detour_distance, recheck_faces
from drake_dmp.online.mpc.fallbacks import RobustSolve, fallback, verified
from drake_dmp.online.mpc.slots import ConstraintSlots
from drake_dmp.online.mpc.sparse import SparseFormulation
from drake_dmp.online.mpc.step_outputs import step_outputs, step_outputs_numpy
from drake_dmp.online.mpc.types import (
    CONDENSED,
    DEFAULT_NU,
    FORMULATIONS,
    MpcMemory,
    MpcRollout,
    MpcSpec,
    MpcStatus,
    MpcStep,
    StateConstraint,
    StepClock,
    as_limits,
)
from drake_dmp.online.obstacles import Polytope, checked_obstacles
from drake_dmp.online.projector import DEFAULT_KAPPA, check_weight_matrix
from drake_dmp.online.qp import QpStatus
from drake_dmp.online.references import ReferenceTable

#: Backends of the robust re-solve (``robust_backend``).
QP_BACKENDS = ("daqp", "osqp", "mathprog", "clarabel")
#: Largest state entry :meth:`DmpMpc.step` accepts: the QPs square the state (times
#: weights up to ~1e7), so beyond ~1e150 their data overflow to inf and NaN (a ValueError
#: from deep inside the ray cast before); no motion of any robot is near it.
MAX_STATE = 1e100

logger = logging.getLogger(__name__)


class DmpMpc:
    """Receding-horizon controller (14)/(15) over learned primitives.

    Args:
        primitives: Learned primitives (F DoF x D demonstrations).
        dt: Control period (s).
        horizon: Preview window P (steps, ≥ 1).
        H: (2, 2) weight of the residuals (default identity, Table 3).
        kappa: κ of the distance term on λ[k].
        nu: Penalty ν on the auxiliary input λ̃.
        duration: Motion duration τ (s) (default ``primitives.duration``).
        goal: Goal (F,) (default ``primitives.goal``).
        formulation: ``"condensed"`` (default: the fast path on DAQP) or ``"sparse"``
            (on any :mod:`drake_dmp.online.qp` backend); see the module docstring.
        backend: QP backend of the sparse formulation (``"daqp"``, ``"osqp"``,
            ``"mathprog"``, ``"clarabel"``); the condensed formulation takes ``"daqp"`` only.
        backend_options: Options for that backend (condensed: ``tikhonov``,
            ``retry_tikhonov`` and DAQP settings).
        position_limits: (F, 2) lower/upper position limits (±inf allowed).
        velocity_limits: (F,) symmetric or (F, 2) lower/upper velocity limits (per s).
        obstacles: Convex obstacles (static or moving); constraints by LP (16).
        constraints: Fixed half-spaces with activity intervals.
        n_extra_constraints: Slots per step for constraints passed to :meth:`step`.
        smoothing: ρ ≥ 0, see the module docstring.
        soft_penalty: Quadratic slack penalty of the softened fallback QP (used only when
            the minimal-violation LP fails; otherwise the fallback is lexicographic).
        references: A prebuilt table of ``primitives`` (its dt and duration are used).
        swept: Impose each obstacle face also on the sample before it (default): the
            segments between samples are clear, not only the samples (``False``: paper).
        recheck: Re-check the plan's segments against the obstacles after the solve (default).
        obstacle_margin: Clearance ≥ 0 added to every obstacle row (``n_faceᵀq ≥ b_face +
            margin``), so rounding cannot put q on the wrong side of a face (default 0: the
            swept faces keep the segments clear with no margin).
        blocked_time: A SOLVED step is reported BLOCKED when the distance to the goal has
            not decreased by ``blocked_progress`` for this long (s) while an imposed row
            or a position limit is binding (within 1e-4) and the state is not within
            ``10 blocked_progress`` of the goal.
        blocked_progress: See ``blocked_time`` (task units).
        robust_backend: The backend of the sparse formulation that re-solves a hard QP
            the formulation did not solve, before any fallback
            (:class:`~drake_dmp.online.mpc.fallbacks.RobustSolve`; default ``"clarabel"``,
            through Drake, imported on the first such step; None: off). With the sparse
            formulation on the same backend, only the further attempts of
            :data:`~drake_dmp.online.mpc.fallbacks.FURTHER_ATTEMPTS` are made (Clarabel
            without equilibration; none for the other backends: off).
        face_choice: Which row an obstacle's ray hit gives (:mod:`~drake_dmp.online.mpc.faces`):
            ``"release"`` (default: the goal-aware face; a face that cuts the goal off
            gives way to the obstacle's silhouette line, 2-D, kept while consecutive,
            where it holds the predicted state (within ``faces.HOLD``) or once the
            distance to the goal has not decreased by ``blocked_progress`` for
            ``release_time``), ``"silhouette"``
            (those lines from the start), ``"goal_aware"`` (faces only) or ``"paper"``
            (the hit face).
        release_time: See ``face_choice`` (s).
        pace_time: Progress too slow to matter (s; default 3 τ; at that pace the goal is
            more than ``pace_time`` away: :func:`~drake_dmp.online.mpc.checks.creeping`)
            is none: over ``blocked_time``, BLOCKED while a row or a position limit
            binds.
        clusters: Go round touching obstacles as one (:mod:`~drake_dmp.online.clusters`;
            off by default: a T of two boxes then held the state at its hull, BLOCKED).
    """

    def __init__(
        self,
        primitives: PrimitiveSet,
        *,
        dt: float,
        horizon: int,
        H: np.ndarray | None = None,
        kappa: float = DEFAULT_KAPPA,
        nu: float = DEFAULT_NU,
        duration: float | None = None,
        goal: np.ndarray | None = None,
        formulation: str = CONDENSED,
        backend: str = "daqp",
        backend_options: dict | None = None,
        position_limits: np.ndarray | None = None,
        velocity_limits: np.ndarray | None = None,
        obstacles: Sequence[Polytope] = (),
        constraints: Sequence[StateConstraint] = (),
        n_extra_constraints: int = 0,
        smoothing: float = 1e-9,
        soft_penalty: float = 1e6,
        references: ReferenceTable | None = None,
        swept: bool = True,
        recheck: bool = True,
        obstacle_margin: float = 0.0,
        blocked_time: float = 0.3,
        blocked_progress: float = 1e-3,
        robust_backend: str | None = "clarabel",
        face_choice: str = "release",
        release_time: float = 0.1,
        pace_time: float | None = None,
        clusters: bool = False,
    ) -> None:
        checks.instance("primitives", primitives, PrimitiveSet)
        F, D = primitives.n_dofs, primitives.n_demos
        self.P = P = checks.integer("horizon", horizon, minimum=1)
        for name, value in (("kappa", kappa), ("smoothing", smoothing)):
            checks.real_number(name, value, minimum=0.0)
        checks.real_number("nu", nu, minimum=0.0, strict=True, what="λ̃ is otherwise free")
        checks.real_number(
            "soft_penalty", soft_penalty, minimum=0.0, strict=True,
            what="breaking a row must cost more than keeping it",
        )  # fmt: skip
        if references is None:
            references = ReferenceTable(primitives, dt=dt, duration=duration)
        elif references.primitives is not primitives:
            raise ValueError("references must be a ReferenceTable built from primitives")
        self.references = references
        self.primitives = primitives
        self.dt = references.dt
        self.F, self.D = F, D
        self.H = check_weight_matrix(H)
        self.kappa, self.nu = float(kappa), float(nu)
        if goal is None:
            self.goal = primitives.goal.copy()
        else:
            self.goal = checks.real_array("goal", goal, finite=False)
        if self.goal.shape != (F,) or not np.all(np.isfinite(self.goal)):
            raise ValueError(f"goal must be a finite array of shape ({F},); got {self.goal.shape}")
        self.position_limits = as_limits(position_limits, F, "position_limits", symmetric=False)
        self._shifted_limits = (
            None if self.position_limits is None else self.position_limits - self.goal[:, None]
        )
        self.velocity_limits = as_limits(velocity_limits, F, "velocity_limits", symmetric=True)
        self.obstacles = checked_obstacles(obstacles, F)
        self.constraints = tuple(constraints)
        for i, c in enumerate(self.constraints):
            if not isinstance(c, StateConstraint) or c.normal.shape != (F,):
                raise ValueError(f"constraints[{i}] must be a StateConstraint with a ({F},) normal")
        self.n_extra = checks.integer("n_extra_constraints", n_extra_constraints, minimum=0)
        self.swept, self.recheck = bool(swept), bool(recheck)
        if face_choice not in FACE_CHOICES:
            raise ValueError(f"face_choice must be one of {FACE_CHOICES}; got {face_choice!r}")
        self.face_choice = face_choice
        checks.real_number("release_time", release_time, minimum=0.0, strict=True)
        self.release_steps = max(1, round(release_time / references.dt))
        pace = 3.0 * references.duration if pace_time is None else pace_time
        checks.real_number("pace_time", pace, minimum=0.0, strict=True, what="seconds")
        self.pace_steps = pace / references.dt
        checks.real_number("obstacle_margin", obstacle_margin, minimum=0.0)
        self.margin = float(obstacle_margin)
        if not isinstance(clusters, bool | np.bool_):
            raise TypeError(f"clusters must be a bool; got {type(clusters).__name__}")
        self._clusters = obstacle_clusters(self.obstacles, margin=self.margin) if clusters else ()
        for name, value in (("blocked_time", blocked_time), ("blocked_progress", blocked_progress)):
            checks.real_number(name, value, minimum=0.0, strict=True)
        self.blocked_steps = max(1, round(blocked_time / references.dt))
        self.blocked_progress = float(blocked_progress)
        self._slots = ConstraintSlots(
            self.constraints, self.obstacles, self.n_extra, P=P, dt=references.dt,
            goal=self.goal, swept=self.swept, margin=self.margin,
        )  # fmt: skip
        self.C = self._slots.C
        if formulation not in FORMULATIONS:
            raise ValueError(f"formulation must be one of {FORMULATIONS}; got {formulation!r}")
        if formulation == CONDENSED and backend != "daqp":
            raise ValueError(
                f"backend must be 'daqp' with the condensed formulation; got {backend!r}"
                " (use formulation='sparse' for other backends)"
            )
        self.formulation, self.backend = formulation, backend
        self.spec = MpcSpec(
            F=F, D=D, P=P, C=self.C, H=self.H, kappa=self.kappa, nu=self.nu,
            smoothing=float(smoothing), soft_penalty=float(soft_penalty), goal=self.goal,
            position_limits=self.position_limits, velocity_limits=self.velocity_limits,
            A_d=references.A_d, B_d=references.B_d, segment_slots=self._slots.segment_slots,
        )  # fmt: skip
        options = dict(backend_options or {})
        if robust_backend is not None and robust_backend not in QP_BACKENDS:
            raise ValueError(
                f"robust_backend must be None or one of {QP_BACKENDS}; got {robust_backend!r}"
            )
        if formulation == CONDENSED:
            self._formulation = CondensedFormulation(self.spec, **options)
        else:
            self._formulation = SparseFormulation(self.spec, backend, options)
        self._robust = None
        if robust_backend is not None:
            repeat = formulation != CONDENSED and robust_backend == backend
            self._robust = RobustSolve(self.spec, robust_backend, further_only=repeat)
        self._lex = None  # _lexicographic()
        self.reset()

    # -- public -----------------------------------------------------------------------
    def initial_memory(self) -> MpcMemory:
        """The memory before the first step (no plan, no faces, cold working sets)."""
        return MpcMemory(faces=tuple({} for _ in self.obstacles))

    @property
    def memory(self) -> MpcMemory:
        """The memory :meth:`step` uses and replaces (see :class:`MpcMemory`)."""
        return self._memory

    def reset(self) -> None:
        """Forget the previous plan, the obstacle constraint memory and the warm starts."""
        self._memory = self.initial_memory()

    def step(
        self,
        k: int,
        x: np.ndarray,
        *,
        references: tuple[np.ndarray, np.ndarray] | None = None,
        extra_constraints: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> MpcStep:
        """Solve the MPC at step k for the state x and return the first input.

        Uses and replaces :attr:`memory`; :meth:`step_from_memory` is the same without it.

        Args:
            k: Step index (time ``k dt``; phase ``k dt / τ``).
            x: State (F, 2) = [q, q̇] in absolute coordinates.
            references: Optional window ``(R (P+1, F, D, 2), u (P+1, F, D))`` in shifted
                coordinates (default: from the reference table).
            extra_constraints: Optional ``(H (P, n_extra, F), E (P, n_extra))`` for steps
                k+1..k+P, ``Hᵀq + E ≤ 0`` in absolute positions; all-zero rows are inactive.

        Returns:
            The step result (see :class:`MpcStep`).

        Raises:
            ValueError: For malformed inputs (shapes, non-finite state); solver failures
                never raise.
        """
        result, self._memory = self.step_from_memory(
            self._memory, k, x, references=references, extra_constraints=extra_constraints
        )
        return result

    def step_from_memory(
        self,
        memory: MpcMemory,
        k: int,
        x: np.ndarray,
        *,
        references: tuple[np.ndarray, np.ndarray] | None = None,
        extra_constraints: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> tuple[MpcStep, MpcMemory]:
        """:meth:`step` from a given memory: ``(result, memory after the step)``.

        The result is a function of the arguments only (``memory`` is not modified, and
        what this object keeps between calls are pure caches: solver factorisations and
        workspaces reused only for identical data). With a sparse backend (``"osqp"``,
        ...) that solver's own warm start stays in the object; it changes solutions
        within the solver's tolerance only.
        """
        clock = StepClock()
        if type(k) is not int:  # the fast path is a plain int (from step() or a system)
            k = checks.integer("k (the step index; call step(k, x))", k, minimum=0)
        if k < 0:
            raise ValueError(f"k must be a non-negative step index; got {k}")
        x = checks.floats("x", x)  # (the systems' float64 arrays: no copy)
        if x.shape != (self.F, 2) or not np.abs(x).max() <= MAX_STATE:  # (NaN fails too)
            raise ValueError(self._bad_state(x))
        xs = x.copy()
        xs[:, 0] -= self.goal
        if references is None:
            R, u = self.references.window(k, self.P)
        else:
            R, u = (np.asarray(a, dtype=float) for a in references)
            want = ((self.P + 1, self.F, self.D, 2), (self.P + 1, self.F, self.D))
            if (R.shape, u.shape) != want:
                raise ValueError(f"references must have shapes {want}; got {(R.shape, u.shape)}")
        extra = self._check_extra(extra_constraints)
        faces = [dict(f) for f in memory.faces] or [{} for _ in self.obstacles]
        ws = dict(memory.working_sets)
        way = None
        if self.face_choice in ("release", "silhouette") and self.obstacles:
            way = detour_distance(self.obstacles, faces, k + 1, self.dt, x[:, 0], self.goal)
        progress = goal_progress(memory.progress, k, xs, self.blocked_progress, way)
        plain, key = math.sqrt(xs[:, 0].dot(xs[:, 0])), (() if way is None else way[1])
        ways = recent_ways(memory.ways, progress[0], key, plain, self.blocked_steps + 1)
        choice = self.face_choice  # "release": lines once no progress for release_time
        if choice == "release" and k - progress[3][1] >= self.release_steps:
            choice = "silhouette"
        clusters = self._clusters and clusters_outside(self._clusters, x[:, 0], k * self.dt)
        if memory.first and self.obstacles:
            # first plan without obstacle faces, then cast from every predicted state
            Hc, Ec, act = self._constraints(k, extra, faces)
            ok, _, _, _, X, ms = self._formulation.solve(xs, R, u, Hc, Ec, act, ws)
            clock.solved(ms, self._formulation.unpack_ms)
            if ok:
                for p in range(1, self.P + 1):
                    self._cast(k + p, X[:, p - 1], faces, choice, clusters)
        Hc, Ec, act = self._constraints(k, extra, faces)
        ok, qp_status, raw, G, X, out = self._hard(clock, k, xs, R, u, Hc, Ec, act, ws)
        fb = None if ok else self._fallback(clock, memory.plan, k, xs, R, u, Hc, Ec, act, raw)
        X = X if fb is None else fb[1]
        # the plan's segments re-checked (faces.py), a fallback plan's too: the faces they
        # enter are attached and the step solved again (hard QP, then the fallbacks)
        for _ in range(2 if self.obstacles and self.recheck else 0):
            changed = recheck_faces(self.obstacles, self.goal, self.dt, k, x, X, faces, choice)
            hulls = recheck_hulls(clusters, self.goal, self.dt, k, x, X, faces, choice)
            if not (changed or hulls):
                break
            Hc, Ec, act = self._constraints(k, extra, faces)
            ok, qp_status, raw, G, X, out = self._hard(clock, k, xs, R, u, Hc, Ec, act, ws)
            fb = None if ok else self._fallback(clock, memory.plan, k, xs, R, u, Hc, Ec, act, raw)
            X = X if fb is None else fb[1]
        if fb is None:
            status, plan, breaches = MpcStatus.SOLVED, (k, G, X, True), ()
        else:
            G, X, status, plan, _ms, breaches = fb
            out = None
        clock.unpacking()
        # applied input, exact next state and the planned x[k+1+P] (absolute)
        if out is None:
            out = step_outputs_numpy(self.spec, xs, u, G, X)
        # constraint for time k+1+P from the planned q[k+1+P]
        if self.obstacles:
            self._cast(k + 1 + self.P, out.end_state, faces, choice, clusters, shifted=False)
            for fo in faces:
                for t in [t for t in fo if t <= k + 1]:
                    del fo[t]
        Hn, En, actn = self._slots.reported(Hc, Ec, act)
        if status is MpcStatus.SOLVED and is_blocked(
            progress, k, xs, Hc, Ec, act, X, self.blocked_steps, self.blocked_progress,
            self._shifted_limits, creeping(ways, self.blocked_steps, self.pace_steps),
        ):  # fmt: skip
            status = MpcStatus.BLOCKED
        new_memory = MpcMemory(
            plan=plan, faces=tuple(faces), first=False, working_sets=ws, progress=progress,
            ways=ways,
        )  # fmt: skip
        result = MpcStep(
            **out._asdict(), status=status, qp_status=qp_status, **clock.times(),
            constraint_normals=Hn, constraint_offsets=En, constraint_active=actn,
            breaches=breaches,
        )  # fmt: skip
        return result, new_memory

    def run(self, x0: np.ndarray, n_steps: int, *, k0: int = 0) -> MpcRollout:
        """Closed-loop rollout from x0 (F, 2) for n_steps steps (resets the memory first)."""
        n_steps = checks.integer("n_steps", n_steps, minimum=0)
        k0 = checks.integer("k0", k0, minimum=0)
        self.reset()
        x = checks.real_array("x0", x0, finite=False)
        if x.shape != (self.F, 2):
            raise ValueError(f"x0 must have shape ({self.F}, 2); got {x.shape}")
        states = [x.copy()]
        steps = []
        for i in range(n_steps):
            s = self.step(k0 + i, x)
            steps.append(s)
            x = s.next_state
            states.append(x.copy())
        X = np.array(states)
        traj = Trajectory(
            times=(k0 + np.arange(len(X))) * self.dt,
            positions=X[..., 0],
            velocities=X[..., 1],
            dof_names=self.primitives.dof_names,
        )
        if steps:
            W = np.array([s.weights for s in steps])
            A = np.array([s.aux for s in steps])
        else:
            W, A = np.zeros((0, self.F, self.D)), np.zeros((0, self.F))
        return MpcRollout(
            trajectory=traj,
            weights=W,
            aux=A,
            statuses=tuple(s.status for s in steps),
            solve_ms=np.array([s.solve_ms for s in steps]),
            step_ms=np.array([s.step_ms for s in steps]),
            steps=tuple(steps),
        )

    # -- internals --------------------------------------------------------------------
    def _bad_state(self, x: np.ndarray) -> str:
        if x.shape != (self.F, 2) or not np.isfinite(x).all():
            got = x.shape if x.shape != (self.F, 2) else f"{np.sum(~np.isfinite(x))} NaN/inf"
            return f"x must be a finite array of shape ({self.F}, 2); got {got}"
        big = f"got {np.abs(x).max():.3g}"
        return f"x must have entries of magnitude <= {MAX_STATE:g} (the QP squares them); {big}"

    def _check_extra(self, extra):
        return self._slots.check_extra(extra)

    def _constraints(self, k, extra, faces):
        """Slots (P, C, F), offsets (P, C) in shifted coordinates and the active mask."""
        return self._slots.rows(k, extra, faces)

    def _cast(self, t_index, x_s, faces, choice, clusters, *, shifted=True) -> None:
        """Ray-cast LP (16) from a planned (shifted) state (F, 2) for absolute time t_index.

        Then the rows of the clusters whose hull the current state is outside
        (``cluster_rows.py``).
        """
        x = x_s.copy()
        if shifted:
            x[:, 0] += self.goal
        cast_faces(self.obstacles, t_index, self.dt, x, self.goal, faces, choice)
        if clusters:
            attach_hull_rows(
                self.obstacles, clusters, t_index, self.dt, x, self.goal, faces, choice
            )

    def _hard(self, clock, k, xs, R, u, Hc, Ec, act, ws):
        """The hard QP, verified, re-solved robustly if not solved.

        Returns ``(ok, status, raw, Γ, X, out)``; ``out`` is the step's outputs when the
        compiled check of a condensed step without obstacles made them (else None).
        """
        ok, qp_status, raw, G, X, ms = self._formulation.solve(xs, R, u, Hc, Ec, act, ws)
        clock.solved(ms, self._formulation.unpack_ms)
        if ok:
            fast = self._fast_outputs(xs, u, Hc, Ec, act, G, X)
            if fast is not None and fast[1] <= SOLVED_TOL and fast[2] >= -1e-12:
                return True, qp_status, raw, G, X, fast[0]  # solved, no weight to clip
            ok, G, X, why = self._verified(k, xs, u, Hc, Ec, act, G, X)
            if not ok:
                qp_status, raw = QpStatus.SOLVED_INACCURATE, why
        if not ok and self._robust is not None:  # fallbacks.RobustSolve
            again = self._robust.solve(k, xs, R, u, Hc, Ec, act)
            if again is not None:
                clock.solved(again[5])
                if again[0]:
                    return (*again[:5], None)
                raw = f"{raw}; {again[2]}"
        return ok, qp_status, raw, G, X, None

    def _fast_outputs(self, xs, u, Hc, Ec, act, G, X):
        """:func:`step_outputs` of a condensed step without obstacles (else None)."""
        if self.obstacles or self.formulation != CONDENSED:
            return None
        return step_outputs(self.spec, xs, u, Hc, Ec, act, G, X)

    def _verified(self, k, xs, u, Hc, Ec, act, G, X):
        return verified(self.spec, self.formulation == CONDENSED, k, xs, u, Hc, Ec, act, G, X)

    def _fallback(self, clock, plan, k, xs, R, u, Hc, Ec, act, why):
        exact = self.formulation == CONDENSED
        out = fallback(
            self.spec, self._formulation, exact, plan, k, xs, R, u, Hc, Ec, act, why,
            robust=self._robust, condensed=self._lexicographic(),
        )  # fmt: skip
        clock.solved(out[4])
        return out

    def _lexicographic(self):
        """The condensed formulation for stage 2 of the fallback (made on the first use)."""
        if self._lex is None:
            self._lex = (
                self._formulation
                if self.formulation == CONDENSED
                else CondensedFormulation(self.spec, fast_kernel=False)
            )
        return self._lex
