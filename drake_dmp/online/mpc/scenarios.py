"""Seeded random 2-D obstacle scenarios for the MPC: the one generator of campaigns and stress.

:func:`sample_scenario(params, seed) <sample_scenario>` -> :class:`Scenario` is a pure
function of the parameters and an integer seed (numpy ``default_rng(seed)``): a
demonstration family (:func:`family_primitives`: F = 2 primitives learned from D = 6
minimum-jerk demonstrations from the unit circle to the goal at the origin, bowed), 1-3
random convex polygons, each the hull of random points around a point of a random
demonstration's path (a moving one arrives there when that demonstration does; some thin
slivers), none within ``goal_clearance`` of the goal during the run, a horizon P and a
start outside every polygon (at rest, or with a random velocity). ``drake-dmp sweep``
(:mod:`drake_dmp.campaign.obstacle_trials`, :data:`ScenarioParams` defaults: family 0, no
slivers, starts at rest) and the stress runs (:mod:`drake_dmp.online.mpc.stress`,
:data:`STRESS_PARAMS`: eight families, slivers, moving starts, τ 0.5-1.3 s) draw from it.

Units: positions in task units (goal at the origin), velocities per second, times in s.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import ConvexHull

from drake_dmp.demonstrations.recordings import DemonstrationSet
from drake_dmp.demonstrations.synthetic import minimum_jerk
from drake_dmp.learning.learn import learn
from drake_dmp.model.primitives import PrimitiveSet
from drake_dmp.online.obstacles import Polytope, segment_depths

DT = 0.01  #: Control period (s).
N_FAMILIES = 8  #: Number of seeded demonstration families.
_MAX_DRAWS = 200


# -- demonstrations -------------------------------------------------------------------------
def family_shape(family: int) -> tuple[float, float, float]:
    """``(first start angle (deg), spread of the starts (deg), bow)`` of a family.

    Family 0 is the paper-style set of :mod:`drake_dmp.diagrams.obstacle_2d` (starts at
    100..175 degrees on the unit circle, bowed clockwise by 0.2 through the half-time via
    point); the others rotate the fan of starts by a seeded angle, change its spread
    (45-90 degrees) and the bow (-0.3..0.3).
    """
    if isinstance(family, bool) or int(family) != family or not 0 <= family < N_FAMILIES:
        raise ValueError(f"family must be an integer in [0, {N_FAMILIES}); got {family!r}")
    if family == 0:
        return 100.0, 75.0, 0.2
    rng = np.random.default_rng([7, family])
    return float(rng.uniform(0, 360)), float(rng.uniform(45, 90)), float(rng.uniform(-0.3, 0.3))


@functools.cache
def family_primitives(family: int) -> PrimitiveSet:
    """F = 2 primitives of demonstration family ``family`` (0 .. N_FAMILIES-1), cached."""
    first, spread, bow = family_shape(family)
    demos = []
    for angle in np.deg2rad(first + np.linspace(0.0, spread, 6)):
        start = np.array([np.cos(angle), np.sin(angle)])
        side = np.array([start[1], -start[0]])  # start rotated by -90 degrees
        demos.append(
            minimum_jerk(start, [0.0, 0.0], duration=1.0, via_points=[0.5 * start + bow * side])
        )
    return learn(DemonstrationSet(demos, dof_names=["x", "y"]), 5, progress=False)


@functools.cache
def family_paths(family: int, dt: float = DT) -> tuple[np.ndarray, float]:
    """Positions (D, M, 2) of a family's demonstrations on the control grid, and their extent.

    The learned primitives reproduced at ``k dt``, k = 0 .. τ/dt; the extent is the
    diagonal of their bounding box (the 1 % criterion's reference length).
    """
    ps = family_primitives(family)
    times = np.arange(round(ps.duration / dt) + 1) * dt
    paths = np.stack([ps.reproduce(d, times=times).positions for d in range(ps.n_demos)])
    flat = paths.reshape(-1, 2)
    return paths, float(np.linalg.norm(flat.max(axis=0) - flat.min(axis=0)))


# -- parameters and scenarios ---------------------------------------------------------------
@dataclass(frozen=True)
class ScenarioParams:
    """The distribution of :func:`sample_scenario` (ranges are inclusive ``(low, high)``).

    Attributes:
        n_obstacles: Range of the number of convex polygons.
        n_vertices: Range of the number of random points whose convex hull is a polygon.
        radius: Range of the polygons' radius (task units; the starts are on the unit circle).
        path_fraction: Range of the demonstration's normalised time at which a polygon's
            centre lies on its path (a moving polygon arrives there at that time).
        center_jitter: Largest offset of a polygon's centre from the path point.
        moving_probability: Probability that a polygon moves (constant velocity).
        speed: Range of a moving polygon's speed (units/s).
        horizon: Range of the MPC preview window P (steps).
        start_radius: Range of the start's distance from the goal.
        start_angle_deg: Range of the start's polar angle (degrees) for family 0; other
            families' ranges turn with their fan of starts.
        start_clearance: A start is redrawn until it is this far outside every polygon.
        goal_clearance: A polygon is redrawn until the goal stays this far outside it.
        duration: Motion duration τ (s).
        t_end: Simulated time (s).
        families: Number of demonstration families drawn from (1: family 0 only).
        sliver_probability: Probability that a polygon is a thin triangle (long edge
            0.1-0.3, height 0.002-0.01).
        start_speed: Range of the start's speed (units/s, random direction; (0, 0): at rest).
        duration_range: Range τ is drawn from, or None (``duration``); ``t_end`` is then
            ``1.5 τ + 0.5``.
    """

    n_obstacles: tuple[int, int] = (1, 3)
    n_vertices: tuple[int, int] = (3, 7)
    radius: tuple[float, float] = (0.04, 0.18)
    path_fraction: tuple[float, float] = (0.15, 0.8)
    center_jitter: float = 0.05
    moving_probability: float = 0.3
    speed: tuple[float, float] = (0.05, 0.4)
    horizon: tuple[int, int] = (5, 10)
    start_radius: tuple[float, float] = (0.8, 1.2)
    start_angle_deg: tuple[float, float] = (95.0, 185.0)
    start_clearance: float = 0.02
    goal_clearance: float = 0.05
    duration: float = 1.0
    t_end: float = 1.5
    families: int = 1
    sliver_probability: float = 0.0
    start_speed: tuple[float, float] = (0.0, 0.0)
    duration_range: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        """Check the ranges (messages name the field)."""
        for key, low in (("n_obstacles", 1), ("n_vertices", 3), ("horizon", 1)):
            if getattr(self, key)[0] < low:
                raise ValueError(f"{key} must be >= {low}; got {getattr(self, key)}")
        for key in ("moving_probability", "sliver_probability"):
            if not 0.0 <= getattr(self, key) <= 1.0:
                raise ValueError(f"{key} must be in [0, 1]; got {getattr(self, key)}")
        for key in ("radius", "start_radius", "speed"):
            if getattr(self, key)[0] <= 0:
                raise ValueError(f"{key} must be > 0; got {getattr(self, key)}")
        for key in ("duration", "t_end"):
            if getattr(self, key) <= 0:
                raise ValueError(f"{key} must be > 0; got {getattr(self, key)}")
        if not 1 <= self.families <= N_FAMILIES:
            raise ValueError(f"families must be in [1, {N_FAMILIES}]; got {self.families}")
        if self.start_speed[0] < 0:
            raise ValueError(f"start_speed must be >= 0; got {self.start_speed}")
        if self.duration_range is not None and self.duration_range[0] <= 0:
            raise ValueError(f"duration_range must be > 0; got {self.duration_range}")


#: The stress runs' distribution (``tests/stress_report.py closed-loop``).
STRESS_PARAMS = ScenarioParams(
    radius=(0.03, 0.18), path_fraction=(0.2, 0.85), moving_probability=0.3, speed=(0.05, 0.6),
    start_angle_deg=(80.0, 195.0), start_clearance=0.01, families=N_FAMILIES,
    sliver_probability=0.3, start_speed=(0.0, 2.0), duration_range=(0.5, 1.3),
)  # fmt: skip


@dataclass(frozen=True)
class Scenario:
    """The inputs of one trial.

    Attributes:
        polygons: ``(vertices (V, 2) ccw at t = 0, velocity (2,))`` per obstacle.
        start: Start position (2,).
        horizon: Preview window P.
        family: Demonstration family (:func:`family_primitives`).
        duration: Motion duration τ (s).
        t_end: Simulated time (s).
        start_velocity: Start velocity (2,) (zeros: at rest).
        seed: The seed it was drawn from.
        dt: Control period (s).
    """

    polygons: tuple[tuple[np.ndarray, np.ndarray], ...]
    start: np.ndarray
    horizon: int
    family: int = 0
    duration: float = 1.0
    t_end: float = 1.5
    start_velocity: np.ndarray = field(default_factory=lambda: np.zeros(2))
    seed: int = -1
    dt: float = DT

    def polytopes(self) -> tuple[Polytope, ...]:
        """The obstacles as (moving) polytopes."""
        return tuple(Polytope.from_vertices_2d(v, velocity=vel) for v, vel in self.polygons)

    @property
    def obstacles(self) -> tuple[Polytope, ...]:
        """Same as :meth:`polytopes`."""
        return self.polytopes()

    @property
    def primitives(self) -> PrimitiveSet:
        """The learned primitives of this scenario's family."""
        return family_primitives(self.family)

    @property
    def start_state(self) -> np.ndarray:
        """Start state (2, 2) = [q, q̇] per DoF (rows x, y)."""
        return np.column_stack([self.start, self.start_velocity])

    @property
    def n_steps(self) -> int:
        """Number of control steps."""
        return round(self.t_end / self.dt)

    def to_json(self) -> str:
        """The polygons as JSON text (a campaign table's ``obstacles`` column)."""
        return json.dumps(
            [{"vertices": v.tolist(), "velocity": vel.tolist()} for v, vel in self.polygons]
        )


def sample_scenario(params: ScenarioParams, seed: int) -> Scenario:
    """Draw the scenario of ``seed`` (deterministic; see the module docstring).

    Options at their defaults draw no random numbers, so a distribution without families,
    slivers or moving starts gives the same scenarios as before they existed.
    """
    if isinstance(seed, bool) or int(seed) != seed or seed < 0:
        raise ValueError(f"seed must be a non-negative integer; got {seed!r}")
    rng = np.random.default_rng(int(seed))
    family = int(rng.integers(params.families)) if params.families > 1 else 0
    duration, t_end = params.duration, params.t_end
    if params.duration_range is not None:
        duration = _uniform(rng, params.duration_range)
        t_end = round(1.5 * duration + 0.5, 2)
    goal = family_primitives(family).goal
    n = _integer(rng, params.n_obstacles)
    polygons = tuple(_polygon(params, rng, family, goal, duration, t_end) for _ in range(n))
    horizon = _integer(rng, params.horizon)
    turn = family_shape(family)[0] - family_shape(0)[0]
    for _ in range(_MAX_DRAWS):
        angle = np.deg2rad(_uniform(rng, params.start_angle_deg) + turn)
        start = goal + _uniform(rng, params.start_radius) * _unit(angle)
        if all(_clear(p, start, params.start_clearance, 0.0, 0.0) for p in polygons):
            break
    else:
        raise RuntimeError(f"no start outside the obstacles in {_MAX_DRAWS} draws")
    velocity = np.zeros(2)
    if params.start_speed[1] > 0:
        velocity = _uniform(rng, params.start_speed) * _unit(rng.uniform(0, 2 * np.pi))
    return Scenario(polygons, start, horizon, family, duration, t_end, velocity, int(seed))


def _uniform(rng, bounds) -> float:
    return float(rng.uniform(bounds[0], bounds[1]))


def _integer(rng, bounds) -> int:
    return int(rng.integers(bounds[0], bounds[1] + 1))


def _unit(angle: float) -> np.ndarray:
    return np.array([np.cos(angle), np.sin(angle)])


def _clear(polygon, point, clearance: float, t0: float, t1: float) -> bool:
    """Whether ``point`` stays ``clearance`` outside the polygon's faces over [t0, t1]."""
    vertices, velocity = polygon
    ob = Polytope.from_vertices_2d(vertices, velocity=velocity)
    grown = Polytope(ob.normals, ob.offsets + clearance, ob.velocity)
    pts = np.array([point, point], dtype=float)
    return bool(segment_depths(grown, pts, np.array([t0, t1]))[0] <= 0.0)


def sliver(rng: np.random.Generator, center: np.ndarray) -> np.ndarray:
    """Vertices (3, 2) of a thin random triangle around ``center``."""
    L, h = rng.uniform(0.1, 0.3), rng.uniform(0.002, 0.01)
    th = rng.uniform(0, np.pi)
    u, v = np.array([np.cos(th), np.sin(th)]), np.array([-np.sin(th), np.cos(th)])
    s = rng.uniform(-0.3, 0.3)
    return center + np.array([-0.5 * L * u, 0.5 * L * u, s * L * u + h * v])


def _polygon(params: ScenarioParams, rng, family, goal, duration, t_end):
    paths, _ = family_paths(family)
    for _ in range(_MAX_DRAWS):
        d = int(rng.integers(len(paths)))
        s = _uniform(rng, params.path_fraction)
        jitter = params.center_jitter * np.sqrt(rng.uniform()) * _unit(rng.uniform(0, 2 * np.pi))
        center = paths[d, round(s * (paths.shape[1] - 1))] + jitter
        if params.sliver_probability > 0 and rng.uniform() < params.sliver_probability:
            points = sliver(rng, center)
        else:
            n = _integer(rng, params.n_vertices)
            angles = rng.uniform(0.0, 2 * np.pi, n)
            radii = _uniform(rng, params.radius) * rng.uniform(0.5, 1.0, n)
            points = center + radii[:, None] * np.column_stack([np.cos(angles), np.sin(angles)])
        moving = rng.uniform() < params.moving_probability
        velocity = (
            _uniform(rng, params.speed) * _unit(rng.uniform(0, 2 * np.pi))
            if moving
            else np.zeros(2)
        )
        try:
            hull = ConvexHull(points)
        except Exception:  # QhullError: collinear points; draw again
            continue
        vertices = points[hull.vertices] - velocity * (s * duration)  # ccw, at t = 0
        if _clear((vertices, velocity), goal, params.goal_clearance, 0.0, t_end):
            return vertices, velocity
    raise RuntimeError(f"no polygon clear of the goal in {_MAX_DRAWS} draws")
