"""The implicit DS (8) on poses: blend the learned primitives from any start pose to any goal.

The orientation part runs in the chart of the *new* goal orientation G: the start is
``r0 = log(G⁻¹ ⊗ q0)``, the tangent goal is 0, and every state maps back by
``q = G ⊗ exp(r)``. The six tangent DoF are then ordinary DoF of
:func:`drake_dmp.online.generalization.generalize`, unchanged underneath, so Proposition 1 holds in
tangent coordinates (from a demonstration's own start pose and goal pose the blend reproduces
that demonstration's learned motion).
"""

from __future__ import annotations

import numpy as np

from drake_dmp.demonstrations.poses import pose_from_tangent
from drake_dmp.learning.poses import PosePrimitives, PoseTrajectory
from drake_dmp.model import checks
from drake_dmp.model.orientation import check_quaternion, to_tangent
from drake_dmp.online.generalization import GeneralizationResult, generalize


def tangent_start(
    position: np.ndarray, quaternion: np.ndarray, goal_position: np.ndarray, goal_orientation
) -> tuple[np.ndarray, np.ndarray]:
    """The six-DoF start ``[p, log(G⁻¹ ⊗ q)]`` and goal ``[p_goal, 0]`` of a pose motion.

    The start's tangent coordinates are on the shortest arc (``|r| ≤ π``): from a start a
    half turn or more from G the motion turns the short way.

    Raises:
        TypeError: For non-numeric arguments (named).
        ValueError: For a wrong shape, non-finite values or a zero quaternion (named).
    """
    p, g = _point("position", position), _point("goal_position", goal_position)
    q = check_quaternion(quaternion, name="quaternion")
    G = check_quaternion(goal_orientation, name="goal_orientation")
    return np.r_[p, to_tangent(q, G)], np.r_[g, 0.0, 0.0, 0.0]


def _point(name: str, value) -> np.ndarray:
    p = checks.real_array(name, value, finite=False)  # TypeError for non-numbers
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"{name} must be a finite array of shape (3,); got {p.shape}")
    return p


def generalize_pose(
    primitives: PosePrimitives,
    position: np.ndarray,
    quaternion: np.ndarray,
    *,
    goal_position: np.ndarray | None = None,
    goal_orientation: np.ndarray | None = None,
    velocity: np.ndarray | None = None,
    tangent_velocity: np.ndarray | None = None,
    **options,
) -> tuple[PoseTrajectory, GeneralizationResult]:
    """Run the implicit DS (8) from a start pose to a goal pose.

    Args:
        primitives: Learned pose primitives.
        position: Start position (3,).
        quaternion: Start orientation (4,) ``[w, x, y, z]`` (any sign, any non-zero length).
        goal_position: Goal position (3,) (default: the demonstrations' mean).
        goal_orientation: Goal orientation (4,) (default: the demonstrations' average).
        velocity: Start linear velocity (3,) per second (default zero).
        tangent_velocity: Start velocity (3,) of the tangent coordinates in rad/s
            (default zero: at rest in orientation).
        **options: Keyword options of :func:`drake_dmp.online.generalization.generalize`
            (``duration``, ``dt``, ``t_end``, ``H``, ``kappa``, ``references``).

    Returns:
        ``(pose trajectory, the six-DoF generalization result)``.
    """
    if not isinstance(primitives, PosePrimitives):
        raise TypeError(f"primitives must be PosePrimitives; got {type(primitives).__name__}")
    gp = primitives.goal_position if goal_position is None else goal_position
    G = primitives.goal_orientation if goal_orientation is None else goal_orientation
    G = check_quaternion(G, name="goal_orientation")
    x0, goal = tangent_start(position, quaternion, gp, G)
    velocities = []
    for name, value in (("velocity", velocity), ("tangent_velocity", tangent_velocity)):
        v = np.zeros(3) if value is None else checks.real_array(name, value, finite=False)
        if v.shape != (3,):
            raise ValueError(f"{name} must have shape (3,); got {v.shape}")
        if not np.all(np.isfinite(v)):
            raise ValueError(f"{name} must be finite; got {v.tolist()}")
        velocities.append(v)
    result = generalize(primitives.primitives, x0, np.concatenate(velocities), goal=goal, **options)
    traj = result.trajectory
    positions, quaternions = pose_from_tangent(traj.positions, G)
    return (
        PoseTrajectory(traj.times, positions, quaternions, traj.positions, traj.velocities),
        result,
    )
