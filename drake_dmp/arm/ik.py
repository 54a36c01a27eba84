"""Inverse kinematics of the Panda's end-effector pose (for start postures)."""

from __future__ import annotations

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.solvers import Solve

from drake_dmp.arm.plant import HOME_POSITIONS, PandaArm
from drake_dmp.model import checks
from drake_dmp.model.orientation import check_quaternion


def solve_pose_ik(
    arm: PandaArm,
    position: np.ndarray,
    quaternion: np.ndarray,
    *,
    seed: np.ndarray | None = None,
    tolerance: float = 1e-6,
) -> np.ndarray:
    """Joint positions (7,) that put the end effector at a pose, closest to ``seed``.

    Nonlinear program (SNOPT here): ``min ‖q - seed‖²`` subject to the end-effector position
    and orientation (within ``tolerance`` m / rad) and the joint limits.

    Args:
        arm: The Panda.
        position: World position (3,) of the end-effector frame.
        quaternion: Its orientation (4,) ``[w, x, y, z]``.
        seed: Initial guess and preferred posture (default the home posture).
        tolerance: Pose tolerance.

    Raises:
        TypeError: For non-numeric arguments or an ``arm`` that is not a PandaArm.
        ValueError: For a wrong shape or non-finite values (named), or if the pose is not
            reachable within the joint limits (the solver fails).
    """
    checks.instance("arm", arm, PandaArm)
    p = checks.real_array("position", position, finite=False)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"position must be a finite array of shape (3,); got {p.shape}")
    R = RotationMatrix(Quaternion(check_quaternion(quaternion, name="quaternion")))
    q_seed = HOME_POSITIONS if seed is None else checks.real_array("seed", seed, shape=(7,))
    tolerance = checks.real_number("tolerance", tolerance, minimum=0.0, strict=True, what="m, rad")
    plant = arm.plant
    ik = InverseKinematics(plant)
    ik.AddPositionConstraint(
        arm.end_effector, np.zeros(3), plant.world_frame(), p - tolerance, p + tolerance
    )
    ik.AddOrientationConstraint(
        arm.end_effector, RotationMatrix(), plant.world_frame(), R, tolerance
    )
    ik.prog().AddQuadraticErrorCost(np.eye(7), q_seed, ik.q())
    ik.prog().SetInitialGuess(ik.q(), q_seed)
    result = Solve(ik.prog())
    if not result.is_success():
        raise ValueError(
            f"the pose position={p.tolist()}, quaternion={np.asarray(quaternion).tolist()} is "
            "not reachable within the joint limits (inverse kinematics failed)"
        )
    return result.GetSolution(ik.q())
