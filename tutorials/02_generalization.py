# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 02 · Generalisation by convex combination (Sec. 5.1, Fig. 4 and 8)
#
# Tutorial 01 learned D dynamical systems per degree of freedom (DoF), one per
# demonstration, sharing one basis. This tutorial combines them online into one motion
# that starts anywhere in the state space (Krug & Dimitrov 2015, Sec. 5.1):
#
# - the **reference states** $R[k] = [x_1[k], \dots, x_D[k]]$ (7) are the states of the D
#   learned systems at time $t_k$, each integrated from its own demonstration's start;
# - the **implicit DS** (8) drives the state $x = [q, \dot q]$ with a convex combination
#   of the D forcing terms, $\dot x = A x + B\, u[k]^T \lambda[k]$;
# - the weights $\lambda[k]$ solve the **projector QP** (10) at every step: project $x[k]$
#   onto the convex hull of the columns of $R[k]$, minimising the residual
#   $\Delta x[k] = x[k] - R[k]\lambda[k]$ (9), with $1^T\lambda = 1$, $\lambda \ge 0$ and a
#   small tie-breaking term $\kappa\, l^T\lambda$.
#
# One DoF throughout (the paper's middle-finger MCP joint, here synthetic), states in
# shifted coordinates $q - g$ (goal $g$), velocities per second, control period 10 ms.

# %%
import os

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Polygon
from scipy.spatial import ConvexHull

import drake_dmp
from drake_dmp.demonstrations.recordings import DemonstrationSet
from drake_dmp.demonstrations.synthetic import minimum_jerk_set
from drake_dmp.diagrams import obstacle_2d as o2
from drake_dmp.diagrams.obstacle_plots import PINK
from drake_dmp.online.generalization import generalize, generalized_step
from drake_dmp.online.projector import project
from drake_dmp.online.references import ReferenceTable

# Under test the notebook runs a shorter version of itself.
FAST = os.environ.get("DRAKE_DMP_TUTORIAL_FAST", "") not in ("", "0")
DT = 0.01  # control period (s): the paper's 100 Hz


# %% [markdown]
# ## Four demonstrations of one joint
#
# As in the paper's Fig. 8, two grasps start from a closed hand and two from an open
# one. They are minimum-jerk motions to the same goal (0.8 rad); each pair passes through
# its own via point, so the demonstrations differ in shape and not only in amplitude
# (without via points all minimum-jerk motions are scaled copies of each other, and the
# reference states of one instant would lie on a line instead of spanning an area).

# %%
closed = minimum_jerk_set([[1.5], [1.3]], [0.8], duration=1.0, via_points=[[1.0]], via_times=[0.35])
opened = minimum_jerk_set([[0.0], [0.25]], [0.8], duration=1.0, via_points=[[0.2]], via_times=[0.5])
demos = DemonstrationSet([*closed, *opened], dof_names=["MCP"])
primitives = drake_dmp.learn(demos, 5, progress=False)
goal = primitives.goal
print(f"F = {primitives.n_dofs} DoF, D = {primitives.n_demos} demonstrations, N = 5 basis")
print(f"goal {goal} rad, duration tau = {primitives.duration:.3f} s")

# %% [markdown]
# ## Reference states R[k] and the convex hull (Fig. 4)
#
# `ReferenceTable` integrates every learned system once with the exact zero-order hold
# of (2), $x_d[k+1] = \bar A x_d[k] + \bar B u_d[k]$, and stores $R[k]$ and $u[k]$. At the
# start all references rest, so their hull is a segment on the $q$ axis; during the
# motion it is a polygon in the phase plane $(q, \dot q)$.
#
# `project` solves (10) exactly. Below, a state from outside the demonstrations is
# projected onto the hull at a few instants: the blue cross is $R[k]\lambda[k]$, the
# arrow the residual $\Delta x$.

# %%
table = ReferenceTable(primitives, dt=DT)
K_END = round(1.5 * primitives.duration / DT)
R_all = table.states(K_END)  # (K+1, F, D, 2), shifted positions
T_END = K_END * DT
outside = generalize(primitives, [1.8], t_end=T_END)  # a start above all demonstrations
between = generalize(primitives, [1.0], t_end=T_END)  # between closed- and open-hand starts

