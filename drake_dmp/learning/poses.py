"""Pose primitives: :func:`drake_dmp.learn` on end-effector poses in tangent form.

A :class:`PosePrimitives` holds the six-DoF primitives (``x, y, z, rx, ry, rz``; see
:mod:`drake_dmp.demonstrations.poses`) and the goal orientation g_d (D, 4) that is the chart of each
demonstration. Positions are in the demonstrations' units, tangent coordinates in rad.

File format: the arrays and ``meta`` of :meth:`PrimitiveSet.save` plus
``goal_orientations`` (D, 4) and ``pose_meta``, the JSON string
``{"format": "drake-dmp-pose-primitives", "version": 1}``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drake_dmp.demonstrations.poses import (
    POSE_DOF_NAMES,
    PoseDemonstrationSet,
    pose_from_tangent,
    preprocess_poses,
)
from drake_dmp.learning.learn import learn
from drake_dmp.model import checks
from drake_dmp.model.orientation import check_quaternions, from_tangent, mean_quaternion
from drake_dmp.model.primitives import PrimitiveSet, read_meta, read_npz, write_npz

POSE_FORMAT_NAME = "drake-dmp-pose-primitives"
POSE_FORMAT_VERSION = 1


@dataclass(frozen=True)
class PoseTrajectory:
    """A pose motion.

    Attributes:
        times: Times (T,) in seconds.
        positions: Positions (T, 3).
        quaternions: Unit quaternions (T, 4) ``[w, x, y, z]``.
        tangent: Six-DoF values (T, 6) ``[x, y, z, r]`` with r in the goal's chart.
        tangent_velocities: Their velocities (T, 6) per second.
    """

    times: np.ndarray
    positions: np.ndarray
    quaternions: np.ndarray
    tangent: np.ndarray
    tangent_velocities: np.ndarray


@dataclass(frozen=True)
class PosePrimitives:
    """Generalized DMPs of end-effector poses (positions and goal-relative tangent orientation).

    Attributes:
        primitives: The six-DoF primitives ``x, y, z, rx, ry, rz``.
        goal_orientations: (D, 4) goal orientation of each demonstration (its chart).
    """

    primitives: PrimitiveSet
    goal_orientations: np.ndarray

    def __post_init__(self) -> None:
        if not isinstance(self.primitives, PrimitiveSet):
            raise TypeError(
                f"primitives must be a PrimitiveSet; got {type(self.primitives).__name__}"
            )
        if self.primitives.dof_names != POSE_DOF_NAMES:
            raise ValueError(
                f"primitives must have the DoF {list(POSE_DOF_NAMES)}; "
                f"got {list(self.primitives.dof_names)}"
            )
        g = check_quaternions(self.goal_orientations, name="goal_orientations")
        if g.shape != (self.primitives.n_demos, 4):
            raise ValueError(
                f"goal_orientations must have shape ({self.primitives.n_demos}, 4); got {g.shape}"
            )
        g.setflags(write=False)
        object.__setattr__(self, "goal_orientations", g)

    @property
    def n_demos(self) -> int:
        """Number D of demonstrations."""
        return self.primitives.n_demos

    @property
    def goal_position(self) -> np.ndarray:
        """Default goal position: the mean of the demonstrations' (3,)."""
        return self.primitives.goal[:3].copy()

    @property
    def goal_orientation(self) -> np.ndarray:
        """Default goal orientation: the average of the demonstrations' (4,)."""
        return mean_quaternion(self.goal_orientations)

    def demonstration_start(self, d: int) -> dict[str, np.ndarray]:
        """Demonstration d's own start and goal as keyword arguments of ``generalize_pose``.

        ``position``, ``quaternion``, ``velocity``, ``tangent_velocity`` (its preprocessed
        initial state) and ``goal_position``, ``goal_orientation``: from them the blend (8)
        reproduces demonstration d's learned motion (Proposition 1).
        """
        d = checks.integer("d", d, minimum=0)
        if d >= self.n_demos:
            raise ValueError(f"demonstration index d={d} out of range [0, {self.n_demos})")
        P, g = self.primitives, self.goal_orientations[d]
        x0, T = P.initial_states[:, d], float(P.durations[d])
        return {
            "position": x0[:3, 0] + P.goals[d, :3],
            "quaternion": from_tangent(x0[3:, 0], g),
            "velocity": x0[:3, 1] / T,
            "tangent_velocity": x0[3:, 1] / T,
            "goal_position": P.goals[d, :3].copy(),
            "goal_orientation": g.copy(),
        }

    def reproduce(
        self, d: int, *, times: np.ndarray | None = None, n_samples: int = 200
    ) -> PoseTrajectory:
        """Reproduce demonstration d by integrating its own DS (see ``PrimitiveSet.reproduce``)."""
        traj = self.primitives.reproduce(d, times=times, n_samples=n_samples)
        positions, quaternions = pose_from_tangent(traj.positions, self.goal_orientations[d])
        return PoseTrajectory(traj.times, positions, quaternions, traj.positions, traj.velocities)

    def save(self, path: str | Path) -> None:
        """Write to an ``.npz`` file (see the module docstring)."""
        meta = {"format": POSE_FORMAT_NAME, "version": POSE_FORMAT_VERSION}
        arrays = self.primitives.to_arrays()
        arrays.update(
            pose_meta=np.array(json.dumps(meta)), goal_orientations=self.goal_orientations
        )
        write_npz(path, arrays)

    @classmethod
    def load(cls, path: str | Path) -> PosePrimitives:
        """Read pose primitives written by :meth:`save`.

        Raises:
            ValueError: If the file is not a pose primitives file of a known version.
        """
        contents = read_npz(path)
        read_meta(contents, "pose_meta", POSE_FORMAT_NAME, POSE_FORMAT_VERSION, source=str(path))
        primitives = PrimitiveSet.from_arrays(
            contents, source=str(path), extra=("pose_meta", "goal_orientations")
        )
        if "goal_orientations" not in contents:
            raise ValueError(f"{path}: missing entry 'goal_orientations'")
        try:
            return cls(primitives, contents["goal_orientations"])
        except ValueError as err:
            raise ValueError(f"{path}: inconsistent pose primitives file ({err})") from err


def learn_poses(
    demos: PoseDemonstrationSet,
    n_basis: int = 5,
    *,
    n_samples: int = 100,
    preprocess_options: dict | None = None,
    **options,
) -> PosePrimitives:
    """Learn pose primitives: preprocess in goal-centred charts, then :func:`drake_dmp.learn`.

    Args:
        demos: Pose demonstrations.
        n_basis: Basis functions per DoF.
        n_samples: Samples M per demonstration.
        preprocess_options: Other keyword options of :meth:`DemonstrationSet.preprocess`.
        **options: Keyword options of :func:`drake_dmp.learn` (``optimize_basis``, ...).

    Returns:
        The pose primitives.
    """
    options_ = {} if preprocess_options is None else preprocess_options
    if not isinstance(options_, dict):
        raise TypeError(
            f"preprocess_options must be a dict of keyword options; got {type(options_).__name__}"
        )
    if "n_samples" in options_:
        raise TypeError("preprocess_options must not hold 'n_samples'; pass n_samples=... itself")
    processed = preprocess_poses(demos, n_samples=n_samples, **options_)
    primitives = learn(processed.demonstrations, n_basis, **options)
    return PosePrimitives(primitives, processed.goal_orientations)
