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
# # 04 · Grasping with the Shadow hand (Sec. 6, Fig. 8 and 9)
#
# The paper's evaluation (Krug & Dimitrov 2015, Sec. 6): nine grasp types recorded with a
# data glove on two cylinders (65 mm and 33 mm), from an open and from a closed hand; one
# generalized DMP per joint learned from the D = 4 demonstrations (Sec. 4, NLP (6)); the
# implicit DS (8) with the projector (10) driving all 20 joints of the Shadow hand on one
# common phase (Sec. 6.2). This tutorial does that for the **tripod** grasp in Drake:
#
# 1. load the hand model and its 20 controlled degrees of freedom (DoF);
# 2. generate the four demonstrations of the grasp;
# 3. learn the grasp's 20 primitives;
# 4. look at one joint's generalisation and disturbance rejection (Fig. 8);
# 5. build the grasping diagram, run it in Meshcat and compare the joints with the
#    demonstrations (Fig. 9), with the result as the `drake-dmp grasp` command reports it.

# %%
import os
import tempfile
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from pydrake.geometry import StartMeshcat
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.framework import DiagramBuilder

from drake_dmp.diagrams import grasp_runs, grasping
from drake_dmp.diagrams.obstacle_plots import PINK  # the paper's colour for demonstrations
from drake_dmp.hand.demonstrations import DEMO_ORDER, grasp_demonstrations
from drake_dmp.hand.grasps import load_grasps
from drake_dmp.hand.plant import CONTROLLED_DOF_NAMES, add_shadow_hand
from drake_dmp.hand.primitives import learn_grasps
from drake_dmp.model.primitives import PrimitiveSet
from drake_dmp.online.generalization import generalize, generalized_step
from drake_dmp.online.references import ReferenceTable

# Under test the notebook runs a shorter version of itself.
FAST = os.environ.get("DRAKE_DMP_TUTORIAL_FAST", "") not in ("", "0")
GRASP, OBJECT = "tripod", "large"
DT = 0.01  # control period (s): the paper's 100 Hz
DEMO_LABELS = [f"d={d + 1}: {o}, {s}" for d, (o, s) in enumerate(DEMO_ORDER)]

# %% [markdown]
# ## 1 · The hand model
#
# `add_shadow_hand` converts the MuJoCo Shadow hand of the `gymnasium-robotics` wheel once
# into a cache (STL to OBJ, one MJCF file) and adds it to a discrete SAP `MultibodyPlant`,
# fixing what Drake's MJCF parser drops: the four distal couplings $q_{J0} = \rho\, q_{J1}$
# become coupler constraints, the effort limits come from `forcerange`, PD gains from the
# actuators' `kp`, and collisions within the hand are filtered. Of its 24 joints, 20 are
# actuated; these are the DoF the primitives drive (J3: abduction, J2: MCP flexion, J1: PIP
# flexion; J0 follows J1).

# %%
builder = DiagramBuilder()
plant, scene_graph = AddMultibodyPlant(
    MultibodyPlantConfig(time_step=5e-3, discrete_contact_approximation="sap"), builder
)
hand = add_shadow_hand(plant, scene_graph)
plant.Finalize()
print(f"{plant.num_positions()} positions, {plant.num_actuators()} actuators")
print("couplers q_J0 = rho q_J1:", {k: round(v, 3) for k, v in hand.coupler_ratios.items()})
print(f"{'DoF':>5} {'lower':>7} {'upper':>7} {'kp':>6} {'effort':>7}")
for k, name in enumerate(CONTROLLED_DOF_NAMES):
    print(
        f"{name:>5} {hand.position_lower[k]:7.3f} {hand.position_upper[k]:7.3f} "
        f"{hand.kp[k]:6.2f} {hand.effort_limits[k]:7.2f}"
    )

