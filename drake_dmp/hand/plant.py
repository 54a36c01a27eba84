"""The Shadow hand in a Drake ``MultibodyPlant`` (converted model: :mod:`drake_dmp.hand.assets`).

:func:`add_shadow_hand` adds the hand to a discrete SAP ``MultibodyPlant`` and fixes what
Drake's MJCF parser drops or gets wrong:

- the four distal couplings (tendons ``T_FFJ1c`` ... ``T_LFJ1c``) become coupler constraints
  ``q_J0 = ρ q_J1`` with ρ = -c_J1 / c_J0 read from the tendon coefficients (ρ ≈ 1.142);
- actuator effort limits are set from ``forcerange`` (the parser mixes in ``ctrlrange``);
- PD gains are set from the actuators' ``kp`` (plus an optional ``kd``);
- collisions within the hand are filtered (the parser ignores contype/conaffinity).

Names: :mod:`drake_dmp.hand.names`; world placement: :data:`drake_dmp.hand.assets.MOUNT_POSE`.
"""

from __future__ import annotations

import functools
import logging
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration, SceneGraph
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import DiscreteContactSolver, MultibodyPlant
from pydrake.multibody.tree import (
    Joint,
    ModelInstanceIndex,
    PdControllerGains,
    PrismaticJoint,
    SpatialInertia,
    WeldJoint,
)

from drake_dmp import models
from drake_dmp.hand.assets import MOUNT_POSE, PACKAGE_NAME, shadow_hand_model
from drake_dmp.hand.names import (
    ARM_JOINT_NAME,
    CONTROLLED_DOF_NAMES,
    JOINT_NAMES,
    JOINT_PREFIX,
)

_log = logging.getLogger(__name__)


def configure_parser(parser: Parser) -> None:
    """Registers the cached hand package and the ``drake_dmp`` models package with a parser.

    After this, ``package://drake_dmp_shadow_hand/shadow_hand.xml`` and
    ``package://drake_dmp/scene/table.sdf`` (and the other files in ``drake_dmp.models``)
    resolve.
    """
    package_map = parser.package_map()
    model = shadow_hand_model()
    if not package_map.Contains(PACKAGE_NAME):
        package_map.AddPackageXml(str(model.package_xml))
    if not package_map.Contains("drake_dmp"):
        package_map.AddPackageXml(str(models.DIRECTORY / "package.xml"))


@dataclass(frozen=True)
class _Tendon:
    j0: str
    j1: str
    ratio: float


def _coupler_tendons(mjcf: Path) -> list[_Tendon]:
    """Reads the ``T_xxJ1c`` tendons: c0 q_J0 + c1 q_J1 = 0, so q_J0 = (-c1 / c0) q_J1."""
    result = []
    for fixed in ET.parse(mjcf).getroot().iter("fixed"):
        name = fixed.get("name", "")
        if not name.endswith("J1c"):
            continue
        coef = {j.get("joint").removeprefix(JOINT_PREFIX): float(j.get("coef")) for j in fixed}
        finger = name.removeprefix(JOINT_PREFIX + "T_")[:2]
        j0, j1 = f"{finger}J0", f"{finger}J1"
        result.append(_Tendon(j0, j1, -coef[j1] / coef[j0]))
    return result


def _actuator_data(mjcf: Path) -> dict[str, tuple[float, float]]:
    """Returns {short joint name: (kp, max |forcerange|)} for the position actuators."""
    result = {}
    for act in ET.parse(mjcf).getroot().find("actuator"):
        force = np.abs(np.array(act.get("forcerange").split(), dtype=float))
        result[act.get("joint").removeprefix(JOINT_PREFIX)] = (float(act.get("kp")), force.max())
    return result


