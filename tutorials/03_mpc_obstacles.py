# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 03 · DMP-based MPC with obstacles (Sec. 5.2-5.3, Fig. 10 and 11)
#
# The projector (10) of tutorial 02 looks at the current step only. The MPC of the paper
# looks P steps ahead and can bend the motion to satisfy state constraints:
#
# - the augmented system (11), $x[k+1] = \bar A x[k] + \bar B \mu[k]^T\gamma[k]$ with
#   $\mu = [u; 1]$ and $\gamma = [\lambda; \tilde\lambda]$, adds an auxiliary input
#   $\tilde\lambda$ that can push the state where no convex combination of the
#   demonstrations goes;
# - the residuals over the window are affine in the stacked inputs,
#   $\Delta X = [\bar A^0; \dots; \bar A^P] x[k] + Z\Gamma$ (12);
# - the QP (13)/(14) minimises $\|\Delta X\|_H^2 + \kappa l^T\lambda + \nu \sum \tilde\lambda^2$
#   per DoF (ν large, so $\tilde\lambda$ acts only when needed), subject to the simplex
#   constraints on λ and the polyhedral position constraints (15),
#   $H[k+p]^T q[k+p] + E[k+p] \le 0$, which couple the F DoF;
# - for an obstacle given by its faces, the ray cast LP (16) picks, from the planned
#   state at the end of the window, the face the motion heads for; that face becomes a
#   constraint (15) for that time step.
#
# Without an active constraint the MPC gives the same motion as the projector DS (8).
# All runs use F = 2 primitives learned from the same D = 6 minimum-jerk demonstrations
# (Sec. 6.3) and the paper's Table 3 parameters ($H = I$, κ = 1e-6, ν = 1e4), at 100 Hz.

# %%
import os

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Polygon
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_dmp.diagrams import obstacle_2d as o2
from drake_dmp.diagrams.obstacle_plots import PINK
from drake_dmp.online.generalization import generalize
from drake_dmp.online.mpc import DmpMpc, StateConstraint
from drake_dmp.online.obstacles import Polytope
from drake_dmp.systems import (
    CanonicalSystem,
    DmpBank,
    DmpMpcController,
    GeneralizedDmp,
)

# Under test the notebook runs a shorter version of itself.
FAST = os.environ.get("DRAKE_DMP_TUTORIAL_FAST", "") not in ("", "0")
DT = o2.DT  # 10 ms


primitives = o2.planar_primitives()  # F = 2 (x, y), D = 6, goal at the origin
print(f"F = {primitives.n_dofs}, D = {primitives.n_demos}, goal {primitives.goal.round(6)}")


def plane(ax, result, title):
    """Obstacle-space axes: pink demonstrations, goal star, dashed controller positions."""
    for _, q, _ in result.demos:
        ax.plot(q[:, 0], q[:, 1], color=PINK, lw=2.5, zorder=1)
    for r in result.runs:
        ax.plot(r.positions[:, 0], r.positions[:, 1], "k--", lw=1.3, zorder=3)
        ax.plot(*r.positions[0], "ko", ms=4)
    ax.plot(*result.goal, "k*", ms=10, zorder=5)
    ax.set(xlabel="x", ylabel="y", xlim=(-1.25, 0.25), ylim=(-0.15, 1.2), title=title)
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)


# %% [markdown]
# ## Fig. 10: one half-plane constraint, P = 10
#
# A `StateConstraint` is a half-plane $h^T q + e \le 0$ on the task positions with an
# activity interval. Fig. 10's constraint keeps $y \ge 0.4$ (it blocks the goal) until
# t = 0.7 s:

# %%
print(o2.FIG10_CONSTRAINT)
# the same by hand:
constraint = StateConstraint(normal=np.array([0.0, -1.0]), offset=0.4, t_end=0.7)

# %% [markdown]
# The numpy core `DmpMpc` runs the controller without Drake (`step` for one step, `run`
# for a closed-loop rollout of the discrete system (11)):

# %%
mpc = DmpMpc(primitives, dt=DT, horizon=10, constraints=(constraint,))
x0 = np.array([[-0.85, 0.0], [0.55, 0.0]])  # [[x, ẋ], [y, ẏ]]
rollout = mpc.run(x0, n_steps=100 if FAST else 150)
y = rollout.trajectory.positions[:, 1]
t = rollout.trajectory.times
print(
    f"min y while active: {y[t < 0.7].min():.6f} (bound 0.4); final position "
    f"{rollout.trajectory.positions[-1].round(4)}"
)
print(
    f"QP solve per step: median {np.median(rollout.solve_ms):.2f} ms; statuses "
    f"{sorted({s.value for s in rollout.statuses})}"
)