# %% [markdown]
# Limits in rad, `kp` in N·m/rad, effort limits in N·m. The J1 upper limits are tightened
# so that the coupled J0 stays within its own limit.
#
# ## 2 · Four demonstrations of the tripod grasp
#
# The paper's glove recordings are not available; `grasp_demonstrations` generates
# recordings with the same structure (Sec. 6, Fig. 6): D = 4 per DoF = {65 mm, 33 mm
# cylinder} x {closed, open start}, sampled at 30 Hz, with per-finger timing offsets and
# sensor noise. Each DoF follows a minimum-jerk profile to the grasp's final configuration
# on that cylinder (from `models/grasps.yaml`, made consistent with Drake's
# `InverseKinematics`). From a closed hand the human first opens to a pre-shape and then
# closes: the "fundamentally different dynamics" that the combination (8) has to blend.
# The order d = 1..4 follows Fig. 8: large/closed, small/closed, large/open, small/open.

# %%
library = load_grasps()
grasp = library.grasp(GRASP)
print(f"{grasp.name}: contact fingertips {grasp.contact_fingers}")
raw = grasp_demonstrations(GRASP, library=library)
JOINTS = ["FFJ2", "MFJ2", "MFJ1", "THJ1"]
fig, axes = plt.subplots(1, len(JOINTS), figsize=(3.4 * len(JOINTS), 3.0), sharex=True)
for ax, name in zip(axes, JOINTS, strict=True):
    f = CONTROLLED_DOF_NAMES.index(name)
    for d, demo in enumerate(raw):
        ax.plot(demo.times, demo.positions[:, f], color=f"C{d}", label=DEMO_LABELS[d])
    ax.set(title=name, xlabel="t [s]")
    ax.grid(alpha=0.3)
axes[0].set_ylabel("q [rad]")
axes[0].legend(fontsize=7)
fig.suptitle("raw glove-like recordings (30 Hz): closed starts open first, then close")
fig.tight_layout()

# %% [markdown]
# ## 3 · Learning the grasp's primitives (Sec. 4, 6.1)
#
# `learn_grasps` preprocesses the recordings as in the paper (segmentation from the first
# to the last moving joint, smoothing, rescaling to $\bar t \in [0, 1]$, shift to end at 0,
# M = 100 samples) and learns one generalized DMP per DoF with N = 5 basis functions
# whose centres and widths are optimised (NLP (6)): 20 fit problems per grasp, 180 for all
# nine, behind one progress bar. With `cache=True` (the default) the result is stored on
# disk under a key of the demonstrations and the options, and later calls only load it.

# %%
GRASPS = [GRASP] if FAST else None  # None: all nine grasps
fresh = learn_grasps(GRASPS, library=library, cache=False, progress=True)  # learn, no cache
n_grasps = len(fresh.primitives)
print(f"{fresh.n_problems} DoF problems ({n_grasps} x 20) learned in {fresh.learn_seconds:.1f} s")
start = time.perf_counter()
learned = learn_grasps(GRASPS, library=library, progress=True)  # the cached way
how = "loaded from" if learned.from_cache else "learned and stored in"
print(f"{how} {learned.cache_dir} in {time.perf_counter() - start:.2f} s")
primitives = learned[grasp.key]
demos = learned.demonstrations[grasp.key]  # the preprocessed demonstrations
tau = primitives.duration
print(f"F = {primitives.n_dofs}, D = {primitives.n_demos}, N = {primitives.n_basis}")
print(f"demonstration durations {demos.durations.round(2)} s; tau = mean = {tau:.2f} s")

# %% [markdown]
# ## 4 · The middle finger's MCP joint (Fig. 8)
#
# Fig. 8 shows the DS (8) of the middle finger's MCP flexion (`MFJ2`) in the tripod grasp,
# started from different states. Every DoF has its own D = 4 systems and its own projector
# (10), coupled to the others only through the phase, so one DoF can be run alone: we take
# `MFJ2`'s slice of the learned primitives. The motion runs with duration τ and goal $g$ (the
# final MCP angle on the large cylinder); the demonstrations (pink) are drawn the way the
# model sees them, time-scaled to τ and shifted to end at $g$.

