"""The paper's simulated examples as Drake diagrams: Fig. 8 (generalisation), 10 and 11 (MPC).

Each scenario builds one diagram, runs it with Drake's ``Simulator`` from several start
states (one Context per run) and returns a :class:`ScenarioResult`;
:func:`drake_dmp.diagrams.obstacle_plots.plot_scenario` draws it in the paper's style
(pink demonstrations, dashed black controller positions, grey obstacle / constraint) and
:func:`summary` gives the CLI's JSON.

- ``fig8``: one DoF, D = 4 minimum-jerk demonstrations (two from "closed", two from
  "open" starts, two through via points), the implicit DS (8) with the projector (10)
  from starts on, between and outside the demonstrations, and pushes in position,
  velocity and both.
- ``fig10``: F = 2 primitives learned from the same D = 6 minimum-jerk demonstrations,
  Table 3 parameters, MPC (14) with P = 10, one half-plane constraint active until
  t = 0.7 s, then released.
- ``fig11``: a convex polygon obstacle, P = 5, constraints from the ray cast (16),
  eight start states.

Positions in the task's units (the goal is added back), time in seconds, dt = 0.01 s (the
paper's 100 Hz).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Context, DiagramBuilder

from drake_dmp.demonstrations.recordings import DemonstrationSet
from drake_dmp.demonstrations.synthetic import minimum_jerk
from drake_dmp.learning.learn import learn
from drake_dmp.model import checks
from drake_dmp.model.primitives import PrimitiveSet
from drake_dmp.online.mpc import DmpMpc, MpcStatus, MpcStep, StateConstraint
from drake_dmp.online.mpc.scenarios import family_primitives
from drake_dmp.online.obstacles import Polytope
from drake_dmp.online.projector import DEFAULT_KAPPA
from drake_dmp.systems import (
    CanonicalSystem,
    ConvexCombinationProjector,
    DmpBank,
    DmpMpcController,
    GeneralizedDmp,
    ObstacleConstraintExtractor,
)
from drake_dmp.systems.status import STATUS_CODES

DT = 0.01  #: Control period (s), the paper's 100 Hz.
#: Status codes of the steps that fell back (the hard QP was not solved).
FALLBACK_CODES = tuple(c for s, c in STATUS_CODES.items() if s.name.startswith("FALLBACK"))
#: The paper's scenarios (the one list; the CLI offers these).
SCENARIOS = ("fig8", "fig10", "fig11")


# -- demonstrations and primitives ------------------------------------------------------------
@functools.cache
def fig8_primitives() -> PrimitiveSet:
    """One DoF ("MCP"), D = 4 minimum-jerk demonstrations of 1 s to the goal 0.8 rad."""
    specs = [  # (start, via points, via times): two "closed", two "open" hand starts
        (1.5, [[1.0]], [0.35]),
        (1.3, None, None),
        (0.0, None, None),
        (0.25, [[0.2]], [0.5]),
    ]
    demos = [
        minimum_jerk([q0], [0.8], duration=1.0, via_points=v, via_times=vt) for q0, v, vt in specs
    ]
    return learn(DemonstrationSet(demos, dof_names=["MCP"]), 5, progress=False)


def planar_primitives() -> PrimitiveSet:
    """F = 2 primitives learned from the same D = 6 minimum-jerk demonstrations (Sec. 6.3).

    The demonstrations start on a unit circle around the goal (the origin), at 100..175
    degrees, and bow clockwise through a via point at half time, 0.2 to the side of the
    straight line: family 0 of :func:`drake_dmp.online.mpc.scenarios.family_primitives`
    (the one home of these demonstrations; cached there).
    """
    return family_primitives(0)


# -- results ----------------------------------------------------------------------------------
@dataclass
class Run:
    """One simulated motion.

    Attributes:
        label: What the run shows.
        start: Start state ``[q (F), q̇ (F)]`` in task units.
        times: Step times (K+1,).
        positions: (K+1, F) in task units.
        velocities: (K+1, F) per second.
        solve_ms: Wall time of the step's QP solve (K+1,) (diagnostics).
        status: Solver status code of each step (K+1,) (0 = solved).
        signed_distance: Signed distance to the obstacle / forbidden half-plane per step
            (K+1,), or None when the scenario has none.
        violation: Constraint violation ``max(0, hᵀq + e)`` per step (K+1,) (0 when none).
        pushes: Times of the applied disturbances.
    """

    label: str
    start: np.ndarray
    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    solve_ms: np.ndarray
    status: np.ndarray
    signed_distance: np.ndarray | None = None
    violation: np.ndarray | None = None
    pushes: tuple[float, ...] = ()


@dataclass
class ScenarioResult:
    """All runs of one scenario and what the plot needs."""

    scenario: str
    primitives: PrimitiveSet
    goal: np.ndarray
    runs: list[Run]
    demos: list[tuple[np.ndarray, np.ndarray, np.ndarray]]  # (times, q, q̇) per demonstration
    extent: float
    info: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Push:
    """A state disturbance applied at ``time`` (s): q += dq, q̇ += dqd, or onto a reference.

    ``to_demo``: when given, the state is set to demonstration ``to_demo``'s reference
    state at that step (the paper's Fig. 8(d) push onto x̄_1), ignoring dq/dqd.
    """

    time: float
    dq: float | np.ndarray = 0.0
    dqd: float | np.ndarray = 0.0
    to_demo: int | None = None


def demo_curves(primitives: PrimitiveSet, t_end: float):
    """Each demonstration's reproduction on the control grid up to ``t_end``: ``[(t, q)]``."""
    n = round(t_end / DT) + 1
    times = np.arange(n) * DT
    curves = []
    for d in range(primitives.n_demos):
        r = primitives.reproduce(d, times=times)
        curves.append((r.times, r.positions, r.velocities))
    return curves


def _extent(curves, goal) -> float:
    q = np.concatenate([c[1] for c in curves])
    return float(np.linalg.norm(q.max(axis=0) - q.min(axis=0)))


# -- the implicit DS (8) diagram --------------------------------------------------------------
@dataclass
class GeneralizedDiagram:
    """Canonical system -> DMP bank -> projector (10) <-> generalized DMP (8)."""

    diagram: object
    canonical: CanonicalSystem
    bank: DmpBank
    dmp: GeneralizedDmp
    projector: ConvexCombinationProjector


def build_generalized_diagram(
    primitives: PrimitiveSet,
    *,
    dt: float = DT,
    H: np.ndarray | None = None,
    kappa: float = DEFAULT_KAPPA,
) -> GeneralizedDiagram:
    """The implicit DS (8) as a diagram (phase, references, projector, DMP)."""
    builder = DiagramBuilder()
    canonical = builder.AddSystem(CanonicalSystem(duration=primitives.duration))
    bank = builder.AddSystem(DmpBank(primitives, dt=dt))
    builder.Connect(canonical.get_phase_output_port(), bank.get_phase_input_port())
    dmp, projector = GeneralizedDmp.AddToBuilder(builder, bank, H=H, kappa=kappa)
    return GeneralizedDiagram(builder.Build(), canonical, bank, dmp, projector)


def _t_end(t_end) -> float:
    return checks.real_number("t_end", t_end, minimum=0, what="seconds")


def _start_simulator(diagram, dmp: GeneralizedDmp, q0, qd0):
    """An initialised Simulator of ``diagram`` with ``dmp`` started at ``(q0, qd0)``.

    Returns:
        ``(simulator, root context, dmp context, q0 (F,), qd0 (F,))``; ``qd0`` defaults to 0.
    """
    sim = Simulator(diagram)
    root = sim.get_mutable_context()
    ctx = dmp.GetMyMutableContextFromRoot(root)
    F = dmp.n_dofs
    q0 = checks.real_array("q0", q0, shape=(F,))
    qd0 = np.zeros(F) if qd0 is None else checks.real_array("qd0", qd0, shape=(F,))
    dmp.set_state(ctx, q0, qd0)
    sim.Initialize()
    return sim, root, ctx, q0, qd0


def simulate_generalized(
    gd: GeneralizedDiagram,
    q0: np.ndarray,
    qd0: np.ndarray | None = None,
    *,
    t_end: float,
    pushes: tuple[Push, ...] = (),
    label: str = "",
) -> Run:
    """Run the implicit DS (8) with the Simulator from ``(q0, qd0)``, applying ``pushes``."""
    sim, root, ctx, q0, qd0 = _start_simulator(gd.diagram, gd.dmp, q0, qd0)
    F = gd.dmp.n_dofs
    pctx = gd.projector.GetMyContextFromRoot(root)
    push_at = {round(p.time / DT): p for p in pushes}
    K = round(_t_end(t_end) / gd.bank.references.dt)
    X = np.empty((K + 1, F, 2))
    ms = np.empty(K + 1)
    for k in range(K + 1):
        if k > 0:  # AdvanceTo(t) leaves x[k]; the update at t_k runs in the next call
            sim.AdvanceTo(k * gd.bank.references.dt)
        if k in push_at:
            X[k] = gd.dmp.get_state(ctx)
            p = push_at[k]
            if p.to_demo is not None:
                x = gd.bank.references.states(k)[k, :, p.to_demo, :]
            else:
                x = X[k] + np.column_stack([np.broadcast_to(p.dq, F), np.broadcast_to(p.dqd, F)])
            g = gd.dmp.goal(ctx)
            gd.dmp.set_state(ctx, x[:, 0] + g, x[:, 1])
        X[k] = gd.dmp.get_state(ctx)
        ms[k] = gd.projector.solve_ms(pctx)
    goal = gd.dmp.goal(ctx)
    return Run(
        label=label,
        start=np.r_[q0, qd0],
        times=np.arange(K + 1) * gd.bank.references.dt,
        positions=X[..., 0] + goal,
        velocities=X[..., 1].copy(),
        solve_ms=ms,
        status=np.zeros(K + 1, dtype=int),
        violation=np.zeros(K + 1),
        pushes=tuple(p.time for p in pushes),
    )


def run_fig8(*, t_end: float = 1.5) -> ScenarioResult:
    """Fig. 8: generalisation from new starts (a-c) and disturbance rejection (d)."""
    ps = fig8_primitives()
    gd = build_generalized_diagram(ps)
    goal = ps.goal
    x0 = ps.initial_states[0, :, :]  # (D, 2) in shifted, normalised-time coordinates
    tau = ps.duration
    runs = []
    for d in range(ps.n_demos):
        q, v = x0[d, 0] + goal[0], x0[d, 1] / tau
        runs.append(simulate_generalized(gd, [q], [v], t_end=t_end, label=f"demo {d + 1} start"))
    for label, q, v in [
        ("between", 1.0, 0.0),
        ("between", 0.55, 0.0),
        ("outside", 1.8, 0.0),
        ("outside", -0.3, 0.0),
        ("outside", 0.8, 3.0),
    ]:
        runs.append(simulate_generalized(gd, [q], [v], t_end=t_end, label=label))
    q1, v1 = x0[1, 0] + goal[0], x0[1, 1] / tau
    for label, push in [
        ("push: position", Push(0.25, dq=-0.35)),
        ("push: velocity", Push(0.25, dqd=2.5)),
        ("push: both, onto demo 1", Push(0.25, to_demo=0)),
    ]:
        runs.append(simulate_generalized(gd, [q1], [v1], t_end=t_end, pushes=(push,), label=label))
    curves = demo_curves(ps, t_end)
    return ScenarioResult("fig8", ps, goal, runs, curves, _extent(curves, goal))


# -- plots (the paper's style) ----------------------------------------------------------------


@dataclass
class MpcDiagram:
    """Canonical -> bank (window P) -> MPC controller <-> GeneralizedDmp (<-> extractor).

    ``extractor`` is None unless the diagram was built with ``paper_extractor=True``.
    """

    diagram: object
    canonical: CanonicalSystem
    bank: DmpBank
    dmp: GeneralizedDmp
    controller: DmpMpcController
    extractor: ObstacleConstraintExtractor | None
    mpc: DmpMpc


def build_mpc_diagram(
    primitives: PrimitiveSet,
    *,
    horizon: int,
    dt: float = DT,
    constraints: tuple[StateConstraint, ...] = (),
    obstacles: tuple[Polytope, ...] = (),
    duration: float | None = None,
    margin: float = 0.0,
    paper_extractor: bool = False,
    **mpc_options,
) -> MpcDiagram:
    """The MPC (14)/(15) closed around a GeneralizedDmp; obstacles through LP (16).

    Args:
        primitives: Learned primitives.
        horizon: Preview window P.
        dt: Control period (s).
        constraints: Fixed half-spaces with activity intervals (given to the core MPC).
        obstacles: Convex obstacles, given to the controller's core
            :class:`~drake_dmp.online.mpc.DmpMpc`: the ray cast (16) with goal-aware face
            choice, swept faces (the segments between samples are clear) and a re-check
            of every solved plan (:mod:`drake_dmp.online.mpc.faces`).
        duration: Motion duration τ (s) (default ``primitives.duration``).
        margin: Clearance of the obstacle constraints (default 0: the swept faces keep
            the continuous path clear without one).
        paper_extractor: Use the paper's extraction instead, an
            :class:`ObstacleConstraintExtractor` feeding the controller's ``constraints``
            port (the ray cast (16) alone: no swept faces, no goal-aware choice, no
            re-check; for comparison).
        **mpc_options: Further keyword options of :class:`drake_dmp.online.mpc.DmpMpc`
            (Table 3 defaults otherwise).
    """
    builder = DiagramBuilder()
    if duration is None:
        tau = primitives.duration
    else:
        tau = checks.real_number("duration", duration, minimum=0, strict=True, what="seconds")
    canonical = builder.AddSystem(CanonicalSystem(duration=tau))
    bank = builder.AddSystem(DmpBank(primitives, dt=dt, duration=tau, horizon=horizon))
    builder.Connect(canonical.get_phase_output_port(), bank.get_phase_input_port())
    dmp = builder.AddSystem(GeneralizedDmp(bank.references))
    extractor = None
    if obstacles and paper_extractor:
        extractor = builder.AddSystem(
            ObstacleConstraintExtractor(obstacles, dt=dt, horizon=horizon, margin=margin)
        )
        core = {"n_extra_constraints": len(obstacles)}
    else:
        core = {"obstacles": obstacles, "obstacle_margin": margin}  # (DmpMpc checks them)
    mpc = DmpMpc(
        primitives, dt=dt, horizon=horizon, references=bank.references,
        constraints=constraints, **core, **mpc_options,
    )  # fmt: skip
    controller = DmpMpcController.AddToBuilder(builder, mpc, bank, dmp, extractor=extractor)
    return MpcDiagram(builder.Build(), canonical, bank, dmp, controller, extractor, mpc)


def simulate_mpc(
    md: MpcDiagram,
    q0: np.ndarray,
    qd0: np.ndarray | None = None,
    *,
    t_end: float,
    label: str = "",
    snapshot_times: tuple[float, ...] = (),
    on_step: Callable[[int, Context, MpcStep | None], None] | None = None,
) -> tuple[Run, dict[float, np.ndarray]]:
    """Run the MPC diagram with the Simulator; returns the run and predicted windows.

    The predicted windows (P+1, F) of positions at ``snapshot_times`` are for the plot.
    ``on_step(k, root context, step)`` is called at every step k with the controller's
    :class:`~drake_dmp.online.mpc.MpcStep` (None on invalid input), e.g. to keep the
    inputs of the steps that fell back (``drake-dmp sweep`` re-solves them).
    """
    sim, root, ctx, q0, qd0 = _start_simulator(md.diagram, md.dmp, q0, qd0)
    cctx = md.controller.GetMyContextFromRoot(root)
    F = md.dmp.n_dofs
    dt = md.bank.references.dt
    K = round(_t_end(t_end) / dt)
    snaps = {round(t / dt): t for t in snapshot_times}
    X = np.empty((K + 1, F, 2))
    ms = np.zeros(K + 1)
    status = np.zeros(K + 1, dtype=int)
    rows: list[tuple[np.ndarray, np.ndarray] | None] = []
    windows = {}
    for k in range(K + 1):
        if k > 0:  # AdvanceTo(t) leaves x[k]; the update at t_k runs in the next call
            sim.AdvanceTo(k * dt)
        X[k] = md.dmp.get_state(ctx)
        st = md.controller.GetOutputPort("status").Eval(cctx)
        status[k] = int(st[0])
        ms[k] = md.controller.solve_ms(cctx)
        step = md.controller.step_result(cctx)
        rows.append(None if step is None else _first_rows(step))
        if on_step is not None:
            on_step(k, root, step)
        if k in snaps:
            pred = md.controller.GetOutputPort("predicted_states").Eval(cctx)
            windows[snaps[k]] = pred.reshape(-1, F, 2)[:, :, 0]
    goal = md.dmp.goal(ctx)
    positions = X[..., 0] + goal
    # violation of the constraints imposed on x[k] (planned at step k-1 for k)
    violation = np.zeros(K + 1)
    for k in range(1, K + 1):
        if rows[k - 1] is not None:
            h, e = rows[k - 1]
            if len(e):
                violation[k] = max(0.0, float(np.max(h @ positions[k] + e)))
    run = Run(
        label=label,
        start=np.r_[q0, qd0],
        times=np.arange(K + 1) * dt,
        positions=positions,
        velocities=X[..., 1].copy(),
        solve_ms=ms,
        status=status,
        violation=violation,
    )
    return run, windows


def _first_rows(step) -> tuple[np.ndarray, np.ndarray]:
    """Active constraint rows ``(h (C', F), e (C',))`` that the step imposed on x[k+1]."""
    act = step.constraint_active[0]
    return step.constraint_normals[0][act], step.constraint_offsets[0][act]


def _pack(scenario, primitives, runs, t_end, info) -> ScenarioResult:
    curves = demo_curves(primitives, t_end)
    return ScenarioResult(
        scenario, primitives, primitives.goal, runs, curves, _extent(curves, None), info
    )


#: fig10: the half-plane y >= 0.4 (it blocks the goal), active for t < 0.7 s.
FIG10_CONSTRAINT = StateConstraint(normal=np.array([0.0, -1.0]), offset=0.4, t_end=0.7)
FIG10_STARTS = ((-0.85, 0.55), (-0.45, 0.85))


def run_fig10(*, t_end: float = 1.5, starts=FIG10_STARTS) -> ScenarioResult:
    """Fig. 10: MPC with P = 10 under one half-plane constraint until t = 0.7 s."""
    ps = planar_primitives()
    md = build_mpc_diagram(ps, horizon=10, constraints=(FIG10_CONSTRAINT,))
    c = FIG10_CONSTRAINT
    runs, windows = [], {}
    for i, q0 in enumerate(starts):
        run, win = simulate_mpc(
            md, q0, t_end=t_end, label=f"start {i + 1}", snapshot_times=(0.2, 0.45, 0.7, 0.9)
        )
        active = run.times < c.t_end - 1e-9
        h = c.normal / np.linalg.norm(c.normal)
        e = c.offset / np.linalg.norm(c.normal)
        run.signed_distance = np.where(active, -(run.positions @ h + e), np.inf)
        runs.append(run)
        windows[i] = win
    info = {"constraint": c, "windows": windows, "horizon": 10}
    return _pack("fig10", ps, runs, t_end, info)


#: fig11: a convex pentagon between the demonstrations and the goal.
FIG11_OBSTACLE_VERTICES = np.array(
    [[-0.62, 0.22], [-0.42, 0.16], [-0.3, 0.32], [-0.42, 0.5], [-0.62, 0.44]]
)


def fig11_starts() -> np.ndarray:
    """Eight start positions around the demonstrations' starts."""
    angles = np.deg2rad(np.linspace(105.0, 175.0, 8))
    radii = np.array([1.0, 0.9, 1.1, 0.95, 1.05, 0.9, 1.0, 1.1])
    return np.column_stack([radii * np.cos(angles), radii * np.sin(angles)])


#: fig11 motion duration τ (s): the demonstrations' own. (With the sparse ``"daqp"``
#: backend the fastest start, 2.7 units/s near the corner, got DAQP exitflag -1 for a few
#: steps and penetrated 1 cm: numerical, from the badly scaled dynamics rows (λ̃ ~ 200
#: through B̄ ~ 5e-5), not a lack of look-ahead; the condensed fast path solves every step.)
FIG11_DURATION = 1.0
FIG11_MARGIN = 1e-4


def run_fig11(
    *,
    t_end: float | None = None,
    starts: np.ndarray | None = None,
    duration: float = FIG11_DURATION,
) -> ScenarioResult:
    """Fig. 11: MPC with P = 5, constraints from the ray cast (16), eight starts."""
    ps = planar_primitives()
    obstacle = Polytope.from_vertices_2d(FIG11_OBSTACLE_VERTICES)
    t_end = 1.5 * duration if t_end is None else t_end
    md = build_mpc_diagram(
        ps, horizon=5, obstacles=(obstacle,), duration=duration, margin=FIG11_MARGIN
    )
    runs = []
    for i, q0 in enumerate(fig11_starts() if starts is None else starts):
        run, _ = simulate_mpc(md, q0, t_end=t_end, label=f"start {i + 1}")
        run.signed_distance = obstacle.signed_distance(run.positions)
        runs.append(run)
    info = {"obstacle": obstacle, "horizon": 5, "duration": duration}
    return _pack("fig11", ps, runs, t_end, info)


def run_scenario(name: str) -> ScenarioResult:
    """Run ``fig8``, ``fig10`` or ``fig11``."""
    runners = {"fig8": run_fig8, "fig10": run_fig10, "fig11": run_fig11}
    if name not in SCENARIOS:
        raise ValueError(f"scenario must be one of {list(SCENARIOS)}; got {name!r}")
    return runners[name]()


def summary(result: ScenarioResult) -> dict:
    """The CLI's JSON: per run start, distances, violation and solve-time statistics.

    ``min_signed_distance`` is None when the scenario has no obstacle or constraint
    (fig8); ``final_goal_distance`` is in the task's units; ``extent`` is the diagonal of
    the demonstrations' bounding box (the 1 % criterion's reference length);
    ``fallback_steps`` counts the steps whose hard QP was not solved (statuses 1-3),
    ``blocked_steps`` the solved steps reported BLOCKED (status 5).
    """
    runs = []
    for r in result.runs:
        sd = r.signed_distance
        sd = (
            None
            if sd is None or not np.any(np.isfinite(sd))
            else float(np.min(sd[np.isfinite(sd)]))
        )
        ms = r.solve_ms[1:] if len(r.solve_ms) > 1 else r.solve_ms
        runs.append(
            {
                "label": r.label,
                "start": [float(v) for v in r.start],
                "min_signed_distance": sd,
                "final_goal_distance": float(np.linalg.norm(r.positions[-1] - result.goal)),
                "max_constraint_violation": float(np.max(r.violation))
                if r.violation is not None
                else 0.0,
                "solve_ms": {"median": float(np.median(ms)), "p95": float(np.percentile(ms, 95))},
                "fallback_steps": int(np.sum(np.isin(r.status, FALLBACK_CODES))),
                "blocked_steps": int(np.sum(r.status == STATUS_CODES[MpcStatus.BLOCKED])),
            }
        )
    return {
        "scenario": result.scenario,
        "extent": result.extent,
        "goal": [float(v) for v in result.goal],
        "runs": runs,
    }
