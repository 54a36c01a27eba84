"""The Panda in a ``MultibodyPlant``: joint limits, position actuators, the end-effector frame.

:func:`add_panda` parses the converted MJCF (:mod:`drake_dmp.arm.assets`) into a plant and
fixes what Drake's MJCF parser drops or misreads:

- effort limits from the actuators' ``forcerange`` (±87 N·m joints 1-4, ±12 N·m joints 5-7;
  the parser takes ``ctrlrange``, radians);
- PD gains ``kp`` from the actuators (870 / 120) and a damping gain ``kd`` (the parser sets 0);
- the controlled point: the frame ``tool_tip`` on ``panda0_link7`` at the tips of the closed
  fingers (:data:`TOOL_TIP_OFFSET`, 0.26 m along link 7, rotated like the MJCF's
  ``end_effector`` site, which is the grasp centre 5 cm further back; the fingers reach
  0.1654 + 0.0945 m). Drawing with the tool tip on a surface keeps the fingers off it;
- collisions within the arm are filtered (the parser ignores contype/conaffinity).

Velocity limits are not in the MJCF (only as comments in ``actuator.xml``); they are the
Franka datasheet values :data:`VELOCITY_LIMITS` (rad/s). The base ``panda0_link0`` is
welded to the world at the origin (z up); the arm's joint damping (100 N·m·s joints 1-4,
10 joints 5-7) is read from the MJCF.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration, SceneGraph
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame, ModelInstanceIndex, PdControllerGains

from drake_dmp.arm.assets import PandaModel, panda_model

#: The seven arm joints, base to wrist.
JOINT_NAMES = tuple(f"panda0_joint{i}" for i in range(1, 8))
#: Joint velocity limits (rad/s) from the comments in ``actuator.xml`` (Franka datasheet).
VELOCITY_LIMITS = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.9671])
#: Effort limits (N·m) from the actuators' ``forcerange``.
EFFORT_LIMITS = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
#: The tool tip: the ``end_effector`` site of ``chain.xml`` (0.21 m along link 7, rotated
#: -π/4 about z) moved forward to the tips of the closed fingers, 0.26 m along link 7.
TOOL_TIP_OFFSET = RigidTransform(RotationMatrix.MakeZRotation(-0.785398), [0.0, 0.0, 0.26])
#: A comfortable posture (rad), inside all limits: the hand ~0.5 m in front of the base.
HOME_POSITIONS = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785398])


@dataclass(frozen=True)
class PandaArm:
    """Handles of the Panda in a finalized plant.

    Attributes:
        plant: The plant.
        model_instance: The arm's model instance.
        end_effector: The controlled frame, ``tool_tip``.
        position_limits: (7, 2) lower/upper joint limits (rad) from the MJCF ranges.
        velocity_limits: (7,) joint speed limits (rad/s).
        damping: (7,) joint damping (N·m·s) from the MJCF.
    """

    plant: MultibodyPlant
    model_instance: ModelInstanceIndex
    end_effector: FixedOffsetFrame
    position_limits: np.ndarray
    velocity_limits: np.ndarray
    damping: np.ndarray

    def end_effector_pose(self, q: np.ndarray) -> RigidTransform:
        """World pose of the end-effector frame at joint positions q (7,)."""
        context = self.plant.CreateDefaultContext()
        self.plant.SetPositions(context, self.model_instance, np.asarray(q, dtype=float))
        return self.end_effector.CalcPoseInWorld(context)


def add_panda(
    plant: MultibodyPlant,
    scene_graph: SceneGraph | None = None,
    *,
    kd: np.ndarray | None = None,
    model: PandaModel | None = None,
    finalize: bool = True,
) -> PandaArm:
    """Add the Panda to an unfinalized plant and (by default) finalize it.

    Args:
        plant: A discrete ``MultibodyPlant`` (for the PD actuators) or a continuous one
            (kinematics only), not yet finalized; other models may be added before.
        scene_graph: Its SceneGraph, for the collision filter (None: no filter).
        kd: (7,) PD damping gains (default ``2 sqrt(kp)`` N·m·s per rad/s).
        model: The converted model (default :func:`panda_model`).
        finalize: Finalize the plant (``False``: the caller adds more and finalizes).

    Returns:
        The arm's handles.
    """
    model = model or panda_model()
    parser = Parser(plant)
    if not parser.package_map().Contains(model.package_xml.parent.name):
        parser.package_map().AddPackageXml(str(model.package_xml))
    (instance,) = parser.AddModels(url=model.url)
    link7 = plant.GetBodyByName("panda0_link7", instance)
    frame = plant.AddFrame(
        FixedOffsetFrame("tool_tip", link7.body_frame(), TOOL_TIP_OFFSET, instance)
    )
    kp = []
    for name in JOINT_NAMES:
        actuator = plant.GetJointActuatorByName(name, instance)
        kp.append(actuator.get_controller_gains().p if actuator.has_controller() else 0.0)
    kp = np.array(kp)
    kd = 2.0 * np.sqrt(kp) if kd is None else np.asarray(kd, dtype=float)
    if kd.shape != (7,) or not np.all(np.isfinite(kd)) or np.any(kd < 0):
        raise ValueError(f"kd must be 7 finite gains >= 0; got {np.asarray(kd).tolist()}")
    for i, name in enumerate(JOINT_NAMES):
        actuator = plant.GetJointActuatorByName(name, instance)
        actuator.set_effort_limit(float(EFFORT_LIMITS[i]))
        if plant.time_step() > 0:
            actuator.set_controller_gains(PdControllerGains(p=float(kp[i]), d=float(kd[i])))
    if scene_graph is not None:
        bodies = [plant.get_body(b) for b in plant.GetBodyIndices(instance)]
        scene_graph.collision_filter_manager().Apply(
            CollisionFilterDeclaration().ExcludeWithin(plant.CollectRegisteredGeometries(bodies))
        )
    if finalize:
        plant.Finalize()
    joints = [plant.GetJointByName(name, instance) for name in JOINT_NAMES]
    return PandaArm(
        plant=plant,
        model_instance=instance,
        end_effector=frame,
        position_limits=np.array(
            [[j.position_lower_limit(), j.position_upper_limit()] for j in joints]
        ),
        velocity_limits=VELOCITY_LIMITS.copy(),
        damping=np.array([j.default_damping() for j in joints]),
    )
