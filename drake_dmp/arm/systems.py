"""Small systems of the arm diagram: pose command, feed-forward, status counts, obstacles."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    Box,
    FramePoseVector,
    GeometryFrame,
    GeometryInstance,
    MakePhongIllustrationProperties,
)
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_dmp.arm.plant import PandaArm
from drake_dmp.model import checks
from drake_dmp.model.orientation import check_quaternion, from_tangent


class PoseCommand(LeafSystem):
    """Maps the six tangent DoF ``[x, y, z, r]`` to an end-effector pose ``[p, G ⊗ exp(r)]``.

    .. pydrake_system::

        name: PoseCommand
        input_ports:
        - task_state
        output_ports:
        - pose

    ``task_state`` (12,) is ``[x, ẋ, y, ẏ, z, ż, r1, ṙ1, r2, ṙ2, r3, ṙ3]`` (the
    :class:`~drake_dmp.systems.GeneralizedDmp` ``task_state`` output); ``pose`` (7,) is
    ``[p, quaternion wxyz]``. The goal orientation G is a numeric parameter of the Context
    (:meth:`set_goal_orientation`), so one diagram serves many goals.

    Args:
        goal_orientation: Default G (4,) ``[w, x, y, z]``.
    """

    def __init__(self, goal_orientation: np.ndarray) -> None:
        super().__init__()
        G = check_quaternion(goal_orientation, name="goal_orientation")
        self._goal_index = self.DeclareNumericParameter(BasicVector(G))
        self._state_input = self.DeclareVectorInputPort("task_state", 12)
        self._pose_output = self.DeclareVectorOutputPort("pose", 7, self._calc_pose)

    def set_goal_orientation(self, context, goal_orientation: np.ndarray) -> None:
        """Set G (4,) in a Context."""
        G = check_quaternion(goal_orientation, name="goal_orientation")
        context.get_mutable_numeric_parameter(self._goal_index).SetFromVector(G)

    def goal_orientation(self, context) -> np.ndarray:
        """G (4,) of a Context."""
        return context.get_numeric_parameter(self._goal_index).get_value().copy()

    def _calc_pose(self, context, output) -> None:
        x = self._state_input.Eval(context).reshape(6, 2)[:, 0]
        G = self.goal_orientation(context)
        output.SetFromVector(np.r_[x[:3], from_tangent(x[3:], G)])


class JointFeedforward(LeafSystem):
    """Generalized forces that cancel gravity and the joint damping at the commanded velocity.

    ``τ = -τ_g(q) + b ⊙ v_d``: with it, the plant's PD on ``[q_d; v_d]`` tracks without the
    steady sag under gravity and without the lag ``b v / kp`` that the MJCF's joint damping b
    would leave (0.11 rad per rad/s on joints 1-4). Sampled every ``dt`` (a zero-order
    hold, so the plant's faster steps do not call Python) and held in the discrete state.

    .. pydrake_system::

        name: JointFeedforward
        input_ports:
        - state
        - desired_state
        output_ports:
        - generalized_force

    ``state`` (14,) the plant's ``[q; v]``; ``desired_state`` (14,) ``[q_d; v_d]``;
    ``generalized_force`` (7,) for the plant's ``applied_generalized_force`` input (a state
    output: no direct feedthrough).

    Args:
        arm: The Panda (its plant computes τ_g in a private Context).
        dt: Sample period (s).
    """

    def __init__(self, arm: PandaArm, *, dt: float) -> None:
        super().__init__()
        checks.instance("arm", arm, PandaArm)
        dt = checks.real_number("dt", dt, minimum=0.0, strict=True, what="seconds")
        self.arm = arm
        self._plant_context = arm.plant.CreateDefaultContext()
        self._state_input = self.DeclareVectorInputPort("state", 14)
        self._desired_input = self.DeclareVectorInputPort("desired_state", 14)
        self._force_index = self.DeclareDiscreteState(7)
        self.DeclarePeriodicDiscreteUpdateEvent(dt, 0.0, self._update)
        self.DeclareInitializationDiscreteUpdateEvent(self._update)
        self.DeclareStateOutputPort("generalized_force", self._force_index)

    def _update(self, context, discrete_state) -> None:
        q = self._state_input.Eval(context)[:7]
        v_d = self._desired_input.Eval(context)[7:]
        self.arm.plant.SetPositions(self._plant_context, self.arm.model_instance, q)
        tau_g = self.arm.plant.CalcGravityGeneralizedForces(self._plant_context)
        discrete_state.get_mutable_vector(self._force_index).SetFromVector(
            -tau_g + self.arm.damping * v_d
        )


class StatusCounter(LeafSystem):
    """Counts the status codes seen on an input, every ``dt`` (for run summaries).

    .. pydrake_system::

        name: StatusCounter
        input_ports:
        - status
        output_ports:
        - counts

    ``status`` is a status vector whose element 0 is an integer code in ``[0, n_codes)``;
    ``counts`` (n_codes + 1,) holds how often each code was seen at the periodic updates
    (the last entry counts anything else). The update reads the input at the same event
    time as the controllers' own updates, so it shares their cached solve (a logger
    publishing after the update would evaluate the controller a second time).

    Args:
        n_codes: Number of known codes.
        size: Size of the status vector.
        dt: Update period (s).
    """

    def __init__(self, n_codes: int, size: int, *, dt: float) -> None:
        super().__init__()
        self.n_codes = checks.integer("n_codes", n_codes, minimum=1)
        size = checks.integer("size", size, minimum=1)
        dt = checks.real_number("dt", dt, minimum=0.0, strict=True, what="seconds")
        self._status_input = self.DeclareVectorInputPort("status", size)
        self._counts_index = self.DeclareDiscreteState(np.zeros(self.n_codes + 1))
        self.DeclarePeriodicDiscreteUpdateEvent(dt, 0.0, self._update)
        self.DeclareStateOutputPort("counts", self._counts_index)

    def counts(self, context) -> np.ndarray:
        """The counts (n_codes + 1,) in a Context."""
        return context.get_discrete_state(self._counts_index).get_value().copy()

    def _update(self, context, discrete_state) -> None:
        code = self._status_input.Eval(context)[0]
        counts = context.get_discrete_state(self._counts_index).get_value().copy()
        k = int(code) if np.isfinite(code) and 0 <= code < self.n_codes else self.n_codes
        counts[k] += 1
        discrete_state.get_mutable_vector(self._counts_index).SetFromVector(counts)


class ObstacleGeometry(LeafSystem):
    """Shows box obstacles (static or moving with constant velocity) in the SceneGraph.

    Registers its own geometry source with one frame per box (illustration role only: the
    boxes are constraints of the controller, not contact geometry) and moves the frames to
    ``center + velocity t``, so a Meshcat recording shows moving obstacles moving.

    .. pydrake_system::

        name: ObstacleGeometry
        output_ports:
        - geometry_pose

    Args:
        scene_graph: The SceneGraph to register with (connect ``geometry_pose`` to its
            ``get_source_pose_port(source_id)``; :meth:`AddToBuilder` does it).
        boxes: ``(center (3,), size (3,), velocity (3,))`` per box.
        rgba: Colour of the boxes.
    """

    def __init__(self, scene_graph, boxes, *, rgba=(0.9, 0.3, 0.2, 0.6)) -> None:
        super().__init__()
        self.source_id = scene_graph.RegisterSource("obstacles")
        self._boxes = [tuple(np.asarray(a, dtype=float) for a in box) for box in boxes]
        self._frames = []
        for i, (_, size, _) in enumerate(self._boxes):
            frame = scene_graph.RegisterFrame(self.source_id, GeometryFrame(f"obstacle_{i}"))
            instance = GeometryInstance(RigidTransform(), Box(*size), f"obstacle_{i}")
            instance.set_illustration_properties(MakePhongIllustrationProperties(list(rgba)))
            scene_graph.RegisterGeometry(self.source_id, frame, instance)
            self._frames.append(frame)
        self.DeclareAbstractOutputPort(
            "geometry_pose", lambda: AbstractValue.Make(FramePoseVector()), self._calc_poses,
            {self.time_ticket()},
        )  # fmt: skip

    @staticmethod
    def AddToBuilder(builder, scene_graph, boxes, **kwargs) -> ObstacleGeometry:
        """Add the system and connect it to the SceneGraph."""
        system = builder.AddSystem(ObstacleGeometry(scene_graph, boxes, **kwargs))
        builder.Connect(
            system.GetOutputPort("geometry_pose"),
            scene_graph.get_source_pose_port(system.source_id),
        )
        return system

    def _calc_poses(self, context, output) -> None:
        poses = output.get_mutable_value()
        t = context.get_time()
        for frame, (center, _, velocity) in zip(self._frames, self._boxes, strict=True):
            poses.set_value(frame, RigidTransform(center + velocity * t))