instants = (0.15, 0.35) if FAST else (0.1, 0.25, 0.4, 0.6)
fig, axes = plt.subplots(1, len(instants), figsize=(3.6 * len(instants), 3.4))
for ax, t in zip(axes, instants, strict=True):
    k = round(t / DT)
    R = R_all[k, 0]  # (D, 2) reference states of the one DoF
    for d in range(primitives.n_demos):  # the reference trajectories, faint
        ax.plot(R_all[:, 0, d, 0] + goal[0], R_all[:, 0, d, 1], color=PINK, lw=1, alpha=0.5)
    hull = ConvexHull(R)
    ax.add_patch(Polygon(R[hull.vertices] + [goal[0], 0], fc=PINK, ec=PINK, alpha=0.6))
    ax.plot(R[:, 0] + goal[0], R[:, 1], "o", color="C3", ms=4, label="$R[k]$")
    for run, name in ((outside, "outside"), (between, "inside")):
        x = run.states[k, 0]
        p = project(x, R, kappa=1e-6)
        proj = x - p.residual[0]
        ax.plot(x[0] + goal[0], x[1], "ko", ms=4, label="x[k]" if name == "inside" else None)
        ax.plot(
            proj[0] + goal[0],
            proj[1],
            "x",
            color="C0",
            ms=9,
            mew=2,
            label="R[k] λ[k]" if name == "inside" else None,
        )
        if np.linalg.norm(p.residual) > 1e-6:
            ax.annotate(
                "",
                xy=(proj[0] + goal[0], proj[1]),
                xytext=(x[0] + goal[0], x[1]),
                arrowprops={"arrowstyle": "->", "color": "0.3"},
            )
        print(
            f"t = {t:.2f} s, {name:>7}: lambda = {p.weights[0].round(3)}, |dx| = "
            f"{np.linalg.norm(p.residual):.2e}"
        )
    ax.set(title=f"t = {t:g} s", xlabel="q [rad]")
axes[0].set_ylabel("q̇ [rad/s]")
axes[0].legend(fontsize=8, loc="lower left")
fig.suptitle("Fig. 4: hull of R[k] (pink), states (black), projections (blue x)", fontsize=11)
fig.tight_layout()

# %% [markdown]
# ## Proposition 1: the residual decays with Ā
#
# Because $\lambda[k]$ is held over the step and the references obey the same discrete
# dynamics, $x[k+1] - R[k+1]\lambda[k] = \bar A\, \Delta x[k]$ exactly. Inside the hull the
# residual is zero and stays zero (the state is a convex combination of the references);
# outside it decays with the transformation system's own dynamics (the matrix $A$ of (2),
# $\alpha = -132.5$, $\beta = -23$). `GeneralizationResult` keeps $x[k]$, $\lambda[k]$ and
# $\Delta x[k]$, so both claims can be checked on the run started outside:

# %%
K = len(outside.states) - 1
R_run = table.states(K)
lhs = outside.states[1:] - np.einsum("kfd,kfdi->kfi", outside.weights[:-1], R_run[1:])
rhs = outside.residuals[:-1] @ table.A_d.T
print(f"max |x[k+1] - R[k+1] lambda[k] - A_d dx[k]| = {np.abs(lhs - rhs).max():.1e}")
between_exact = generalize(primitives, [1.0], t_end=T_END, kappa=0.0)
print(
    f"max |dx| from the start inside the hull: {np.abs(between_exact.residuals).max():.1e} "
    f"with kappa = 0, {np.abs(between.residuals).max():.1e} with kappa = 1e-6"
)
assert np.abs(lhs - rhs).max() < 1e-12  # "exactly" (rounding only)
assert np.abs(between_exact.residuals).max() < 1e-6  # zero to the QP tolerance (outside: ~1)

