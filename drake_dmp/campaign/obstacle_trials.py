"""``obstacle_2d`` trials: random convex polygons on the planar demonstrations' paths.

One trial (from its seed alone, :func:`~drake_dmp.online.mpc.scenarios.sample_scenario`,
the generator the stress runs share): 1-3 convex polygons, each the hull of random points
around a point of a random demonstration's path (a moving one arrives there when that
demonstration does), a start outside them, a horizon P; then the MPC diagram of
``drake-dmp obstacle`` (:func:`drake_dmp.diagrams.obstacle_2d.build_mpc_diagram`, the
ray cast (16) in the core MPC) runs from that start and :func:`run` measures the row:

- the figures of ``drake-dmp obstacle`` (:func:`drake_dmp.diagrams.obstacle_2d.summary`);
- status counts per step (one column per :class:`~drake_dmp.online.mpc.MpcStatus`);
- NaN; penetration depth at samples and along the straight segments between them
  (:mod:`drake_dmp.campaign.geometry`), counted above its ``PENETRATION_TOL`` (1e-6);
- every fallback step re-solved by :func:`~drake_dmp.campaign.feasibility.hard_step_feasibility`
  (a feasible one is a *false infeasible*);
- whether the goal was reached, whether a free path existed (occupancy grid with the
  obstacles where they are at the end), and whether a ``BLOCKED`` status was reported;
  the final speed, and whether a run that missed was still arriving (its distance to the
  goal fell by more than the controller's ``blocked_progress`` over its last
  ``blocked_time``: not stuck, too slow for ``t_end``, so not BLOCKED either).
"""

from __future__ import annotations

import numpy as np
import pyarrow as pa

from drake_dmp.campaign.config import Obstacle2dParams
from drake_dmp.campaign.feasibility import hard_step_feasibility
from drake_dmp.campaign.geometry import (
    PENETRATION_TOL,
    free_path,
    polygon_signed_distance,
    sample_depths,
    segment_depths,
)
from drake_dmp.diagrams.obstacle_2d import (
    Run,
    ScenarioResult,
    build_mpc_diagram,
    simulate_mpc,
    summary,
)
from drake_dmp.online.mpc import MpcStatus
from drake_dmp.online.mpc.scenarios import Scenario, family_paths, sample_scenario
from drake_dmp.systems.status import INVALID_INPUT, STATUS_CODES

#: Statuses whose steps are re-solved (the hard QP was not solved).
FALLBACKS = tuple(s for s in MpcStatus if s.name.startswith("FALLBACK"))
#: Status column names by the controller's status code (one per MpcStatus, invalid input).
STATUS_NAMES = {code: status.value for status, code in STATUS_CODES.items()} | {
    INVALID_INPUT: "invalid_input"
}
RESOLVE_COLUMNS = (
    "resolved_steps",
    "false_infeasible_steps",
    "confirmed_infeasible_steps",
    "unverified_steps",
    "failed_resolves",
    "false_infeasible_max_aux",
)

_I, _F, _B, _S = pa.int64(), pa.float64(), pa.bool_(), pa.string()
#: The kind's columns of the table (inputs, figures, counts, outcomes), in order.
COLUMNS: dict[str, pa.DataType] = {
    "horizon": _I,
    "n_obstacles": _I,
    "n_moving": _I,
    "start_x": _F,
    "start_y": _F,
    "obstacles": _S,
    "duration": _F,
    "t_end": _F,
    "min_signed_distance": _F,
    "final_goal_distance": _F,
    "max_constraint_violation": _F,
    "fallback_steps": _I,
    "wall_solve_ms_median": _F,
    "wall_solve_ms_p95": _F,
    **{f"steps_{name}": _I for _, name in sorted(STATUS_NAMES.items())},
    "has_nan": _B,
    "start_outside": _B,
    "max_depth_samples": _F,
    "n_penetrating_samples": _I,
    "max_depth_between": _F,
    "n_clipping_segments": _I,
    **dict.fromkeys(RESOLVE_COLUMNS[:-1], _I),
    RESOLVE_COLUMNS[-1]: _F,
    "reached": _B,
    "free_path": _B,
    "blocked_reported": _B,
    "missed_free_path": _B,
    "unreported_block": _B,
    "final_speed": _F,
    "arriving": _B,
    "success": _B,
}


