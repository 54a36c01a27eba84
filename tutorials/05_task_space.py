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
# # 05 · Task space: orientation primitives, 3-D obstacles and a Franka Panda
#
# Tutorials 01-04 work in joint space. Here the same method runs on end-effector poses:
#
# 1. quaternions: normalising, sign continuity, the log/exp maps and the goal-relative
#    tangent chart that turns an orientation into three ordinary DoF;
# 2. learning pose primitives from demonstrations (LASA shapes drawn on a vertical plane,
#    with orientations *constructed* by minimum-jerk slerp) and checking Proposition 1;
# 3. the Panda diagram: phase → DMP bank → MPC (obstacle faces, workspace box) →
#    differential IK → plant;
# 4. a box placed across the demonstrated path, and the same box moving.

# %%
import os

import matplotlib.pyplot as plt
import numpy as np

from drake_dmp.arm.demonstrations import TOOL_ORIENTATION, arm_demonstrations
from drake_dmp.demonstrations.poses import PoseDemonstration, PoseDemonstrationSet
from drake_dmp.diagrams.arm_reach import arm_primitives, build_arm_diagram, scenario_obstacles
from drake_dmp.diagrams.arm_runs import run_arm, start_poses
from drake_dmp.learning.poses import learn_poses
from drake_dmp.model.orientation import (
    angle_between,
    check_quaternions,
    exp_map,
    from_tangent,
    log_map,
    make_continuous,
    to_tangent,
)
from drake_dmp.online.poses import generalize_pose
from drake_dmp.online.references import ReferenceTable

# Under test the notebook runs a shorter version of itself.
FAST = os.environ.get("DRAKE_DMP_TUTORIAL_FAST", "") not in ("", "0")

# %% [markdown]
# ## 1 · Quaternions as three DoF
#
# A quaternion is `[w, x, y, z]`; `q` and `-q` are the same rotation. Recorders switch
# between them, and they rarely deliver exactly unit length. `check_quaternions`
# normalises (and names the first zero or non-finite sample), `make_continuous` removes
# the sign jumps. The chart centred on a goal orientation G, `r = log(G⁻¹ ⊗ q)`, gives
# three coordinates in radians that are 0 at the goal: the DMP's attractor.

# %%
q = exp_map(np.array([[0.0, 0.0, 0.1 * k] for k in range(6)]))
recorded = q * np.array([1, -1, 1, 1, -1, -1])[:, None] * 1.7  # flipped and scaled
clean = make_continuous(check_quaternions(recorded))
print("dots between neighbours:", np.einsum("ij,ij->i", clean[1:], clean[:-1]).round(3))
print("log map (rotation vectors):", log_map(clean)[:, 2].round(3))
try:
    check_quaternions([[1.0, 0, 0, 0], [0.0, 0, 0, 0]])
except ValueError as err:
    print("error:", err)
G = TOOL_ORIENTATION
r = to_tangent(clean, G)
print("round trip error (rad):", angle_between(from_tangent(r, G), clean).max())

# %% [markdown]
# ## 2 · Pose demonstrations and their primitives
#
# The LASA handwriting shapes (human demonstrations, 2-D) are drawn by the tool tip on the
# plane x = 0.5 m in front of the robot, scaled to 0.3 m. LASA has no orientations: each
# demonstration gets a constructed one, starting tilted by 0.2-0.4 rad about a random axis
# and turning to the tool orientation with minimum-jerk timing. `learn_poses` preprocesses
# every demonstration in the chart of its own goal orientation and fits six DoF
# (x, y, z, r1, r2, r3) with the unchanged `learn`.

# %%
demos = arm_demonstrations("Sshape")
primitives = arm_primitives("Sshape")  # learn_poses(demos, 7), cached
print(primitives.primitives.dof_names, "D =", primitives.n_demos)

fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
for d, demo in enumerate(demos):
    rep = primitives.reproduce(d, n_samples=300)
    ax1.plot(demo.positions[:, 1], demo.positions[:, 2], color="pink", lw=3)
    ax1.plot(rep.positions[:, 1], rep.positions[:, 2], "k--", lw=1)
    ax2.plot(demo.times, np.degrees(angle_between(demo.quaternions, G)), color="pink", lw=3)
    ax2.plot(rep.times, np.degrees(angle_between(rep.quaternions, G)), "k--", lw=1)
ax1.set(xlabel="y (m)", ylabel="z (m)", title="positions on the plane", aspect="equal")
ax2.set(xlabel="t (s)", ylabel="angle to the goal (deg)", title="orientations")
plt.show()

# %% [markdown]
# Proposition 1 in tangent coordinates: from a demonstration's own start (and goal) the
# blend (8) reproduces that demonstration's learned motion.

# %%
P = primitives.primitives
d = 2
g = primitives.goal_orientations[d]
table = ReferenceTable(P, dt=0.01, duration=P.durations[d])
start = primitives.demonstration_start(d)  # its position, quaternion, velocities and goal
traj, result = generalize_pose(primitives, **start, references=table)
ref = table.reference_trajectory(d, len(traj.times) - 1, goal=np.r_[P.goals[d, :3], 0, 0, 0])
print(
    "max angle to the reference (rad):",
    angle_between(traj.quaternions, from_tangent(ref.positions[:, 3:], g)).max(),
)