decay = np.array(
    [np.linalg.matrix_power(table.A_d, k) @ outside.residuals[0, 0] for k in range(K + 1)]
)
t = outside.trajectory.times
fig, axes = plt.subplots(1, 2, figsize=(10, 3.2))
for i, (ax, name) in enumerate(
    zip(axes, ("position residual [rad]", "velocity residual [rad/s]"), strict=True)
):
    ax.plot(t, outside.residuals[:, 0, i], color="C0", lw=3, alpha=0.5, label="Δx[k] of the run")
    ax.plot(t, decay[:, i], "k--", lw=1.2, label="Ā^k Δx[0]")
    ax.set(xlabel="t [s]", ylabel=name)
    ax.grid(alpha=0.3)
axes[0].legend(fontsize=8)
fig.tight_layout()

# %% [markdown]
# Until about 0.5 s the projection stays on the same hull vertex (demonstration 1), so
# the residual is exactly $\bar A^k \Delta x[0]$; then the state reaches the hull and the
# residual drops to zero. (The velocity part grows at first: the transformation system
# pulls the position residual in, which takes velocity.)
#
# ## Generalisation from new starts (Fig. 8 a-c), numpy core
#
# `drake_dmp.generalize(primitives, q0, qd0)` runs (8) with the projector (10) from any start and
# returns the trajectory (goal added back) with the histories of λ and Δx. Starts on the
# demonstrations reproduce them; starts between them blend their neighbours with constant
# weights; starts outside are attracted to the hull with the dynamics of A.

# %%
STARTS = [  # (label, q0 [rad], qd0 [rad/s])
    ("between", 1.0, 0.0),
    ("between", 0.55, 0.0),
    ("outside", 1.8, 0.0),
    ("outside", -0.3, 0.0),
    ("outside", 0.8, 3.0),
]
if FAST:
    STARTS = STARTS[::2]
x0 = table.states(0)[0, 0]  # (D, 2): the demonstrations' own starts
starts = [(f"demo {d + 1}", x0[d, 0] + goal[0], x0[d, 1]) for d in range(primitives.n_demos)]
starts += STARTS
runs = {
    f"{label}, q0 = {q0:.2f}": generalize(primitives, [q0], [qd0], t_end=T_END)
    for label, q0, qd0 in starts
}
demo_curves = [
    primitives.reproduce(d, times=outside.trajectory.times) for d in range(primitives.n_demos)
]


def fig8_axes(axes, curves, pushes=()):
    """Position, velocity and phase-plane panels: pink demonstrations, dashed runs."""
    ax_q, ax_v, ax_p = axes
    for c in demo_curves:
        ax_q.plot(c.times, c.positions[:, 0], color=PINK, lw=2.5)
        ax_v.plot(c.times, c.velocities[:, 0], color=PINK, lw=2.5)
        ax_p.plot(c.positions[:, 0], c.velocities[:, 0], color=PINK, lw=2.5)
    for t, q, v in curves:
        ax_q.plot(t, q, "k--", lw=1.2)
        ax_v.plot(t, v, "k--", lw=1.2)
        ax_p.plot(q, v, "k--", lw=1.2)
        ax_p.plot(q[0], v[0], "ko", ms=3)
        for tp in pushes:
            k = round(tp / DT)
            ax_q.plot(t[k], q[k], "kx", ms=7)
            ax_v.plot(t[k], v[k], "kx", ms=7)
            ax_p.plot(q[k], v[k], "kx", ms=7)
    ax_q.set(xlabel="t [s]", ylabel="q [rad]")
    ax_v.set(xlabel="t [s]", ylabel="q̇ [rad/s]")
    ax_p.set(xlabel="q [rad]", ylabel="q̇ [rad/s]")
    for ax in axes:
        ax.grid(alpha=0.3)


fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
fig8_axes(
    axes,
    [
        (r.trajectory.times, r.trajectory.positions[:, 0], r.trajectory.velocities[:, 0])
        for r in runs.values()
    ],
)
for ax, title in zip(axes, ("(a) position", "(b) velocity", "(c) phase plane"), strict=True):
    ax.set_title(title, fontsize=10)