# %%
f = CONTROLLED_DOF_NAMES.index("MFJ2")
mcp = PrimitiveSet(
    centers=primitives.centers[f : f + 1],
    widths=primitives.widths[f : f + 1],
    weights=primitives.weights[f : f + 1],
    initial_states=primitives.initial_states[f : f + 1],
    durations=primitives.durations,
    goals=primitives.goals[:, f : f + 1],
    dof_names=("MFJ2",),
    config=primitives.config,
)
goal = grasp.final(OBJECT)[f : f + 1]
table = ReferenceTable(mcp, dt=DT, duration=tau)
K_END = round(1.5 * tau / DT)
R_all = table.states(K_END)  # (K+1, 1, D, 2), shifted
U_all = table.inputs(K_END)  # (K+1, 1, D)
x_demo = R_all[0, 0]  # (D, 2): the demonstrations' starts
t_demo = demos.phase * tau
demo_curves = [  # (t, q, q̇) of each demonstration, in the run's time scale and goal
    (t_demo, demos.positions[f, d] + goal[0], demos.velocities[f, d] / tau)
    for d in range(demos.n_demos)
]

q_open, q_closed = (library.start(s)[f] for s in ("open", "closed"))
STARTS = [(x_demo[d, 0] + goal[0], x_demo[d, 1]) for d in range(mcp.n_demos)]
STARTS += [(library.start("pronated")[f], 0.0), (0.5 * (q_open + q_closed), 0.0)]
if not FAST:
    STARTS += [(q_closed + 0.3, 0.0), (q_open - 0.2, 0.0), (goal[0], 3.0)]
runs = [
    generalize(mcp, [q0], [qd0], duration=tau, goal=goal, references=table) for q0, qd0 in STARTS
]


def fig8_axes(axes, curves, pushes=()):
    """Position, velocity and phase-plane panels: pink demonstrations, dashed runs."""
    ax_q, ax_v, ax_p = axes
    for t, q, v in demo_curves:
        ax_q.plot(t, q, color=PINK, lw=3)
        ax_v.plot(t, v, color=PINK, lw=3)
        ax_p.plot(q, v, color=PINK, lw=3)
    for t, q, v in curves:
        ax_q.plot(t, q, "k--", lw=1.2)
        ax_v.plot(t, v, "k--", lw=1.2)
        ax_p.plot(q, v, "k--", lw=1.2)
        ax_p.plot(q[0], v[0], "ko", ms=3)
        for tp in pushes:
            k = round(tp / DT)
            for ax, a, b in ((ax_q, t, q), (ax_v, t, v), (ax_p, q, v)):
                ax.plot(a[k], b[k], "kx", ms=7)
    ax_q.set(xlabel="t [s]", ylabel="MFJ2 q [rad]")
    ax_v.set(xlabel="t [s]", ylabel="q̇ [rad/s]")
    ax_p.set(xlabel="q [rad]", ylabel="q̇ [rad/s]")
    for ax in axes:
        ax.grid(alpha=0.3)


fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
fig8_axes(
    axes,
    [
        (r.trajectory.times, r.trajectory.positions[:, 0], r.trajectory.velocities[:, 0])
        for r in runs
    ],
)
for ax, title in zip(axes, ("(a) position", "(b) velocity", "(c) phase plane"), strict=True):
    ax.set_title(title, fontsize=10)
fig.suptitle(
    "Fig. 8 (a-c): tripod grasp, MCP joint MFJ2; pink: demonstrations, dashed: DS (8) "
    "from different starts"
)
fig.tight_layout()
for (q0, qd0), r in zip(STARTS, runs, strict=True):
    q_end = r.trajectory.positions[-1, 0]
    print(
        f"start q0 = {q0:6.3f} rad, qd0 = {qd0:4.1f} rad/s: "
        f"final error {abs(q_end - goal[0]):.1e} rad, lambda[0] = {r.weights[0, 0].round(2)}"
    )