# %% [markdown]
# Sign-flipped recordings give the same primitives (negation is exact in floating point):

# %%
flipped = PoseDemonstrationSet(
    [PoseDemonstration(x.times, x.positions, -x.quaternions) for x in demos][:3],
    ends_at_rest=False,  # LASA ends in motion
)
same = PoseDemonstrationSet(
    [PoseDemonstration(x.times, x.positions, x.quaternions) for x in demos][:3],
    ends_at_rest=False,
)
a, b = learn_poses(flipped, 5), learn_poses(same, 5)
print("weights identical:", np.array_equal(a.primitives.weights, b.primitives.weights))

# %% [markdown]
# ## 3 · The Panda diagram
#
# The arm comes from the gymnasium-robotics wheel's `kitchen_franka` assets (converted
# once, licence copied). The diagram runs the MPC (14)/(15) on the six tangent DoF with the
# workspace box as position limits of x, y, z; the pose command `[p, G ⊗ exp(r)]` goes to
# a differential IK with the joint position and velocity limits, whose status says when
# the arm cannot follow; the joint command drives the plant's PD actuators.

# %%
t_end = 1.0 if FAST else None  # None: τ + 1.5 s
starts = start_poses(primitives)
print([s.name for s in starts])
free = build_arm_diagram(primitives)
run = run_arm(free, starts[0], t_end=t_end)
print({k: v for k, v in run.summary().items() if k != "link_clearance"})

# %% [markdown]
# When the arm cannot follow (here a pose command 1.5 m away), the differential IK scales
# its step down within the joint limits, reports `lagging` (or `stuck` / `no_solution`)
# and its remaining error on the `status` port, and never outputs NaN; a non-finite command
# is held (`invalid_input`).

# %%
from drake_dmp.arm.diff_ik import STATUS_NAMES, DifferentialIk

ik = DifferentialIk(free.arm, dt=0.01)
ik_context = ik.CreateDefaultContext()
ik.GetInputPort("pose").FixValue(ik_context, np.r_[[1.5, 0.0, 0.5], TOOL_ORIENTATION])
for _ in range(50):
    ik_context.SetDiscreteState(ik.EvalUniquePeriodicDiscreteUpdate(ik_context))
code, position_error, angle_error = ik.GetOutputPort("status").Eval(ik_context)
print(STATUS_NAMES[int(code)], f"position error {position_error:.2f} m")

# %% [markdown]
# ## 4 · A box across the demonstrated path
#
# The box stands on the drawing plane where the demonstrations pass. Grown by a 3 cm
# clearance (room for the closed fingers beside the tool tip) and lifted onto the position
# DoF, its faces are picked by the ray cast (16) and imposed on the tool tip; the links are
# not constrained (their clearance is measured: `run_arm(..., clearance=LinkClearance(...))`).

# %%
box = scenario_obstacles(primitives, "box")[0]
guarded = build_arm_diagram(primitives, obstacles=(box,))
chosen = starts[:1] if FAST else starts[:4]
fig, ax = plt.subplots(figsize=(5, 5))
V = box.vertices()
ax.add_patch(
    plt.Rectangle((V[:, 1].min(), V[:, 2].min()), np.ptp(V[:, 1]), np.ptp(V[:, 2]), color="0.8")
)
for start in chosen:
    r_free = run_arm(free, start, t_end=t_end)
    r_box = run_arm(guarded, start, t_end=t_end)
    ax.plot(r_free.ee_positions[:, 1], r_free.ee_positions[:, 2], "k:", lw=1)
    ax.plot(r_box.ee_positions[:, 1], r_box.ee_positions[:, 2], "b-", lw=1.5)
    print(
        f"{start.name}: min signed distance {1e3 * r_box.min_obstacle_distance:.1f} mm, "
        f"final error {1e3 * r_box.final_position_error:.2f} mm"
    )
ax.set(
    xlabel="y (m)", ylabel="z (m)", aspect="equal", title="tool tip: free (dotted), with the box"
)
plt.show()

# %% [markdown]
# ## 5 · A moving obstacle
#
# The same box, starting 8 cm to the left and moving right at 3 cm/s across the path; the
# extractor casts the rays
# against the box at each step's time, exactly as in 2-D.

# %%
moving = build_arm_diagram(primitives, obstacles=scenario_obstacles(primitives, "moving"))
r_mov = run_arm(moving, starts[0], t_end=t_end)
print(
    f"min signed distance to the moving box {1e3 * r_mov.min_obstacle_distance:.1f} mm, "
    f"IK statuses {r_mov.ik_status_counts}, MPC statuses {r_mov.mpc_status_counts}"
)

# %% [markdown]
# The same runs from the command line: `drake-dmp arm --shape Sshape --obstacle box --json
# arm.json` (and `--html replay.html` for a Meshcat replay, `--list` for the starts).
