"""DMP-based model predictive control (11)-(15) with polyhedral state constraints.

Notation (paper Sec. 5.2-5.3): F DoF, D demonstrations per DoF, preview window of P steps.
Per DoF the augmented system (11) is ``x[k+1] = Ā x[k] + B̄ μ[k]ᵀ γ[k]`` with
``μ[k] = [u[k]; 1]`` (D+1) and ``γ[k] = [λ[k]; λ̃[k]]`` (D+1); ``Γ_f`` stacks
``γ_f[k] … γ_f[k+P]`` ((D+1)(P+1)). ``Ā``, ``B̄``, ``u`` and the reference states ``R`` come
from one :class:`~drake_dmp.references.ReferenceTable` (exact ZOH), positions are shifted
(``q - goal``) inside, velocities per second; everything the caller sees is in the task's
absolute coordinates.

The QP solved every step is (14)/(15):

    minimise  Σ_f ‖ΔX_f‖²_H + κ l_f[k]ᵀλ_f[k] + ν Σ_p λ̃_f[k+p]² (+ ρ Σ_p ‖λ_f[k+p] - λ_f[k+p-1]‖²)
    s.t.      1ᵀλ_f[k+p] = 1, λ_f[k+p] ≥ 0                     p = 0..P
              Hᵀ[k+p] q[k+p] + E[k+p] ≤ 0                      p = 1..P  (couples the DoF)
              joint position / velocity limits on x_f[k+p]      p = 1..P  (beyond the paper)

``ΔX_f = Φ x_f[k] + Z Γ_f`` (12) and ``X_f = Φ₁ x_f[k] + Υ Γ_f``; :func:`prediction_Z` and
:func:`prediction_upsilon` build them. Two formulations of the same QP:

- ``backend="daqp_condensed"`` (default, the fast path): the condensed QP over Γ only,
  per DoF, with the equalities ``1ᵀλ = 1`` eliminated by substitution (λ_D = 1 - Σ λ_d),
  prediction matrices built vectorised over the F DoF, unit-norm constraint rows, and
  solved by DAQP (dual active set, exact) with one kept ``daqp.Model`` per problem
  (warm-started working set; H and A are passed again only when they changed). The
  objective (14) is separable per DoF, and every constraint row whose normal has a single
  non-zero component (joint limits, ``q_y ≥ 0.4``, axis-aligned faces) is a bound on one
  DoF's predicted positions; only DoF joined by an active row with several non-zero
  components are solved as one joint QP. A Tikhonov term 1e-10 ‖λ‖² makes the Hessian
  positive definite.
- any :mod:`drake_dmp.qp` backend (``"daqp"``, ``"osqp"``, ``"mathprog"``, ``"clarabel"``):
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
(:func:`drake_dmp.obstacles.ray_cast`); a hit face becomes the constraint for that
obstacle at the absolute time index ``k+1+P``, and constraints stay attached to their
time index as the window slides (one face per obstacle and time; a miss leaves that time
unconstrained). On the first step the faces are cast from every predicted state of an
unconstrained first plan, so obstacles close to the start are covered too.

Faults (never NaN, never an exception inside :meth:`DmpMpc.step`): when the QP is not
solved the controller falls back, in this order, to (1) the previous hard-constrained plan
shifted by the steps since it was made (at most P), (2) the same QP with every position
and constraint row softened by a slack with a large quadratic penalty (logged as a
warning; velocity limits stay hard, which is always feasible since λ̃ is free), (3) the
projector DS (8) (λ from (10), λ̃ = 0). :class:`MpcStatus` reports which. Everything a
step leaves for the next that can change its result is an :class:`MpcMemory`.

A state on the wrong side of a constraint imposed at k+1 (a start inside an obstacle: the
first cast gives its nearest face for every step of the window) is not infeasible as such:
λ̃ is unbounded, so the hard QP leaves in one step at whatever speed that takes (0.13 in
10 ms, ~20 units/s, for the tutorial's start inside the Fig. 11 obstacle; the DS then
brakes over ~8 steps and overshoots by ~0.6). Give ``velocity_limits`` to bound it: the
hard QP is then infeasible and the softened QP leaves through the face at the limit
speed (Fig. 11 start, limits 2/s: 7 softened steps, |q̇| ≤ 2).
"""

from __future__ import annotations

import enum
import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from drake_dmp.obstacles import Polytope, ray_cast
from drake_dmp.primitives import PrimitiveSet, Trajectory
from drake_dmp.projector import check_weight_matrix, project
from drake_dmp.qp import QpStatus, make_qp_solver
from drake_dmp.references import ReferenceTable

logger = logging.getLogger(__name__)

#: The fast path: condensed QP on DAQP with kept models (the default backend).
FAST_BACKEND = "daqp_condensed"

#: Table 3 of the paper.
DEFAULT_KAPPA = 1e-6
DEFAULT_NU = 1e4
_BIG = 1e30  # finite stand-in for ±inf bounds (DAQP)


# ---------------------------------------------------------------------------------------
# prediction matrices (12) and Υ, for one DoF
# ---------------------------------------------------------------------------------------
def _mu(u: np.ndarray) -> np.ndarray:
    u = np.asarray(u, dtype=float)
    return np.concatenate([u, np.ones((*u.shape[:-1], 1))], axis=-1)


def state_powers(A_d: np.ndarray, P: int, *, start: int = 0) -> np.ndarray:
    """Stacked powers ``[Ā^start; …; Ā^P]``, shape (2 (P - start + 1), 2)."""
    out = [np.linalg.matrix_power(A_d, p) for p in range(start, P + 1)]
    return np.vstack(out)


def _input_blocks(u: np.ndarray, A_d: np.ndarray, B_d: np.ndarray) -> np.ndarray:
    """``Ā^{p-1-j} B̄ μ[j]ᵀ`` for p = 1..P, j < p as (P, P+1, 2, D+1) (zero for j ≥ p)."""
    mu = _mu(u)  # (P+1, D+1)
    P1, D1 = mu.shape
    P = P1 - 1
    powB = np.empty((max(P, 1), 2))  # Ā^i B̄
    v = np.asarray(B_d, dtype=float).copy()
    for i in range(P):
        powB[i] = v
        v = A_d @ v
    out = np.zeros((P, P1, 2, D1))
    for p in range(1, P + 1):
        for j in range(p):
            out[p - 1, j] = np.outer(powB[p - 1 - j], mu[j])
    return out


def prediction_Z(R: np.ndarray, u: np.ndarray, A_d: np.ndarray, B_d: np.ndarray) -> np.ndarray:
    """The matrix Z of (12) for one DoF: ``ΔX = [Ā⁰; …; Ā^P] x[k] + Z Γ``.

    Args:
        R: Reference states over the window, (P+1, D, 2) (``R[p]ᵀ`` is the paper's R[k+p]).
        u: Forcing values over the window, (P+1, D).
        A_d: Ā (2, 2).
        B_d: B̄ (2,).

    Returns:
        Z of shape (2 (P+1), (D+1)(P+1)).
    """
    R = np.asarray(R, dtype=float)
    P1, D, _ = R.shape
    blocks = np.zeros((P1, P1, 2, D + 1))
    blocks[1:] = _input_blocks(u, A_d, B_d)
    for p in range(P1):
        blocks[p, p, :, :D] = -R[p].T
    return blocks.transpose(0, 2, 1, 3).reshape(2 * P1, P1 * (D + 1))


def prediction_upsilon(u: np.ndarray, A_d: np.ndarray, B_d: np.ndarray) -> np.ndarray:
    """The matrix Υ of Sec. 5.3 for one DoF: ``[x[k+1]; …; x[k+P]] = [Ā; …; Ā^P] x[k] + Υ Γ``.

    Args:
        u: Forcing values over the window, (P+1, D).
        A_d: Ā (2, 2).
        B_d: B̄ (2,).

    Returns:
        Υ of shape (2P, (D+1)(P+1)).
    """
    blocks = _input_blocks(u, A_d, B_d)
    P, P1, _, D1 = blocks.shape
    return blocks.transpose(0, 2, 1, 3).reshape(2 * P, P1 * D1)


# ---------------------------------------------------------------------------------------
# constraints, results
# ---------------------------------------------------------------------------------------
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
        h = np.asarray(self.normal, dtype=float).reshape(-1)
        if not (np.all(np.isfinite(h)) and np.any(h != 0)):
            raise ValueError(f"normal must be finite and non-zero; got {h}")
        if not np.isfinite(self.offset):
            raise ValueError(f"offset must be finite; got {self.offset}")
        if not self.t_start < self.t_end:
            raise ValueError(f"t_start must be < t_end; got {self.t_start} and {self.t_end}")
        h.setflags(write=False)
        object.__setattr__(self, "normal", h)
        object.__setattr__(self, "offset", float(self.offset))


