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
  offsets removed); a DoF further away restarts from the band's edge and the measured
  velocity. Restarting every DoF from the measurement at every step (band 0) leaves the PD
  with only the one-step-ahead error, ≈ v·dt and a·dt: the servo loses its stiffness
  (``kp`` is scaled by ≈ dt, the damping feed-forward at v_d ≈ v cancels the joints'
  damping), the descent and the squeeze push the joints away (the wrist to its limit, the
  cylinder by 3-6 cm) and the DS starts from the pushed state, since it has no memory of
  where it should be (16/36 sweep runs passed). The band keeps the servo's stiffness
  inside it and bounds the lead of the reference over a blocked joint outside it.

The motion's duration τ and its goal (default: the grasp's final configuration on the chosen
object) are parameters. :func:`run_grasp` builds, runs and evaluates one grasp and returns a
:class:`GraspResult` with the JSON fields of the ``drake-dmp grasp`` command.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams, Role
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import LogVectorOutput

from drake_dmp.hand.primitives import learn_grasps
from drake_dmp.hand.grasps import GraspLibrary, load_grasps
from drake_dmp.model.primitives import PrimitiveSet
from drake_dmp.online.references import ReferenceTable
from drake_dmp.hand.scene import CYLINDERS, add_scene, set_camera
from drake_dmp.hand.plant import CONTROLLED_DOF_NAMES, FINGERS, JOINT_PREFIX, add_shadow_hand
from drake_dmp.systems.canonical import CanonicalSystem
from drake_dmp.systems.dmp_bank import DmpBank
from drake_dmp.systems.generalized_dmp import GeneralizedDmp