@dataclass(frozen=True)
class ApproachArm:
    """A position-controlled vertical lift carrying the hand (the arm of the paper's Fig. 1).

    The paper's arm moved the hand to the object with spline trajectories of the same duration
    as the hand motion (Sec. 6.2). Here one prismatic joint :data:`ARM_JOINT_NAME` along the
    world z axis carries a light carriage body to which the hand mount is welded at
    :data:`MOUNT_POSE`; ``q_arm = 0`` is the grasp pose, ``q_arm > 0`` lifts the hand.

    Attributes:
        model_instance: The arm's model instance (``approach_arm``); the hand's own model
            instance keeps exactly its 24 joints.
        joint: The prismatic joint.
        kp: PD stiffness, N/m.
        kd: PD damping, N·s/m.
        effort_limit: Force limit of the actuator, N.
        carried_mass: Mass the joint lifts (carriage + hand), kg; ``carried_mass * g`` is the
            gravity feed-forward.
    """

    model_instance: ModelInstanceIndex
    joint: PrismaticJoint
    kp: float
    kd: float
    effort_limit: float
    carried_mass: float


@dataclass(frozen=True)
class ShadowHand:
    """Handles and maps for a Shadow hand added to a plant (see :func:`add_shadow_hand`).

    Attributes:
        plant: The plant the hand was added to.
        model_instance: The hand's model instance.
        coupler_ratios: {J0 short name: ρ} with q_J0 = ρ q_J1, e.g. ``{"FFJ0": 1.1418...}``.
        effort_limits: Shape (20,), N·m, per controlled DoF (from ``forcerange``).
        kp: Shape (20,), proportional gains per controlled DoF, N·m/rad.
        position_lower: Shape (20,), lower limits of the controlled DoF, rad.
        position_upper: Shape (20,), upper limits of the controlled DoF, rad. For the coupled
            J1 joints this is tightened so that J0 = ρ J1 stays within J0's own limit
            (1.571 / ρ ≈ 1.376 rad).
        arm: The approach arm, or None when the hand is welded at :data:`MOUNT_POSE`.

    The 20-vectors are in :data:`CONTROLLED_DOF_NAMES` order, which is also the actuator
    order of the hand's desired-state and actuation input ports.
    """

    plant: MultibodyPlant
    model_instance: ModelInstanceIndex
    coupler_ratios: dict[str, float]
    effort_limits: np.ndarray
    kp: np.ndarray
    position_lower: np.ndarray
    position_upper: np.ndarray
    arm: ApproachArm | None = None

    def joint(self, name: str) -> Joint:
        """The plant joint for a short name such as ``"FFJ3"``."""
        if name not in JOINT_NAMES:
            raise ValueError(f"joint name {name!r} is not one of {JOINT_NAMES}")
        return self.plant.GetJointByName(JOINT_PREFIX + name, self.model_instance)

    @functools.cached_property
    def position_names(self) -> tuple[str, ...]:
        """Short joint names in the order of ``plant.GetPositions(context, model_instance)``.

        Needs a finalized plant.
        """
        if not self.plant.is_finalized():
            raise RuntimeError("position_names needs plant.Finalize() first")
        return tuple(sorted(JOINT_NAMES, key=lambda n: self.joint(n).position_start()))

    @functools.cached_property
    def coupling(self) -> np.ndarray:
        """Shape (24, 20): hand positions = coupling @ controlled DoF (J0 rows = ρ × J1)."""
        rows = {n: i for i, n in enumerate(self.position_names)}
        matrix = np.zeros((len(JOINT_NAMES), len(CONTROLLED_DOF_NAMES)))
        for k, name in enumerate(CONTROLLED_DOF_NAMES):
            matrix[rows[name], k] = 1.0
        for j0, ratio in self.coupler_ratios.items():
            matrix[rows[j0], CONTROLLED_DOF_NAMES.index(j0[:2] + "J1")] = ratio
        return matrix

    @functools.cached_property
    def selection(self) -> np.ndarray:
        """Shape (20, 24): controlled DoF = selection @ hand positions."""
        rows = {n: i for i, n in enumerate(self.position_names)}
        matrix = np.zeros((len(CONTROLLED_DOF_NAMES), len(JOINT_NAMES)))
        for k, name in enumerate(CONTROLLED_DOF_NAMES):
            matrix[k, rows[name]] = 1.0
        return matrix

    def to_positions(self, q_controlled: np.ndarray) -> np.ndarray:
        """Maps controlled DoF, shape (20,) or (20, T), to the 24 hand positions (J0 = ρ J1)."""
        q = np.asarray(q_controlled, dtype=float)
        if q.shape[:1] != (len(CONTROLLED_DOF_NAMES),):
            raise ValueError(f"q_controlled has shape {q.shape}; expected (20,) or (20, T)")
        return self.coupling @ q

    def to_controlled(self, q_positions: np.ndarray) -> np.ndarray:
        """Picks the 20 controlled DoF out of the 24 hand positions, shape (24,) or (24, T)."""
        q = np.asarray(q_positions, dtype=float)
        if q.shape[:1] != (len(JOINT_NAMES),):
            raise ValueError(f"q_positions has shape {q.shape}; expected (24,) or (24, T)")
        return self.selection @ q