# %% [markdown]
# `diagrams/obstacle_2d.run_fig10` runs the same controller as a Drake diagram
# (`CanonicalSystem` -> `DmpBank` -> `DmpMpcController` <-> `GeneralizedDmp`) with the
# Simulator, from two starts, and keeps the predicted windows at a few instants
# (blue; each is P = 10 steps = 0.1 s ahead).

# %%
fig10 = o2.run_fig10(starts=o2.FIG10_STARTS[:1] if FAST else o2.FIG10_STARTS)
fig, (ax, axq) = plt.subplots(1, 2, figsize=(12, 4.8), gridspec_kw={"width_ratios": [1, 1.2]})
plane(ax, fig10, "(a) obstacle space")
ax.axhspan(-0.15, 0.4, color="0.85", zorder=0, label="forbidden for t < 0.7 s")
for i in range(len(fig10.runs)):
    for window in fig10.info["windows"][i].values():
        ax.plot(window[:, 0], window[:, 1], color="tab:blue", lw=1.5, zorder=4)
ax.legend(loc="upper right", fontsize=8)
for _, q, _ in fig10.demos:
    axq.plot(fig10.demos[0][0], q, color=PINK, lw=2.5)
for r in fig10.runs:
    axq.plot(r.times, r.positions[:, 0], "k--", lw=1.2)
    axq.plot(r.times, r.positions[:, 1], "k:", lw=1.2)
axq.axvspan(0.0, constraint.t_end, color="0.92", zorder=0)
axq.set(xlabel="t [s]", ylabel="q (x dashed, y dotted)", title="(b) positions")
axq.grid(alpha=0.3)
fig.suptitle("Fig. 10: MPC (14) with one half-plane constraint until 0.7 s, P = 10", fontsize=11)
fig.tight_layout()
for run in o2.summary(fig10)["runs"]:
    print(
        f"{run['label']}: max violation {run['max_constraint_violation']:.1e}, "
        f"final distance to goal {run['final_goal_distance']:.1e}, "
        f"solve median {run['solve_ms']['median']:.2f} ms"
    )

# %% [markdown]
# While the constraint is active the motion slides along $y = 0.4$; λ̃ carries it where
# the demonstrations (all heading for the blocked goal) cannot. At 0.7 s the constraint
# vanishes and the motion settles on the blend of the demonstrations again.
#
# ## Fig. 11: a polygon obstacle, constraints from the ray cast (16), P = 5
#
# `Polytope` holds a convex obstacle in H-representation (`from_vertices_2d`, `box`,
# `regular_polygon`). The controller's core `DmpMpc(obstacles=...)` casts the ray (16)
# from its predicted end of window at every step and constrains that step by the hit
# face; beyond the paper it imposes each face on the sample before it too (so the
# segments between samples are clear), replaces a face that cuts the goal off by another
# separating face, and re-checks every solved plan (`drake_dmp.online.mpc.faces`). The
# paper's `ObstacleConstraintExtractor` system (the ray cast alone, feeding the
# controller's `constraints` port) is `build_mpc_diagram(..., paper_extractor=True)`.
# `run_fig11` builds this diagram and runs it from
# several starts at the demonstrations' own duration (τ = `o2.FIG11_DURATION` s; with
# P = 5 and dt = 0.01 s the window sees 50 ms ahead).

# %%
starts = o2.fig11_starts()[::3] if FAST else o2.fig11_starts()
fig11 = o2.run_fig11(starts=starts)
obstacle = fig11.info["obstacle"]
fig, ax = plt.subplots(figsize=(6.5, 5.5))
plane(ax, fig11, f"Fig. 11: constraints by (16), P = 5, τ = {fig11.info['duration']:g} s")
ax.add_patch(Polygon(o2.FIG11_OBSTACLE_VERTICES, fc="0.75", ec="0.3", lw=1.5, zorder=2))
fig.tight_layout()
for run in o2.summary(fig11)["runs"]:
    print(
        f"{run['label']}: min signed distance {run['min_signed_distance']:.1e}, "
        f"final distance {run['final_goal_distance']:.1e}, "
        f"fallback steps {run['fallback_steps']}"
    )

