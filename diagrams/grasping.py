"""The grasping diagram: learned grasp primitives driving a simulated Shadow hand (paper Sec. 6.2).

Data flow (one ``Diagram``, run by a ``Simulator``)::

    CanonicalSystem (phase s, shared by all 20 DoF)
      -> DmpBank (reference states R[k] and forcing u[k] of the 20 x 4 learned DS)
      -> motion generator (100 Hz): by default the MPC (11)-(15) with the joint limits as
         state constraints (DmpMpcController); or the generalized DMP (8) alone
         (GeneralizedDmp + ConvexCombinationProjector), ``GraspSettings(generator=...)``
      -> HandCommand: desired state [q_d, v_d] of the 20 controlled DoF and the gravity
         feed-forward torque at q_d (J0 gravity mapped to J1 through the couplers)
      -> MultibodyPlant (discrete, SAP): Shadow hand with PD position control on its 20
         actuators, the table and the cylinder standing where the grasp wants it
      -> MeshcatVisualizer (optional, with recording for the HTML replay).

Modes (:data:`MODES`):

- ``"open-loop"``: the paper's hardware runs. The motion generator integrates its own state
  and its output is the PD reference; the plant's state is not fed back.
- ``"closed-loop"``: state feedback through a band (:class:`BandedDmp`). The motion
  generator integrates its own state while every controlled DoF is within
  ``GraspSettings.feedback_band`` of the measured one (shifted by the goal, the finger
  offsets removed, through a first-order filter of ``feedback_filter_time``); a DoF
  further away restarts from the band's edge with the DS's own velocity. Restarting every
  DoF from the measurement at every step (band 0) leaves the PD with only the
  one-step-ahead error, ≈ v·dt and a·dt: the servo loses its stiffness (``kp`` is scaled
  by ≈ dt, the damping feed-forward at v_d ≈ v cancels the joints' damping), the descent
  and the squeeze push the joints away (the wrist to its limit, the cylinder by 3-6 cm)
  and the DS starts from the pushed state, since it has no memory of where it should be
  (16/36 sweep runs passed). The band keeps the servo's stiffness inside it and bounds
  the lead of the reference over a blocked joint outside it.

The motion's duration τ and its goal (default: the grasp's final configuration on the chosen
object) are parameters. :func:`run_grasp` builds, runs and evaluates one grasp and returns a
:class:`GraspResult` with the JSON fields of the ``drake-dmp grasp`` command.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams, Role
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from drake_dmp.hand.approach import ApproachCommand
from drake_dmp.hand.banded_dmp import BandedDmp
from drake_dmp.hand.grasps import GraspLibrary, load_grasps
from drake_dmp.hand.names import CONTROLLED_DOF_NAMES
from drake_dmp.hand.plant import add_shadow_hand
from drake_dmp.hand.scene import CYLINDERS, add_scene
from drake_dmp.hand.squeeze import squeeze_increment
from drake_dmp.hand.systems import HandCommand, MeasuredDmpState
from drake_dmp.model.primitives import PrimitiveSet
from drake_dmp.online.references import ReferenceTable
from drake_dmp.systems.canonical import CanonicalSystem
from drake_dmp.systems.dmp_bank import DmpBank
from drake_dmp.systems.generalized_dmp import GeneralizedDmp

_log = logging.getLogger(__name__)


#: Motion-generation modes.
MODES: tuple[str, ...] = ("open-loop", "closed-loop")
#: Motion generators.
GENERATORS: tuple[str, ...] = ("mpc", "generalized-dmp")


@dataclass(frozen=True)
class GraspSettings:
    """Simulation and control settings.

    Attributes:
        time_step: Plant time step, s (discrete SAP plant; 5 ms runs ≈ 4x faster than real
            time with contact and keeps the joint limits to < 1e-3 rad).
        contact_model: ``MultibodyPlantConfig.contact_model`` (the cylinders are compliant
            hydroelastic, the table rigid; the hand's capsules fall back to point contact).
        control_period: Period of the motion generator, s (paper: 100 Hz).
        duration: Motion duration τ, s; None: the mean demonstration duration.
        settle_time: Simulated time after τ, s (the DS settle within ≈ 0.5 τ).
        kp_scale: Factor on the MJCF position gains.
        kd: Derivative gain of every actuator, N·m·s/rad (the joints also have the MJCF
            damping).
        horizon: MPC preview window P, steps.
        generator: ``"mpc"`` (default): the MPC (14)/(15) with the joint limits as state
            constraints; ``"generalized-dmp"``: the implicit DS (8) alone (no constraints).
        limit_margin: The MPC keeps positions this far inside the joint limits, rad (room
            for the PD tracking error).
        contact_distance: A fingertip touches the object when its signed distance is at most
            this, m.
        gravity_feedforward: Add the gravity torque at the reference configuration.
        damping_feedforward: Add the joint-damping torque at the reference velocity (the
            MJCF joints have 0.1-0.5 N·m·s/rad of damping against PD gains of 1-5 N·m/rad,
            which would otherwise make the hand lag by ~0.2 rad during the motion).
        approach: Carry the hand on the approach arm (:class:`drake_dmp.hand.plant.
            ApproachArm`) and bring it to the object as the paper's arm did (Sec. 6.2):
            the hand starts ``approach_height`` above its grasp pose, where the cylinder is
            out of the fingers' reach, and descends along the cylinder's axis with a
            minimum-jerk profile on the common phase. Along that axis the object's cross
            section is constant, so a final configuration that clears the object clears it
            during the whole descent. False: the hand is welded at the grasp pose.
        approach_height: Retreat height of the hand above the grasp pose, m (at 0.12 m every
            start configuration is > 20 mm above the top of either cylinder).
        approach_start: Phase s at which the descent starts.
        approach_end: Phase s at which the hand arrives (the fingers' DMP are then within a
            few percent of their goal and are only slightly more open than the grasp).
        approach_clearance: During the descent the contact fingertips are held this far
            (m) further from the object along their contact normals (pre-grasp aperture: the
            final configuration grazes the cylinder at 0.2-1 mm), ramped in before the descent
            starts and out after the arrival.
        squeeze_depth: The paper's "empiric small increment" past the final configuration
            (Sec. 6.2): after the arrival the contact fingers' joints are commanded on,
            ramped in over ``squeeze_phase``, by the least-norm joint increment that moves
            each contact fingertip this far (plus its remaining gap) into the object along
            the contact normal, m. 0: no squeeze.
        squeeze_max_step: Largest squeeze increment of one joint, rad (a free finger then
            ends at most this far from the final configuration).
        squeeze_phase: Phase duration of the squeeze ramp.
        feedback_band: Closed-loop mode: the motion generator keeps its own state while each
            controlled DoF's position is within this band of the measured one and restarts
            a DoF from the band's edge (with the DS's own velocity) when it is outside, rad
            (:class:`BandedDmp`). The PD's tracking error in an unobstructed motion stays
            below ≈ 0.07 rad (measured over the nine grasps), so the band does not fight
            the servo's lag, and it bounds the reference's lead over a blocked or pushed
            joint to ``kp * band`` of torque. It must also exceed the squeeze (up to
            ``squeeze_max_step``): a fingertip stopped by the object is that far behind its
            reference (band 0.03 rad: 32/36 closed-loop runs, contact lost on the small
            cylinder's large-diameter and parallel-extension grasps; 0.1: 36/36).
            0 restarts from the measurement every step (16/36).
        feedback_filter_time: Closed-loop mode: time constant of the first-order filter
            of the measured positions that the band compares with, s (0: the raw
            measurement). The servo's rebound after a push overshoots the band (tripod,
            MFJ2 pushed 0.4 rad: 0.12 rad past the reference for ~50 ms) and a band test on
            the raw measurement drags the reference along with it (commanded jump 0.12
            rad/sample, the command 0.5 rad above the open-loop one); through the filter
            such a transient stays inside the band, and a sustained deviation moves the
            band's edge, and the restarted DS, by at most ``dt / (T + dt)`` of the
            deviation per step.
    """

    time_step: float = 5e-3
    contact_model: str = "hydroelastic_with_fallback"
    control_period: float = 0.01
    duration: float | None = None
    settle_time: float = 0.6
    kp_scale: float = 1.0
    kd: float = 0.0
    horizon: int = 5
    generator: str = "mpc"
    limit_margin: float = 0.0
    contact_distance: float = 1e-3
    gravity_feedforward: bool = True
    damping_feedforward: bool = True
    approach: bool = True
    approach_height: float = 0.12
    approach_start: float = 0.6
    approach_end: float = 1.3
    approach_clearance: float = 0.003
    squeeze_depth: float = 0.002
    squeeze_max_step: float = 0.04
    squeeze_phase: float = 0.15
    feedback_band: float = 0.1
    feedback_filter_time: float = 0.05

    @property
    def motion_phase(self) -> float:
        """Phase at which the commanded motion (fingers, arm, squeeze) is complete."""
        if not self.approach:
            return 1.0
        return max(1.0, self.approach_end + self.squeeze_phase)

    def __post_init__(self) -> None:
        for name in ("time_step", "control_period"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"GraspSettings.{name} must be > 0 s; got {value}")
        if self.duration is not None and not (np.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f"GraspSettings.duration must be > 0 s or None; got {self.duration}")
        if not self.settle_time >= 0:
            raise ValueError(f"GraspSettings.settle_time must be >= 0 s; got {self.settle_time}")
        if self.generator not in GENERATORS:
            raise ValueError(
                f"GraspSettings.generator must be one of {GENERATORS}; got {self.generator!r}"
            )
        if not (np.isfinite(self.approach_height) and self.approach_height >= 0):
            raise ValueError(
                f"GraspSettings.approach_height must be >= 0 m; got {self.approach_height}"
            )
        if not (0 <= self.approach_start < self.approach_end):
            raise ValueError(
                "GraspSettings.approach_start and approach_end must satisfy "
                f"0 <= start < end; got {self.approach_start}, {self.approach_end}"
            )
        if not (np.isfinite(self.squeeze_depth) and self.squeeze_depth >= 0):
            raise ValueError(
                f"GraspSettings.squeeze_depth must be >= 0 m; got {self.squeeze_depth}"
            )
        if not self.feedback_band >= 0:
            raise ValueError(
                f"GraspSettings.feedback_band must be >= 0 rad; got {self.feedback_band}"
            )
        if not (np.isfinite(self.feedback_filter_time) and self.feedback_filter_time >= 0):
            raise ValueError(
                "GraspSettings.feedback_filter_time must be a finite number >= 0 s; "
                f"got {self.feedback_filter_time}"
            )
        if not self.squeeze_phase > 0:
            raise ValueError(f"GraspSettings.squeeze_phase must be > 0; got {self.squeeze_phase}")
        ratio = self.control_period / self.time_step
        if abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(
                f"GraspSettings.control_period ({self.control_period}) must be a multiple of "
                f"time_step ({self.time_step})"
            )


@dataclass
class GraspDiagram:
    """A built grasping diagram and handles to its parts (see :func:`build_grasp_diagram`)."""

    diagram: object
    plant: object
    scene_graph: object
    hand: object
    object_body: object
    canonical: CanonicalSystem
    bank: DmpBank
    generator: object
    controller: object
    command: HandCommand
    measured: MeasuredDmpState | None
    visualizer: MeshcatVisualizer | None
    state_log: object
    desired_log: object
    references: ReferenceTable
    primitives: PrimitiveSet
    goal: np.ndarray
    mode: str
    generator_name: str
    settings: GraspSettings
    approach: ApproachCommand | None = None

    def initialize(self, context, q0: np.ndarray) -> None:
        """Set the hand (plant and motion generator) to ``q0`` at rest, phase 0.

        With the approach arm, the arm is put at its retreat height, at rest.
        """
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        instance = self.hand.model_instance
        self.plant.SetPositions(plant_context, instance, self.hand.to_positions(q0))
        self.plant.SetVelocities(plant_context, instance, np.zeros(self.hand.selection.shape[1]))
        if self.hand.arm is not None:
            arm = self.hand.arm.model_instance
            z0 = self.approach.arm_height(0.0)[0] if self.approach is not None else 0.0
            self.plant.SetPositions(plant_context, arm, [z0])
            self.plant.SetVelocities(plant_context, arm, [0.0])
        generator_context = self.generator.GetMyMutableContextFromRoot(context)
        if hasattr(self.generator, "set_goal"):
            self.generator.set_goal(generator_context, self.goal)
        if hasattr(self.generator, "set_state"):
            self.generator.set_state(generator_context, np.asarray(q0, float))


def _add_generator(builder, bank, hand, goal, mode, settings, plant):
    """The motion generator.

    Open loop: a :class:`GeneralizedDmp` integrating its own state, driven by the MPC or by
    the projector (8). Closed loop: the same, a :class:`BandedDmp` fed the measured state.

    Returns:
        (generator system, desired-state port, whether that port is in task units,
        measured-state system or None, MPC controller or None, name).
    """
    measured = None
    if mode == "closed-loop":
        measured = builder.AddSystem(
            MeasuredDmpState(
                hand, goal=goal, offset=settings.approach or settings.squeeze_depth > 0
            )
        )
        builder.Connect(
            plant.get_state_output_port(hand.model_instance), measured.GetInputPort("hand_state")
        )
        dmp = builder.AddSystem(
            BandedDmp(
                bank.references,
                goal=goal,
                band=settings.feedback_band,
                filter_time=settings.feedback_filter_time,
            )
        )
        builder.Connect(measured.get_output_port(), dmp.GetInputPort("measured"))
        state_port, task_port = dmp.GetOutputPort("feedback_state"), "feedback_task_state"
    else:
        dmp = builder.AddSystem(GeneralizedDmp(bank.references, goal=goal))
        state_port, task_port = dmp.GetOutputPort("state"), "task_state"
    builder.Connect(bank.GetOutputPort("forcing"), dmp.GetInputPort("forcing"))
    if settings.generator == "mpc":
        from drake_dmp.online.mpc import DmpMpc
        from drake_dmp.systems.mpc_controller import DmpMpcController

        margin = settings.limit_margin
        limits = np.column_stack([hand.position_lower + margin, hand.position_upper - margin])
        mpc = DmpMpc(
            bank.references.primitives,
            dt=bank.references.dt,
            horizon=settings.horizon,
            goal=goal,
            position_limits=limits,
            references=bank.references,
        )
        ctrl = builder.AddSystem(DmpMpcController(mpc))
        builder.Connect(dmp.GetOutputPort(task_port), ctrl.GetInputPort("state"))
        for name in ("reference_window", "forcing_window"):
            builder.Connect(bank.GetOutputPort(name), ctrl.GetInputPort(name))
        builder.Connect(ctrl.GetOutputPort("weights"), dmp.GetInputPort("weights"))
        builder.Connect(ctrl.GetOutputPort("auxiliary"), dmp.GetInputPort("auxiliary"))
        return dmp, dmp.GetOutputPort("state"), False, measured, ctrl, "mpc"
    from drake_dmp.systems.projector import ConvexCombinationProjector

    projector = ConvexCombinationProjector.AddToBuilder(builder, bank, state_port)
    builder.Connect(projector.GetOutputPort("weights"), dmp.GetInputPort("weights"))
    return dmp, dmp.GetOutputPort("state"), False, measured, None, "generalized-dmp"


def build_grasp_diagram(
    primitives: PrimitiveSet,
    grasp: str,
    object: str,
    *,
    mode: str = "open-loop",
    goal: np.ndarray | None = None,
    settings: GraspSettings | None = None,
    library: GraspLibrary | None = None,
    meshcat: Meshcat | None = None,
) -> GraspDiagram:
    """Build the grasping diagram for one grasp on one cylinder.

    Args:
        primitives: The grasp's learned primitives (20 DoF).
        grasp: Grasp key or name (for the object's position and the default goal).
        object: ``"large"`` or ``"small"``.
        mode: ``"open-loop"`` or ``"closed-loop"``.
        goal: Goal (20,); default the grasp's final configuration on ``object``.
        settings: Simulation settings.
        library: Grasp library (default: the packaged one).
        meshcat: Add a MeshcatVisualizer on it.

    Returns:
        The diagram and handles.

    Raises:
        ValueError: For an unknown mode or object, or a goal of the wrong shape.
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}; got {mode!r}")
    if object not in CYLINDERS:
        raise ValueError(f"object must be one of {sorted(CYLINDERS)}; got {object!r}")
    settings = GraspSettings() if settings is None else settings
    library = load_grasps() if library is None else library
    g = library.grasp(grasp)
    F = len(CONTROLLED_DOF_NAMES)
    if primitives.dof_names != CONTROLLED_DOF_NAMES:
        raise ValueError(
            f"primitives must cover the 20 controlled DoF {CONTROLLED_DOF_NAMES}; "
            f"got {primitives.dof_names}"
        )
    goal = g.final(object) if goal is None else np.asarray(goal, dtype=float)
    if goal.shape != (F,) or not np.all(np.isfinite(goal)):
        raise ValueError(f"goal must be a finite array of shape ({F},); got {goal.shape}")
    duration = primitives.duration if settings.duration is None else settings.duration

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(
        MultibodyPlantConfig(
            time_step=settings.time_step,
            discrete_contact_approximation="sap",
            contact_model=settings.contact_model,
        ),
        builder,
    )
    hand = add_shadow_hand(
        plant, scene_graph, kp_scale=settings.kp_scale, kd=settings.kd, arm=settings.approach
    )
    body = add_scene(plant, object=object, position=g.object_position(object))
    plant.Finalize()

    references = ReferenceTable(primitives, dt=settings.control_period, duration=duration)
    canonical = builder.AddSystem(CanonicalSystem(duration=duration))
    bank = builder.AddSystem(DmpBank(primitives, references=references, horizon=settings.horizon))
    builder.Connect(canonical.get_phase_output_port(), bank.get_phase_input_port())
    generator, state_port, absolute, measured, controller, name = _add_generator(
        builder, bank, hand, goal, mode, settings, plant
    )
    command = builder.AddSystem(
        HandCommand(
            hand,
            goal=goal,
            gravity=settings.gravity_feedforward,
            damping=settings.damping_feedforward,
            absolute=absolute,
            offset=settings.approach or settings.squeeze_depth > 0,
        )
    )
    builder.Connect(state_port, command.GetInputPort("dmp_state"))
    approach = None
    if settings.approach or settings.squeeze_depth > 0:
        approach = builder.AddSystem(
            ApproachCommand(
                duration=duration,
                height=settings.approach_height if settings.approach else 0.0,
                start=settings.approach_start if settings.approach else 0.0,
                end=settings.approach_end if settings.approach else 1.0,
                mass=hand.arm.carried_mass if hand.arm is not None else 0.0,
                gravity=float(np.linalg.norm(plant.gravity_field().gravity_vector())),
                squeeze=np.zeros(F),  # set below, once the geometry can be queried
                squeeze_phase=settings.squeeze_phase,
            )
        )
        builder.Connect(canonical.get_phase_output_port(), approach.GetInputPort("phase"))
        builder.Connect(approach.GetOutputPort("finger_offset"), command.GetInputPort("offset"))
        if measured is not None:
            builder.Connect(
                approach.GetOutputPort("finger_offset"), measured.GetInputPort("offset")
            )
        if hand.arm is not None:
            arm = hand.arm.model_instance
            builder.Connect(
                approach.GetOutputPort("arm_desired_state"),
                plant.get_desired_state_input_port(arm),
            )
            builder.Connect(
                approach.GetOutputPort("arm_feedforward"), plant.get_actuation_input_port(arm)
            )
    builder.Connect(
        command.GetOutputPort("desired_state"),
        plant.get_desired_state_input_port(hand.model_instance),
    )
    builder.Connect(
        command.GetOutputPort("feedforward"), plant.get_actuation_input_port(hand.model_instance)
    )
    visualizer = None
    if meshcat is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, meshcat, MeshcatVisualizerParams(role=Role.kIllustration)
        )
    state_log = LogVectorOutput(
        plant.get_state_output_port(hand.model_instance), builder, settings.control_period
    )
    desired_log = LogVectorOutput(
        command.GetOutputPort("desired_state"), builder, settings.control_period
    )
    diagram = builder.Build()
    diagram.set_name(f"grasping_{g.key}_{object}")
    if approach is not None and settings.squeeze_depth > 0:
        plant_context = plant.GetMyMutableContextFromRoot(diagram.CreateDefaultContext())
        approach.set_offsets(
            *squeeze_increment(
                plant, hand, body, plant_context, goal, g.contact_fingers,
                settings.squeeze_depth, clearance=settings.approach_clearance,
                max_step=settings.squeeze_max_step,
            )
        )  # fmt: skip
    return GraspDiagram(
        diagram=diagram,
        plant=plant,
        scene_graph=scene_graph,
        hand=hand,
        object_body=body,
        canonical=canonical,
        bank=bank,
        generator=generator,
        controller=controller,
        command=command,
        measured=measured,
        visualizer=visualizer,
        state_log=state_log,
        desired_log=desired_log,
        references=references,
        primitives=primitives,
        goal=goal,
        mode=mode,
        generator_name=name,
        settings=settings,
        approach=approach,
    )