def add_shadow_hand(
    plant: MultibodyPlant,
    scene_graph: SceneGraph,
    *,
    parser: Parser | None = None,
    kp_scale: float = 1.0,
    kd: float = 0.0,
    arm: bool = False,
    arm_kp: float = 2.0e4,
    arm_effort_limit: float = 500.0,
) -> ShadowHand:
    """Adds the Shadow hand, welded at :data:`MOUNT_POSE`, and fixes the MJCF parser gaps.

    Call before ``plant.Finalize()``. Adds four coupler constraints, sets effort limits and PD
    gains on the 20 actuators and filters collisions within the hand. With ``arm`` the mount
    is not welded to the world but carried by a vertical prismatic joint (see
    :class:`ApproachArm`), PD position-controlled (critically damped for the carried mass)
    through the arm instance's own desired-state and actuation input ports.

    Args:
        plant: A discrete plant using the SAP contact solver (couplers need it).
        scene_graph: The plant's SceneGraph (for the collision filter).
        parser: Parser to use (one is made for ``plant`` if None).
        kp_scale: Factor on the MJCF ``kp`` gains.
        kd: Derivative gain for every actuator, N·m·s/rad.
        arm: Carry the hand on the approach arm instead of welding it.
        arm_kp: The arm's PD stiffness, N/m.
        arm_effort_limit: The arm actuator's force limit, N.

    Returns:
        The hand's handles and the controlled-DoF/position maps.

    Raises:
        ValueError: If the plant is continuous or does not use SAP.
    """
    if plant.time_step() <= 0:
        raise ValueError("plant must be discrete (time_step > 0) for coupler constraints")
    if plant.get_discrete_contact_solver() != DiscreteContactSolver.kSap:
        raise ValueError(
            "plant must use the SAP discrete solver for coupler constraints; got "
            f"{plant.get_discrete_contact_solver()} (set discrete_contact_approximation='sap')"
        )
    if parser is None:
        parser = Parser(plant)
    configure_parser(parser)
    model = shadow_hand_model()
    # The parser's remaining warnings are exactly the gaps fixed below (tendons ignored,
    # asymmetric ctrlrange taken as an effort limit); keep them out of the user's log.
    drake_log = logging.getLogger("drake")
    previous = drake_log.level
    drake_log.setLevel(logging.ERROR)
    try:
        (instance,) = parser.AddModels(url=model.url)
    finally:
        drake_log.setLevel(previous)

    def joint(short: str):
        return plant.GetJointByName(JOINT_PREFIX + short, instance)

    # Before the couplers: MultibodyPlant.RemoveJoint refuses once constraints exist.
    approach_arm = _add_arm(plant, instance, arm_kp, arm_effort_limit) if arm else None
    tendons = _coupler_tendons(model.mjcf)
    for t in tendons:
        plant.AddCouplerConstraint(joint(t.j0), joint(t.j1), gear_ratio=t.ratio)
    act_data = _actuator_data(model.mjcf)
    kp, effort = [], []
    for name in CONTROLLED_DOF_NAMES:
        gain, limit = act_data[name]
        actuator = plant.GetJointActuatorByName(f"{JOINT_PREFIX}A_{name}", instance)
        actuator.set_effort_limit(limit)
        actuator.set_controller_gains(PdControllerGains(p=kp_scale * gain, d=kd))
        kp.append(kp_scale * gain)
        effort.append(limit)

    bodies = [plant.get_body(i) for i in plant.GetBodyIndices(instance)]
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeWithin(plant.CollectRegisteredGeometries(bodies))
    )

    lower = np.array([joint(n).position_lower_limits()[0] for n in CONTROLLED_DOF_NAMES])
    upper = np.array([joint(n).position_upper_limits()[0] for n in CONTROLLED_DOF_NAMES])
    for t in tendons:
        k = CONTROLLED_DOF_NAMES.index(t.j1)
        upper[k] = min(upper[k], joint(t.j0).position_upper_limits()[0] / t.ratio)
        lower[k] = max(lower[k], joint(t.j0).position_lower_limits()[0] / t.ratio)
    return ShadowHand(
        plant=plant,
        model_instance=instance,
        coupler_ratios={t.j0: t.ratio for t in tendons},
        effort_limits=np.array(effort),
        kp=np.array(kp),
        position_lower=lower,
        position_upper=upper,
        arm=approach_arm,
    )