fig.suptitle("Fig. 8 (a-c): DS (8) from new starts (numpy core)", fontsize=11)
fig.tight_layout()
for name, r in runs.items():
    print(
        f"{name:>14}: final error {abs(r.trajectory.positions[-1, 0] - goal[0]):.1e} rad, "
        f"lambda[0] = {r.weights[0, 0].round(2)}"
    )
    assert abs(r.trajectory.positions[-1, 0] - goal[0]) < 1e-3  # every start reaches the goal
for d in range(primitives.n_demos):  # a start on a demonstration reproduces it
    assert np.argmax(list(runs.values())[d].weights[0, 0]) == d

# %% [markdown]
# For a start inside the hull the state stays a convex combination of the references, but
# the weights themselves need not stay constant: with D = 4 references in the plane a
# point has many convex representations, and (10) re-picks one every step (κ prefers
# near references). With κ = 1e-6 the tie-break costs a residual of order 1e-5 (printed
# above); κ = 0 keeps it at rounding level.

# %%
fig, ax = plt.subplots(figsize=(6, 2.8))
r = runs["between, q0 = 1.00"]
for d in range(primitives.n_demos):
    ax.plot(r.trajectory.times, r.weights[:, 0, d], label=f"λ_{d + 1}")
ax.set(xlabel="t [s]", ylabel="λ", title="weights of the start q0 = 1.0 rad", ylim=(-0.05, 1.05))
ax.legend(fontsize=8, ncol=4)
fig.tight_layout()

# %% [markdown]
# ## Disturbance rejection (Fig. 8 d), numpy core
#
# `generalize` runs from one start without interruption. To push the state during the
# motion, step (8) yourself with `generalized_step` on the same `ReferenceTable`: it
# solves (10) and applies one zero-order-hold step. The motion starts at demonstration 2's
# initial state and is pushed at 0.25 s in position, in velocity, and onto demonstration
# 1's reference state (a push in both). After the push, (10) picks new weights at the next
# step and the motion continues as a blend of the references it now lies between.

# %%
T_PUSH = 0.25
K_PUSH = round(T_PUSH / DT)
x_demo2 = table.states(0)[0, :, 1]  # (F, 2) demonstration 2's start
U_all = table.inputs(K_END)  # (K+1, F, D) forcing values held over each step
PUSHES = [
    ("position", lambda x, k: x + np.array([[-0.35, 0.0]])),
    ("velocity", lambda x, k: x + np.array([[0.0, 2.5]])),
    ("onto demo 1", lambda x, k: R_all[k, :, 0]),
]


def pushed_run(push):
    """Step (8) from demonstration 2's start and apply ``push`` at ``T_PUSH``."""
    x = x_demo2.copy()
    states = [x]
    for k in range(K_END):
        if k == K_PUSH:
            x = states[-1] = push(x, k)
        x, _ = generalized_step(x, R_all[k], U_all[k], table.A_d, table.B_d, kappa=1e-6)
        states.append(x)
    X = np.array(states)[:, 0]  # (K+1, 2) of the one DoF
    return np.arange(K_END + 1) * DT, X[:, 0] + goal[0], X[:, 1]


pushed = [pushed_run(push) for _, push in PUSHES]
fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
fig8_axes(axes, pushed, pushes=(T_PUSH,))
for ax, title in zip(axes, ("(d) position", "(e) velocity", "(f) phase plane"), strict=True):
    ax.set_title(title, fontsize=10)
fig.suptitle("Fig. 8 (d): pushes at 0.25 s (x) in position, velocity and onto demo 1", fontsize=11)
fig.tight_layout()

# %% [markdown]
# ## The same as a Drake diagram
#
# At control rate the implicit DS is a diagram of four systems:
#
# - `CanonicalSystem`: the phase $s$ (1), $\dot s = 1/\tau$ (continuous state);
# - `DmpBank`: looks up $R[k]$ and $u[k]$ of all F x D systems from the phase;
# - `ConvexCombinationProjector`: solves (10) for λ;
# - `GeneralizedDmp`: the state $x$, updated every `dt` by (8) with the projector's λ.
#
# `GeneralizedDmp.AddToBuilder` adds the last two and closes the loop between them.

# %%
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_dmp.systems import CanonicalSystem, DmpBank, GeneralizedDmp

