"""Seeded random stress problems for the MPC (13)-(15): one-step QPs and 2-D closed loops.

Two generators, both a pure function of an integer seed (numpy ``default_rng(seed)``):

- :func:`random_one_step(seed) <random_one_step>` -> :class:`OneStepProblem`: a state x[k]
  (near the demonstrations, often far outside their hull and fast), a step k, a horizon
  P in 5..10 and random polyhedral state rows ``Hᵀq + E ≤ 0`` on x[k+1..k+P] (faces of
  random convex polygons on the demonstrations' paths, as the ray cast (16) attaches
  them, and random half-planes), sometimes position limits. Every generated problem is
  feasible (λ̃ is free, so any positions q[k+1..k+P] can be reached; the rows of each
  step are checked to leave a non-empty set). :func:`solve_one_step` solves it with
  :class:`~drake_dmp.online.mpc.DmpMpc`; an independent formulation lives in
  :mod:`drake_dmp.mathprog.mpc_check`.
- :func:`random_scenario(seed) <random_scenario>` -> :class:`Scenario`: F = 2 primitives
  learned from one of :data:`N_FAMILIES` seeded families of D = 6 minimum-jerk
  demonstrations (unit circle to the origin, bowed), 1-3 random convex polygons on the
  demonstrations' paths (some thin slivers, some moving), a random start outside every
  obstacle, a horizon 5-10 and a motion duration τ. :func:`run_scenario` runs it in
  closed loop with :meth:`DmpMpc.step` and returns :class:`ScenarioFigures`: penetration
  depth at the samples and between them (segment against polygon, exact), final goal
  distance, status counts, fallback steps (with their one-step problems, to be re-solved
  independently), blocked steps.

Units: positions in task units (goal at the origin), velocities per second, times in s.
"""

from __future__ import annotations

import functools
import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from drake_dmp.demonstrations.recordings import DemonstrationSet
from drake_dmp.demonstrations.synthetic import minimum_jerk
from drake_dmp.learning.learn import learn
from drake_dmp.model.primitives import PrimitiveSet
from drake_dmp.online.mpc.controller import DmpMpc
from drake_dmp.online.mpc.types import MpcStatus, MpcStep
from drake_dmp.online.obstacles import Polytope

DT = 0.01  #: Control period (s).
N_FAMILIES = 8  #: Number of seeded demonstration families.
HORIZONS = (5, 10)  #: Inclusive range of the preview window P.


# -- demonstrations -------------------------------------------------------------------------
@functools.cache
def family_primitives(family: int) -> PrimitiveSet:
    """F = 2 primitives of demonstration family ``family`` (0 .. N_FAMILIES-1), cached.

    Family 0 is the paper-style set of :mod:`drake_dmp.diagrams.obstacle_2d` (starts at
    100..175 degrees on the unit circle, bowed clockwise by 0.2 through the half-time via
    point); the others rotate the fan of starts by a seeded angle, change its spread
    (45-90 degrees) and the bow (-0.3..0.3).
    """
    if isinstance(family, bool) or int(family) != family or not 0 <= family < N_FAMILIES:
        raise ValueError(f"family must be an integer in [0, {N_FAMILIES}); got {family!r}")
    if family == 0:
        first, spread, bow = 100.0, 75.0, 0.2
    else:
        rng = np.random.default_rng([7, family])
        first, spread, bow = rng.uniform(0, 360), rng.uniform(45, 90), rng.uniform(-0.3, 0.3)
    demos = []
    for angle in np.deg2rad(first + np.linspace(0.0, spread, 6)):
        start = np.array([np.cos(angle), np.sin(angle)])
        side = np.array([start[1], -start[0]])
        demos.append(
            minimum_jerk(start, [0.0, 0.0], duration=1.0, via_points=[0.5 * start + bow * side])
        )
    return learn(DemonstrationSet(demos, dof_names=["x", "y"]), 5, progress=False)


def _demo_paths(family: int, n: int = 101) -> np.ndarray:
    """Demonstration positions (D, n, 2) reproduced by the learned primitives."""
    ps = family_primitives(family)
    t = np.linspace(0.0, ps.duration, n)
    return np.array([ps.reproduce(d, times=t).positions for d in range(ps.n_demos)])


def _random_polygon(rng: np.random.Generator, center: np.ndarray, *, sliver: bool) -> np.ndarray:
    """Vertices (K, 2) of a random convex polygon around ``center``."""
    if sliver:  # a thin triangle: long edge 0.1-0.3, height 0.002-0.01
        L, h = rng.uniform(0.1, 0.3), rng.uniform(0.002, 0.01)
        th = rng.uniform(0, np.pi)
        u, v = np.array([np.cos(th), np.sin(th)]), np.array([-np.sin(th), np.cos(th)])
        s = rng.uniform(-0.3, 0.3)
        return center + np.array([-0.5 * L * u, 0.5 * L * u, s * L * u + h * v])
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
@dataclass(frozen=True)
class Scenario:
    """One seeded 2-D closed-loop trial (see the module docstring).

    Attributes:
        seed: The seed it was drawn from (:func:`random_scenario` of it gives it back).
        family: Demonstration family (:func:`family_primitives`).
        horizon: Preview window P.
        duration: Motion duration τ (s).
        start: Start state (2, 2) = [q, q̇] per DoF (rows x, y).
        obstacles: Convex obstacles (``Polytope``; moving ones have a velocity).
        t_end: Simulated time (s).
        dt: Control period (s).
    """

    seed: int
    family: int
    horizon: int
    duration: float
    start: np.ndarray
    obstacles: tuple[Polytope, ...]
    t_end: float
    dt: float = DT

    @property
    def primitives(self) -> PrimitiveSet:
        """The learned primitives of this scenario's family."""
        return family_primitives(self.family)

    @property
    def n_steps(self) -> int:
        """Number of control steps."""
        return round(self.t_end / self.dt)


