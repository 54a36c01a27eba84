"""Seeded random stress problems for the MPC (13)-(15): one-step QPs and 2-D closed loops.

Two generators, both a pure function of an integer seed (numpy ``default_rng``):

- :func:`random_one_step(seed) <random_one_step>` -> :class:`OneStepProblem`: a state x[k]
  (near the demonstrations, often far outside their hull and fast), a step k, a horizon
  P in 5..10 and random polyhedral state rows ``Hᵀq + E ≤ 0`` on x[k+1..k+P] (faces of
  random convex polygons on the demonstrations' paths, as the ray cast (16) attaches
  them, and random half-planes), sometimes position limits. Every generated problem is
  feasible (λ̃ is free, so any positions q[k+1..k+P] can be reached; the rows of each
  step are checked to leave a non-empty set). :func:`solve_one_step` solves it with
  :class:`~drake_dmp.online.mpc.DmpMpc`; an independent formulation lives in
  :mod:`drake_dmp.mathprog.mpc_check`.
- :func:`random_scenario(seed) <random_scenario>` -> a
  :class:`~drake_dmp.online.mpc.scenarios.Scenario`:
  the one scenario generator (:mod:`~drake_dmp.online.mpc.scenarios`, shared with
  ``drake-dmp sweep``) with :data:`~drake_dmp.online.mpc.scenarios.STRESS_PARAMS`: one of
  :data:`N_FAMILIES` seeded families of D = 6 minimum-jerk demonstrations, 1-3 random
  convex polygons on their paths (some thin slivers, some moving), a start outside every
  obstacle (often moving), a horizon 5-10 and a motion duration τ 0.5-1.3 s.
  :func:`run_scenario` runs it in closed loop with :meth:`DmpMpc.step` and returns
  :class:`ScenarioFigures`: penetration depth at the samples and between them (exact,
  :func:`~drake_dmp.online.obstacles.segment_depths`), final goal distance, status counts,
  fallback steps (with their one-step problems, to be re-solved independently), blocked
  steps.

Units: positions in task units (goal at the origin), velocities per second, times in s.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from drake_dmp.model.primitives import PrimitiveSet
from drake_dmp.online.mpc.controller import DmpMpc
from drake_dmp.online.mpc.scenarios import (
    DT,
    N_FAMILIES,
    STRESS_PARAMS,
    Scenario,
    family_paths,
    family_primitives,
    sample_scenario,
)
from drake_dmp.online.mpc.scenarios import sliver as sliver_triangle
from drake_dmp.online.mpc.types import MpcStatus, MpcStep
from drake_dmp.online.obstacles import Polytope, sample_depths, segment_depths

HORIZONS = (5, 10)  #: Inclusive range of the preview window P.


# -- demonstrations -------------------------------------------------------------------------
def _demo_paths(family: int, n: int = 101) -> np.ndarray:
    """Demonstration positions (D, n, 2) reproduced by the learned primitives."""
    ps = family_primitives(family)
    t = np.linspace(0.0, ps.duration, n)
    return np.array([ps.reproduce(d, times=t).positions for d in range(ps.n_demos)])


def _random_polygon(rng: np.random.Generator, center: np.ndarray, *, sliver: bool) -> np.ndarray:
    """Vertices (K, 2) of a random convex polygon around ``center``."""
    if sliver:  # a thin triangle: long edge 0.1-0.3, height 0.002-0.01
        return sliver_triangle(rng, center)
    r = rng.uniform(0.03, 0.18)
    k = int(rng.integers(3, 8))
    ang = np.sort(rng.uniform(0, 2 * np.pi, k))
    rad = r * rng.uniform(0.5, 1.0, k)
    aspect = np.array([1.0, rng.uniform(0.3, 1.0)])
    th = rng.uniform(0, np.pi)
    rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    pts = (rad[:, None] * np.column_stack([np.cos(ang), np.sin(ang)]) * aspect) @ rot.T
    return center + pts


def _polygon_ok(V: np.ndarray) -> bool:
    try:
        Polytope.from_vertices_2d(V)
    except ValueError:
        return False
    return True


# -- closed-loop scenarios ------------------------------------------------------------------
def random_scenario(seed: int) -> Scenario:
    """The stress scenario of ``seed``.

    :func:`~drake_dmp.online.mpc.scenarios.sample_scenario` of
    :data:`~drake_dmp.online.mpc.scenarios.STRESS_PARAMS` (the campaigns' generator).
    """
    return sample_scenario(STRESS_PARAMS, seed)


@dataclass
class ScenarioFigures:
    """What :func:`run_scenario` measured (lengths in task units).

    Attributes:
        seed: The scenario's seed.
        n_steps: Control steps run.
        penetration_at_samples: Deepest sample q[k] (k ≥ 1) inside an obstacle (at t_k), ≥ 0.
        penetration_between_samples: Deepest point of a straight segment q[k]→q[k+1]
            inside an obstacle (in the obstacle's frame, where it is straight too), ≥ 0.
        min_clearance: Smallest signed distance of a sample to an obstacle.
        final_goal_distance: ‖q[K] - goal‖.
        extent: Diagonal of the demonstrations' bounding box (reference length).
        status_counts: Steps per :class:`MpcStatus` value.
        fallback_steps: Step indices whose status is not SOLVED (nor BLOCKED).
        blocked_steps: Number of steps reported BLOCKED.
        max_abs_aux: Largest applied |λ̃|.
        finite: Every state finite.
        fallback_problems: The one-step problems of the fallback steps (to re-solve).
    """

    seed: int
    n_steps: int
    penetration_at_samples: float
    penetration_between_samples: float
    min_clearance: float
    final_goal_distance: float
    extent: float
    status_counts: dict[str, int]
    fallback_steps: list[int]
    blocked_steps: int
    max_abs_aux: float
    finite: bool
    fallback_problems: list[OneStepProblem] = field(default_factory=list, repr=False)

    def row(self) -> dict:
        """Flat scalars for a table row (no problem data)."""
        return {
            "seed": self.seed,
            "n_steps": self.n_steps,
            "penetration_at_samples": self.penetration_at_samples,
            "penetration_between_samples": self.penetration_between_samples,
            "min_clearance": self.min_clearance,
            "final_goal_distance": self.final_goal_distance,
            "extent": self.extent,
            "n_fallback": len(self.fallback_steps),
            "blocked_steps": self.blocked_steps,
            "max_abs_aux": self.max_abs_aux,
            "finite": self.finite,
            **{f"status_{k}": v for k, v in sorted(self.status_counts.items())},
        }


def scenario_mpc(scenario: Scenario, **mpc_options) -> DmpMpc:
    """The :class:`DmpMpc` of a scenario (obstacles in the core controller)."""
    return DmpMpc(
        scenario.primitives,
        dt=scenario.dt,
        horizon=scenario.horizon,
        duration=scenario.duration,
        obstacles=scenario.obstacles,
        **mpc_options,
    )


def run_scenario(scenario: Scenario, **mpc_options) -> ScenarioFigures:
    """Run ``scenario`` in closed loop and measure it (see :class:`ScenarioFigures`).

    Args:
        scenario: From :func:`random_scenario`.
        **mpc_options: Keyword options of :class:`DmpMpc` (defaults otherwise).
    """
    mpc = scenario_mpc(scenario, **mpc_options)
    x = scenario.start_state
    K = scenario.n_steps
    Q = [x[:, 0].copy()]
    counts: Counter[str] = Counter()
    fallback, problems = [], []
    max_aux = 0.0
    finite = True
    for k in range(K):
        step = mpc.step(k, x)
        counts[step.status.value] += 1
        if step.status not in (MpcStatus.SOLVED, MpcStatus.BLOCKED):
            fallback.append(k)
            problems.append(problem_from_step(mpc, k, x, step))
        max_aux = max(max_aux, float(np.abs(step.aux).max()))
        x = step.next_state
        if not np.all(np.isfinite(x)):
            finite = False
            break
        Q.append(x[:, 0].copy())
    Q = np.array(Q)
    times = np.arange(len(Q)) * scenario.dt
    pen_at, pen_between, clear = 0.0, 0.0, math.inf
    for ob in scenario.obstacles:
        sd = [ob.at_time(t).signed_distance(q) for t, q in zip(times, Q, strict=True)]
        clear = min(clear, float(min(sd)))
        pen_at = max(pen_at, float(sample_depths(ob, Q[1:], times[1:]).max()))
        pen_between = max(pen_between, float(segment_depths(ob, Q, times).max()))
    return ScenarioFigures(
        seed=scenario.seed,
        n_steps=len(Q) - 1,
        penetration_at_samples=max(0.0, pen_at),
        penetration_between_samples=max(0.0, pen_between),
        min_clearance=clear,
        final_goal_distance=float(np.linalg.norm(Q[-1] - mpc.goal)),
        extent=family_paths(scenario.family)[1],
        status_counts=dict(counts),
        fallback_steps=fallback,
        blocked_steps=counts.get("blocked", 0),
        max_abs_aux=max_aux,
        finite=finite,
        fallback_problems=problems,
    )


# -- one-step problems ----------------------------------------------------------------------
@dataclass(frozen=True)
class OneStepProblem:
    """One MPC step (14)/(15) with explicit state rows, in absolute coordinates.

    Attributes:
        seed: Seed it was drawn from (-1 when taken from a closed loop).
        family: Demonstration family (:func:`family_primitives`).
        horizon: P.
        duration: τ (s).
        k: Step index.
        x: State (F, 2).
        H: Row normals (P, C, F) for x[k+1..k+P] (all-zero rows inactive).
        E: Offsets (P, C): ``H[p, c]ᵀ q[k+1+p] + E[p, c] ≤ 0``.
        position_limits: (F, 2) or None.
        dt: Control period (s).
    """

    seed: int
    family: int
    horizon: int
    duration: float
    k: int
    x: np.ndarray
    H: np.ndarray
    E: np.ndarray
    position_limits: np.ndarray | None = None
    dt: float = DT

    @property
    def primitives(self) -> PrimitiveSet:
        """The learned primitives of this problem's family."""
        return family_primitives(self.family)


def problem_from_step(mpc: DmpMpc, k: int, x: np.ndarray, step: MpcStep) -> OneStepProblem:
    """The one-step problem that ``mpc`` solved at step k (its rows as the step reports)."""
    act = step.constraint_active
    H = np.where(act[..., None], step.constraint_normals, 0.0)
    E = np.where(act, step.constraint_offsets, 0.0)
    fam = next((f for f in range(N_FAMILIES) if family_primitives(f) is mpc.primitives), -1)
    return OneStepProblem(
        seed=-1,
        family=fam,
        horizon=mpc.P,
        duration=mpc.references.duration,
        k=int(k),
        x=np.array(x, dtype=float),
        H=H,
        E=E,
        position_limits=None if mpc.position_limits is None else mpc.position_limits.copy(),
        dt=mpc.dt,
    )


def random_one_step(seed: int) -> OneStepProblem:
    """Draw the one-step problem of ``seed`` (deterministic; see the module docstring).

    The state is a demonstration's reference state at a random step k ≤ 1.2 τ / dt moved by
    up to 0.4 in position and up to 3 units/s in velocity (a push); or, with probability
    0.3, 1e-4..0.03 outside a face of a random polygon, moving into it at 0.1-5 units/s
    (that face is then imposed on the whole window). Rows: 1-3 random
    polygons on the demonstrations' paths; for each, at each prediction step (with
    probability 0.7) the face that the ray from the free (unconstrained) motion's
    prediction would hit, or else the face nearest to that prediction, as ``stay on the
    outer side of that face``; plus with probability 0.3 one random half-plane active on
    a random suffix of the window that keeps its step's set non-empty. With probability
    0.2, position limits 0.02-0.3 beyond the state.
    """
    if isinstance(seed, bool) or int(seed) != seed or seed < 0:
        raise ValueError(f"seed must be a non-negative integer; got {seed!r}")
    rng = np.random.default_rng([13, int(seed)])
    family = int(rng.integers(N_FAMILIES))
    P = int(rng.integers(HORIZONS[0], HORIZONS[1] + 1))
    duration = float(rng.uniform(0.7, 1.3))
    ps = family_primitives(family)
    mpc = DmpMpc(ps, dt=DT, horizon=P, duration=duration)
    k = int(rng.integers(0, int(1.2 * duration / DT)))
    R, _u = mpc.references.window(k, P)
    d = int(rng.integers(ps.n_demos))
    x = R[0, :, d].copy()  # shifted (goal 0) = absolute here
    x[:, 0] += rng.uniform(-0.4, 0.4, 2) * (rng.uniform() < 0.8)
    x[:, 1] += rng.uniform(-3.0, 3.0, 2) * (rng.uniform() < 0.6)
    paths = _demo_paths(family)
    rows: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # (p mask, h, e) per slot
    if rng.uniform() < 0.3:  # imminent contact: just outside a face, moving into it
        for _t in range(50):
            c = paths[int(rng.integers(paths.shape[0])), int(rng.uniform(0.1, 0.9) * 100)]
            V = _random_polygon(rng, c, sliver=rng.uniform() < 0.2)
            if _polygon_ok(V):
                break
        ob = Polytope.from_vertices_2d(V)
        face = int(rng.integers(ob.n_faces))
        n = ob.normals[face]
        on_face = V.mean(0) + (ob.offsets[face] - n @ V.mean(0)) * n
        x[:, 0] = on_face + 10.0 ** rng.uniform(-4, -1.5) * n
        tang = np.array([-n[1], n[0]])
        x[:, 1] = rng.uniform(0.1, 5.0) * (-n + rng.uniform(-1, 1) * tang)
        whole = np.ones(P, dtype=bool)
        rows.append((whole, np.broadcast_to(-n, (P, 2)), np.full(P, ob.offsets[face])))
    free = mpc.step(k, x)  # free prediction
    Xp = free.predicted_states  # (P, F, 2)
    for _ in range(int(rng.integers(1, 4))):
        for _t in range(50):
            c = paths[int(rng.integers(paths.shape[0])), int(rng.uniform(0.1, 0.9) * 100)]
            V = _random_polygon(rng, c + rng.uniform(-0.1, 0.1, 2), sliver=rng.uniform() < 0.2)
            if _polygon_ok(V):
                break
        ob = Polytope.from_vertices_2d(V)
        hs, es, on = np.zeros((P, 2)), np.zeros(P), np.zeros(P, dtype=bool)
        for p in range(P):
            if rng.uniform() > 0.7:
                continue
            q = Xp[p, :, 0]
            r = ob.face_residuals(q)
            face = int(np.argmax(r))  # nearest face (outer side): always a half-plane
            hs[p], es[p], on[p] = -ob.normals[face], ob.offsets[face], True
        rows.append((on, hs, es))
    if rng.uniform() < 0.3:
        th = rng.uniform(0, 2 * np.pi)
        h = np.array([np.cos(th), np.sin(th)])
        on = np.zeros(P, dtype=bool)
        on[int(rng.integers(P)) :] = True
        e = -h @ Xp[-1, :, 0] + rng.uniform(-0.2, 0.2)
        rows.append((on, np.broadcast_to(h, (P, 2)), np.full(P, e)))
    C = len(rows)
    H = np.zeros((P, C, 2))
    E = np.zeros((P, C))
    for c, (on, hs, es) in enumerate(rows):
        H[on, c] = hs[on]
        E[on, c] = es[on]
    limits = None
    if rng.uniform() < 0.2:
        lo = x[:, 0] - rng.uniform(0.02, 0.3, 2)
        hi = x[:, 0] + rng.uniform(0.02, 0.3, 2)
        limits = np.column_stack([lo, hi])
    prob = OneStepProblem(seed, family, P, duration, k, x, H, E, limits)
    return _make_feasible(prob)


def _make_feasible(prob: OneStepProblem) -> OneStepProblem:
    """Drop the random rows of a step whose set (rows and limits) is empty (LP check)."""
    import scipy.optimize as so

    H, E = prob.H.copy(), prob.E.copy()
    lim = prob.position_limits
    bounds = [(None, None)] * 2 if lim is None else [tuple(v) for v in lim]
    for p in range(prob.horizon):
        while True:
            on = np.any(H[p] != 0, axis=1)
            if not on.any():
                break
            res = so.linprog(np.zeros(2), A_ub=H[p][on], b_ub=-E[p][on], bounds=bounds)
            if res.status == 0:
                break
            last = np.flatnonzero(on)[-1]
            H[p, last], E[p, last] = 0.0, 0.0
    return OneStepProblem(
        prob.seed, prob.family, prob.horizon, prob.duration, prob.k, prob.x, H, E, lim, prob.dt
    )


def problem_mpc(prob: OneStepProblem, **mpc_options) -> DmpMpc:
    """A :class:`DmpMpc` for ``prob`` (its rows as extra constraint slots)."""
    return DmpMpc(
        prob.primitives,
        dt=prob.dt,
        horizon=prob.horizon,
        duration=prob.duration,
        position_limits=prob.position_limits,
        n_extra_constraints=prob.H.shape[1],
        **mpc_options,
    )


def solve_one_step(prob: OneStepProblem, mpc: DmpMpc | None = None, **mpc_options) -> MpcStep:
    """Solve ``prob`` with :class:`DmpMpc` from a fresh memory (cold working sets)."""
    mpc = problem_mpc(prob, **mpc_options) if mpc is None else mpc
    extra = (prob.H, prob.E) if prob.H.shape[1] else None
    step, _ = mpc.step_from_memory(mpc.initial_memory(), prob.k, prob.x, extra_constraints=extra)
    return step