builder = DiagramBuilder()
canonical = builder.AddSystem(CanonicalSystem(duration=primitives.duration))
bank = builder.AddSystem(DmpBank(primitives, dt=DT))
builder.Connect(canonical.get_phase_output_port(), bank.get_phase_input_port())
dmp, projector = GeneralizedDmp.AddToBuilder(builder, bank)
diagram = builder.Build()

# %% [markdown]
# Run it from the start outside the hull. The start state goes into the `GeneralizedDmp`'s
# context; after `AdvanceTo(k dt)` the state is $x[k]$ (the update at $t_k$ runs at the
# start of the next call), and the projector's `weights` port gives λ[k].

# %%
simulator = Simulator(diagram)
root = simulator.get_mutable_context()
dmp_context = dmp.GetMyMutableContextFromRoot(root)
projector_context = projector.GetMyContextFromRoot(root)
dmp.set_state(dmp_context, [1.8], [0.0])
simulator.Initialize()
q_drake, lam_drake = [], []
for k in range(K + 1):
    if k > 0:
        simulator.AdvanceTo(k * DT)
    q_drake.append(dmp.GetOutputPort("position").Eval(dmp_context)[0])
    lam_drake.append(projector.GetOutputPort("weights").Eval(projector_context))
q_drake = np.array(q_drake)
dq = np.abs(q_drake - outside.trajectory.positions[:, 0]).max()
dlam = np.abs(np.array(lam_drake) - outside.weights[:, 0]).max()
print(f"Drake vs numpy core: max |q| difference {dq:.1e} rad, max |lambda| difference {dlam:.1e}")
assert dq < 1e-12  # the Drake diagram is the numpy core
assert dlam < 1e-12

# %% [markdown]
# `drake_dmp.diagrams.obstacle_2d` has this loop as `simulate_generalized`, with pushes
# (`Push(time, dq=..., dqd=...)` or `Push(time, to_demo=d)`). Wrapping our own diagram in
# its `GeneralizedDiagram` record lets it run the Fig. 8 cases with the Simulator:

# %%
gd = o2.GeneralizedDiagram(diagram, canonical, bank, dmp, projector)
free = [o2.simulate_generalized(gd, [q0], [qd0], t_end=T_END) for _, q0, qd0 in starts]
q2, v2 = x_demo2[0, 0] + goal[0], x_demo2[0, 1]
push_cases = [o2.Push(T_PUSH, dq=-0.35), o2.Push(T_PUSH, dqd=2.5), o2.Push(T_PUSH, to_demo=0)]
hit = [o2.simulate_generalized(gd, [q2], [v2], t_end=T_END, pushes=(p,)) for p in push_cases]

fig, axes = plt.subplots(2, 3, figsize=(13, 7))
fig8_axes(axes[0], [(r.times, r.positions[:, 0], r.velocities[:, 0]) for r in free])
fig8_axes(axes[1], [(r.times, r.positions[:, 0], r.velocities[:, 0]) for r in hit], (T_PUSH,))
titles = (
    "(a) position",
    "(b) velocity",
    "(c) phase plane",
    "(d) pushes: position",
    "(e) velocity",
    "(f) phase plane",
)
for ax, title in zip(axes.ravel(), titles, strict=True):
    ax.set_title(title, fontsize=10)
fig.suptitle(
    "Fig. 8 with Drake's Simulator (pink: demonstrations, dashed: DS (8), x: push)", fontsize=11
)
fig.tight_layout()
same = max(np.abs(a.positions[:, 0] - b[1]).max() for a, b in zip(hit, pushed, strict=True))
print(f"pushed runs, Drake vs numpy core: max |q| difference {same:.1e} rad")
assert same < 1e-12
print(
    "projector solve per step (ms): median",
    f"{np.median(np.concatenate([r.solve_ms[1:] for r in free])):.3f}",
)

# %% [markdown]
# `drake-dmp obstacle --scenario fig8 --png fig8.png` draws the same figure from the
# command line. Tutorial 03 replaces the projector (10) by the MPC (13)-(15), which looks
# ahead over a window of P steps and can bend the motion around obstacles.