def random_scenario(seed: int) -> Scenario:
    """Draw the scenario of ``seed`` (deterministic; see the module docstring).

    Obstacles: 1-3 convex polygons centred on a random demonstration at a random phase in
    [0.2, 0.85] (offset by up to 0.05), one in four a thin sliver; each moves with
    probability 0.3 at up to 0.4 units/s. None contains the goal (with 0.05 clearance) at
    any time of the run. The start lies near the demonstrations' starts (radius 0.8-1.2,
    angle within the fan ± 20 degrees), outside every obstacle at t = 0 by at least 0.01,
    with a velocity of up to 1 unit/s in a random direction (zero half of the time).
    """
    if isinstance(seed, bool) or int(seed) != seed or seed < 0:
        raise ValueError(f"seed must be a non-negative integer; got {seed!r}")
    rng = np.random.default_rng([11, int(seed)])
    family = int(rng.integers(N_FAMILIES))
    horizon = int(rng.integers(HORIZONS[0], HORIZONS[1] + 1))
    duration = float(rng.uniform(0.5, 1.3))
    t_end = round(1.5 * duration + 0.5, 2)
    paths = _demo_paths(family)
    D, n = paths.shape[:2]
    obstacles: list[Polytope] = []
    n_obs = int(rng.integers(1, 4))
    tries = 0
    while len(obstacles) < n_obs and tries < 100:
        tries += 1
        d = int(rng.integers(D))
        s = rng.uniform(0.2, 0.85)
        c = paths[d, int(s * (n - 1))] + rng.uniform(-0.05, 0.05, 2)
        V = _random_polygon(rng, c, sliver=rng.uniform() < 0.3)
        if not _polygon_ok(V):
            continue
        vel = rng.uniform(-0.6, 0.6, 2) if rng.uniform() < 0.3 else np.zeros(2)
        ob = Polytope.from_vertices_2d(V, velocity=vel)
        times = np.linspace(0.0, t_end, 30)
        if any(ob.at_time(t).signed_distance(np.zeros(2)) < 0.05 for t in times):
            continue
        obstacles.append(ob)
    starts = paths[:, 0]
    ang = np.arctan2(starts[:, 1], starts[:, 0])
    ang = np.unwrap(ang)
    for _ in range(200):
        a = rng.uniform(ang.min() - np.deg2rad(20), ang.max() + np.deg2rad(20))
        q0 = rng.uniform(0.8, 1.2) * np.array([np.cos(a), np.sin(a)])
        if all(ob.signed_distance(q0) > 0.01 for ob in obstacles):
            break
    v0 = np.zeros(2)
    if rng.uniform() < 0.5:
        th = rng.uniform(0, 2 * np.pi)
        v0 = rng.uniform(0.0, 2.0) * np.array([np.cos(th), np.sin(th)])
    return Scenario(
        seed=int(seed),
        family=family,
        horizon=horizon,
        duration=duration,
        start=np.column_stack([q0, v0]),
        obstacles=tuple(obstacles),
        t_end=t_end,
    )


def segment_penetration(polytope: Polytope, a: np.ndarray, b: np.ndarray) -> float:
    """Deepest point of the segment a→b inside the (static) polytope: ``max(0, depth)``.

    ``depth(q) = min_h (b_h - n_hᵀq)`` is the distance to the boundary for a point inside
    (negative outside); along the segment it is concave piecewise linear, so its maximum
    over [0, 1] is at an end or where two faces' lines cross. Exact up to rounding.
    """
    N, off = polytope.normals, polytope.offsets
    c = off - N @ a  # depth per face at τ = 0
    g = -(N @ (b - a))  # its slope in τ
    taus = [0.0, 1.0]
    H = len(c)
    for i in range(H):
        for j in range(i + 1, H):
            dg = g[i] - g[j]
            if dg != 0.0:
                t = (c[j] - c[i]) / dg
                if 0.0 < t < 1.0:
                    taus.append(t)
    T = np.array(taus)
    depth = np.min(c[None, :] + g[None, :] * T[:, None], axis=1)
    return max(0.0, float(depth.max()))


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
    x = np.asarray(scenario.start, dtype=float).copy()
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
    pen_at, pen_between, clear = 0.0, 0.0, math.inf
    for ob in scenario.obstacles:
        for i in range(len(Q)):
            sd = float(ob.at_time(i * scenario.dt).signed_distance(Q[i]))
            clear = min(clear, sd)
            if i > 0:
                pen_at = max(pen_at, -sd)
        static = Polytope(ob.normals, ob.offsets)  # obstacle frame: q - v t
        rel = Q - np.arange(len(Q))[:, None] * scenario.dt * ob.velocity
        for i in range(len(Q) - 1):
            pen_between = max(pen_between, segment_penetration(static, rel[i], rel[i + 1]))
    paths = _demo_paths(scenario.family)
    flat = paths.reshape(-1, 2)
    return ScenarioFigures(
        seed=scenario.seed,
        n_steps=len(Q) - 1,
        penetration_at_samples=max(0.0, pen_at),
        penetration_between_samples=pen_between,
        min_clearance=clear,
        final_goal_distance=float(np.linalg.norm(Q[-1] - mpc.goal)),
        extent=float(np.linalg.norm(flat.max(0) - flat.min(0))),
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