class MpcStatus(enum.Enum):
    """What produced the applied input."""

    SOLVED = "solved"
    FALLBACK_SHIFTED = "fallback_shifted"  # previous plan, shifted
    FALLBACK_SOFT = "fallback_soft"  # constraints softened with penalised slacks
    FALLBACK_PROJECTOR = "fallback_projector"  # the projector DS (8)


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
            (``sense`` arrays: 1 active upper, 3 active lower, 0 inactive). DAQP is an
            exact active-set method, but on the badly scaled problems that need a large
            λ̃ whether it succeeds can depend on where it starts (measured: cold starts
            on the hand benchmark failed 32 of 480 steps that warm starts solve), so the
            working set is state too.
    """

    plan: tuple[int, np.ndarray, np.ndarray, bool] | None = None
    faces: tuple[dict[int, int], ...] = ()
    first: bool = True
    working_sets: dict[tuple, np.ndarray] = field(default_factory=dict)


@dataclass(frozen=True)
class MpcStep:
    """Result of one :meth:`DmpMpc.step` (absolute coordinates, seconds).

    Attributes:
        weights: λ[k] (F, D) applied over this step.
        aux: λ̃[k] (F,).
        next_state: x[k+1] (F, 2) = [q, q̇] under the applied input.
        predicted_states: Planned x[k+1..k+P] (P, F, 2).
        plan: Planned γ[k..k+P] (P+1, F, D+1).
        status: Which path produced the input.
        qp_status: Status of the main QP solve.
        solve_ms: Wall time of the QP solve(s) in ms.
        step_ms: Wall time of the whole step in ms.
        constraint_normals: (P, C, F) normals h of the coupling slots at k+1..k+P.
        constraint_offsets: (P, C) offsets e (``hᵀq + e ≤ 0``).
        constraint_active: (P, C) which slots were imposed.
    """

    weights: np.ndarray
    aux: np.ndarray
    next_state: np.ndarray
    predicted_states: np.ndarray
    plan: np.ndarray
    status: MpcStatus
    qp_status: QpStatus
    solve_ms: float
    step_ms: float
    constraint_normals: np.ndarray
    constraint_offsets: np.ndarray
    constraint_active: np.ndarray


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


# ---------------------------------------------------------------------------------------
# the sparse QP
# ---------------------------------------------------------------------------------------
class _SparseQp:
    """Index bookkeeping and value assembly of the sparse form of (14)/(15)."""

    def __init__(
        self, F, D, P, C, *, has_pos, has_vel, smoothing, nu, aux_scale, soft_penalty=None
    ):
        self.F, self.D, self.P, self.C = F, D, P, C
        self.aux_scale = aux_scale  # λ̃ = aux_scale · (solver variable), for conditioning
        self.D1 = D + 1
        self.ng = (P + 1) * self.D1
        self.nf = self.ng + 2 * P
        self.soft = soft_penalty is not None
        self.smoothing, self.nu = smoothing, nu
        f = np.arange(F)
        # variable indices
        base = f[:, None, None] * self.nf
        self.i_gam = base + np.arange(P + 1)[None, :, None] * self.D1 + np.arange(self.D1)
        self.i_x = base + self.ng + np.arange(P)[None, :, None] * 2 + np.arange(2)
        n = F * self.nf
        lam = self.i_gam[..., :D]
        # ---- P pattern (upper triangle), in value order
        iu, ju = np.triu_indices(D)
        self._iu, self._ju = iu, ju
        rows = [lam[:, :, iu].ravel(), self.i_gam[..., D].ravel()]
        cols = [lam[:, :, ju].ravel(), self.i_gam[..., D].ravel()]
        hu, hv = np.triu_indices(2)
        self._hu, self._hv = hu, hv
        if P > 0:
            rows += [self.i_x[:, :, hu].ravel(), np.repeat(lam[:, 1:, :, None], 2, axis=3).ravel()]
            cols += [
                self.i_x[:, :, hv].ravel(),
                np.repeat(self.i_x[:, :, None, :], D, axis=2).ravel(),
            ]
            if smoothing > 0:
                rows.append(lam[:, :-1, :].ravel())
                cols.append(lam[:, 1:, :].ravel())
        # ---- A pattern, rows in blocks
        arows, acols = [], []
        r = 0
        # dynamics: x[p+1] - Ā x[p] - B̄ μ[p]ᵀ γ[p] = rhs, rows (F, P, 2)
        self.r_dyn = r + np.arange(F * P * 2).reshape(F, P, 2)
        r += F * P * 2
        if P > 0:
            arows.append(self.r_dyn.ravel())
            acols.append(self.i_x.ravel())  # identity on x[p+1]
            ar = np.repeat(self.r_dyn[:, 1:, :, None], 2, axis=3)  # (F, P-1, 2, 2)
            ac = np.repeat(self.i_x[:, :-1, None, :], 2, axis=2)
            arows.append(ar.ravel())
            acols.append(ac.ravel())
            arows.append(np.repeat(self.r_dyn[..., None], self.D1, axis=3).ravel())
            acols.append(np.repeat(self.i_gam[:, :-1, None, :], 2, axis=2).ravel())
        self._n_const_dyn = F * P * 2 + F * max(P - 1, 0) * 4
        # simplex sums (F, P+1), non-negativity (F, P+1, D)
        self.r_sum = r + np.arange(F * (P + 1)).reshape(F, P + 1)
        r += F * (P + 1)
        arows.append(np.repeat(self.r_sum[..., None], D, axis=2).ravel())
        acols.append(lam.ravel())
        self.r_pos = r + np.arange(F * (P + 1) * D).reshape(F, P + 1, D)
        r += F * (P + 1) * D
        arows.append(self.r_pos.ravel())
        acols.append(lam.ravel())
        # limits (F, P) each
        soft_rows = []
        self.r_qlim = self.r_vlim = None
        if has_pos:
            self.r_qlim = r + np.arange(F * P).reshape(F, P)
            r += F * P
            arows.append(self.r_qlim.ravel())
            acols.append(self.i_x[..., 0].ravel())
            soft_rows.append(self.r_qlim.ravel())
        if has_vel:
            self.r_vlim = r + np.arange(F * P).reshape(F, P)
            r += F * P
            arows.append(self.r_vlim.ravel())
            acols.append(self.i_x[..., 1].ravel())  # velocity limits stay hard when soft
        # coupling (P, C) rows with F entries each
        self.r_cpl = r + np.arange(P * C).reshape(P, C)
        r += P * C
        if C > 0 and P > 0:
            arows.append(np.repeat(self.r_cpl[..., None], F, axis=2).ravel())
            acols.append(np.broadcast_to(self.i_x[:, :, 0].T[:, None, :], (P, C, F)).ravel())
            soft_rows.append(self.r_cpl.ravel())
        self.n_const_rows = r
        # soft slacks: one free variable per softened row, penalty soft_penalty/2 s²
        self.n_slack = 0
        if self.soft:
            srows = np.concatenate(soft_rows) if soft_rows else np.zeros(0, dtype=int)
            self.n_slack = len(srows)
            self.i_slack = n + np.arange(self.n_slack)
            arows.append(srows)
            acols.append(self.i_slack)
            rows.append(self.i_slack)
            cols.append(self.i_slack)
            self.soft_penalty = float(soft_penalty)
        self.n = n + self.n_slack
        self.m = r
        self._P_perm, self.P_indptr, self.P_indices = _pattern(rows, cols, self.n, self.n)
        self._A_perm, self.A_indptr, self.A_indices = _pattern(arows, acols, self.m, self.n)
        # constant value pieces
        self._Pn = sum(len(x) for x in rows)
        self._An = sum(len(x) for x in arows)

    # -- values -----------------------------------------------------------------------
    def P_values(self, R, H):
        """Hessian values for references R (P+1, F, D, 2) and weight H."""
        F, D, P = self.F, self.D, self.P
        HR = R @ H  # (P+1, F, D, 2)
        M = 2.0 * np.einsum("pfdi,pfei->fpde", HR, R)  # (F, P+1, D, D)
        if self.smoothing > 0 and P > 0:
            mult = np.full(P + 1, 2.0)
            mult[[0, -1]] = 1.0
            idx = np.arange(D)
            M[:, :, idx, idx] += 2.0 * self.smoothing * mult[None, :, None]
        vals = [
            M[:, :, self._iu, self._ju].ravel(),
            np.full(F * (P + 1), 2.0 * self.nu * self.aux_scale**2),
        ]
        if P > 0:
            vals.append(np.broadcast_to(2.0 * H[self._hu, self._hv], (F, P, 3)).ravel())
            vals.append((-2.0 * HR[1:].transpose(1, 0, 2, 3)).ravel())  # (F, P, D, 2)
            if self.smoothing > 0:
                vals.append(np.full(F * P * D, -2.0 * self.smoothing))
        if self.soft:
            vals.append(np.full(self.n_slack, self.soft_penalty))
        return np.concatenate(vals)[self._P_perm]

    def A_values(self, u, A_d, B_d, Hc):
        """Constraint values: forcing u (P+1, F, D), coupling normals Hc (P, C, F)."""
        F, P = self.F, self.P
        vals = []
        if P > 0:
            vals.append(np.ones(F * P * 2))
            vals.append(np.broadcast_to(-A_d, (F, P - 1, 2, 2)).ravel())
            mu = _mu(u[:P].transpose(1, 0, 2))  # (F, P, D+1)
            mu[..., -1] = self.aux_scale
            vals.append((-B_d[None, None, :, None] * mu[:, :, None, :]).ravel())
        vals.append(np.ones(F * (P + 1) * self.D * 2))
        if self.r_qlim is not None:
            vals.append(np.ones(F * P))
        if self.r_vlim is not None:
            vals.append(np.ones(F * P))
        if self.C > 0 and P > 0:
            vals.append(Hc.ravel())
        if self.soft:
            vals.append(np.ones(self.n_slack))
        return np.concatenate(vals)[self._A_perm]

    def P_matrix(self, values):
        return sp.csc_matrix((values, self.P_indices, self.P_indptr), shape=(self.n, self.n))

    def A_matrix(self, values):
        return sp.csc_matrix((values, self.A_indices, self.A_indptr), shape=(self.m, self.n))


def _pattern(rows, cols, m, n):
    """CSC pattern of the triplets and the permutation from triplet order to CSC data."""
    r = np.concatenate(rows).astype(np.int64)
    c = np.concatenate(cols).astype(np.int64)
    order = np.lexsort((r, c))
    key = c[order] * m + r[order]
    if np.any(np.diff(key) == 0):
        raise AssertionError("duplicate entries in the QP pattern")  # internal invariant
    indptr = np.concatenate([[0], np.cumsum(np.bincount(c, minlength=n))])
    return order, indptr, r[order]


# ---------------------------------------------------------------------------------------
# the controller
# ---------------------------------------------------------------------------------------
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
        backend: :mod:`drake_dmp.qp` backend name (``"osqp"`` keeps its workspace).
        backend_options: Options for that backend.
        position_limits: (F, 2) lower/upper position limits (±inf allowed).
        velocity_limits: (F,) symmetric or (F, 2) lower/upper velocity limits (per s).
        obstacles: Convex obstacles (static or moving); constraints by LP (16).
        constraints: Fixed half-spaces with activity intervals.
        n_extra_constraints: Slots per step for constraints passed to :meth:`step`.
        smoothing: ρ ≥ 0, see the module docstring.
        soft_penalty: Quadratic slack penalty of the softened fallback QP.
        references: A prebuilt table of ``primitives`` (its dt and duration are used).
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
        backend: str = FAST_BACKEND,
        backend_options: dict | None = None,
        position_limits: np.ndarray | None = None,
        velocity_limits: np.ndarray | None = None,
        obstacles: Sequence[Polytope] = (),
        constraints: Sequence[StateConstraint] = (),
        n_extra_constraints: int = 0,
        smoothing: float = 1e-9,
        soft_penalty: float = 1e6,
        references: ReferenceTable | None = None,
    ) -> None:
        F, D = primitives.n_dofs, primitives.n_demos
        if isinstance(horizon, bool) or int(horizon) != horizon or horizon < 1:
            raise ValueError(f"horizon must be an integer >= 1; got {horizon!r}")
        self.P = P = int(horizon)
        for name, value in (("kappa", kappa), ("nu", nu), ("smoothing", smoothing)):
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0; got {value}")
        if not nu > 0:
            raise ValueError(f"nu must be > 0 (λ̃ is otherwise free); got {nu}")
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
        self.goal = primitives.goal.copy() if goal is None else np.asarray(goal, dtype=float)
        if self.goal.shape != (F,) or not np.all(np.isfinite(self.goal)):
            raise ValueError(f"goal must be a finite array of shape ({F},); got {self.goal.shape}")
        self.position_limits = _limits(position_limits, F, "position_limits", symmetric=False)
        self.velocity_limits = _limits(velocity_limits, F, "velocity_limits", symmetric=True)
        self.obstacles = tuple(obstacles)
        for i, ob in enumerate(self.obstacles):
            if not isinstance(ob, Polytope) or ob.dim != F:
                raise ValueError(f"obstacles[{i}] must be a Polytope of dimension {F}")
        self.constraints = tuple(constraints)
        for i, c in enumerate(self.constraints):
            if not isinstance(c, StateConstraint) or c.normal.shape != (F,):
                raise ValueError(f"constraints[{i}] must be a StateConstraint with a ({F},) normal")
        if isinstance(n_extra_constraints, bool) or int(n_extra_constraints) < 0:
            raise ValueError(f"n_extra_constraints must be >= 0; got {n_extra_constraints!r}")
        self.n_extra = int(n_extra_constraints)
        self._fixed_last = None  # (activity, slots) of the last _constraints (fixed only)
        self._fixed = (  # the constraints as arrays: normals, offsets, t_start, t_end
            np.array([c.normal for c in self.constraints]).reshape(-1, F),
            np.array([c.offset for c in self.constraints], dtype=float),
            np.array([c.t_start for c in self.constraints], dtype=float),
            np.array([c.t_end for c in self.constraints], dtype=float),
        )
        self.C = len(self.constraints) + len(self.obstacles) + self.n_extra
        self._soft_penalty = float(soft_penalty)
        self._layout_args = dict(
            has_pos=self.position_limits is not None,
            has_vel=self.velocity_limits is not None,
            smoothing=float(smoothing),
            nu=self.nu,
            aux_scale=1.0,
        )
        self._backend_name = backend
        self._backend_options = dict(backend_options or {})
        # without coupling slots the F DoF are independent: F small QPs (one layout)
        self.decoupled = self.C == 0
        self._qp = _SparseQp(1 if self.decoupled else F, D, P, self.C, **self._layout_args)
        n_solvers = F if self.decoupled else 1
        self._fast = None
        if backend == FAST_BACKEND:
            self._fast = _CondensedDaqp(self, **self._backend_options)
            self._solvers = []
        else:
            self._solvers = [
                make_qp_solver(backend, **self._backend_options) for _ in range(n_solvers)
            ]
        self._setup_done = [False] * n_solvers
        self._soft_qp: _SparseQp | None = None
        self._soft_solver = None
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

        Uses and replaces :attr:`memory`; :meth:`step_from` is the same without it.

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
        result, self._memory = self.step_from(
            self._memory, k, x, references=references, extra_constraints=extra_constraints
        )
        return result

    def step_from(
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
        t0 = time.perf_counter()
        k = int(k)
        if k < 0:
            raise ValueError(f"k must be a non-negative step index; got {k}")
        x = np.asarray(x, dtype=float)
        if x.shape != (self.F, 2) or not np.all(np.isfinite(x)):
            raise ValueError(f"x must be a finite array of shape ({self.F}, 2); got {x.shape}")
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
        solve_ms = 0.0
        if memory.first and self.obstacles:
            # first plan without obstacle faces, then cast from every predicted state
            Hc, Ec, act = self._constraints(k, extra, faces)
            ok, _, _, _, X, ms = self._main_solve(xs, R, u, Hc, Ec, act, ws)
            solve_ms += ms
            if ok:
                for p in range(1, self.P + 1):
                    self._cast(k + p, X[:, p - 1], faces)
        Hc, Ec, act = self._constraints(k, extra, faces)
        ok, qp_status, raw, G, X, ms = self._main_solve(xs, R, u, Hc, Ec, act, ws)
        solve_ms += ms
        if ok:
            status = MpcStatus.SOLVED
            plan = (k, G, X, True)
        else:
            G, X, status, plan, ms = self._fallback(memory.plan, k, xs, R, u, Hc, Ec, act, raw)
            solve_ms += ms
        # applied input and exact next state
        lam0, aux0 = G[:, 0, : self.D], G[:, 0, self.D]
        drive = np.sum(u[0] * lam0, axis=1) + aux0
        x_next = xs @ self.references.A_d.T + drive[:, None] * self.references.B_d
        # constraint for time k+1+P from the planned q[k+1+P]
        if self.obstacles:
            drive_end = np.sum(u[self.P] * G[:, self.P, : self.D], axis=1) + G[:, self.P, self.D]
            x_end = X[:, -1] @ self.references.A_d.T + drive_end[:, None] * self.references.B_d
            self._cast(k + 1 + self.P, x_end, faces)
            for fo in faces:
                for t in [t for t in fo if t <= k + 1]:
                    del fo[t]
        pred = X.transpose(1, 0, 2).copy()  # (P, F, 2)
        pred[..., 0] += self.goal
        x_next[:, 0] += self.goal
        Hn, En = Hc.copy(), Ec.copy()
        En = En - Hn @ self.goal  # back to absolute: hᵀq + (e_s - hᵀg)
        new_memory = MpcMemory(plan=plan, faces=tuple(faces), first=False, working_sets=ws)
        result = MpcStep(
            weights=lam0.copy(),
            aux=aux0.copy(),
            next_state=x_next,
            predicted_states=pred,
            plan=G.transpose(1, 0, 2).copy(),
            status=status,
            qp_status=qp_status,
            solve_ms=solve_ms,
            step_ms=(time.perf_counter() - t0) * 1e3,
            constraint_normals=Hn,
            constraint_offsets=np.where(act, En, 0.0),
            constraint_active=act.copy(),
        )
        return result, new_memory

    def run(self, x0: np.ndarray, n_steps: int, *, k0: int = 0) -> MpcRollout:
        """Closed-loop rollout from x0 (F, 2) for n_steps steps (resets the memory first)."""
        self.reset()
        x = np.asarray(x0, dtype=float)
        if x.shape != (self.F, 2):
            raise ValueError(f"x0 must have shape ({self.F}, 2); got {x.shape}")
        states = [x.copy()]
        steps = []
        for i in range(int(n_steps)):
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
    def _check_extra(self, extra):
        if extra is None:
            return None
        if self.n_extra == 0:
            raise ValueError("extra_constraints given but n_extra_constraints is 0")
        Hx, Ex = (np.asarray(a, dtype=float) for a in extra)
        want = ((self.P, self.n_extra, self.F), (self.P, self.n_extra))
        if (Hx.shape, Ex.shape) != want or not (
            np.all(np.isfinite(Hx)) and np.all(np.isfinite(Ex))
        ):
            raise ValueError(
                f"extra_constraints must be finite with shapes {want}; got {(Hx.shape, Ex.shape)}"
            )
        return Hx, Ex

    def _constraints(self, k, extra, faces):
        """Slots (P, C, F), offsets (P, C) in shifted coordinates and the active mask."""
        P, C, F = self.P, self.C, self.F
        Hc = np.zeros((P, C, F))
        Ec = np.zeros((P, C))
        act = np.zeros((P, C), dtype=bool)
        t = (k + 1 + np.arange(P)) * self.dt
        c = len(self.constraints)
        only_fixed = not self.obstacles and extra is None and c == C
        if c:
            cn, co, cs, ce = self._fixed
            on = (t[:, None] >= cs - 1e-12) & (t[:, None] < ce - 1e-12)  # (P, Cf)
            last = self._fixed_last
            if only_fixed and last is not None and np.array_equal(last[0], on):
                return last[1]  # the same slots as the last call (read-only arrays)
            Hc[:, :c] = np.where(on[..., None], cn, 0.0)
            Ec[:, :c] = np.where(on, co, 0.0)
            act[:, :c] = on
        for o, ob in enumerate(self.obstacles):
            for p in range(P):
                face = faces[o].get(k + 1 + p)
                if face is not None:
                    n = ob.normals[face]
                    Hc[p, c] = -n
                    Ec[p, c] = ob.offsets[face] + n @ ob.velocity * t[p]
                    act[p, c] = True
            c += 1
        if extra is not None:
            Hx, Ex = extra
            on = np.any(Hx != 0, axis=-1)
            Hc[:, c:] = Hx
            Ec[:, c:] = np.where(on, Ex, 0.0)
            act[:, c:] = on
        Ec = Ec + Hc @ self.goal  # to shifted coordinates
        if only_fixed and c:
            for a in (Hc, Ec, act):
                a.setflags(write=False)
            self._fixed_last = (on, (Hc, Ec, act))
        return Hc, Ec, act

    def _cast(self, t_index: int, x_s: np.ndarray, faces: list[dict[int, int]]) -> None:
        """Ray-cast LP (16) from a planned shifted state (F, 2) for absolute time t_index."""
        q = x_s[:, 0] + self.goal
        t = t_index * self.dt
        for o, ob in enumerate(self.obstacles):
            moving = np.any(ob.velocity != 0)
            poly = ob.at_time(t) if moving else ob
            hit = ray_cast(poly, q, x_s[:, 1] - ob.velocity)
            if hit is None:
                faces[o].pop(t_index, None)
            else:
                faces[o][t_index] = hit.face

    def _bounds(self, qp: _SparseQp, xs, Ec, act, sl=slice(None)):
        lo = np.empty(qp.m)
        hi = np.empty(qp.m)
        F, P = qp.F, self.P
        dyn = np.zeros((F, P, 2))
        dyn[:, 0] = xs @ self.references.A_d.T
        lo[qp.r_dyn] = hi[qp.r_dyn] = dyn
        lo[qp.r_sum] = hi[qp.r_sum] = 1.0
        lo[qp.r_pos] = 0.0
        hi[qp.r_pos] = np.inf
        if qp.r_qlim is not None:
            lim = self.position_limits[sl] - self.goal[sl, None]
            lo[qp.r_qlim] = lim[:, :1]
            hi[qp.r_qlim] = lim[:, 1:]
        if qp.r_vlim is not None:
            lo[qp.r_vlim] = self.velocity_limits[sl, :1]
            hi[qp.r_vlim] = self.velocity_limits[sl, 1:]
        lo[qp.r_cpl] = -np.inf
        hi[qp.r_cpl] = np.where(act, -Ec, np.inf)
        return lo, hi

    def _values(self, qp, xs, R, u, Hc, Ec, act, sl=slice(None)):
        """QP data ``(P, q, A, l, u)`` for the DoF ``sl``."""
        R, u, xs = R[:, sl], u[:, sl], xs[sl]
        Pv = qp.P_values(R, self.H)
        Hz = np.where(act[..., None], Hc, 0.0)
        Av = qp.A_values(u, self.references.A_d, self.references.B_d, Hz)
        qv = np.zeros(qp.n)
        dist = np.linalg.norm(xs[:, None, :] - R[0], axis=-1)
        lin = -2.0 * np.einsum("fdi,fi->fd", R[0] @ self.H, xs) + self.kappa * dist
        qv[qp.i_gam[:, 0, : self.D]] = lin
        lo, hi = self._bounds(qp, xs, Ec, act, sl)
        return qp.P_matrix(Pv), qv, qp.A_matrix(Av), lo, hi

    @staticmethod
    def _run_solver(solver, data, done):
        P, q, A, lo, hi = data
        if not done:
            solver.setup(P, q, A, lo, hi)
        else:
            solver.update(q=q, l=lo, u=hi, P=P, A=A)
        return solver.solve()

    def _main_solve(self, xs, R, u, Hc, Ec, act, ws):
        """Solve the hard QP: ``(ok, status, raw_status, Γ, X, ms)``; updates ``ws``."""
        qp = self._qp
        if self._fast is not None:
            return self._fast.solve(xs, R, u, Hc, Ec, act, ws)
        if not self.decoupled:
            res = self._run_solver(
                self._solvers[0], self._values(qp, xs, R, u, Hc, Ec, act), self._setup_done[0]
            )
            self._setup_done[0] = True
            G, X = self._unpack(qp, res.x)
            return res.ok, res.status, res.raw_status, G, X, res.solve_ms
        Gs, Xs, ms = [], [], 0.0
        status, raw, ok = QpStatus.SOLVED, "", True
        for f, solver in enumerate(self._solvers):
            sl = slice(f, f + 1)
            res = self._run_solver(
                solver, self._values(qp, xs, R, u, Hc, Ec, act, sl), self._setup_done[f]
            )
            self._setup_done[f] = True
            ms += res.solve_ms
            G, X = self._unpack(qp, res.x)
            Gs.append(G)
            Xs.append(X)
            if not res.ok and ok:
                ok, status, raw = False, res.status, f"DoF {f}: {res.raw_status}"
        return ok, status, raw, np.concatenate(Gs), np.concatenate(Xs), ms

    def _unpack(self, qp, z):
        G = z[qp.i_gam]  # (F, P+1, D+1)
        G[..., -1] *= qp.aux_scale
        return G, z[qp.i_x]  # (F, P, 2)

    def _fallback(self, plan, k, xs, R, u, Hc, Ec, act, why):
        """Fallbacks (1)-(3): ``(Γ, X, status, plan to remember, ms)``."""
        if plan is not None and plan[3] and 0 < k - plan[0] < self.P:
            i = k - plan[0]
            G = np.concatenate([plan[1][:, i:], np.repeat(plan[1][:, -1:], i, axis=1)], axis=1)
            X = np.concatenate([plan[2][:, i:], np.repeat(plan[2][:, -1:], i, axis=1)], axis=1)
            logger.info(
                "MPC step %d: QP not solved (%s); using the plan of step %d", k, why, plan[0]
            )
            return G, X, MpcStatus.FALLBACK_SHIFTED, plan, 0.0
        if self._fast is not None:
            ok, G, X, ms = self._fast.solve_soft(xs, R, u, Hc, Ec, act, self._soft_penalty)
        else:
            if self._soft_qp is None:
                self._soft_qp = _SparseQp(
                    self.F, self.D, self.P, self.C, soft_penalty=self._soft_penalty,
                    **self._layout_args,
                )  # fmt: skip
                self._soft_solver = make_qp_solver(self._backend_name, **self._backend_options)
                self._soft_setup = False
            qp = self._soft_qp
            res = self._run_solver(
                self._soft_solver, self._values(qp, xs, R, u, Hc, Ec, act), self._soft_setup
            )
            self._soft_setup = True
            ok, ms = res.ok, res.solve_ms
            if ok:
                G, X = self._unpack(qp, res.x)
        if ok:
            logger.warning(
                "MPC step %d: QP not solved (%s); state constraints softened (penalty %g)",
                k, why, self._soft_penalty,
            )  # fmt: skip
            return G, X, MpcStatus.FALLBACK_SOFT, (k, G, X, False), ms
        logger.warning("MPC step %d: QP and softened QP failed (%s); projector DS (8)", k, why)
        proj = project(xs, R[0], H=self.H, kappa=self.kappa)
        G = np.zeros((self.F, self.P + 1, self.D + 1))
        G[..., : self.D] = proj.weights[:, None, :]
        X = np.empty((self.F, self.P, 2))
        xp = xs
        for p in range(self.P):
            drive = np.sum(u[p] * proj.weights, axis=1)
            xp = xp @ self.references.A_d.T + drive[:, None] * self.references.B_d
            X[:, p] = xp
        return G, X, MpcStatus.FALLBACK_PROJECTOR, None, ms


def _limits(value, F, name, *, symmetric):
    if value is None:
        return None
    a = np.asarray(value, dtype=float)
    if symmetric and a.shape == (F,):
        if np.any(~(a > 0)):
            raise ValueError(f"{name} must be positive; got {a}")
        a = np.column_stack([-a, a])
    if a.shape != (F, 2) or np.isnan(a).any() or np.any(a[:, 0] >= a[:, 1]):
        shape = f"({F},) or ({F}, 2)" if symmetric else f"({F}, 2)"
        raise ValueError(f"{name} must have shape {shape} with lower < upper; got {a.tolist()}")
    return a


# ---------------------------------------------------------------------------------------
# condensed form on DAQP (the fast path)
# ---------------------------------------------------------------------------------------
def _z_upsilon_batch(R, u, A_d, B_d):
    """Z (F, 2(P+1), n_Γ) and Υ (F, 2P, n_Γ) for every DoF, vectorised over F."""
    P1, F, D, _ = R.shape
    P, D1 = P1 - 1, D + 1
    powB = np.empty((max(P, 1), 2))
    v = np.asarray(B_d, dtype=float).copy()
    for i in range(P):
        powB[i] = v
        v = A_d @ v
    mu = _mu(u.transpose(1, 0, 2))  # (F, P+1, D+1)
    p_idx, j_idx = np.tril_indices(P, 0)  # block row p-1 = p_idx, column j ≤ p-1
    Y = np.zeros((F, P, P1, 2, D1))
    Y[:, p_idx, j_idx] = powB[p_idx - j_idx][None, :, :, None] * mu[:, j_idx, None, :]
    Zb = np.zeros((F, P1, P1, 2, D1))
    Zb[:, 1:] = Y
    ar = np.arange(P1)
    Zb[:, ar, ar, :, :D] = -R.transpose(1, 0, 3, 2)  # -R[p]ᵀ: (F, P+1, 2, D)
    Z = Zb.transpose(0, 1, 3, 2, 4).reshape(F, 2 * P1, P1 * D1)
    U = Y.transpose(0, 1, 3, 2, 4).reshape(F, 2 * P, P1 * D1)
    return Z, U


def _normalise_rows(A, lo, hi, n_bounds):
    """Scale the general rows ``lo ≤ A y ≤ hi`` to unit norm (batched over leading axes).

    The position rows carry B̄-sized coefficients (1e-5): unscaled, DAQP reported feasible
    problems that need a large λ̃ as infeasible (exitflag -1, seen in closed-loop grasps).
    Bounds at ±_BIG stay there; ``lo``/``hi`` hold the ``n_bounds`` simple bounds first
    (scaled in place). Returns the scaled A and the row scales.
    """
    norm = np.sqrt(np.einsum("...ij,...ij->...i", A, A))
    sc = np.where(norm > 0, 1.0 / np.where(norm > 0, norm, 1.0), 1.0)
    A = A * sc[..., None]
    for b in (lo, hi):
        g = b[..., n_bounds:]
        g[...] = np.where(np.abs(g) >= _BIG, g, g * sc)
    return A, sc


class _DaqpProblem:
    """One kept ``daqp.Model`` for a fixed group of DoF, with the last data it was given."""

    def __init__(self, dofs: tuple[int, ...]) -> None:
        self.dofs = dofs
        self.model = None
        self.H = self.A = None  # last matrices passed (skip unchanged refactorisations)


class _CondensedDaqp:
    """The condensed QP (14)/(15) over Γ only, solved by DAQP.

    Per DoF the equalities ``1ᵀλ[k+p] = 1`` are eliminated by substitution,
    ``λ_D[k+p] = 1 - Σ_{d<D} λ_d[k+p]``: the variables are ``y = (λ_1..λ_{D-1} per step,
    λ̃ per step)``, ``λ_d ≥ 0`` (d < D) are DAQP simple bounds and ``λ_D ≥ 0`` is the row
    ``Σ_{d<D} λ_d ≤ 1``; ``Γ_f = T y_f + t₀`` (fixed ``T``, ``t₀``), and the condensed data
    ``Z T``, ``Υ T`` are built vectorised over the F DoF.

    The objective (14) is separable per DoF, and so is every constraint row whose normal
    has a single non-zero component (joint limits, ``q_y ≥ 0.4``, axis-aligned obstacle
    faces): such rows become bounds on that DoF's predicted positions. Only DoF joined by
    an active row with several non-zero components go into one joint QP (the connected
    components of these rows); every other DoF is its own small QP. Each group of DoF keeps
    its own ``daqp.Model`` (warm-started working set; the Hessian is refactorised only
    when it changed). A Tikhonov term ``tikhonov ‖λ‖²`` (default 1e-7) makes the Hessian
    positive definite enough for DAQP to solve it without proximal iterations (with 1e-10
    it iterated proximally from the kept model's last iterate, so results depended on the
    model's history by up to 1e-6 per step; with 1e-7 the kept model gives the cold result
    to rounding). A failed solve is retried cold, one-shot, with ``retry_tikhonov``
    (default 1e-10: DAQP's proximal mode, more robust on the badly scaled problems that
    need a large λ̃).
    """

    def __init__(
        self,
        mpc: DmpMpc,
        *,
        tikhonov: float = 1e-7,
        retry_tikhonov: float = 1e-10,
        **settings,
    ) -> None:
        self.mpc = mpc
        F, D, P = mpc.F, mpc.D, mpc.P
        P1, D1 = P + 1, D + 1
        self.P1, self.D1 = P1, D1
        self.ng = P1 * D1
        Dm = D - 1
        self.nly = P1 * Dm  # free λ per DoF (simple bounds ≥ 0)
        self.ny = self.nly + P1  # variables per DoF
        self.n_sum = P1 if Dm > 0 else 0  # rows Σ_{d<D} λ_d ≤ 1
        self.has_pos = mpc.position_limits is not None
        self.has_vel = mpc.velocity_limits is not None
        self.pos_rows = self.has_pos or mpc.C > 0  # single-DoF rows tighten these
        self.tikhonov = float(tikhonov)
        self.settings = {"primal_tol": 1e-9, "iter_limit": 10000, **settings}
        g = np.arange(self.ng).reshape(P1, D1)
        self.col = np.r_[g[:, :Dm].ravel(), g[:, D]].astype(np.intp)  # Γ index of y
        self.lastc = g[:, Dm].copy()  # Γ index of the eliminated λ_D[k+p]
        T = np.zeros((self.ng, self.ny))
        T[self.col, np.arange(self.ny)] = 1.0
        T[np.repeat(self.lastc, Dm), np.arange(self.nly)] -= 1.0
        t0 = np.zeros(self.ng)
        t0[self.lastc] = 1.0
        self.T, self.t0 = T, t0
        lam_g, aux_g = g[:, :D].ravel(), g[:, D]
        Hreg = np.zeros((self.ng, self.ng))
        Hreg[aux_g, aux_g] += 2.0 * mpc.nu
        Hreg[lam_g, lam_g] += 2.0 * self.tikhonov
        rho = mpc._layout_args["smoothing"]
        if rho > 0:
            a, b = g[:-1, :D].ravel(), g[1:, :D].ravel()
            np.add.at(Hreg, (a, a), 2.0 * rho)
            np.add.at(Hreg, (b, b), 2.0 * rho)
            Hreg[a, b] -= 2.0 * rho
            Hreg[b, a] -= 2.0 * rho
        self.Hreg_y = T.T @ Hreg @ T
        self.freg_y = T.T @ (Hreg @ t0)
        dreg = np.zeros((self.ng, self.ng))  # what the retry takes off the Tikhonov term
        dreg[lam_g, lam_g] = 2.0 * (self.tikhonov - float(retry_tikhonov))
        self.dH_y, self.df_y = T.T @ dreg @ T, T.T @ (dreg @ t0)
        S = np.zeros((self.n_sum, self.ny))
        if self.n_sum:
            S[np.repeat(np.arange(P1), Dm), np.arange(self.nly)] = 1.0
        self.S = S
        self.PhiQ = state_powers(mpc.references.A_d, P, start=1)  # (2P, 2)
        self.Phi = state_powers(mpc.references.A_d, P)  # (2(P+1), 2)
        # W[p-1, i, j] = (Ā^{p-1-j} B̄)_i for j < p (zero otherwise): Υ = W ⊗ μ per DoF
        W = np.zeros((P, 2, P1))
        v = np.asarray(mpc.references.B_d, dtype=float).copy()
        for i in range(P):
            for p in range(i + 1, P + 1):
                W[p - 1, :, p - 1 - i] = v
            v = mpc.references.A_d @ v
        self.W = W
        self.W2 = W.reshape(2 * P, P1)
        self.H_identity = bool(np.array_equal(mpc.H, np.eye(2)))
        self.problems: dict[tuple[int, ...], _DaqpProblem] = {}
        self.free_problems: dict[tuple[int, ...], _DaqpProblem] = {}  # no state rows
        self._last_HA: dict[str, tuple | None] = {}  # (S, H, A) of the last batch per kind
        self._class_key = self._class_val = None  # last (Hc, Ec, act) and _classify of it
        self._split_val = None  # _split of _class_val
        self._win_key = self._win_val = None  # last (R, u) and _window_data of it
        self._ver = 0  # version of _window_data (H and A of the batches follow it)
        self._S_scaled = None  # the rows S at unit norm and their scales
        self._rows_cache: dict[str, tuple] = {}  # per kind: (S, ver), scaled rows, scales
        self.y_init = np.zeros((F, self.ny))  # placeholder of DoF not solved (discarded)
        if Dm > 0:
            self.y_init[:, : self.nly] = 1.0 / D
        if self.has_pos:
            self.qlim = np.clip(mpc.position_limits - mpc.goal[:, None], -_BIG, _BIG)
        if self.has_vel:
            self.vlim = mpc.velocity_limits

    def _reduce(self, M: np.ndarray) -> np.ndarray:
        """``M T`` for a stack of matrices over Γ (..., ng) -> (..., ny)."""
        My = M[..., self.col]
        Dm = self.D1 - 2
        if Dm > 0:
            My[..., : self.nly] -= np.repeat(M[..., self.lastc], Dm, axis=-1)
        return My

    def _run(
        self, prob: _DaqpProblem, key, ws, H, f, A, hi, lo, *, new_H=None, new_A=None,
        scale=None, dHf=None,
    ):  # fmt: skip
        """Set up or update the kept model and solve: ``(y or None, flag, ms)``.

        The solve starts from the working set ``ws[key]`` (cold when absent) and leaves the
        new one there (from the signs of the multipliers; cold after a failure), so the
        result depends on the data and ``ws`` only, never on what the kept model saw
        before (it is passed explicitly, which overrides DAQP's own warm start).
        ``new_H``/``new_A``: whether H/A differ from the last ones given to this model
        (None: compare); unchanged ones keep their factorisation. ``scale``: the row
        scales of :func:`_normalise_rows`. When the solve fails (DAQP can cycle or report
        infeasible on the feasible but badly scaled problems that need a large λ̃), the
        problem is retried cold with ``retry_tikhonov`` (``dHf``: the change of H and f),
        with the unscaled rows and then with DAQP's default tolerance; a retry counts only
        if its solution meets the original rows within 1e-8 (absolute) and λ ≥ -1e-7.
        """
        import daqp

        t0 = time.perf_counter()
        sense = ws.get(key)
        if sense is None or len(sense) != len(hi):
            sense = np.zeros(len(hi), dtype=np.intc)
        if prob.model is None:
            prob.model = daqp.Model()
            prob.model.setup(H, f, A, hi, lo, sense)
            st = prob.model.settings
            st.update(self.settings)
            prob.model.settings = st
            prob.H, prob.A = H, A
        else:
            kw = {"f": f, "bupper": hi, "blower": lo, "sense": sense}
            if new_H is None:
                new_H = not np.array_equal(H, prob.H)
            if new_A is None:
                new_A = not np.array_equal(A, prob.A)
            if new_H:
                kw["H"] = prob.H = H
            if new_A:
                kw["A"] = prob.A = A
            prob.model.update(**kw)
        x, _fval, flag, info = prob.model.solve()
        if flag in (1, 2) and np.isfinite(x).all():
            lam = np.asarray(info["lam"])
            ws[key] = np.where(lam > 0, 1, np.where(lam < 0, 3, 0)).astype(np.intc)
            return x, flag, (time.perf_counter() - t0) * 1e3
        ws.pop(key, None)  # next time cold
        if dHf is not None:
            H, f = H - dHf[0], f - dHf[1]
        x = self._retry(H, f, A, hi, lo, scale, n_bounds=len(hi) - A.shape[0])
        ms = (time.perf_counter() - t0) * 1e3
        return (x, 1, ms) if x is not None else (None, flag, ms)

    def _retry(self, H, f, A, hi, lo, scale, *, n_bounds):
        """Cold one-shot DAQP solves of a failed problem (see :meth:`_run`)."""
        import daqp

        if scale is None:
            scale = np.ones(A.shape[0])
        gl, gh = lo[n_bounds:], hi[n_bounds:]
        big = (np.abs(gl) >= _BIG, np.abs(gh) >= _BIG)
        A0 = A / scale[:, None]
        lo0, hi0 = lo.copy(), hi.copy()
        lo0[n_bounds:] = np.where(big[0], gl, gl / scale)
        hi0[n_bounds:] = np.where(big[1], gh, gh / scale)
        sense = np.zeros(len(hi), dtype=np.intc)
        tol = self.settings["primal_tol"]
        for Ak, lk, hk, ptol in ((A0, lo0, hi0, tol), (A, lo, hi, 1e-6), (A0, lo0, hi0, 1e-6)):
            x, _f, flag, _i = daqp.solve(
                H, f, Ak, hk, lk, sense, primal_tol=ptol, iter_limit=self.settings["iter_limit"]
            )
            if flag not in (1, 2) or not np.all(np.isfinite(x)):
                continue
            v = A0 @ x
            viol = max(
                float(np.max(np.where(big[0], 0.0, lo0[n_bounds:] - v), initial=0.0)),
                float(np.max(np.where(big[1], 0.0, v - hi0[n_bounds:]), initial=0.0)),
            )
            if viol <= 1e-8 and np.min(x[:n_bounds], initial=0.0) >= -1e-7:
                logger.debug("DAQP retry solved (primal_tol %g, violation %.2g)", ptol, viol)
                return np.asarray(x, dtype=float)
        return None

    def _condense(self, xs, R, u):
        """Condensed data ``(Hy, fy, Uy, Uq, Uv, xfree)`` of every DoF (see the class)."""
        mpc = self.mpc
        F, D, P = mpc.F, mpc.D, mpc.P
        Dm = D - 1
        Hy, Uy, Uq, Uv, HZ, Ut0, Zt0 = self._window_data(R, u)
        free = xs @ self.Phi.T + Zt0  # Φ x_f + Z t₀
        fy = 2.0 * np.matmul(free[:, None, :], HZ)[:, 0] + self.freg_y  # (F, ny)
        dist = np.sqrt(np.sum((xs[:, None, :] - R[0]) ** 2, axis=-1))  # κ lᵀλ[k]
        fy[:, :Dm] += mpc.kappa * (dist[:, :-1] - dist[:, -1:])
        xfree = (xs @ self.PhiQ.T + Ut0).reshape(F, P, 2)
        return Hy, fy, Uy, Uq, Uv, xfree

    def _window_data(self, R, u):
        """The part of :meth:`_condense` that depends on the window ``(R, u)`` only.

        Kept while the window's values are unchanged (a pure cache); ``self._ver`` counts
        the recomputations, so that H and A built from it are known unchanged while it is.
        """
        key = self._win_key
        if key is not None and np.array_equal(key[0], R) and np.array_equal(key[1], u):
            return self._win_val
        val = self._window_data_new(R, u)
        self._win_key = (np.array(R), np.array(u))
        self._win_val = val
        self._ver += 1
        return val

    def _window_data_new(self, R, u):
        mpc = self.mpc
        F, D, P = mpc.F, mpc.D, mpc.P
        P1, ny, nly = self.P1, self.ny, self.nly
        Dm = D - 1
        # reduced prediction matrices Υ T (F, 2P, ny), Z T (F, 2(P+1), ny) and Υ t₀, Z t₀
        uT = u.transpose(1, 0, 2)  # (F, P+1, D)
        du = uT[..., :Dm] - uT[..., Dm:]  # μ in the reduced variables
        Uy = np.empty((F, P, 2, ny))
        Uy[..., :nly] = (self.W[None, :, :, :, None] * du[:, None, None]).reshape(F, P, 2, nly)
        Uy[..., nly:] = self.W
        Zy = np.zeros((F, P1, 2, ny))
        Zy[:, 1:] = Uy
        RT = R.transpose(1, 0, 3, 2)  # (F, P+1, 2, D)
        ar = np.arange(P1)
        blk = ar[:, None] * Dm + np.arange(Dm)  # (P+1, D-1): columns of λ_{<D}[k+p]
        Zy[:, ar[:, None], :, blk] = -(RT[..., :Dm] - RT[..., Dm:]).transpose(1, 3, 0, 2)
        Zy = Zy.reshape(F, 2 * P1, ny)
        Uy = Uy.reshape(F, 2 * P, ny)
        Ut0 = uT[..., Dm] @ self.W2.T  # (F, 2P)
        Zt0 = -RT[..., Dm].reshape(F, 2 * P1)
        Zt0[:, 2:] += Ut0
        HZ = Zy if self.H_identity else np.matmul(mpc.H, Zy.reshape(F, P1, 2, ny)).reshape(Zy.shape)
        Hy = np.matmul(Zy.transpose(0, 2, 1), HZ)  # (F, ny, ny)
        Hy *= 2.0
        Hy += self.Hreg_y
        return Hy, Uy, Uy[:, 0::2], Uy[:, 1::2], HZ, Ut0, Zt0

    def _classified(self, Hc, Ec, act):
        """:meth:`_classify`, reused while the rows are unchanged (a pure cache)."""
        key = self._class_key
        if (
            key is not None
            and (
                (key[3] is Hc and key[4] is Ec and key[5] is act)  # same read-only arrays
                or all(np.array_equal(a, b) for a, b in zip(key[:3], (Hc, Ec, act), strict=True))
            )
        ):
            return self._class_val
        val = self._classify(Hc, Ec, act)
        ro = not (Hc.flags.writeable or Ec.flags.writeable or act.flags.writeable)
        self._class_key = (
            Hc.copy(),
            Ec.copy(),
            act.copy(),
            *((Hc, Ec, act) if ro else (None,) * 3),
        )
        self._class_val = val
        self._split_val = None
        return val

    def _split(self, qlo, qhi, groups):
        """The DoF solved alone, ``(free, bounded)``, of the last :meth:`_classified`."""
        if self._split_val is None:
            in_group = np.zeros(self.mpc.F, dtype=bool)
            for grp in groups:
                in_group[list(grp)] = True
            S = np.flatnonzero(~in_group)
            if self.pos_rows and not self.has_vel:
                free = np.all(qlo[S] <= -_BIG, axis=1) & np.all(qhi[S] >= _BIG, axis=1)
            else:
                free = np.zeros(S.size, dtype=bool)
            self._split_val = (S[free], S[~free])
        return self._split_val

    def _assemble(self, Y, Uy, xfree):
        F, P1 = self.mpc.F, self.P1
        G = (Y @ self.T.T + self.t0).reshape(F, P1, self.D1)
        X = xfree + np.matmul(Uy, Y[..., None]).reshape(F, self.mpc.P, 2)
        return G, X

    def solve(self, xs, R, u, Hc, Ec, act, ws):
        """Return ``(ok, status, raw, Γ (F, P+1, D+1), X (F, P, 2), ms)``; updates ``ws``."""
        Hy, fy, Uy, Uq, Uv, xfree = self._condense(xs, R, u)
        # bounds on the predicted positions (shifted), tightened by single-DoF rows, and
        # the groups of DoF coupled by multi-DoF rows
        qlo, qhi, groups, multi = self._classified(Hc, Ec, act)
        S_free, S_bounded = self._split(qlo, qhi, groups)
        Y = self.y_init.copy()
        status, raw, total = QpStatus.SOLVED, "", 0.0

        def fail(flag, what):
            nonlocal status, raw
            if status is QpStatus.SOLVED:
                status = QpStatus.INFEASIBLE if flag == -1 else QpStatus.FAILED
                raw = f"{what}: DAQP exitflag {flag}"

        # ---- one-DoF problems, assembled per kind for all of them at once: DoF without
        # any finite state bound get a model without the position rows
        for kind, Sk in (("free", S_free), ("bounded", S_bounded)):
            if Sk.size == 0:
                continue
            args = (Sk, kind == "bounded", Hy, fy, Uq, Uv, xfree, qlo, qhi, ws)
            for f, x, flag, ms in self._solve_batch(kind, *args):
                total += ms
                if x is None:
                    fail(flag, f"DoF {f}")
                else:
                    Y[f] = x
        # ---- joint problems of coupled DoF
        for grp in groups:
            H, f, A, lo, hi, _soft = self._group_problem(
                grp, Hy, fy, Uq, Uv, xfree, qlo, qhi, Hc, Ec, act & multi
            )
            if np.any(lo > hi):
                x, flag, ms = None, -1, 0.0
            else:
                A, sc = _normalise_rows(A, lo, hi, len(grp) * self.nly)
                prob = self.problems.get(grp)
                if prob is None:
                    prob = self.problems[grp] = _DaqpProblem(grp)
                x, flag, ms = self._run(
                    prob, ("group", grp), ws, H, f, A, hi, lo, scale=sc, dHf=self._group_dHf(grp)
                )
            total += ms
            if x is None:
                fail(flag, f"DoF {list(grp)}")
            else:
                Y[list(grp)] = x[self._idx(len(grp))]
        G, X = self._assemble(Y, Uy, xfree)
        return status is QpStatus.SOLVED, status, raw, G, X, total

    def solve_soft(self, xs, R, u, Hc, Ec, act, penalty):
        """The softened fallback QP (2) on the same per-DoF / per-group split.

        Every finite side of every position row (joint limits and single-DoF rows, as the
        position bounds of :meth:`_classify`, and each multi-DoF row) gets a free slack t
        with the cost ``penalty/2 t²`` (t in the row's units: position units for the
        bounds, ``hᵀq`` for a multi-DoF row); the simplex rows and the velocity limits stay
        hard (velocity limits alone are always feasible, λ̃ being free). Each problem is
        solved cold (one-shot DAQP). Returns ``(ok, Γ, X, ms)``.
        """
        import daqp

        t0 = time.perf_counter()
        F = self.mpc.F
        Hy, fy, Uy, Uq, Uv, xfree = self._condense(xs, R, u)
        qlo, qhi, groups, multi = self._classified(Hc, Ec, act)
        in_group = np.zeros(F, dtype=bool)
        problems = []
        for grp in groups:
            in_group[list(grp)] = True
            data = self._group_problem(grp, Hy, fy, Uq, Uv, xfree, qlo, qhi, Hc, Ec, act & multi)
            problems.append((list(grp), self._idx(len(grp)), len(grp) * self.nly, data))
        S = np.flatnonzero(~in_group)
        if S.size:
            As, los, his, Hs, fs, soft = self._batch_problem(
                S, True, Hy, fy, Uq, Uv, xfree, qlo, qhi
            )
            for i, f in enumerate(S.tolist()):
                data = (Hs[i], fs[i], As[i], los[i], his[i], soft)
                problems.append(([f], slice(None), self.nly, data))
        Y = self.y_init.copy()
        for dofs, idx, nb, (H, f, A, lo, hi, soft) in problems:
            H, f, A, lo, hi = _soften(H, f, A, lo, hi, nb, soft, penalty)
            x, _fv, flag, _info = daqp.solve(
                H, f, A, hi, lo, np.zeros(len(hi), dtype=np.intc), **self.settings
            )
            if flag not in (1, 2) or not np.all(np.isfinite(x)):
                return False, None, None, (time.perf_counter() - t0) * 1e3
            Y[dofs] = x[: len(dofs) * self.ny][idx] if len(dofs) > 1 else x[: self.ny]
        G, X = self._assemble(Y, Uy, xfree)
        return True, G, X, (time.perf_counter() - t0) * 1e3

    def _classify(self, Hc, Ec, act):
        """Position bounds (F, P) from limits and single-DoF rows; coupled groups."""
        F, P = self.mpc.F, self.mpc.P
        qlo = np.full((F, P), -_BIG)
        qhi = np.full((F, P), _BIG)
        if self.has_pos:
            qlo[:] = self.qlim[:, :1]
            qhi[:] = self.qlim[:, 1:]
        groups: list[tuple[int, ...]] = []
        multi = np.zeros(act.shape, dtype=bool)
        if act.any():
            nz = (Hc != 0) & act[..., None]  # (P, C, F)
            cnt = nz.sum(axis=-1)
            single = cnt == 1
            if single.any():
                p, c = np.nonzero(single)
                f = np.argmax(nz[p, c], axis=-1)
                h = Hc[p, c, f]
                b = -Ec[p, c] / h  # h q + e ≤ 0
                up = h > 0
                np.minimum.at(qhi, (f[up], p[up]), b[up])
                np.maximum.at(qlo, (f[~up], p[~up]), b[~up])
            multi = cnt > 1
            if multi.any():
                groups = _components(F, nz[multi])
        return qlo, qhi, groups, multi

    def _batch_problem(self, S, bounded, Hy, fy, Uq, Uv, xfree, qlo, qhi):
        """One-DoF QP data of the DoF S (same layout), unscaled.

        Returns ``(A, lo, hi, H, f, soft)``: A (|S|, m, ny), bounds (|S|, nly + m) (the
        simple bounds λ ≥ 0 first), H, f, and the mask (m,) of the position rows.
        """
        F = self.mpc.F
        nly, n_sum = self.nly, self.n_sum
        all_dofs = S.size == F

        def pick(a):
            return a if all_dofs else a[S]

        rows = [np.broadcast_to(self.S, (S.size, *self.S.shape))]
        lo_parts = [np.zeros((S.size, nly)), np.full((S.size, n_sum), -_BIG)]
        hi_parts = [np.full((S.size, nly), _BIG), np.ones((S.size, n_sum))]
        soft = [np.zeros(n_sum, dtype=bool)]
        if bounded:
            xf = pick(xfree)
            if self.pos_rows:
                rows.append(pick(Uq))
                lo_parts.append(pick(qlo) - xf[..., 0])
                hi_parts.append(pick(qhi) - xf[..., 0])
                soft.append(np.ones(self.mpc.P, dtype=bool))
            if self.has_vel:
                rows.append(pick(Uv))
                lo_parts.append(self.vlim[S, :1] - xf[..., 1])
                hi_parts.append(self.vlim[S, 1:] - xf[..., 1])
                soft.append(np.zeros(self.mpc.P, dtype=bool))
        As = np.concatenate(rows, axis=1) if len(rows) > 1 else rows[0].copy()
        los = np.concatenate(lo_parts, axis=1)
        his = np.concatenate(hi_parts, axis=1)
        return As, los, his, pick(Hy), pick(fy), np.concatenate(soft)

    def _solve_batch(self, kind, S, bounded, Hy, fy, Uq, Uv, xfree, qlo, qhi, ws):
        """One-DoF QPs of the DoF S (same layout), yields ``(f, y or None, flag, ms)``.

        The same data as :meth:`_batch_problem` scaled by :func:`_normalise_rows`, with the
        scaled rows kept while ``S`` and the window (``self._ver``) are unchanged.
        """
        nly, n_sum, P = self.nly, self.n_sum, self.mpc.P
        n = S.size
        # rows (scaled) and the row scales: a function of S and (bounded only) the window
        key = (S.tobytes(), self._ver if bounded else None)
        cached = self._rows_cache.get(kind)
        same = cached is not None and cached[0] == key
        if not same:
            # the rows of _batch_problem, scaled as by _normalise_rows
            if self._S_scaled is None:
                Sn = np.sqrt(np.einsum("ij,ij->i", self.S, self.S))
                sS = np.where(Sn > 0, 1.0 / np.where(Sn > 0, Sn, 1.0), 1.0)
                self._S_scaled = (self.S * sS[:, None], sS)
            S_sc, sS = self._S_scaled
            blocks = []
            if bounded:
                if self.pos_rows:
                    blocks.append(Uq if n == self.mpc.F else Uq[S])
                if self.has_vel:
                    blocks.append(Uv if n == self.mpc.F else Uv[S])
            m = n_sum + P * len(blocks)
            As = np.empty((n, m, self.ny))
            scs = np.empty((n, m))
            As[:, :n_sum] = S_sc
            scs[:, :n_sum] = sS
            if blocks:
                B = blocks[0] if len(blocks) == 1 else np.concatenate(blocks, axis=1)
                norm = np.sqrt(np.einsum("...ij,...ij->...i", B, B))
                sc = np.where(norm > 0, 1.0 / np.where(norm > 0, norm, 1.0), 1.0)
                As[:, n_sum:] = B * sc[..., None]
                scs[:, n_sum:] = sc
            base_lo = np.concatenate([np.zeros(nly), np.full(n_sum, -_BIG)])
            base_hi = np.concatenate([np.full(nly, _BIG), sS])
            cached = self._rows_cache[kind] = (key, As, scs, base_lo, base_hi)
        _key, As, scs, base_lo, base_hi = cached
        m0 = nly + n_sum
        los = np.empty((n, As.shape[1] + nly))
        his = np.empty_like(los)
        los[:, :m0] = base_lo
        his[:, :m0] = base_hi
        if bounded:
            xf = xfree if n == self.mpc.F else xfree[S]
            r = m0
            parts = []
            if self.pos_rows:
                q0 = xf[..., 0]
                parts.append((r, qlo[S] - q0, qhi[S] - q0))
                r += P
            if self.has_vel:
                v0 = xf[..., 1]
                parts.append((r, self.vlim[S, :1] - v0, self.vlim[S, 1:] - v0))
                r += P
            for r0, lo_p, hi_p in parts:
                sc = scs[:, r0 - nly : r0 - nly + P]
                los[:, r0 : r0 + P] = np.where(np.abs(lo_p) >= _BIG, lo_p, lo_p * sc)
                his[:, r0 : r0 + P] = np.where(np.abs(hi_p) >= _BIG, hi_p, hi_p * sc)
            bad = np.any(los[:, m0:] > his[:, m0:], axis=1)
        else:
            bad = np.zeros(n, dtype=bool)
        Hs = Hy if n == self.mpc.F else Hy[S]
        fs = fy if n == self.mpc.F else fy[S]
        # refactorise only if the data changed since the last batch of the same DoF
        # (a refactorisation changes DAQP's result in the last digits: compare the values
        # when they may have changed, so that it happens exactly when the data changed)
        last = self._last_HA.get(kind)
        keep = last is not None and last[0] == key[0] and not bad.any()
        new_H = not (keep and (last[1] == self._ver or np.array_equal(last[2], Hs)))
        new_A = not (keep and (same or np.array_equal(last[3], As)))
        self._last_HA[kind] = None if bad.any() else (key[0], self._ver, Hs, As)
        problems = self.problems if bounded else self.free_problems
        for i, f in enumerate(S.tolist()):
            if bad[i]:
                yield f, None, -1, 0.0  # contradictory bounds: infeasible, not solved
                continue
            prob = problems.get((f,))
            if prob is None:
                prob = problems[(f,)] = _DaqpProblem((f,))
            x, flag, ms = self._run(
                prob, (kind, f), ws, Hs[i], fs[i], As[i], his[i], los[i],
                new_H=new_H, new_A=new_A, scale=scs[i], dHf=(self.dH_y, self.df_y),
            )  # fmt: skip
            yield f, x, flag, ms

    def _group_dHf(self, grp):
        """The retry's change of H and f (see :meth:`_run`) for a joint QP over ``grp``."""
        idx = self._idx(len(grp))
        n = len(grp) * self.ny
        dH, df = np.zeros((n, n)), np.zeros(n)
        for i in range(len(grp)):
            dH[np.ix_(idx[i], idx[i])] = self.dH_y
            df[idx[i]] = self.df_y
        return dH, df

    def _idx(self, Fp: int) -> np.ndarray:
        """Group variable index of each DoF's y entries, (Fp, ny)."""
        i = np.arange(Fp)[:, None]
        return np.concatenate(
            [i * self.nly + np.arange(self.nly), Fp * self.nly + i * self.P1 + np.arange(self.P1)],
            axis=1,
        )

    def _group_problem(self, grp, Hy, fy, Uq, Uv, xfree, qlo, qhi, Hc, Ec, act):
        """Data ``(H, f, A, lo, hi, soft)`` of one joint QP over the DoF ``grp``, unscaled.

        ``act``: the multi-DoF rows; ``soft``: mask of the position and multi-DoF rows.
        """
        mpc = self.mpc
        P, C = mpc.P, mpc.C
        Fp = len(grp)
        gl = list(grp)
        idx = self._idx(Fp)
        n = Fp * self.ny
        H = np.zeros((n, n))
        f = np.zeros(n)
        for i, d in enumerate(gl):
            H[np.ix_(idx[i], idx[i])] = Hy[d]
            f[idx[i]] = fy[d]
        blocks, lo, hi = [], [np.zeros(Fp * self.nly)], [np.full(Fp * self.nly, _BIG)]
        soft = [np.zeros(Fp * self.n_sum, dtype=bool)]
        for i in range(Fp):
            A = np.zeros((self.n_sum, n))
            A[:, idx[i]] = self.S
            blocks.append(A)
            lo.append(np.full(self.n_sum, -_BIG))
            hi.append(np.ones(self.n_sum))
        for use, Uc, col, blo, bhi in (
            (self.pos_rows, Uq, 0, qlo, qhi),
            (
                self.has_vel,
                Uv,
                1,
                self.vlim[:, :1] if self.has_vel else None,
                self.vlim[:, 1:] if self.has_vel else None,
            ),
        ):
            if not use:
                continue
            for i, d in enumerate(gl):
                A = np.zeros((P, n))
                A[:, idx[i]] = Uc[d]
                blocks.append(A)
                lo.append(np.broadcast_to(blo[d], (P,)) - xfree[d, :, col])
                hi.append(np.broadcast_to(bhi[d], (P,)) - xfree[d, :, col])
                soft.append(np.full(P, col == 0))
        # coupling rows (p, c): Σ_f h_pcf (Uq_f[p] y_f) ≤ -e - Σ_f h_pcf xfree_f[p]
        Hz = np.where(act[..., None], Hc, 0.0)[..., gl]  # (P, C, Fp)
        A = np.zeros((P, C, n))
        for i, d in enumerate(gl):
            A[..., idx[i]] += Hz[:, :, i, None] * Uq[d][:, None, :]
        blocks.append(A.reshape(P * C, n))
        bound = -Ec - np.einsum("pcf,fp->pc", Hz, xfree[gl, :, 0])
        lo.append(np.full(P * C, -_BIG))
        hi.append(np.where(act, bound, _BIG).ravel())
        soft.append(np.ones(P * C, dtype=bool))
        return (
            H,
            f,
            np.concatenate(blocks),
            np.concatenate(lo),
            np.concatenate(hi),
            np.concatenate(soft),
        )


def _soften(H, f, A, lo, hi, n_bounds, soft, penalty):
    """Soften the rows ``soft`` of ``lo ≤ A y ≤ hi`` (after ``n_bounds`` simple bounds).

    Each finite side of a softened row becomes its own one-sided row with a free slack
    ``t``: ``a y + t ≤ hi`` (or ``≥ lo``), cost ``penalty/2 t²``. Rows are scaled to unit
    norm (as in the hard QP) with the slack rescaled along, so the slack's coefficient is
    1 and its cost ``penalty/2 (t'/sc)²``. Returns the data ``(H, f, A, lo, hi)``.
    """
    gl, gh = lo[n_bounds:], hi[n_bounds:]
    keep = ~soft
    up = soft & (gh < _BIG)
    dn = soft & (gl > -_BIG)
    n_up, n_dn = int(up.sum()), int(dn.sum())
    ns = n_up + n_dn
    A2 = np.concatenate([A[keep], A[up], A[dn]])
    lo2 = np.concatenate([lo[:n_bounds], gl[keep], np.full(n_up, -_BIG), gl[dn]])
    hi2 = np.concatenate([hi[:n_bounds], gh[keep], gh[up], np.full(n_dn, _BIG)])
    A2, sc = _normalise_rows(A2, lo2, hi2, n_bounds)
    n, nk = A.shape[1], int(keep.sum())
    A3 = np.zeros((A2.shape[0], n + ns))
    A3[:, :n] = A2
    A3[nk + np.arange(ns), n + np.arange(ns)] = 1.0
    H3 = np.zeros((n + ns, n + ns))
    H3[:n, :n] = H
    H3[n + np.arange(ns), n + np.arange(ns)] = penalty / sc[nk:] ** 2
    return H3, np.concatenate([f, np.zeros(ns)]), A3, lo2, hi2


def _components(F: int, rows: np.ndarray) -> list[tuple[int, ...]]:
    """Connected components (size ≥ 2) of the DoF joined by rows (R, F) of a nonzero mask."""
    parent = list(range(F))

    def root(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for r in rows:
        dofs = np.flatnonzero(r)
        a = root(int(dofs[0]))
        for d in dofs[1:]:
            b = root(int(d))
            if b != a:
                parent[b] = a
    comp: dict[int, list[int]] = {}
    for i in range(F):
        comp.setdefault(root(i), []).append(i)
    return sorted(tuple(c) for c in comp.values() if len(c) > 1)