# %% [markdown]
# ## Your own scenario: a moving obstacle and joint limits
#
# These are the few lines `build_mpc_diagram` runs. The obstacle is a box moving at
# constant velocity (`velocity=`; the ray is cast in the obstacle's frame and the face
# shifted to each step's time). Beyond the paper, `DmpMpc` takes position limits
# (F, 2) and velocity limits (F,) (symmetric) or (F, 2) as constraints on every predicted
# step, and `obstacle_margin`, a clearance added to every obstacle face.

# %%
P, TAU = 5, 1.5
moving = Polytope.box([-0.45, 0.55], [-0.3, 0.7], velocity=[-0.1, -0.2])
builder = DiagramBuilder()
canonical = builder.AddSystem(CanonicalSystem(duration=TAU))
bank = builder.AddSystem(DmpBank(primitives, dt=DT, duration=TAU, horizon=P))
builder.Connect(canonical.get_phase_output_port(), bank.get_phase_input_port())
dmp = builder.AddSystem(GeneralizedDmp(bank.references))
controller_core = DmpMpc(
    primitives,
    dt=DT,
    horizon=P,
    references=bank.references,  # the bank's table: same Ā, B̄, R[k], u[k]
    obstacles=[moving],
    obstacle_margin=1e-4,
    position_limits=[[-np.inf, np.inf], [-0.02, np.inf]],  # y >= -0.02
    velocity_limits=[0.9, 0.9],  # |ẋ|, |ẏ| <= 0.9 per second
)
controller = DmpMpcController.AddToBuilder(builder, controller_core, bank, dmp)
diagram = builder.Build()

# %% [markdown]
# Run it with the Simulator, reading the controller's `status` port at every step:
# element 0 says what produced the input (0 solved, 1 previous plan shifted, 2 softened
# constraints, 3 projector DS (8), 4 invalid input, 5 blocked: solved but no progress
# toward the goal while a constraint binds), element 1 the QP's status (0 solved,
# 2 infeasible, ...). See `drake_dmp.systems.mpc_controller` for the table.


# %%
def simulate(diagram, dmp, controller, q0, t_end, on_init=None):
    """Positions, velocities, statuses and solve times of one closed-loop run."""
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    dmp_context = dmp.GetMyMutableContextFromRoot(root)
    controller_context = controller.GetMyContextFromRoot(root)
    dmp.set_state(dmp_context, q0)
    simulator.Initialize()
    if on_init is not None:
        on_init(root)
    states, statuses, ms = [], [], []
    for k in range(round(t_end / DT) + 1):
        if k > 0:  # after AdvanceTo(k dt) the state is x[k]
            simulator.AdvanceTo(k * DT)
        states.append(dmp.GetOutputPort("task_state").Eval(dmp_context).reshape(2, 2))
        statuses.append(controller.GetOutputPort("status").Eval(controller_context).copy())
        ms.append(controller.solve_ms(controller_context))
    X = np.array(states)
    return np.arange(len(X)) * DT, X[..., 0], X[..., 1], np.array(statuses), np.array(ms)


t, q, qd, status, ms = simulate(
    diagram, dmp, controller, [-0.7, 0.7], t_end=(1.0 if FAST else 1.5) * TAU
)
distance = np.array([moving.at_time(tk).signed_distance(qk) for tk, qk in zip(t, q, strict=True)])
print(f"min signed distance to the moving box {distance.min():.1e}; max |q̇| {np.abs(qd).max(0)}")
print(
    f"status codes seen: {np.unique(status[:, 0]).astype(int)}; "
    f"solve median {np.median(ms[1:]):.2f} ms; final position {q[-1].round(4)}"
)

fig, (ax, axv) = plt.subplots(1, 2, figsize=(12, 4.8))
free = generalize(primitives, np.array([-0.7, 0.7]), duration=TAU, t_end=t[-1])
ax.plot(*free.trajectory.positions.T, color=PINK, lw=2.5, label="DS (8), no obstacle")
ax.plot(*q.T, "k--", lw=1.3, label="MPC")
for tk in np.linspace(0.0, 0.8 * TAU, 5):
    box = moving.at_time(tk)
    k = round(tk / DT)
    lo, hi = -box.offsets[2:], box.offsets[:2]  # box faces [+x, +y, -x, -y]
    ax.add_patch(plt.Rectangle(lo, *(hi - lo), fc="0.6", alpha=0.25 + 0.15 * tk, ec="0.3"))
    ax.plot(*q[k], "ko", ms=4)
    ax.text(*hi, f"{tk:.1f} s", fontsize=7)