__all__ = [
    "MODES",
    "ApproachCommand",
    "GraspDiagram",
    "GraspResult",
    "GraspSettings",
    "HandCommand",
    "build_grasp_diagram",
    "run_grasp",
    "run_grasps",
    "squeeze_increment",
]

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
            a DoF from the band's edge (and the measured velocity) when it is outside, rad
            (:class:`BandedDmp`). The PD's tracking error in an unobstructed motion stays
            below ≈ 0.07 rad (measured over the nine grasps), so the band does not fight
            the servo's lag, and it bounds the reference's lead over a blocked or pushed
            joint to ``kp * band`` of torque. It must also exceed the squeeze (up to
            ``squeeze_max_step``): a fingertip stopped by the object is that far behind its
            reference (band 0.03 rad: 32/36 closed-loop runs, contact lost on the small
            cylinder's large-diameter and parallel-extension grasps; 0.1: 36/36).
            0 restarts from the measurement every step (16/36).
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
        if not self.squeeze_phase > 0:
            raise ValueError(f"GraspSettings.squeeze_phase must be > 0; got {self.squeeze_phase}")
        ratio = self.control_period / self.time_step
        if abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(
                f"GraspSettings.control_period ({self.control_period}) must be a multiple of "
                f"time_step ({self.time_step})"
            )


@dataclass(frozen=True)
class GraspResult:
    """Outcome of one simulated grasp (the first fields are the JSON of ``drake-dmp grasp``).

    Attributes:
        grasp: Grasp key.
        object: ``"large"`` or ``"small"``.
        start: Start configuration name (or ``"custom"``).
        final_joint_error_rad: Max over the 20 DoF of |q(T) - final configuration|.
        max_joint_limit_violation_rad: Largest excursion of any controlled DoF beyond its
            limits over the run (0 if none).
        fingers_in_contact: Fingertips within ``contact_distance`` of the object at the end.
        object_displacement_m: Distance the cylinder moved, m.
        sim_seconds: Simulated time, s.
        wall_seconds: Wall time of ``Simulator.AdvanceTo``, s.
        realtime_factor: sim_seconds / wall_seconds.
        mode: ``"open-loop"`` or ``"closed-loop"``.
        generator: ``"mpc"`` or ``"generalized-dmp"``.
        duration: τ used, s.
        contact_fingers: The grasp's contact fingertips (from the library).
        times: Log times (T,), s.
        positions: Measured controlled DoF (T, 20), rad.
        desired: Commanded controlled DoF (T, 20), rad.
        goal: Goal (20,), rad.
    """

    grasp: str
    object: str
    start: str
    final_joint_error_rad: float
    max_joint_limit_violation_rad: float
    fingers_in_contact: list[str]
    object_displacement_m: float
    sim_seconds: float
    wall_seconds: float
    realtime_factor: float
    mode: str = "open-loop"
    generator: str = "mpc"
    duration: float = 0.0
    contact_fingers: tuple[str, ...] = ()
    times: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    positions: np.ndarray = field(default_factory=lambda: np.zeros((0, 20)), repr=False)
    desired: np.ndarray = field(default_factory=lambda: np.zeros((0, 20)), repr=False)
    goal: np.ndarray = field(default_factory=lambda: np.zeros(20), repr=False)

    _JSON_FIELDS = (
        "grasp",
        "object",
        "start",
        "final_joint_error_rad",
        "max_joint_limit_violation_rad",
        "fingers_in_contact",
        "object_displacement_m",
        "sim_seconds",
        "wall_seconds",
        "realtime_factor",
    )

    @property
    def all_contacts(self) -> bool:
        """Whether every contact fingertip of the grasp touches the object."""
        return set(self.contact_fingers) <= set(self.fingers_in_contact)

    def to_json_dict(self) -> dict:
        """The JSON fields of issue 4 (plus mode, generator and duration)."""
        data = asdict(self)
        out = {k: data[k] for k in self._JSON_FIELDS}
        out["fingers_in_contact"] = list(self.fingers_in_contact)
        out.update(mode=self.mode, generator=self.generator, duration=self.duration)
        return out

    def to_json(self) -> str:
        """JSON text of :meth:`to_json_dict`."""
        return json.dumps(self.to_json_dict(), indent=2)


class HandCommand(LeafSystem):
    """From the motion generator's state to the hand's PD reference and gravity feed-forward.

    .. pydrake_system::

        name: HandCommand
        input_ports:
        - dmp_state
        - offset (optional)
        output_ports:
        - desired_state
        - feedforward

    ``dmp_state`` (F, 2) flattened in C order, shifted coordinates ``[q_f - g_f, q̇_f]``;
    the goal g (20,) is a numeric parameter. ``desired_state`` = ``[q_d (20), v_d (20)]`` in
    actuator order (the plant's desired-state input); ``feedforward`` (20) = the actuation
    that cancels gravity at ``q_d``: ``-Cᵀ τ_g(C q_d)`` with the coupling C (24 x 20), so the
    gravity torque on each coupled J0 is carried by its J1 actuator. Both outputs depend on
    the input and the parameter only (they are recomputed at the control rate, not at every
    plant step).

    Args:
        hand: The :class:`drake_dmp.hand.plant.ShadowHand` of a finalized plant.
        goal: Default goal (20,).
        gravity: Compensate gravity.
        damping: Compensate the joint damping.
        absolute: The input is ``[q_f, q̇_f]`` in task units (an MPC's ``next_state``), not
            shifted by the goal.
        offset: Declare an ``offset`` input (20), added to the commanded positions (the
            squeeze of :class:`ApproachCommand`).
    """

    def __init__(
        self,
        hand,
        *,
        goal: np.ndarray,
        gravity: bool = True,
        damping: bool = True,
        absolute: bool = False,
        offset: bool = False,
    ) -> None:
        super().__init__()
        self._absolute = bool(absolute)
        self._hand = hand
        self._plant = hand.plant
        self._plant_context = self._plant.CreateDefaultContext()
        self._gravity = bool(gravity)
        names = hand.position_names
        self._damping = (
            np.array([hand.joint(n).default_damping() for n in names])
            if damping
            else np.zeros(len(names))
        )
        F = len(CONTROLLED_DOF_NAMES)
        self._goal_index = self.DeclareNumericParameter(BasicVector(np.asarray(goal, float)))
        self._input = self.DeclareVectorInputPort("dmp_state", 2 * F)
        self._offset = self.DeclareVectorInputPort("offset", F) if offset else None
        deps = {self.all_input_ports_ticket(), self.all_parameters_ticket()}
        self.DeclareVectorOutputPort("desired_state", 2 * F, self._calc_desired, deps)
        self.DeclareVectorOutputPort("feedforward", F, self._calc_feedforward, deps)

    def set_goal(self, context, goal: np.ndarray) -> None:
        """Store the goal (20,) in ``context``."""
        context.get_mutable_numeric_parameter(self._goal_index).SetFromVector(goal)

    def _q_v(self, context) -> tuple[np.ndarray, np.ndarray]:
        x = self._input.Eval(context).reshape(-1, 2)
        q = x[:, 0].copy()
        if not self._absolute:
            q += context.get_numeric_parameter(self._goal_index).value()
        if self._offset is not None:
            q += self._offset.Eval(context)
        return q, x[:, 1]

    def _calc_desired(self, context, output) -> None:
        q, v = self._q_v(context)
        output.SetFromVector(np.concatenate([q, v]))

    def _calc_feedforward(self, context, output) -> None:
        q, v = self._q_v(context)
        C = self._hand.coupling
        tau = self._damping * (C @ v)
        if self._gravity:
            instance = self._hand.model_instance
            self._plant.SetPositions(self._plant_context, instance, C @ q)
            tau_g = self._plant.CalcGravityGeneralizedForces(self._plant_context)
            tau = tau - self._plant.GetVelocitiesFromArray(instance, tau_g)
        output.SetFromVector(C.T @ tau)


class MeasuredDmpState(LeafSystem):
    """The plant's controlled DoF as a motion-generator state ``[q - g, q̇]`` (F, 2) flattened.

    .. pydrake_system::

        name: MeasuredDmpState
        input_ports:
        - hand_state
        output_ports:
        - dmp_state

    ``hand_state`` is the plant's state output of the hand instance (24 positions, 24
    velocities); the goal is a numeric parameter. With ``absolute`` the output is
    ``[q, q̇]`` in task units (the ``state`` input of a DmpMpcController). With ``offset``
    an ``offset`` input (20) is subtracted from q (the finger offset that
    :class:`HandCommand` adds to the reference).
    """

    def __init__(
        self, hand, *, goal: np.ndarray, absolute: bool = False, offset: bool = False
    ) -> None:
        super().__init__()
        self._hand = hand
        self._absolute = bool(absolute)
        F = len(CONTROLLED_DOF_NAMES)
        self._goal_index = self.DeclareNumericParameter(BasicVector(np.asarray(goal, float)))
        self._input = self.DeclareVectorInputPort("hand_state", 2 * hand.selection.shape[1])
        self._offset = self.DeclareVectorInputPort("offset", F) if offset else None
        self.DeclareVectorOutputPort(
            "dmp_state",
            2 * F,
            self._calc,
            {self.all_input_ports_ticket(), self.all_parameters_ticket()},
        )

    def set_goal(self, context, goal: np.ndarray) -> None:
        """Store the goal (20,) in ``context``."""
        context.get_mutable_numeric_parameter(self._goal_index).SetFromVector(goal)

    def _calc(self, context, output) -> None:
        x = self._input.Eval(context)
        n = self._hand.selection.shape[1]
        q = self._hand.selection @ x[:n]
        v = self._hand.selection @ x[n:]
        goal = 0.0 if self._absolute else context.get_numeric_parameter(self._goal_index).value()
        if self._offset is not None:  # the motion generator's own state excludes the offset
            q = q - self._offset.Eval(context)
        output.SetFromVector(np.column_stack([q - goal, v]).ravel())


def _min_jerk(u: float) -> tuple[float, float, float]:
    """Minimum-jerk profile on [0, 1] (clipped) and its first two derivatives in u."""
    if u <= 0.0:
        return 0.0, 0.0, 0.0
    if u >= 1.0:
        return 1.0, 0.0, 0.0
    return (
        u**3 * (10 - 15 * u + 6 * u**2),
        30 * u**2 * (1 - u) ** 2,
        60 * u * (1 - u) * (1 - 2 * u),
    )


class ApproachCommand(LeafSystem):
    """The arm's approach and the squeeze, both on the common phase s.

    .. pydrake_system::

        name: ApproachCommand
        input_ports:
        - phase
        output_ports:
        - arm_desired_state
        - arm_feedforward
        - finger_offset

    ``arm_desired_state`` = ``[z, ż]`` of the approach arm: ``z = h (1 - m(u))`` with the
    minimum-jerk profile m and ``u = (s - s_0) / (s_1 - s_0)``, so the hand descends by the
    retreat height h between the phases s_0 and s_1 (ṡ = 1 / τ). ``arm_feedforward`` is the
    force that carries the hand's weight and its commanded acceleration. ``finger_offset``
    (20) is the squeeze increment Δq ramped in with m((s - s_1) / Δs) after the arrival.

    Args:
        duration: τ, s.
        height: Retreat height h, m.
        start: s_0.
        end: s_1.
        mass: Carried mass, kg.
        gravity: Magnitude of gravity, m/s².
        squeeze: Δq (20,), rad.
        squeeze_phase: Δs.
    """

    def __init__(
        self,
        *,
        duration: float,
        height: float,
        start: float,
        end: float,
        mass: float,
        gravity: float,
        squeeze: np.ndarray,
        squeeze_phase: float,
    ) -> None:
        super().__init__()
        self._tau, self._h = float(duration), float(height)
        self._s0, self._s1 = float(start), float(end)
        self._mass, self._g = float(mass), float(gravity)
        self._squeeze = np.asarray(squeeze, dtype=float).copy()
        self._opening = np.zeros_like(self._squeeze)
        self._ds = float(squeeze_phase)
        self._phase = self.DeclareVectorInputPort("phase", 1)
        deps = {self.all_input_ports_ticket()}
        self.DeclareVectorOutputPort("arm_desired_state", 2, self._calc_arm, deps)
        self.DeclareVectorOutputPort("arm_feedforward", 1, self._calc_force, deps)
        self.DeclareVectorOutputPort("finger_offset", len(self._squeeze), self._calc_offset, deps)

    @property
    def squeeze(self) -> np.ndarray:
        """The squeeze increment Δq (20,), rad."""
        return self._squeeze.copy()

    @property
    def opening(self) -> np.ndarray:
        """The pre-grasp clearance offset (20,), rad, held during the approach."""
        return self._opening.copy()

    def set_offsets(self, opening: np.ndarray, squeeze: np.ndarray) -> None:
        """Replace the clearance offset and Δq (20,); call before creating contexts."""
        for name, value in (("opening", opening), ("squeeze", squeeze)):
            value = np.asarray(value, dtype=float)
            if value.shape != self._squeeze.shape or not np.all(np.isfinite(value)):
                raise ValueError(
                    f"{name} must be finite with shape {self._squeeze.shape}; got {value.shape}"
                )
        self._opening = np.asarray(opening, dtype=float).copy()
        self._squeeze = np.asarray(squeeze, dtype=float).copy()

    def arm_height(self, phase: float) -> tuple[float, float, float]:
        """``(z, ż, z̈)`` of the arm at phase s, m, m/s, m/s²."""
        span = (self._s1 - self._s0) * self._tau
        m, dm, ddm = _min_jerk((phase - self._s0) / (self._s1 - self._s0))
        return self._h * (1 - m), -self._h * dm / span, -self._h * ddm / span**2

    def _s(self, context) -> float:
        return float(self._phase.Eval(context)[0])

    def _calc_arm(self, context, output) -> None:
        z, zd, _ = self.arm_height(self._s(context))
        output.SetFromVector([z, zd])

    def _calc_force(self, context, output) -> None:
        _, _, zdd = self.arm_height(self._s(context))
        output.SetFromVector([self._mass * (self._g + zdd)])

    def offset(self, phase: float) -> np.ndarray:
        """Finger offset (20,) at phase s.

        The clearance is ramped in before the descent and out after the arrival, the
        squeeze ramped in after the arrival.
        """
        ramp_in = _min_jerk(phase / self._s0)[0] if self._s0 > 0 else 1.0
        close = _min_jerk((phase - self._s1) / self._ds)[0]
        return (ramp_in - close) * self._opening + close * self._squeeze

    def _calc_offset(self, context, output) -> None:
        output.SetFromVector(self.offset(self._s(context)))


def fingertip_normal_increments(
    plant, hand, object_body, plant_context, q_final: np.ndarray, fingers
) -> tuple[np.ndarray, np.ndarray]:
    """Joint increments that move each contact fingertip along its contact normal.

    For each contact fingertip at the final configuration: the closest points between its
    distal capsule and the object, the contact normal n (object to fingertip) and the
    translational Jacobian J of the fingertip's closest point over that finger's flexion
    joints (controlled DoF, J0 through the coupler; abduction J3/LFJ4 excluded, all thumb
    joints). ``-Jᵀn / |Jᵀn|²`` is the least-norm increment per metre towards the object.

    Args:
        plant: Finalized plant.
        hand: :class:`drake_dmp.hand.plant.ShadowHand`.
        object_body: The cylinder's body.
        plant_context: A plant context (of a diagram with the SceneGraph) with the object at
            its grasp pose and the arm (if any) at 0; the hand positions are overwritten.
        q_final: Final configuration (20,).
        fingers: Contact fingertip keys.

    Returns:
        ``(per_metre, gaps)``: shape (K, 20) increments per metre of motion into the object
        and the K fingertips' signed distances, m.
    """
    from pydrake.multibody.tree import JacobianWrtVariable

    instance = hand.model_instance
    plant.SetPositions(plant_context, instance, hand.to_positions(q_final))
    query = plant.get_geometry_query_input_port().Eval(plant_context)
    inspector = query.inspector()
    (object_id,) = plant.GetCollisionGeometriesForBody(object_body)
    per_metre, gaps = np.zeros((len(fingers), len(CONTROLLED_DOF_NAMES))), np.zeros(len(fingers))
    for k, finger in enumerate(fingers):
        body = plant.GetBodyByName(JOINT_PREFIX + FINGERS[finger], instance)
        (tip_id,) = plant.GetCollisionGeometriesForBody(body)
        r = query.ComputeSignedDistancePairClosestPoints(tip_id, object_id)
        # nhat_BA_W points from B to A.
        if r.id_A == tip_id:
            p_GC, normal = r.p_ACa, np.asarray(r.nhat_BA_W)
        else:
            p_GC, normal = r.p_BCb, -np.asarray(r.nhat_BA_W)
        p_BC = inspector.GetPoseInFrame(tip_id) @ p_GC
        J = plant.CalcJacobianTranslationalVelocity(
            plant_context, JacobianWrtVariable.kV, body.body_frame(), p_BC,
            plant.world_frame(), plant.world_frame(),
        )  # fmt: skip
        J_hand = np.column_stack([plant.GetVelocitiesFromArray(instance, row) for row in J]).T
        J_c = J_hand @ hand.coupling  # 3 x 20 controlled DoF
        prefix = finger.upper()
        mask = np.array(
            [
                n.startswith(prefix) and (prefix == "TH" or n[2:] not in ("J3", "J4"))
                for n in CONTROLLED_DOF_NAMES
            ]
        )
        grad = J_c[:, mask].T @ normal  # d(normal distance)/dq
        gaps[k] = r.distance
        if np.any(grad):
            per_metre[k, mask] = -grad / (grad @ grad)
        _log.debug("%s: gap %.2e m, |dn/dq| %.3f m/rad", finger, r.distance, np.linalg.norm(grad))
    return per_metre, gaps


def _capped(rows: np.ndarray, distances: np.ndarray, max_step: float) -> np.ndarray:
    """Σ_k rows[k] distances[k], each finger's step scaled to at most ``max_step`` per joint."""
    total = np.zeros(rows.shape[1])
    for row, d in zip(rows, distances, strict=True):
        step = row * d
        largest = np.abs(step).max(initial=0.0)
        total += step if largest <= max_step else step * (max_step / largest)
    return total


def squeeze_increment(
    plant,
    hand,
    object_body,
    plant_context,
    q_final: np.ndarray,
    fingers,
    depth: float,
    *,
    clearance: float = 0.0,
    max_step: float = 0.04,
) -> tuple[np.ndarray, np.ndarray]:
    """The pre-grasp clearance and the squeeze Δq (20,) of the contact ``fingers``.

    See :func:`fingertip_normal_increments`. The clearance moves each contact fingertip
    ``clearance`` away from the object along the normal (held during the approach), the
    squeeze moves it its remaining gap plus ``depth`` into it (the paper's "empiric small
    increment", Sec. 6.2). Each finger's step is scaled down to at most ``max_step`` per joint
    (a fingertip whose joints hardly move it along the normal would otherwise get a large
    increment); the squeezed configuration is clipped to the joint limits.

    Returns:
        ``(open_offset, squeeze)``, each (20,), rad, relative to ``q_final``.
    """
    rows, gaps = fingertip_normal_increments(
        plant, hand, object_body, plant_context, q_final, fingers
    )
    opening = _capped(rows, np.full(len(gaps), -float(clearance)), max_step)
    squeeze = _capped(rows, np.maximum(gaps, 0.0) + depth, max_step)
    squeeze = np.clip(q_final + squeeze, hand.position_lower, hand.position_upper) - q_final
    opening = np.clip(q_final + opening, hand.position_lower, hand.position_upper) - q_final
    return opening, squeeze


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
        dmp = builder.AddSystem(BandedDmp(bank.references, goal=goal, band=settings.feedback_band))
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


class BandedDmp(GeneralizedDmp):
    """A :class:`GeneralizedDmp` whose state is kept within a band around the measured one.

    .. pydrake_system::

        name: BandedDmp
        input_ports:
        - weights
        - forcing
        - auxiliary (optional)
        - measured
        output_ports:
        - state
        - task_state
        - position
        - feedback_state
        - feedback_task_state

    ``measured`` (F, 2) flattened: the plant's state in shifted coordinates (a
    :class:`MeasuredDmpState`). Every step the DS continues from the feedback state
    ``x̂ = Π(x, x_m)`` (outputs ``feedback_state``, shifted, for a projector, and
    ``feedback_task_state``, task units, for an MPC): each DoF whose position is within
    ``band`` of the measured one keeps its own state; a DoF further away restarts from the
    nearest state of the band, ``[q_m ± band, q̇_m]``. ``state`` (the PD reference) is the
    DS's own x. ``band = 0`` restarts every DoF from the measurement at every step (pure
    state feedback; the PD then sees only a one-step error and the hand loses its
    stiffness), ``band = inf`` is the open-loop DS.

    Args:
        references: The table of the DS.
        goal: Default goal (F,).
        band: Position band, rad (>= 0).
    """

    _logger = _log

    def __init__(
        self, references: ReferenceTable, *, goal: np.ndarray | None = None, band: float
    ) -> None:
        super().__init__(references, goal=goal)
        if not band >= 0:
            raise ValueError(f"band must be >= 0 rad; got {band}")
        self.band = float(band)
        F = self.n_dofs
        self._measured_input = self.DeclareVectorInputPort("measured", 2 * F)
        # the outputs depend on the state, the goal and the measurement only (not on λ)
        deps = {self.xd_ticket(), self.all_parameters_ticket(), self._measured_input.ticket()}
        self.DeclareVectorOutputPort(
            "feedback_state",
            2 * F,
            lambda c, o: o.SetFromVector(self.feedback_state(c).ravel()),
            deps,
        )
        self.DeclareVectorOutputPort("feedback_task_state", 2 * F, self._calc_feedback_task, deps)
        self.clamped_steps = 0  # diagnostics: DoF-steps restarted from the band's edge

    def feedback_state(self, context) -> np.ndarray:
        """``Π(x, x_m)`` (F, 2) in shifted coordinates."""
        x = self.get_state(context)
        measured = self._measured_input.Eval(context).reshape(self.n_dofs, 2)
        error = x[:, 0] - measured[:, 0]
        out = np.abs(error) > self.band
        x[out, 0] = measured[out, 0] + np.sign(error[out]) * self.band
        x[out, 1] = measured[out, 1]
        return x

    def _calc_feedback_task(self, context, output) -> None:
        x = self.feedback_state(context)
        x[:, 0] += self.goal(context)
        output.SetFromVector(x.ravel())

    def _state_to_step(self, context) -> np.ndarray:
        """The state clamped into the band around a finite measurement (else unchanged)."""
        x = self.get_state(context)
        if np.all(np.isfinite(self._measured_input.Eval(context))):
            x_hat = self.feedback_state(context)
            self.clamped_steps += int(np.sum(x_hat[:, 0] != x[:, 0]))
            x = x_hat
        return x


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


def _fingertip_distances(gd: GraspDiagram, context) -> dict[str, float]:
    """Signed distance of each fingertip body's collision geometry to the object, m."""
    plant, sg = gd.plant, gd.scene_graph
    query = plant.get_geometry_query_input_port().Eval(plant.GetMyContextFromRoot(context))
    inspector = query.inspector()
    object_ids = plant.GetCollisionGeometriesForBody(gd.object_body)
    del sg
    result = {}
    for finger, body_name in FINGERS.items():
        body = plant.GetBodyByName(JOINT_PREFIX + body_name, gd.hand.model_instance)
        distances = [
            query.ComputeSignedDistancePairClosestPoints(a, b).distance
            for a in plant.GetCollisionGeometriesForBody(body)
            for b in object_ids
            if inspector.GetProximityProperties(a) is not None
        ]
        result[finger] = min(distances) if distances else np.inf
    return result


def _reset(gd: GraspDiagram, context, q0: np.ndarray, X_WO) -> None:
    """Start a new motion at the current time: hand at ``q0``, object at ``X_WO``, phase 0."""
    gd.initialize(context, q0)
    plant_context = gd.plant.GetMyMutableContextFromRoot(context)
    gd.plant.SetFreeBodyPose(plant_context, gd.object_body, X_WO)
    gd.plant.SetFreeBodySpatialVelocity(plant_context, gd.object_body, SpatialVelocity.Zero())
    canonical_context = gd.canonical.GetMyMutableContextFromRoot(context)
    canonical_context.get_mutable_continuous_state_vector().SetAtIndex(0, 0.0)
    if gd.controller is not None:
        gd.controller.reset(gd.controller.GetMyMutableContextFromRoot(context))


def run_grasps(
    grasp: str,
    object: str,
    starts: Sequence[str | np.ndarray],
    *,
    mode: str = "open-loop",
    meshcat: Meshcat | None = None,
    html: str | Path | None = None,
    primitives: PrimitiveSet | None = None,
    goal: np.ndarray | None = None,
    settings: GraspSettings | None = None,
    library: GraspLibrary | None = None,
    realtime_rate: float = 0.0,
) -> list[GraspResult]:
    """Simulate one grasp from several starts, one after the other in one diagram.

    Each motion runs for τ + ``settle_time`` (rounded up to the control period); then hand,
    object and phase are reset for the next start, so a Meshcat recording (and the HTML
    replay) shows all motions in sequence.

    Args:
        grasp: Grasp key or name.
        object: ``"large"`` or ``"small"``.
        starts: Each ``"open"``, ``"closed"``, ``"pronated"`` or a configuration (20,).
        mode: ``"open-loop"`` or ``"closed-loop"``.
        meshcat: Show the runs in this Meshcat (recorded; see ``html``).
        html: Write a self-contained HTML replay here (needs ``meshcat``).
        primitives: The grasp's primitives (default: learned/cached by
            :func:`drake_dmp.hand.primitives.learn_grasps`).
        goal: Goal (20,); default the grasp's final configuration on ``object``.
        settings: Simulation settings.
        library: Grasp library.
        realtime_rate: Simulator target realtime rate (0: as fast as possible).

    Returns:
        One :class:`GraspResult` per start.

    Raises:
        ValueError: For ``html`` without ``meshcat``, no starts or a bad start.
    """
    if html is not None and meshcat is None:
        raise ValueError("html needs a meshcat instance to record; got meshcat=None")
    if len(starts) == 0:
        raise ValueError("starts is empty; expected at least one start configuration")
    settings = GraspSettings() if settings is None else settings
    library = load_grasps() if library is None else library
    g = library.grasp(grasp)
    if primitives is None:
        primitives = learn_grasps(library=library)[g.key]
    named = []
    for start in starts:
        if isinstance(start, str):
            named.append((start, library.start(start)))
        else:
            q = np.asarray(start, dtype=float)
            if q.shape != (len(CONTROLLED_DOF_NAMES),) or not np.all(np.isfinite(q)):
                raise ValueError(f"start must be a start name or a finite (20,) array; got {q}")
            named.append(("custom", q))
    gd = build_grasp_diagram(
        primitives, g.key, object, mode=mode, goal=goal, settings=settings, library=library,
        meshcat=meshcat,
    )  # fmt: skip
    context = gd.diagram.CreateDefaultContext()
    plant = gd.plant
    X_WO = plant.EvalBodyPoseInWorld(plant.GetMyContextFromRoot(context), gd.object_body)
    X_WO = RigidTransform(X_WO)
    simulator = Simulator(gd.diagram, context)
    simulator.set_target_realtime_rate(realtime_rate)
    if meshcat is not None:
        set_camera(meshcat)
        gd.visualizer.StartRecording(True)
    period = settings.control_period
    motion = gd.references.duration * settings.motion_phase
    segment = np.ceil((motion + settings.settle_time) / period - 1e-9) * period
    hand = gd.hand
    n = hand.selection.shape[1]
    results = []
    for i, (start_name, q0) in enumerate(named):
        t0 = i * segment
        _reset(gd, context, q0, X_WO)
        if i == 0:
            simulator.Initialize()
        wall = time.perf_counter()
        simulator.AdvanceTo(t0 + segment)
        wall = time.perf_counter() - wall
        plant_context = plant.GetMyContextFromRoot(context)
        X1 = plant.EvalBodyPoseInWorld(plant_context, gd.object_body).translation()
        q_end = hand.to_controlled(plant.GetPositions(plant_context, hand.model_instance))
        # The sample at t0 of a later run was logged before the reset (the previous run's
        # final state): start after it.
        first = t0 - 1e-9 if i == 0 else t0 + 1e-9
        log = gd.state_log.FindLog(context)
        keep = (log.sample_times() >= first) & (log.sample_times() <= t0 + segment + 1e-9)
        q_log = (hand.selection @ log.data()[:n, keep]).T
        desired_log = gd.desired_log.FindLog(context)
        keep_d = (desired_log.sample_times() >= first) & (
            desired_log.sample_times() <= t0 + segment + 1e-9
        )
        desired = desired_log.data()[: len(CONTROLLED_DOF_NAMES), keep_d].T
        over = np.maximum(hand.position_lower - q_log, q_log - hand.position_upper)
        violation = float(max(0.0, over.max())) if over.size else 0.0
        distances = _fingertip_distances(gd, context)
        touching = [f for f, d in distances.items() if d <= settings.contact_distance]
        results.append(
            GraspResult(
                grasp=g.key,
                object=object,
                start=start_name,
                final_joint_error_rad=float(np.max(np.abs(q_end - gd.goal))),
                max_joint_limit_violation_rad=violation,
                fingers_in_contact=touching,
                object_displacement_m=float(np.linalg.norm(X1 - X_WO.translation())),
                sim_seconds=float(segment),
                wall_seconds=float(wall),
                realtime_factor=float(segment / wall) if wall > 0 else float("inf"),
                mode=mode,
                generator=gd.generator_name,
                duration=float(gd.references.duration),
                contact_fingers=tuple(g.contact_fingers),
                times=log.sample_times()[keep] - t0,
                positions=q_log,
                desired=desired,
                goal=gd.goal.copy(),
            )
        )
    if meshcat is not None:
        gd.visualizer.StopRecording()
        gd.visualizer.PublishRecording()
        if html is not None:
            Path(html).write_text(meshcat.StaticHtml())
    return results


def run_grasp(
    grasp: str,
    object: str,
    start: str | np.ndarray,
    *,
    mode: str = "open-loop",
    meshcat: Meshcat | None = None,
    html: str | Path | None = None,
    **kwargs,
) -> GraspResult:
    """Simulate one grasp from one start and evaluate it (see :func:`run_grasps`).

    Args:
        grasp: Grasp key or name.
        object: ``"large"`` or ``"small"``.
        start: ``"open"``, ``"closed"``, ``"pronated"`` or a configuration (20,).
        mode: ``"open-loop"`` or ``"closed-loop"``.
        meshcat: Show the run in this Meshcat.
        html: Write a self-contained HTML replay here (needs ``meshcat``).
        **kwargs: ``primitives``, ``goal``, ``settings``, ``library``, ``realtime_rate`` of
            :func:`run_grasps`.

    Returns:
        The evaluation, with the JSON fields of ``drake-dmp grasp``.
    """
    return run_grasps(grasp, object, [start], mode=mode, meshcat=meshcat, html=html, **kwargs)[0]