def _add_arm(
    plant: MultibodyPlant, hand: ModelInstanceIndex, kp: float, effort_limit: float
) -> ApproachArm:
    """Replaces the world-mount weld of the parsed hand by a PD-controlled vertical lift."""
    if not (np.isfinite(kp) and kp > 0):
        raise ValueError(f"arm_kp must be > 0 N/m; got {kp}")
    if not (np.isfinite(effort_limit) and effort_limit > 0):
        raise ValueError(f"arm_effort_limit must be > 0 N; got {effort_limit}")
    mount = plant.GetBodyByName(JOINT_PREFIX + "hand mount", hand)
    (weld,) = [
        plant.get_joint(j)
        for j in plant.GetJointIndices(hand)
        if plant.get_joint(j).child_body().index() == mount.index()
    ]
    plant.RemoveJoint(weld)
    instance = plant.AddModelInstance("approach_arm")
    carriage_mass = 0.5
    carriage = plant.AddRigidBody(
        "arm_carriage", instance, SpatialInertia.SolidBoxWithMass(carriage_mass, 0.05, 0.05, 0.05)
    )
    joint = plant.AddJoint(
        PrismaticJoint(ARM_JOINT_NAME, plant.world_frame(), carriage.body_frame(), [0.0, 0.0, 1.0])
    )
    joint.set_position_limits([-0.05], [0.5])
    plant.AddJoint(
        WeldJoint("arm_carriage_welds_to_hand_mount", carriage.body_frame(), mount.body_frame(),
                  MOUNT_POSE)
    )  # fmt: skip
    hand_mass = sum(plant.get_body(b).default_mass() for b in plant.GetBodyIndices(hand))
    mass = carriage_mass + hand_mass
    kd = 2.0 * np.sqrt(kp * mass)  # critically damped
    actuator = plant.AddJointActuator("A_" + ARM_JOINT_NAME, joint, effort_limit)
    actuator.set_controller_gains(PdControllerGains(p=kp, d=kd))
    return ApproachArm(
        model_instance=instance,
        joint=joint,
        kp=float(kp),
        kd=float(kd),
        effort_limit=float(effort_limit),
        carried_mass=float(mass),
    )