ax.set(xlabel="x", ylabel="y", title="a box moving down-left; dots: the state at those times")
ax.set_aspect("equal")
ax.legend(fontsize=8)
ax.grid(alpha=0.3)
axv.plot(free.trajectory.times, free.trajectory.velocities, color=PINK, lw=2.5)
axv.plot(t, qd, "k--", lw=1.2)
axv.axhline(0.9, color="0.4", lw=1)
axv.axhline(-0.9, color="0.4", lw=1)
axv.set(xlabel="t [s]", ylabel="q̇ (pink: DS (8), dashed: MPC)", title="velocity limits ±0.9")
axv.grid(alpha=0.3)
fig.tight_layout()

# %% [markdown]
# ## Fault case: start inside an obstacle
#
# A start inside an obstacle has no feasible plan that keeps it outside at once. With the
# paper's extractor its `inside` port flags the obstacle; the ray cast returns ξ = 0 and the nearest
# face, and the controller pushes the state out through that face; no NaN and no
# exception reach the Simulator. The status port tells what happened at every step.
# While inside, the hard QP is infeasible and the softened QP (status 2) moves the state
# out through the face over a few steps; then the hard QP (status 0) takes over.

# %%
md = o2.build_mpc_diagram(
    primitives,
    horizon=5,
    obstacles=(obstacle,),
    duration=o2.FIG11_DURATION,
    margin=1e-4,
    paper_extractor=True,
)
inside = md.extractor.GetOutputPort("inside")
show = lambda root: print("inside:", inside.Eval(md.extractor.GetMyContextFromRoot(root)))  # noqa: E731
t_end = 0.3 if FAST else 1.5 * o2.FIG11_DURATION
_, q_in, _, status_in, _ = simulate(md.diagram, md.dmp, md.controller, [-0.46, 0.33], t_end, show)
sd = obstacle.signed_distance(q_in)
print("signed distance of the first steps:", sd[:5].round(4))
speed = np.linalg.norm(np.diff(q_in, axis=0), axis=1) / DT
peak = np.linalg.norm(fig11.runs[0].velocities, axis=1).max()
print(f"speed while leaving: {speed[:3].round(1)} units/s; a fig11 run peaks at {peak:.1f}")
print(
    "status codes [step 0..9]:",
    status_in[:10, 0].astype(int),
    "; positions finite:",
    bool(np.all(np.isfinite(q_in))),
)

# %% [markdown]
# Contradictory constraints (x ≤ -0.8 and x ≥ -0.6 at once) make every QP infeasible: the
# controller falls back (status 1: the previous plan shifted, 2: the constraints
# softened, 3: the projector DS) and keeps running.

# %%
contradictory = (
    StateConstraint(normal=[1.0, 0.0], offset=0.8),  # x <= -0.8
    StateConstraint(normal=[-1.0, 0.0], offset=-0.6),  # x >= -0.6
)
md_bad = o2.build_mpc_diagram(primitives, horizon=5, constraints=contradictory)
bad, _ = o2.simulate_mpc(md_bad, [-0.9, 0.5], t_end=0.1)
codes, counts = np.unique(bad.status, return_counts=True)
print("status code: steps", dict(zip(codes.tolist(), counts.tolist(), strict=True)))
print("positions finite:", bool(np.all(np.isfinite(bad.positions))))

fig, ax = plt.subplots(figsize=(6.5, 5.5))
for _, qd_, _ in fig11.demos:
    ax.plot(qd_[:, 0], qd_[:, 1], color=PINK, lw=2.5, zorder=1)
ax.add_patch(Polygon(o2.FIG11_OBSTACLE_VERTICES, fc="0.75", ec="0.3", lw=1.5, zorder=2))
ax.plot(*q_in.T, "k--", lw=1.3, zorder=3)
ax.plot(*q_in[0], "ro", ms=5, zorder=4, label="start inside")
ax.set(xlabel="x", ylabel="y", title="fault: start inside the obstacle")
ax.set_aspect("equal")
ax.legend(fontsize=8)
ax.grid(alpha=0.3)
fig.tight_layout()

# %% [markdown]
# `drake-dmp obstacle --scenario fig10|fig11 --png FILE --json FILE` regenerates the
# paper's figures with their JSON summaries, and `drake-dmp bench mpc` measures the
# per-step latency of the fast backend against Drake's `MathematicalProgram` path.
