"""Differential inverse kinematics from end-effector pose commands to joint commands.

Every ``dt`` the spatial velocity that reaches the commanded pose in one step,
``V = [ω; v] = [log(R_d Rᵀ); p_d - p] / dt`` (world frame), is passed to Drake's
``DoDifferentialInverseKinematics`` (the QP of ``DifferentialInverseKinematicsIntegrator``:
``J v_next = α V`` with 0 ≤ α ≤ 1, joint position limits on ``q + v_next dt``, joint velocity
limits, a joint-centering secondary objective), and the joint command is integrated,
``q ← q + dt v_next``. Unlike the integrator system, the QP's status and the tracking error
are outputs, so a caller sees when the arm cannot follow.

Status codes (element 0 of ``status``):

====  =================  ==========================================================
code  name               meaning
====  =================  ==========================================================
0     FOLLOWING          a solution was found and the FK of the command is within
                         ``tolerance`` of the commanded pose
1     LAGGING            a solution was found but the FK of the command is further
                         than ``tolerance`` from the commanded pose (a joint position
                         or velocity limit scaled the step down, α < 1)
2     STUCK              Drake's kStuck (α below its threshold): the command barely moves
3     NO_SOLUTION        kNoSolutionFound: the command is held (v = 0)
4     INVALID_INPUT      non-finite pose command, a zero quaternion (norm below
                         1e-12), or a position so far that the step's velocity
                         overflows: the command is held
====  =================  ==========================================================

Elements 1 and 2 are the position error (m) and the orientation error (rad) between the
commanded pose and the FK of the joint command after the step. Nothing non-finite is ever
output: on codes 3 and 4 the previous joint positions are held with zero velocity.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import (
    DifferentialInverseKinematicsParameters,
    DifferentialInverseKinematicsStatus,
    DoDifferentialInverseKinematics,
)
from pydrake.systems.framework import EventStatus, LeafSystem

from drake_dmp.arm.plant import HOME_POSITIONS, PandaArm
from drake_dmp.model import checks
from drake_dmp.model.orientation import angle_between, check_quaternions

FOLLOWING, LAGGING, STUCK, NO_SOLUTION, INVALID_INPUT = range(5)
STATUS_NAMES = ("following", "lagging", "stuck", "no_solution", "invalid_input")


class DifferentialIk(LeafSystem):
    """Joint commands (7) that follow an end-effector pose command, with limits.

    .. pydrake_system::

        name: DifferentialIk
        input_ports:
        - pose
        output_ports:
        - desired_state
        - status

    ``pose`` (7,) is ``[p (3), quaternion (4) wxyz]`` of the end-effector frame in the
    world; ``desired_state`` (14,) ``[q; v]`` is the joint command (for the plant's PD
    ``desired_state`` input); ``status`` (3,) see the module docstring. Both outputs are
    state outputs (no direct feedthrough).

    Args:
        arm: The Panda (its plant is used for kinematics in a private Context).
        dt: Update period (s).
        initial_positions: Joint positions (7,) of a new Context (default the home posture).
        centering_gain: Gain (1/s) pulling the null space towards ``nominal_positions``.
        nominal_positions: Joint posture of the centering objective (default home).
        position_margin: Joint limits are tightened by this (rad) in the QP.
        tolerance: Position error (m) above which a scaled-down step counts as lagging;
            ``tolerance`` rad for the orientation.
    """

    def __init__(
        self,
        arm: PandaArm,
        *,
        dt: float,
        initial_positions: np.ndarray | None = None,
        centering_gain: float = 1.0,
        nominal_positions: np.ndarray | None = None,
        position_margin: float = 1e-3,
        tolerance: float = 1e-3,
    ) -> None:
        super().__init__()
        checks.instance("arm", arm, PandaArm)
        dt = checks.real_number("dt", dt, minimum=0.0, strict=True, what="seconds")
        tolerance = checks.real_number("tolerance", tolerance, minimum=0.0, strict=True)
        gain = checks.real_number("centering_gain", centering_gain, minimum=0.0, what="1/s")
        lo, hi = arm.position_limits[:, 0], arm.position_limits[:, 1]
        half_range = 0.5 * float(np.min(hi - lo))
        margin = checks.real_number("position_margin", position_margin, minimum=0.0, what="rad")
        if margin >= half_range:  # Drake aborts the process on crossed limits
            raise ValueError(
                f"position_margin must be below half the narrowest joint range ({half_range:.4g}"
                f" rad); got {position_margin!r}"
            )
        self.arm, self.dt, self.tolerance = arm, dt, tolerance
        self._plant_context = arm.plant.CreateDefaultContext()
        nominal = HOME_POSITIONS if nominal_positions is None else nominal_positions
        q0 = HOME_POSITIONS if initial_positions is None else initial_positions
        self.initial_positions = self._check_positions("initial_positions", q0)
        self.params = params = DifferentialInverseKinematicsParameters(7, 7)
        params.set_time_step(self.dt)
        params.set_joint_position_limits((lo + margin, hi - margin))
        params.set_joint_velocity_limits((-arm.velocity_limits, arm.velocity_limits))
        params.set_nominal_joint_position(self._check_positions("nominal_positions", nominal))
        params.set_joint_centering_gain(gain * np.eye(7))
        self._pose_input = self.DeclareVectorInputPort("pose", 7)
        self._state_index = self.DeclareDiscreteState(np.r_[self.initial_positions, np.zeros(7)])
        self._status_index = self.DeclareDiscreteState(np.zeros(3))
        self.DeclarePeriodicDiscreteUpdateEvent(self.dt, 0.0, self._update)
        self._state_output = self.DeclareStateOutputPort("desired_state", self._state_index)
        self._status_output = self.DeclareStateOutputPort("status", self._status_index)

    def _check_positions(self, name: str, q) -> np.ndarray:
        q = checks.real_array(name, q, finite=False)
        lo, hi = self.arm.position_limits[:, 0], self.arm.position_limits[:, 1]
        if q.shape != (7,) or not np.all(np.isfinite(q)) or np.any(q < lo) or np.any(q > hi):
            raise ValueError(
                f"{name} must be 7 finite joint positions within the joint limits; got "
                f"{np.asarray(q).tolist()}"
            )
        return q

    def set_positions(self, context, q: np.ndarray) -> None:
        """Set the joint command (7,) in a Context (zero velocity, status reset)."""
        q = self._check_positions("q", q)
        context.SetDiscreteState(self._state_index, np.r_[q, np.zeros(7)])
        context.SetDiscreteState(self._status_index, np.zeros(3))

    def pose_of(self, q: np.ndarray) -> RigidTransform:
        """FK of the end-effector frame at joint positions q (7,)."""
        self.arm.plant.SetPositions(self._plant_context, self.arm.model_instance, q)
        return self.arm.end_effector.CalcPoseInWorld(self._plant_context)

    def _update(self, context, discrete_state) -> EventStatus:
        x = context.get_discrete_state(self._state_index).get_value()
        q, v = x[:7].copy(), x[7:]
        pose = self._pose_input.Eval(context)
        try:  # non-finite entries, a zero quaternion
            quat = check_quaternions(pose[3:])
            checks.real_array("pose", pose)
        except ValueError:
            return self._store(discrete_state, q, np.zeros(7), INVALID_INPUT, np.nan, np.nan)
        X = self.pose_of(q)
        R_err = RotationMatrix(Quaternion(quat)) @ X.rotation().inverse()
        angle_axis = R_err.ToAngleAxis()
        with np.errstate(over="ignore"):
            V = np.r_[angle_axis.angle() * angle_axis.axis(), pose[:3] - X.translation()] / self.dt
        if not np.all(np.isfinite(V)):  # a position beyond the floats' range per dt
            return self._store(discrete_state, q, np.zeros(7), INVALID_INPUT, np.nan, np.nan)
        self.arm.plant.SetVelocities(self._plant_context, self.arm.model_instance, v)
        result = DoDifferentialInverseKinematics(
            self.arm.plant, self._plant_context, V, self.arm.end_effector, self.params
        )
        if (
            result.status == DifferentialInverseKinematicsStatus.kNoSolutionFound
            or result.joint_velocities is None
            or not np.all(np.isfinite(result.joint_velocities))
        ):
            return self._store(discrete_state, q, np.zeros(7), NO_SOLUTION, pose, quat)
        v_next = np.asarray(result.joint_velocities).reshape(7)
        q_next = q + self.dt * v_next
        code = STUCK if result.status == DifferentialInverseKinematicsStatus.kStuck else FOLLOWING
        return self._store(discrete_state, q_next, v_next, code, pose, quat)

    def _store(self, discrete_state, q, v, code, pose, quat) -> EventStatus:
        if isinstance(pose, np.ndarray):
            X = self.pose_of(q)
            e_p = _norm(X.translation() - pose[:3])
            e_r = float(angle_between(X.rotation().ToQuaternion().wxyz(), quat))
            if code == FOLLOWING and max(e_p, e_r) > self.tolerance:
                code = LAGGING
        else:
            previous = discrete_state.get_vector(self._status_index).get_value()
            e_p, e_r = float(previous[1]), float(previous[2])
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(np.r_[q, v])
        discrete_state.get_mutable_vector(self._status_index).SetFromVector([code, e_p, e_r])
        return EventStatus.Succeeded()


def _norm(d: np.ndarray) -> float:
    """Euclidean norm without overflow of the squares (finite for every finite d)."""
    big = float(np.max(np.abs(d)))
    return big * float(np.linalg.norm(d / big)) if big > 0 else 0.0
