"""Pose demonstrations: end-effector positions (3) and unit quaternions, and their tangent form.

A pose demonstration has T samples: ``times`` (T,) in seconds, ``positions`` (T, 3) and
``quaternions`` (T, 4) ``[w, x, y, z]``. On construction the quaternions are normalised and
made sign-continuous (:func:`~drake_dmp.model.orientation.make_continuous`); a zero or
non-finite quaternion is an error naming the sample, and consecutive samples more than 90°
apart give a :class:`DemonstrationWarning` (sign continuity takes the short way between
samples, so a recording that turns more than 180° between two samples is silently aliased).

Tangent form (see :mod:`drake_dmp.model.orientation`). The orientation of demonstration d is
written in the chart centred on its goal orientation g_d, ``r = log(g_d⁻¹ ⊗ q)`` (3
coordinates in rad), so that a pose becomes six ordinary DoF ``x, y, z, rx, ry, rz``
(:data:`POSE_DOF_NAMES`) that :func:`drake_dmp.learn` fits like joints. The goal g_d is where
the *segmented* motion ends, which preprocessing finds; :func:`preprocess_poses` therefore
starts from the chart at the last sample and re-centres it on the goal it finds until the
tangent goal is zero (to 1e-12 rad; the error shrinks quadratically, 2-3 rounds).

CSV layout: one file per demonstration, header ``t,x,y,z,qw,qx,qy,qz`` (any column order,
these names; other columns ignored), one row per sample (see :func:`load_pose_csv` on the
quaternion order).
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drake_dmp.demonstrations.io import csv_paths, read_csv_table
from drake_dmp.demonstrations.recordings import (
    Demonstration,
    DemonstrationSet,
    DemonstrationWarning,
    ProcessedDemonstrations,
    demonstration_tuple,
)
from drake_dmp.model import checks
from drake_dmp.model.orientation import (
    check_quaternion,
    check_quaternions,
    exp_map,
    from_tangent,
    make_continuous,
    multiply,
    to_tangent,
    unwrap_tangent,
)

#: Names of the six DoF of a pose in tangent form.
POSE_DOF_NAMES = ("x", "y", "z", "rx", "ry", "rz")
#: CSV columns of a pose demonstration.
CSV_COLUMNS = ("t", "x", "y", "z", "qw", "qx", "qy", "qz")

_CHART_TOL = 1e-12  # rad: tangent goal accepted as zero
_MAX_STEP = np.pi / 2  # rad between consecutive samples above which a recording is suspect
_CHART_ROUNDS = 8


@dataclass(frozen=True)
class PoseDemonstration:
    """One recorded end-effector motion.

    Attributes:
        times: Sample times (T,) in seconds, strictly increasing.
        positions: Positions (T, 3).
        quaternions: Unit quaternions (T, 4) ``[w, x, y, z]``, normalised and sign-continuous
            (given ones may have any non-zero length and switch between q and -q).
    """

    times: np.ndarray
    positions: np.ndarray
    quaternions: np.ndarray

    def __post_init__(self) -> None:
        p = checks.real_array("positions", self.positions, finite=False)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError(f"positions must have shape (T, 3); got {p.shape}")
        q = checks.real_array("quaternions", self.quaternions, finite=False)
        if q.ndim != 2 or q.shape != (len(p), 4):
            raise ValueError(
                f"quaternions must have shape (T, 4) = ({len(p)}, 4) to match positions; "
                f"got {q.shape}"
            )
        demo = Demonstration(self.times, p)  # validates times and positions
        q = make_continuous(check_quaternions(q, name="quaternions"))
        steps = 2.0 * np.arccos(np.clip(np.einsum("ij,ij->i", q[1:], q[:-1]), -1.0, 1.0))
        if len(steps) and steps.max() > _MAX_STEP:
            k = int(np.argmax(steps))
            warnings.warn(
                f"quaternions[{k}] and quaternions[{k + 1}] are {np.degrees(steps[k]):.0f} deg "
                f"apart; expected consecutive samples under {np.degrees(_MAX_STEP):.0f} deg (a "
                "rotation of more than 180 deg between samples cannot be told from the short "
                "way back, so this recording may be undersampled)",
                DemonstrationWarning,
                stacklevel=3,
            )
        q.setflags(write=False)
        object.__setattr__(self, "times", demo.times)
        object.__setattr__(self, "positions", demo.positions)
        object.__setattr__(self, "quaternions", q)

    @property
    def n_samples(self) -> int:
        """Number of samples T."""
        return len(self.times)

    def tangent(self, center: np.ndarray) -> Demonstration:
        """The six DoF ``[x, y, z, log(center⁻¹ ⊗ q)]`` as a :class:`Demonstration`.

        The tangent coordinates are continuous (:func:`unwrap_tangent`, from the last
        sample backwards): a motion that turns through π relative to ``center`` keeps
        going smoothly, with |r| > π before the crossing, instead of jumping to -r.
        """
        center = check_quaternion(center, name="center")
        r = unwrap_tangent(to_tangent(self.quaternions, center))
        return Demonstration(self.times, np.column_stack([self.positions, r]))


class PoseDemonstrationSet:
    """D pose demonstrations, each with its own time vector.

    Args:
        demonstrations: The D demonstrations.
        ends_at_rest: Whether the recordings end at rest (see :class:`DemonstrationSet`;
            False for data ending in motion by design, such as LASA shapes).
    """

    def __init__(
        self, demonstrations: Sequence[PoseDemonstration], *, ends_at_rest: bool = True
    ) -> None:
        if not isinstance(ends_at_rest, bool | np.bool_):
            raise TypeError(f"ends_at_rest must be a bool; got {type(ends_at_rest).__name__}")
        self.ends_at_rest = bool(ends_at_rest)
        self._demos = demonstration_tuple(demonstrations, PoseDemonstration)

    @classmethod
    def from_arrays(
        cls,
        times_list: Sequence[np.ndarray],
        positions_list: Sequence[np.ndarray],
        quaternions_list: Sequence[np.ndarray],
        *,
        ends_at_rest: bool = True,
    ) -> PoseDemonstrationSet:
        """Build a set from D arrays each of times (T_d,), positions (T_d, 3), quaternions (T_d, 4).

        Raises:
            ValueError: On mismatched list lengths or an invalid demonstration (named).
        """
        lists = (list(times_list), list(positions_list), list(quaternions_list))
        if len({len(x) for x in lists}) != 1:
            raise ValueError(
                f"times_list, positions_list and quaternions_list have {[len(x) for x in lists]} "
                "entries; expected one of each per demonstration"
            )
        demos = []
        for d, (t, p, q) in enumerate(zip(*lists, strict=True)):
            try:
                demos.append(PoseDemonstration(t, p, q))
            except (TypeError, ValueError) as err:
                raise type(err)(f"demonstration {d}: {err}") from err
        return cls(demos, ends_at_rest=ends_at_rest)

    @property
    def n_demos(self) -> int:
        """Number of demonstrations D."""
        return len(self._demos)

    def __len__(self) -> int:
        return len(self._demos)

    def __iter__(self) -> Iterator[PoseDemonstration]:
        return iter(self._demos)

    def __getitem__(self, index: int) -> PoseDemonstration:
        return self._demos[index]

    def tangent_set(self, centers: np.ndarray) -> DemonstrationSet:
        """The demonstrations in tangent form, demonstration d in the chart at ``centers[d]``."""
        centers = check_quaternions(centers, name="centers").reshape(-1, 4)
        if len(centers) != self.n_demos:
            raise ValueError(f"centers must have shape ({self.n_demos}, 4); got {centers.shape}")
        return DemonstrationSet(
            [demo.tangent(c) for demo, c in zip(self._demos, centers, strict=True)],
            dof_names=POSE_DOF_NAMES,
            ends_at_rest=self.ends_at_rest,
        )


@dataclass(frozen=True)
class ProcessedPoses:
    """Preprocessed pose demonstrations in tangent form.

    Attributes:
        demonstrations: Six DoF ``x, y, z, rx, ry, rz`` (tangent goals zero to 1e-12 rad).
        goal_orientations: (D, 4) goal orientation g_d of each demonstration (the chart).
    """

    demonstrations: ProcessedDemonstrations
    goal_orientations: np.ndarray


def preprocess_poses(demos: PoseDemonstrationSet, **options) -> ProcessedPoses:
    """Preprocess pose demonstrations in goal-centred tangent charts (see the module docstring).

    Args:
        demos: The pose demonstrations.
        **options: Keyword options of :meth:`DemonstrationSet.preprocess` (``n_samples``,
            ``segment``, ``smoothing``, ...).

    Returns:
        The processed six-DoF demonstrations and their goal orientations.
    """
    if not isinstance(demos, PoseDemonstrationSet):
        raise TypeError(f"demos must be a PoseDemonstrationSet; got {type(demos).__name__}")
    centers = np.array([demo.quaternions[-1] for demo in demos])
    for round_ in range(_CHART_ROUNDS):
        with warnings.catch_warnings():
            if round_ > 0:  # the first round has warned already
                warnings.simplefilter("ignore", DemonstrationWarning)
            processed = demos.tangent_set(centers).preprocess(**options)
        rho = processed.goals[:, 3:]
        if np.max(np.abs(rho)) <= _CHART_TOL:
            break
        centers = multiply(centers, exp_map(rho))
        centers /= np.linalg.norm(centers, axis=1, keepdims=True)
    centers.setflags(write=False)
    return ProcessedPoses(processed, centers)


def pose_from_tangent(values: np.ndarray, goal_orientation: np.ndarray) -> tuple[np.ndarray, ...]:
    """Split six-DoF tangent values (..., 6) into positions (..., 3) and quaternions (..., 4)."""
    values = checks.real_array("values", values, finite=False)
    if values.ndim == 0 or values.shape[-1] != 6:
        raise ValueError(f"values must have shape (..., 6) = [x, y, z, r]; got {values.shape}")
    G = check_quaternion(goal_orientation, name="goal_orientation")
    return values[..., :3], from_tangent(values[..., 3:], G)


def load_pose_csv(path_or_paths: str | os.PathLike | Sequence[str | os.PathLike]):
    """Load pose demonstrations from CSV files (header ``t,x,y,z,qw,qx,qy,qz``), one per file.

    Columns are found by name, in any order; other columns are ignored. The quaternion
    columns must hold the scalar-first convention ``qw, qx, qy, qz`` *under those names*: a
    file written scalar-last (ROS, SciPy ``as_quat``) but labelled ``qw,qx,qy,qz`` cannot be
    detected, since every non-zero 4-vector is some rotation; it loads as other rotations.
    Name the columns as they are (``t,x,y,z,qx,qy,qz,qw`` reads such a file correctly).

    Args:
        path_or_paths: A file, a sequence of files, or a directory (its ``*.csv``, sorted).

    Returns:
        A :class:`PoseDemonstrationSet`.

    Raises:
        TypeError: If ``path_or_paths`` is not a path or a sequence of paths.
        ValueError: On a missing file or column, a duplicate column name, a row of another
            length than the header or with a non-numeric value (naming the line), or an
            invalid demonstration (NaN, times not strictly increasing, a zero quaternion,
            too few samples); the message names the file.
    """
    paths = csv_paths(path_or_paths)
    demos = []
    for path in paths:
        if not path.is_file():
            raise ValueError(f"{path}: no such file")
        header, data = read_csv_table(path, "t")
        missing = [c for c in CSV_COLUMNS if c not in header]
        if missing:
            raise ValueError(
                f"{path}: header {header} lacks columns {missing}; expected {','.join(CSV_COLUMNS)}"
            )
        col = {c: header.index(c) for c in CSV_COLUMNS}
        try:
            demos.append(
                PoseDemonstration(
                    data[:, col["t"]],
                    data[:, [col["x"], col["y"], col["z"]]],
                    data[:, [col["qw"], col["qx"], col["qy"], col["qz"]]],
                )
            )
        except ValueError as err:
            raise ValueError(f"{path}: {err}") from err
    return PoseDemonstrationSet(demos)


def save_pose_csv(demos: PoseDemonstrationSet, directory: str | os.PathLike) -> list[Path]:
    """Write demonstration d to ``<directory>/pose_<d>.csv`` (17 significant digits).

    Returns:
        The written paths, in demonstration order.
    """
    checks.instance("demos", demos, PoseDemonstrationSet)
    checks.instance("directory", directory, str | os.PathLike)
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    width = len(str(demos.n_demos - 1))
    paths = []
    for d, demo in enumerate(demos):
        path = out / f"pose_{d:0{width}d}.csv"
        data = np.column_stack([demo.times, demo.positions, demo.quaternions])
        np.savetxt(
            path, data, delimiter=",", header=",".join(CSV_COLUMNS), comments="", fmt="%.17g"
        )
        paths.append(path)
    return paths
