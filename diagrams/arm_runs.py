"""Runs of the arm diagram (:mod:`drake_dmp.diagrams.arm_reach`): starts, metrics, replay.

:func:`run_arm` simulates one start pose and measures what the issue's targets name:
final end-effector position error (m) and orientation error (deg) to the goal pose, the
largest joint-limit violation of the measured joint positions (rad, ≤ 0 when inside),
the smallest signed distance of the end-effector point (from the measured joints' FK)
to every box over the run (m), the same for the arm's links (:class:`LinkClearance`, not
constrained by the MPC), MPC and IK status counts, NaN checks and the realtime factor
(simulated over wall seconds of ``AdvanceTo``; ``cpu_seconds`` is the process CPU time of
the same call, which a loaded machine does not inflate).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.geometry import Box, Convex, Mesh, Role
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, CoulombFriction
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_dmp.arm.diff_ik import STATUS_NAMES
from drake_dmp.arm.ik import solve_pose_ik
from drake_dmp.arm.plant import add_panda
from drake_dmp.diagrams.arm_reach import MPC_STATUS_NAMES, ArmDiagram
from drake_dmp.learning.poses import PosePrimitives
from drake_dmp.model import checks
from drake_dmp.model.orientation import (
    angle_between,
    check_quaternion,
    exp_map,
    from_tangent,
    multiply,
)
from drake_dmp.online.obstacles import Polytope, checked_obstacles
from drake_dmp.online.poses import tangent_start


@dataclass(frozen=True)
class StartPose:
    """A start pose of the end effector.

    Attributes:
        name: Short label (``demo2``, ``left+6cm``, ...).
        position: (3,) m.
        quaternion: (4,) ``[w, x, y, z]``.
        inside: Whether it is a demonstration's start (inside the demonstrated range).
    """

    name: str
    position: np.ndarray
    quaternion: np.ndarray
    inside: bool

    def __post_init__(self) -> None:
        """Check the pose (the message names the field); store it as float arrays."""
        p = checks.real_array("position", self.position, shape=(3,))
        object.__setattr__(self, "position", p)
        object.__setattr__(self, "quaternion", check_quaternion(self.quaternion))


def start_poses(primitives: PosePrimitives) -> list[StartPose]:
    """Eight starts: four demonstrations' own starts, four 5-8 cm / 0.2-0.3 rad outside them.

    Raises:
        ValueError: For primitives of fewer than 7 demonstrations (it uses 0, 2, 4, 6, 3).
    """
    checks.instance("primitives", primitives, PosePrimitives)
    if primitives.n_demos < 7:
        raise ValueError(
            f"primitives must have at least 7 demonstrations (the LASA shapes' count); got "
            f"{primitives.n_demos}"
        )
    prims, G_d = primitives.primitives, primitives.goal_orientations
    demo_starts = []
    for d in range(prims.n_demos):
        x0 = prims.initial_states[:, d, 0]
        demo_starts.append((x0[:3] + prims.goals[d, :3], from_tangent(x0[3:], G_d[d])))
    out = [StartPose(f"demo{d}", *demo_starts[d], True) for d in (0, 2, 4, 6)]
    p, q = demo_starts[3]
    offsets = [  # (name, position offset, rotation vector applied in the world frame)
        ("up+6cm", [0.0, 0.0, 0.06], [0.0, 0.0, 0.25]),
        ("left+8cm", [0.0, 0.08, 0.0], [0.2, 0.0, 0.0]),
        ("near-5cm", [-0.05, 0.02, 0.03], [0.0, -0.3, 0.0]),
        ("far+5cm", [0.05, -0.03, 0.05], [0.15, 0.2, 0.0]),
    ]
    for name, dp, rv in offsets:
        out.append(StartPose(name, p + np.array(dp), multiply(exp_map(np.array(rv)), q), False))
    return out


class LinkClearance:
    """Signed distances of the arm's links to box obstacles (a kinematics-only plant).

    Each link's collision mesh is taken as its convex hull (Drake's ``Convex``), which
    contains the mesh: the distances are lower bounds of the true ones. The fingers'
    capsules and boxes are used as they are.

    Args:
        obstacles: Static boxes (their bounding boxes are used; pass axis-aligned boxes).
    """

    def __init__(self, obstacles: tuple[Polytope, ...]) -> None:
        obstacles = checked_obstacles(obstacles, 3)
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
        self._boxes = []
        for i, ob in enumerate(obstacles):
            V = ob.vertices()
            lo, hi = V.min(axis=0), V.max(axis=0)
            self._boxes.append(
                plant.RegisterCollisionGeometry(
                    plant.world_body(),
                    RigidTransform(0.5 * (lo + hi)),
                    Box(*(hi - lo)),
                    f"obstacle_{i}",
                    CoulombFriction(1.0, 1.0),
                )
            )
        self.arm = add_panda(plant, None, finalize=False)
        inspector = scene_graph.model_inspector()
        self._link_of = {}
        for gid in inspector.GetAllGeometryIds(Role.kProximity):
            shape = inspector.GetShape(gid)
            if isinstance(shape, Mesh):  # mesh-box distances are not supported: use the hull
                continue
            if gid not in self._boxes:
                self._link_of[gid] = plant.GetBodyFromFrameId(inspector.GetFrameId(gid)).name()
        for gid in inspector.GetAllGeometryIds(Role.kProximity):
            shape = inspector.GetShape(gid)
            if isinstance(shape, Mesh):
                body = plant.GetBodyFromFrameId(inspector.GetFrameId(gid))
                X_BG = inspector.GetPoseInFrame(gid)
                new = plant.RegisterCollisionGeometry(
                    body, X_BG, Convex(shape.source(), shape.scale3()),
                    f"{inspector.GetName(gid)}_hull", CoulombFriction(1.0, 1.0),
                )  # fmt: skip
                self._link_of[new] = body.name()
        plant.Finalize()
        self.diagram = builder.Build()
        self._context = self.diagram.CreateDefaultContext()
        self._plant, self._scene_graph = plant, scene_graph

    def min_distances(self, joint_positions: np.ndarray) -> dict[str, float]:
        """Smallest signed distance (m) of each link to any box over joint samples (K, 7)."""
        out: dict[str, float] = {}
        pc = self._plant.GetMyMutableContextFromRoot(self._context)
        sc = self._scene_graph.GetMyContextFromRoot(self._context)
        for q in np.atleast_2d(joint_positions):
            self._plant.SetPositions(pc, self.arm.model_instance, q)
            query = self._scene_graph.get_query_output_port().Eval(sc)
            for pair in query.ComputeSignedDistancePairwiseClosestPoints(0.5):
                if (pair.id_A in self._boxes) == (pair.id_B in self._boxes):
                    continue
                link = self._link_of.get(pair.id_B if pair.id_A in self._boxes else pair.id_A)
                if link is not None:
                    out[link] = min(out.get(link, np.inf), float(pair.distance))
        return out


@dataclass
class ArmResult:
    """One run of :func:`run_arm` (see the module docstring for the measures)."""

    start: str
    final_position_error: float
    final_orientation_error_deg: float
    max_joint_limit_violation: float
    min_obstacle_distance: float | None
    min_command_distance: float | None
    link_clearance: dict[str, float] | None
    mpc_status_counts: dict[str, int]
    ik_status_counts: dict[str, int]
    has_nan: bool
    sim_seconds: float
    wall_seconds: float
    realtime_factor: float
    cpu_seconds: float
    times: np.ndarray = field(repr=False)
    joint_positions: np.ndarray = field(repr=False)
    ee_positions: np.ndarray = field(repr=False)
    command_positions: np.ndarray = field(repr=False)

    def summary(self) -> dict:
        """JSON-ready measures (no arrays)."""
        keys = (
            "start", "final_position_error", "final_orientation_error_deg",
            "max_joint_limit_violation", "min_obstacle_distance", "min_command_distance",
            "link_clearance", "mpc_status_counts", "ik_status_counts", "has_nan",
            "sim_seconds", "wall_seconds", "realtime_factor", "cpu_seconds",
        )  # fmt: skip
        return {k: getattr(self, k) for k in keys}


def run_arm(
    ad: ArmDiagram,
    start: StartPose,
    *,
    t_end: float | None = None,
    clearance: LinkClearance | None = None,
    record: bool = False,
) -> ArmResult:
    """Simulate one run from ``start`` (a new Context; the diagram is reused).

    Args:
        ad: The built diagram.
        start: Start pose; the arm starts there at rest (joint positions by IK).
        t_end: Simulated seconds (default τ + ``settings.settle``).
        clearance: Measure link clearances with it (obstacle runs).
        record: Record into the diagram's Meshcat visualizer (if any).
    """
    checks.instance("ad", ad, ArmDiagram)
    checks.instance("start", start, StartPose)
    if t_end is not None:  # Drake aborts the process on a time before the start
        t_end = checks.real_number("t_end", t_end, minimum=0.0, strict=True, what="s")
    if clearance is not None:
        checks.instance("clearance", clearance, LinkClearance)
    arm, plant = ad.arm, ad.arm.plant
    simulator = Simulator(ad.diagram)
    context = simulator.get_mutable_context()
    q_joint = solve_pose_ik(
        arm, start.position, start.quaternion, seed=ad.diff_ik.initial_positions
    )
    plant.SetPositions(plant.GetMyMutableContextFromRoot(context), arm.model_instance, q_joint)
    ad.diff_ik.set_positions(ad.diff_ik.GetMyMutableContextFromRoot(context), q_joint)
    x0, _ = tangent_start(start.position, start.quaternion, ad.goal_position, ad.goal_orientation)
    ad.dmp.set_state(ad.dmp.GetMyMutableContextFromRoot(context), x0)
    T = ad.canonical.duration(ad.canonical.GetMyContextFromRoot(context)) + ad.settings.settle
    T = T if t_end is None else float(t_end)
    if record and ad.visualizer is not None:
        ad.visualizer.StartRecording(True)
    simulator.Initialize()
    wall, cpu = time.perf_counter(), time.process_time()
    simulator.AdvanceTo(T)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    if record and ad.visualizer is not None:
        ad.visualizer.StopRecording()
        ad.visualizer.PublishRecording()
    log = {name: lg.FindLog(context) for name, lg in ad.loggers.items()}
    times = log["state"].sample_times()
    q = log["state"].data()[:7].T
    command = log["command"].data()[:3].T
    ik = log["ik_status"].data()[0]
    ee = np.array([arm.end_effector_pose(qk).translation() for qk in q])
    X_end = arm.end_effector_pose(q[-1])
    lo, hi = arm.position_limits[:, 0], arm.position_limits[:, 1]
    counts = ad.mpc_counter.counts(ad.mpc_counter.GetMyContextFromRoot(context))
    result = ArmResult(
        start=start.name,
        final_position_error=float(np.linalg.norm(X_end.translation() - ad.goal_position)),
        final_orientation_error_deg=float(
            np.degrees(angle_between(X_end.rotation().ToQuaternion().wxyz(), ad.goal_orientation))
        ),
        max_joint_limit_violation=float(np.max(np.maximum(lo - q, q - hi))),
        min_obstacle_distance=_min_distance(ad.obstacles, times, ee),
        min_command_distance=_min_distance(ad.obstacles, times, command),
        link_clearance=None if clearance is None else clearance.min_distances(q[::5]),
        mpc_status_counts={
            n: int(c) for n, c in zip((*MPC_STATUS_NAMES, "other"), counts, strict=True)
        },
        ik_status_counts={n: int(np.sum(ik == i)) for i, n in enumerate(STATUS_NAMES)},
        has_nan=bool(not np.all(np.isfinite(log["state"].data()))),
        sim_seconds=float(T),
        wall_seconds=float(wall),
        realtime_factor=float(T / wall) if wall > 0 else float("inf"),
        cpu_seconds=float(cpu),
        times=times,
        joint_positions=q,
        ee_positions=ee,
        command_positions=command,
    )
    return result


def _min_distance(obstacles, times, points) -> float | None:
    if not obstacles:
        return None
    return float(
        min(
            ob.at_time(t).signed_distance(p)
            for ob in obstacles
            for t, p in zip(times, points, strict=True)
        )
    )


def write_html(ad: ArmDiagram, path: str | Path) -> None:
    """Write the Meshcat recording of the runs made with ``record=True`` to an HTML file."""
    if ad.meshcat is None:
        raise ValueError("the diagram has no Meshcat visualizer; build it with meshcat=...")
    Path(path).write_text(ad.meshcat.StaticHtml())