# %% [markdown]
# The four runs from the demonstrations' own starts lie on the demonstrations: the
# reproduction of Sec. 6.1. The closed-start demonstrations (d = 1, 2) start flexed, open
# (q falls) and close again; the open-start ones (d = 3, 4) close directly. Starts between
# them blend their neighbours; starts outside the demonstrations' hull are drawn to it with
# the dynamics of $A$ (Prop. 1) and then follow the blend. All runs end at $g$.
#
# ## Disturbances (Fig. 8 d)
#
# As in the paper, the motion starts at demonstration 2's initial state and is pushed at
# 0.3 s: in position, in velocity, and onto demonstration 1's reference state. We step (8)
# with `generalized_step` on the same `ReferenceTable`; after the push, (10) picks new
# weights at the next step.

# %%
T_PUSH = 0.3
K_PUSH = round(T_PUSH / DT)
PUSHES = [
    ("position", lambda x, k: x + np.array([[-0.25, 0.0]])),
    ("velocity", lambda x, k: x + np.array([[0.0, 2.0]])),
    ("onto d=1", lambda x, k: R_all[k, :, 0]),
]


def pushed_run(push):
    """Step (8) from demonstration 2's start and apply ``push`` at ``T_PUSH``."""
    x = R_all[0, :, 1].copy()  # (1, 2)
    states = [x]
    for k in range(K_END):
        if k == K_PUSH:
            x = states[-1] = push(x, k)
        x, _ = generalized_step(x, R_all[k], U_all[k], table.A_d, table.B_d, kappa=1e-6)
        states.append(x)
    X = np.array(states)[:, 0]
    return np.arange(K_END + 1) * DT, X[:, 0] + goal[0], X[:, 1]


pushed = [pushed_run(push) for _, push in PUSHES]
fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
fig8_axes(axes, pushed, pushes=(T_PUSH,))
for ax, title in zip(axes, ("(d) position", "(e) velocity", "(f) phase plane"), strict=True):
    ax.set_title(title, fontsize=10)
fig.suptitle(f"Fig. 8 (d): pushes at {T_PUSH} s (x): " + ", ".join(n for n, _ in PUSHES))
fig.tight_layout()
k_after = K_PUSH + 5
gap = abs(pushed[-1][1][k_after] - (R_all[k_after, 0, 0, 0] + goal[0]))
print(f"pushed onto d=1: 5 steps later |q - q_1| = {gap:.1e} rad")

# %% [markdown]
# ## 5 · The grasping diagram (Sec. 6.2)
#
# `build_grasp_diagram` composes one Drake `Diagram`:
#
# - `CanonicalSystem`: the common phase $s$, $\dot s = 1/\tau$, shared by all 20 DoF
#   (this is what synchronises the fingers);
# - `DmpBank`: the reference states $R[k]$ and forcing terms $u[k]$ of the 20 x 4 systems;
# - `DmpMpcController` (default): the MPC (14)/(15) at 100 Hz with the joint limits as
#   state constraints, driving a `GeneralizedDmp` (the DS (11)); with
#   `GraspSettings(generator="generalized-dmp")` the projector QP (10) replaces it;
# - `HandCommand`: the PD reference $[q_d, \dot q_d]$ of the 20 actuators with gravity and
#   damping feed-forward;
# - `ApproachCommand`: the arm's descent onto the cylinder on the same phase (the paper's
#   arm moved "such that hand and arm motion comprised the same duration") and the
#   "empiric small increment" that squeezes the object after the arrival;
# - the discrete SAP `MultibodyPlant` with the hand, the table and the 65 mm cylinder,
#   and a `MeshcatVisualizer`.
#
# As on the paper's hardware the generator runs open loop (`mode="open-loop"`): the plant
# state is not fed back. In `"closed-loop"` the generator integrates its own state while every
# joint stays within `GraspSettings.feedback_band` of the measured one and restarts a joint
# from the edge of that band when it is further away (state feedback that keeps the PD stiff).

# %%
gd = grasping.build_grasp_diagram(primitives, GRASP, OBJECT, library=library)
print(f"{gd.diagram.get_name()}: {gd.generator_name}, {gd.mode}, tau = {gd.references.duration} s")
print("systems:", ", ".join(type(system).__name__ for system in gd.diagram.GetSystems()))

