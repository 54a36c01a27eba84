"""The Panda draws a learned LASA shape in task space, around a box, as one Drake diagram.

::

    CanonicalSystem -> DmpBank (6 DoF: x, y, z, r1, r2, r3) -> DmpMpcController <-> GeneralizedDmp
       (obstacles: swept faces, re-check)            | task_state
    PoseCommand (p, G ⊗ exp(r)) -> DifferentialIk (joint limits) -> [q_d; v_d]
    -> MultibodyPlant (PD position actuators + JointFeedforward) -> MeshcatVisualizer (optional)

The MPC (14)/(15) runs on the six tangent DoF of :mod:`drake_dmp.learning.poses`
unchanged; the box obstacles are 3-D polytopes grown by a clearance
(:meth:`Polytope.inflated`) and lifted onto the position DoF (:meth:`Polytope.embed`), and
the workspace box is a position
limit of the x, y, z DoF. The end-effector command is the MPC's one-step-ahead state (open
loop with respect to the arm, as in the paper's hardware runs); the differential IK turns
it into joint commands within the joint position and velocity limits and reports when it
cannot follow (:mod:`drake_dmp.arm.diff_ik` status codes). Only the end-effector point is
constrained; the links are not (their clearance to the box is measured, see
:func:`link_clearances`).

Units: m, rad, s; dt = 0.01 s (100 Hz MPC and IK), plant step :attr:`ArmSettings.time_step`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams, Role
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from drake_dmp.arm.demonstrations import arm_demonstrations
from drake_dmp.arm.diff_ik import DifferentialIk
from drake_dmp.arm.plant import PandaArm, add_panda
from drake_dmp.arm.systems import JointFeedforward, ObstacleGeometry, PoseCommand, StatusCounter
from drake_dmp.hand.scene import set_camera
from drake_dmp.learning.poses import PosePrimitives, learn_poses
from drake_dmp.model import checks
from drake_dmp.model.orientation import check_quaternion
from drake_dmp.online.mpc import DmpMpc
from drake_dmp.online.obstacles import Polytope, checked_obstacles
from drake_dmp.online.references import ReferenceTable
from drake_dmp.systems import (
    CanonicalSystem,
    DmpBank,
    DmpMpcController,
    GeneralizedDmp,
)
from drake_dmp.systems.status import INVALID_INPUT, STATUS_CODES

DT = 0.01  #: MPC and IK period (s).
_BY_CODE = {code: status.value for status, code in STATUS_CODES.items()}
_BY_CODE[INVALID_INPUT] = "invalid_input"
#: Names of the MPC controller's status codes 0, 1, ... (``drake_dmp.systems.status``).
MPC_STATUS_NAMES = tuple(_BY_CODE.get(c, f"code_{c}") for c in range(max(_BY_CODE) + 1))
OBSTACLES = ("none", "box", "moving")
#: Workspace box of the end effector (m): in front of the robot, above the base.
WORKSPACE = (np.array([0.3, -0.35, 0.25]), np.array([0.7, 0.35, 0.85]))


@dataclass(frozen=True)
class ArmSettings:
    """Parameters of the arm diagram.

    Attributes:
        horizon: MPC preview window P.
        time_step: Plant time step (s).
        clearance: The tool tip keeps out of every box grown by this (m)
            (:meth:`Polytope.inflated`), which keeps the closed fingers (≈2.6 cm to the side
            of the tip) off the box.
        margin: Extra clearance (m) added to every obstacle face constraint (the paper: 0).
        workspace: ``(lower (3,), upper (3,))`` position limits of the end effector (m).
        settle: Seconds simulated after the duration τ.
        n_basis: Basis functions per DoF.
    """

    horizon: int = 10
    time_step: float = 2e-3
    clearance: float = 0.03
    margin: float = 0.0
    workspace: tuple[np.ndarray, np.ndarray] = field(default=WORKSPACE)
    settle: float = 1.5
    n_basis: int = 7

    def __post_init__(self) -> None:
        """Validate every field (the message names it)."""
        checks.integer("horizon", self.horizon, minimum=1)
        checks.integer("n_basis", self.n_basis, minimum=1)
        # the PD position actuators need a discrete plant
        checks.real_number("time_step", self.time_step, minimum=0.0, strict=True, what="s")
        for name in ("clearance", "margin"):
            checks.real_number(name, getattr(self, name), minimum=0.0, what="m")
        checks.real_number("settle", self.settle, minimum=0.0, what="s")
        if not isinstance(self.workspace, tuple | list) or len(self.workspace) != 2:
            raise TypeError(
                f"workspace must be a pair (lower (3,), upper (3,)); got {self.workspace!r}"
            )
        lower = checks.real_array("workspace lower", self.workspace[0], shape=(3,))
        upper = checks.real_array("workspace upper", self.workspace[1], shape=(3,))
        if np.any(lower >= upper):
            raise ValueError(
                f"workspace must have lower < upper elementwise; got lower={lower.tolist()}, "
                f"upper={upper.tolist()}"
            )


@functools.cache
def arm_primitives(shape: str = "Sshape", n_basis: int = 7, seed: int = 0) -> PosePrimitives:
    """Pose primitives learned from :func:`~drake_dmp.arm.demonstrations.arm_demonstrations`."""
    return learn_poses(arm_demonstrations(shape, seed=seed), n_basis)


def box_across_path(
    primitives: PosePrimitives, *, fraction: float = 0.55, size: float = 0.06
) -> Polytope:
    """A box (``size`` x ``size`` on the plane) across the mean demonstrated path.

    Its (y, z) centre is the mean of the demonstrations' reproduced positions at
    ``fraction`` of their duration, so the demonstrated path runs through it. It stands on
    the drawing plane like an object on a wall: from 3 mm in front of the plane to 9.7 cm
    behind it, so the end effector (on the plane) must go around it while the hand, which
    is behind the end effector along the tool axis, stays in front of it.
    """
    checks.instance("primitives", primitives, PosePrimitives)
    fraction = checks.real_number("fraction", fraction, minimum=0.0, maximum=1.0)
    size = checks.real_number("size", size, minimum=0.0, strict=True, what="m")
    points = []
    for d in range(primitives.n_demos):
        T = float(primitives.primitives.durations[d])
        points.append(primitives.reproduce(d, times=np.array([fraction * T])).positions[0])
    center = np.mean(points, axis=0) + np.array([0.047, 0.0, 0.0])
    return Polytope.oriented_box(center, [0.05, 0.5 * size, 0.5 * size])


def moving_box(primitives: PosePrimitives, *, speed: float = 0.03) -> Polytope:
    """The box of :func:`box_across_path`, starting 8 cm to the left (+y) and moving right.

    At ``speed`` m/s along -y it passes its static place at 0.08 / speed s (2.7 s of the
    ~4.7 s motion), sweeping across the demonstrated path.
    """
    speed = checks.real_number("speed", speed, what="m/s")
    box = box_across_path(primitives)
    start = Polytope(box.normals, box.offsets + box.normals @ np.array([0.0, 0.08, 0.0]))
    return Polytope(start.normals, start.offsets, [0.0, -speed, 0.0])


def scenario_obstacles(primitives: PosePrimitives, obstacle: str) -> tuple[Polytope, ...]:
    """The obstacles of a named scenario: ``none``, ``box`` or ``moving``."""
    if obstacle not in OBSTACLES:
        raise ValueError(f"obstacle must be one of {list(OBSTACLES)}; got {obstacle!r}")
    if obstacle == "box":
        return (box_across_path(primitives),)
    if obstacle == "moving":
        return (moving_box(primitives),)
    return ()


@dataclass
class ArmDiagram:
    """A built diagram and handles of its parts."""

    diagram: object
    arm: PandaArm
    primitives: PosePrimitives
    goal_position: np.ndarray
    goal_orientation: np.ndarray
    obstacles: tuple[Polytope, ...]
    canonical: CanonicalSystem
    dmp: GeneralizedDmp
    controller: DmpMpcController
    pose_command: PoseCommand
    diff_ik: DifferentialIk
    loggers: dict
    mpc_counter: StatusCounter
    visualizer: MeshcatVisualizer | None
    meshcat: Meshcat | None
    settings: ArmSettings


def build_arm_diagram(
    primitives: PosePrimitives,
    *,
    obstacles: tuple[Polytope, ...] = (),
    goal_position: np.ndarray | None = None,
    goal_orientation: np.ndarray | None = None,
    settings: ArmSettings | None = None,
    meshcat: Meshcat | None = None,
) -> ArmDiagram:
    """Build the diagram of the module docstring for one goal pose.

    Args:
        primitives: Learned pose primitives.
        obstacles: 3-D bounded polytopes (static or moving) for the end effector, a
            sequence (drawn as their bounding boxes).
        goal_position: Goal position (3,) (default: the demonstrations' mean).
        goal_orientation: Goal orientation (4,) (default: the demonstrations' average).
        settings: Parameters (default :class:`ArmSettings`).
        meshcat: Add a MeshcatVisualizer on it.

    Raises:
        TypeError: For arguments of the wrong kind (named; a single Polytope as
            ``obstacles``).
        ValueError: For wrong shapes or values (named), or an unbounded obstacle.
    """
    checks.instance("primitives", primitives, PosePrimitives)
    settings = ArmSettings() if settings is None else settings
    checks.instance("settings", settings, ArmSettings)
    if meshcat is not None:
        checks.instance("meshcat", meshcat, Meshcat)
    obstacles = checked_obstacles(obstacles, 3)
    for i, ob in enumerate(obstacles):  # drawn as their bounding boxes
        try:
            ob.vertices()
        except ValueError as err:
            raise ValueError(f"obstacles[{i}] must be a bounded 3-D polytope ({err})") from None
    if goal_position is None:
        gp = primitives.goal_position
    else:
        gp = checks.real_array("goal_position", goal_position, shape=(3,))
    G = primitives.goal_orientation if goal_orientation is None else goal_orientation
    G = check_quaternion(G, name="goal_orientation")
    prims = primitives.primitives
    goal = np.r_[gp, 0.0, 0.0, 0.0]
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, settings.time_step)
    arm = add_panda(plant, scene_graph)
    if obstacles:
        boxes = []
        for ob in obstacles:  # drawn as their bounding boxes
            corners = ob.vertices()
            lo, hi = corners.min(axis=0), corners.max(axis=0)
            boxes.append((0.5 * (lo + hi), hi - lo, ob.velocity))
        ObstacleGeometry.AddToBuilder(builder, scene_graph, boxes)
    table = ReferenceTable(prims, dt=DT)
    canonical = builder.AddSystem(CanonicalSystem(duration=table.duration))
    bank = builder.AddSystem(DmpBank(prims, horizon=settings.horizon, references=table))
    builder.Connect(canonical.get_phase_output_port(), bank.get_phase_input_port())
    dmp = builder.AddSystem(GeneralizedDmp(table, goal=goal))
    lower, upper = settings.workspace
    limits = np.column_stack([np.r_[lower, [-np.inf] * 3], np.r_[upper, [np.inf] * 3]])
    lifted = tuple(ob.inflated(settings.clearance).embed(6, [0, 1, 2]) for ob in obstacles)
    mpc = DmpMpc(
        prims, dt=DT, horizon=settings.horizon, goal=goal, references=table,
        position_limits=limits, obstacles=lifted, obstacle_margin=settings.margin,
    )  # fmt: skip
    controller = DmpMpcController.AddToBuilder(builder, mpc, bank, dmp)
    pose_command = builder.AddSystem(PoseCommand(G))
    builder.Connect(dmp.GetOutputPort("task_state"), pose_command.GetInputPort("task_state"))
    diff_ik = builder.AddSystem(DifferentialIk(arm, dt=DT))
    builder.Connect(pose_command.GetOutputPort("pose"), diff_ik.GetInputPort("pose"))
    desired = diff_ik.GetOutputPort("desired_state")
    builder.Connect(desired, plant.get_desired_state_input_port(arm.model_instance))
    feedforward = builder.AddSystem(JointFeedforward(arm, dt=DT))
    builder.Connect(
        plant.get_state_output_port(arm.model_instance), feedforward.GetInputPort("state")
    )
    builder.Connect(desired, feedforward.GetInputPort("desired_state"))
    builder.Connect(
        feedforward.GetOutputPort("generalized_force"),
        plant.get_applied_generalized_force_input_port(),
    )
    loggers = {
        "state": LogVectorOutput(plant.get_state_output_port(arm.model_instance), builder, DT),
        "command": LogVectorOutput(pose_command.GetOutputPort("pose"), builder, DT),
        "ik_status": LogVectorOutput(diff_ik.GetOutputPort("status"), builder, DT),
    }
    mpc_counter = builder.AddSystem(StatusCounter(len(MPC_STATUS_NAMES), 2, dt=DT))
    builder.Connect(controller.GetOutputPort("status"), mpc_counter.GetInputPort("status"))
    visualizer = None
    if meshcat is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, meshcat, MeshcatVisualizerParams(role=Role.kIllustration)
        )
        # the whole arm and the drawing plane, seen from the front left and above
        set_camera(meshcat, target=(0.25, 0.0, 0.42), distance=1.0, azimuth_deg=35.0,
                   elevation_deg=20.0)  # fmt: skip
    return ArmDiagram(
        diagram=builder.Build(),
        arm=arm,
        primitives=primitives,
        goal_position=gp,
        goal_orientation=G,
        obstacles=tuple(obstacles),
        canonical=canonical,
        dmp=dmp,
        controller=controller,
        pose_command=pose_command,
        diff_ik=diff_ik,
        loggers=loggers,
        mpc_counter=mpc_counter,
        visualizer=visualizer,
        meshcat=meshcat,
        settings=settings,
    )