def simulate(params: Obstacle2dParams, seed: int):
    """Draw and simulate the trial of ``seed``: ``(scenario, diagram, run, fallback recorder)``."""
    scenario = sample_scenario(params, seed)
    options = {} if params.margin is None else {"margin": params.margin}
    if params.clusters:
        options["clusters"] = True
    md = build_mpc_diagram(
        scenario.primitives, horizon=scenario.horizon, obstacles=scenario.polytopes(),
        duration=scenario.duration, **options,
    )  # fmt: skip
    recorder = FallbackRecorder(md)
    run, _ = simulate_mpc(
        md, scenario.start, scenario.start_velocity, t_end=scenario.t_end, on_step=recorder
    )
    return scenario, md, run, recorder


def run(params: Obstacle2dParams, seed: int) -> dict:
    """Simulate the trial of ``seed`` and measure its row (see the module docstring)."""
    scenario, md, motion, recorder = simulate(params, seed)
    obstacles = scenario.polytopes()
    ps = scenario.primitives
    row = _inputs(scenario)
    row.update(_figures(motion, scenario))
    row.update(_penetrations(motion, obstacles))
    row.update(resolve_fallbacks(md, motion, recorder.steps if params.resolve_fallbacks else None))
    _, extent = family_paths(scenario.family)
    reached = row["final_goal_distance"] <= params.goal_tolerance * extent
    free = free_path(
        scenario.start, ps.goal, list(scenario.polygons), scenario.t_end, cell=params.grid
    )
    blocked = any(row[f"steps_{n}"] > 0 for n in STATUS_NAMES.values() if "blocked" in n)
    d = np.linalg.norm(motion.positions - ps.goal, axis=1)
    back = min(md.mpc.blocked_steps, len(d) - 1)
    row.update(
        reached=bool(reached),
        free_path=free,
        blocked_reported=blocked,
        missed_free_path=bool(free and not reached),
        unreported_block=bool(free and not reached and not blocked),
        final_speed=float(np.linalg.norm(motion.velocities[-1])),
        arriving=bool(not reached and d[-1 - back] - d[-1] > md.mpc.blocked_progress),
        success=bool(reached and not row["has_nan"] and row["n_penetrating_samples"] == 0),
    )
    return row


def _inputs(scenario: Scenario) -> dict:
    return {
        "horizon": scenario.horizon,
        "n_obstacles": len(scenario.polygons),
        "n_moving": sum(bool(np.any(v != 0)) for _, v in scenario.polygons),
        "start_x": float(scenario.start[0]),
        "start_y": float(scenario.start[1]),
        "obstacles": scenario.to_json(),
        "duration": scenario.duration,
        "t_end": scenario.t_end,
    }


def _figures(run: Run, scenario: Scenario) -> dict:
    """``drake-dmp obstacle``'s per-run figures, status counts and NaN."""
    sd = np.full(len(run.times), np.inf)
    for vertices, velocity in scenario.polygons:
        moved = run.positions - run.times[:, None] * velocity
        sd = np.minimum(sd, polygon_signed_distance(vertices, moved))
    run.signed_distance = sd
    ps = scenario.primitives
    extent = family_paths(scenario.family)[1]
    result = ScenarioResult("obstacle_2d", ps, ps.goal, [run], [], extent)
    figures = summary(result)["runs"][0]
    codes = run.status.astype(int)
    return {
        "min_signed_distance": figures["min_signed_distance"],
        "final_goal_distance": figures["final_goal_distance"],
        "max_constraint_violation": figures["max_constraint_violation"],
        "fallback_steps": figures["fallback_steps"],
        "wall_solve_ms_median": figures["solve_ms"]["median"],
        "wall_solve_ms_p95": figures["solve_ms"]["p95"],
        **{f"steps_{name}": int(np.sum(codes == c)) for c, name in sorted(STATUS_NAMES.items())},
        "has_nan": bool(
            not (np.all(np.isfinite(run.positions)) and np.all(np.isfinite(run.velocities)))
        ),
    }