# %% [markdown]
# `run_grasps` builds this diagram with a `MeshcatVisualizer`, runs the grasp from several
# starts one after the other (hand, object and phase reset in between), records the
# animation and evaluates each run. The `pronated` start was never demonstrated.
# `StartMeshcat` serves the viewer locally (no network needed): open the printed URL.
# Outside the test the runs play in real time and a self-contained HTML replay is written;
# `drake-dmp demo` does the same from the command line.

# %%
meshcat = StartMeshcat()
print("Meshcat:", meshcat.web_url())
START_NAMES = ["open", "closed"] if FAST else ["open", "closed", "pronated"]
html = None if FAST else Path(tempfile.gettempdir()) / "drake_dmp_tutorial_04.html"
results = grasp_runs.run_grasps(
    GRASP,
    OBJECT,
    START_NAMES,
    primitives=primitives,
    library=library,
    meshcat=meshcat,
    html=html,
    realtime_rate=0.0 if FAST else 1.0,
)
if html is not None:
    print("HTML replay:", html)

# %% [markdown]
# ## Joint trajectories against the demonstrations (Fig. 9)
#
# One row per start, one panel per finger: commanded (dashed) and measured (solid)
# joints, and the demonstrations of the same joints (pink, time-scaled to τ; the two on
# the large cylinder end at this run's goal, the two on the small one elsewhere). All
# joints finish together: they share the phase. The commanded curves leave the DMP near
# the end by the squeeze increment (contact fingers only); the measured ones stop where
# the object stops them.

# %%
FINGER_JOINTS = {
    "first finger": ["FFJ3", "FFJ2", "FFJ1"],
    "middle finger": ["MFJ3", "MFJ2", "MFJ1"],
    "thumb": ["THJ4", "THJ3", "THJ1"],
}
if not FAST:
    FINGER_JOINTS["ring finger"] = ["RFJ3", "RFJ2", "RFJ1"]
fig, axes = plt.subplots(
    len(results),
    len(FINGER_JOINTS),
    figsize=(3.6 * len(FINGER_JOINTS), 2.9 * len(results)),
    sharex=True,
    squeeze=False,
)
# The first logged sample of a later run still holds the previous run's end state; skip it.
for row, r in zip(axes, results, strict=True):
    for ax, (finger, names) in zip(row, FINGER_JOINTS.items(), strict=True):
        for j, name in enumerate(names):
            k = CONTROLLED_DOF_NAMES.index(name)
            for d in range(demos.n_demos):
                ax.plot(t_demo, demos.positions[k, d] + demos.goals[d, k], color=PINK, lw=2.5)
            ax.plot(r.times[1:], r.desired[1:, k], "--", color=f"C{j}", lw=1.2)
            ax.plot(r.times[1:], r.positions[1:, k], "-", color=f"C{j}", lw=1.2, label=name)
        ax.set_title(f"{r.start} start: {finger}", fontsize=10)
        ax.grid(alpha=0.3)
    row[0].set_ylabel("q [rad]")
for ax in axes[0]:
    ax.legend(fontsize=7, loc="center right")
for ax in axes[-1]:
    ax.set_xlabel("t [s]")
fig.suptitle("Fig. 9: tripod grasp, commanded (dashed), measured (solid), demonstrations (pink)")
fig.tight_layout()

# %% [markdown]
# ## The result
#
# Each run is summarised with the fields `drake-dmp grasp --json` writes: the largest
# final joint error against the grasp's final configuration (max over the 20 DoF), the
# largest joint-limit violation, the fingertips touching the cylinder (the tripod's are
# thumb, first and middle finger), how far the cylinder moved, and the realtime factor.

# %%
for r in results:
    print(r.to_json())
    print(f"all contact fingers touching: {r.all_contacts}")

# %% [markdown]
# `drake-dmp grasp --type TYPE --object large|small --start open|closed|pronated` runs
# any of the nine grasps the same way; `drake-dmp grasp --list` lists them.