def _penetrations(run: Run, obstacles) -> dict:
    at = np.zeros(len(run.times))
    between = np.zeros(len(run.times) - 1)
    for ob in obstacles:
        at = np.maximum(at, sample_depths(ob, run.positions, run.times))
        between = np.maximum(between, segment_depths(ob, run.positions, run.times))
    hit = at > PENETRATION_TOL
    clipping = (between > PENETRATION_TOL) & ~hit[:-1] & ~hit[1:]
    return {
        "start_outside": bool(at[0] <= 0.0),
        "max_depth_samples": float(max(at.max(), 0.0)),
        "n_penetrating_samples": int(hit.sum()),
        "max_depth_between": float(max(between.max(), 0.0)),
        "n_clipping_segments": int(clipping.sum()),
    }


class FallbackRecorder:
    """``on_step`` of :func:`~drake_dmp.diagrams.obstacle_2d.simulate_mpc`: keeps fallbacks.

    ``steps`` collects ``(k, MpcStep, R, u)`` of every step whose status is a fallback,
    with the reference and forcing windows the controller was given.
    """

    def __init__(self, md) -> None:
        self.md = md
        self.steps: list[tuple] = []

    def __call__(self, k: int, context, step) -> None:
        """Keep step k if it fell back."""
        if step is not None and step.status in FALLBACKS:
            bank = self.md.bank
            sub = bank.GetMyContextFromRoot(context)
            R = bank.GetOutputPort("reference_window").Eval(sub)
            u = bank.GetOutputPort("forcing_window").Eval(sub)
            self.steps.append((k, step, R, u))


def resolve_fallbacks(md, run: Run, fallbacks: list | None) -> dict:
    """Re-solve each fallback step's hard QP with Clarabel (independent formulation).

    ``fallbacks`` None (re-solving switched off): the columns are null.
    """
    if fallbacks is None:
        return dict.fromkeys(RESOLVE_COLUMNS)
    verdicts = {"feasible": 0, "infeasible": 0, "unverified": 0, "failed": 0}
    needed = 0.0
    mpc = md.mpc
    ref = mpc.references
    F, P, D = mpc.F, mpc.P, mpc.D
    for k, step, R, u in fallbacks:
        x = np.column_stack([run.positions[k], run.velocities[k]])
        answer = hard_step_feasibility(
            ref.A_d, ref.B_d, x, R.reshape(P + 1, F, D, 2), u.reshape(P + 1, F, D), mpc.goal,
            step.constraint_normals, step.constraint_offsets, step.constraint_active,
            position_limits=mpc.position_limits, velocity_limits=mpc.velocity_limits,
        )  # fmt: skip
        verdicts[answer.verdict] += 1
        if answer.verdict == "feasible":
            needed = max(needed, answer.max_aux)
    return {
        "resolved_steps": len(fallbacks),  # keys: RESOLVE_COLUMNS
        "false_infeasible_steps": verdicts["feasible"],
        "confirmed_infeasible_steps": verdicts["infeasible"],
        "unverified_steps": verdicts["unverified"],
        "failed_resolves": verdicts["failed"],
        "false_infeasible_max_aux": float(needed),
    }


def plot_trial(params: Obstacle2dParams, seed: int, path: str) -> None:
    """Draw the trial of ``seed`` (PNG).

    Demonstrations, the obstacles at t = 0 (and, dashed, at the end when they move), the
    controller's path, the start and the goal.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    scenario, _, run, _ = simulate(params, seed)
    fig, ax = plt.subplots(figsize=(7, 6))
    for q in family_paths(scenario.family)[0]:
        ax.plot(q[:, 0], q[:, 1], color="#f4a6c6", lw=2.5, zorder=1)
    for vertices, velocity in scenario.polygons:
        ax.add_patch(Polygon(vertices, closed=True, fc="0.75", ec="0.3", zorder=2))
        if np.any(velocity != 0):
            end = vertices + scenario.t_end * velocity
            ax.add_patch(Polygon(end, closed=True, fill=False, ec="0.3", ls="--", zorder=2))
            c = vertices.mean(axis=0)
            ax.annotate("", c + scenario.t_end * velocity, c, arrowprops={"arrowstyle": "->"})
    ax.plot(run.positions[:, 0], run.positions[:, 1], "k.--", lw=1, ms=2, zorder=3)
    ax.plot(*scenario.start, "ko", ms=5)
    ax.plot(*scenario.primitives.goal, "k*", ms=10)
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_title(f"obstacle_2d trial (seed {seed}), P = {scenario.horizon}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
