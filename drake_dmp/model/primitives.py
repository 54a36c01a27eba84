"""Learned primitives of F DoF x D demonstrations, their reproduction and file format.

Shapes: ``centers`` and ``widths`` (F, N) (one basis shared by the D demonstrations of a
DoF), ``weights`` (F, D, N), ``initial_states`` (F, D, 2) = ``[q̄, q̄']`` of each
demonstration in shifted coordinates and normalised time, ``durations`` (D,) in
seconds, ``goals`` (D, F) in the original position units.

File format (``.npz``, loaded with ``allow_pickle=False``, so loading never runs code):
the arrays above under their names, plus ``meta``: a JSON string with
``{"format": "drake-dmp-primitives", "version": 1, "dof_names": [...], "config": {...},
"fit": [...]}``. Nothing else: :meth:`PrimitiveSet.load` rejects unknown arrays.
"""

from __future__ import annotations

import json
import os
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from drake_dmp.model import checks
from drake_dmp.model.basis import gaussian_basis
from drake_dmp.model.config import DmpConfig
from drake_dmp.model.dynamics import hermite_resample, simulate

FORMAT_NAME = "drake-dmp-primitives"
FORMAT_VERSION = 1
_ARRAYS = ("centers", "widths", "weights", "initial_states", "durations", "goals")


@dataclass(frozen=True)
class Trajectory:
    """A motion in the original units and time scale.

    Attributes:
        times: Times (T,) in seconds, starting at 0.
        positions: Positions (T, F).
        velocities: Velocities (T, F) per second.
        dof_names: Names of the F DoF.
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    dof_names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        t = np.asarray(self.times)
        q, qd = np.shape(self.positions), np.shape(self.velocities)
        if t.ndim != 1:
            raise ValueError(f"Trajectory times must have shape (T,); got {t.shape}")
        T = t.size
        if len(q) != 2 or q[0] != T:
            raise ValueError(f"Trajectory positions must have shape ({T}, F); got {q}")
        if qd != q:
            raise ValueError(f"Trajectory velocities must have the positions' shape {q}; got {qd}")
        if T > 1 and not np.all(np.diff(t) > 0):
            raise ValueError("Trajectory times must be strictly increasing")
        if self.dof_names and len(self.dof_names) != q[1]:
            raise ValueError(
                f"Trajectory dof_names must name the {q[1]} DoF; got {len(self.dof_names)}"
            )

    def __repr__(self) -> str:
        t = np.asarray(self.times)
        span = f"{t[0]:.3g}..{t[-1]:.3g} s" if t.size else "empty"
        names = list(self.dof_names) if len(self.dof_names) <= 6 else f"{len(self.dof_names)} DoF"
        return (
            f"Trajectory({t.size} samples, {span}, positions {np.shape(self.positions)}, "
            f"dof_names={names})"
        )


@dataclass(frozen=True)
class PrimitiveSet:
    """Generalized DMPs for F DoF, each encoding D demonstrations with one shared basis.

    Build one with :func:`drake_dmp.learn` or :meth:`load`.
    """

    centers: np.ndarray
    widths: np.ndarray
    weights: np.ndarray
    initial_states: np.ndarray
    durations: np.ndarray
    goals: np.ndarray
    dof_names: tuple[str, ...]
    config: DmpConfig = field(default_factory=DmpConfig)
    fit_info: tuple[dict[str, Any], ...] = ()

    def __post_init__(self) -> None:
        arrays = {name: checks.real_array(name, getattr(self, name)) for name in _ARRAYS}
        checks.instance("config", self.config, DmpConfig)
        if isinstance(self.dof_names, str) or not hasattr(self.dof_names, "__iter__"):
            raise TypeError(
                f"dof_names must be a sequence of strings; got {type(self.dof_names).__name__} "
                f"{self.dof_names!r}"
            )
        for name in self.dof_names:
            if not isinstance(name, str) or not name:
                raise TypeError(f"dof_names must hold non-empty strings; got {name!r}")
        if isinstance(self.fit_info, dict) or not all(isinstance(x, dict) for x in self.fit_info):
            raise TypeError("fit_info must be a sequence of dicts (one per DoF)")
        F, N = arrays["centers"].shape if arrays["centers"].ndim == 2 else (None, None)
        if F is None:
            raise ValueError(f"centers must have shape (F, N); got {arrays['centers'].shape}")
        D = arrays["weights"].shape[1] if arrays["weights"].ndim == 3 else None
        expected = {
            "centers": (F, N),
            "widths": (F, N),
            "weights": (F, D, N),
            "initial_states": (F, D, 2),
            "durations": (D,),
            "goals": (D, F),
        }
        for name, shape in expected.items():
            if arrays[name].shape != shape:
                raise ValueError(f"{name} must have shape {shape}; got {arrays[name].shape}")
            if not np.all(np.isfinite(arrays[name])):
                raise ValueError(f"{name} contains NaN or inf")
        if np.any(arrays["widths"] <= 0):
            raise ValueError("widths must be positive")
        if np.any(arrays["durations"] <= 0):
            raise ValueError(f"durations must be positive; got {arrays['durations']}")
        names = tuple(self.dof_names)
        if len(names) != F:
            raise ValueError(f"dof_names has {len(names)} names; expected {F}")
        for name, value in arrays.items():
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "dof_names", names)
        object.__setattr__(self, "fit_info", tuple(dict(x) for x in self.fit_info))

    def __repr__(self) -> str:
        names = list(self.dof_names) if self.n_dofs <= 6 else f"{self.n_dofs} names"
        methods = sorted({str(x.get("method")) for x in self.fit_info if "method" in x})
        fit = f", fit={'/'.join(methods)}" if methods else ""
        return (
            f"PrimitiveSet(F={self.n_dofs} DoF x D={self.n_demos} demonstrations, "
            f"N={self.n_basis} basis functions, duration={self.duration:.3g} s, "
            f"max |w|={float(np.abs(self.weights).max()):.3g}{fit}, dof_names={names})"
        )

    @property
    def n_dofs(self) -> int:
        """Number F of DoF."""
        return self.centers.shape[0]

    @property
    def n_demos(self) -> int:
        """Number D of demonstrations (dynamical systems) per DoF."""
        return self.weights.shape[1]

    @property
    def n_basis(self) -> int:
        """Number N of basis functions per DoF."""
        return self.centers.shape[1]

    @property
    def duration(self) -> float:
        """Default duration τ for new motions: the mean demonstration duration (s)."""
        return float(np.mean(self.durations))

    @property
    def goal(self) -> np.ndarray:
        """Default goal: the mean of the demonstrations' goals (F,)."""
        return self.goals.mean(axis=0)

    def select(self, dofs: Sequence[str | int]) -> PrimitiveSet:
        """Return the primitives of a subset of DoF (by name or index), in the given order.

        Raises:
            ValueError: For an unknown name, an index out of range, or an empty selection.
        """
        if len(dofs) == 0:
            raise ValueError("select needs at least one DoF")
        index = []
        for dof in dofs:
            if isinstance(dof, str):
                if dof not in self.dof_names:
                    raise ValueError(f"unknown DoF {dof!r}; expected one of {list(self.dof_names)}")
                index.append(self.dof_names.index(dof))
            elif isinstance(dof, (int, np.integer)) and 0 <= dof < self.n_dofs:
                index.append(int(dof))
            else:
                raise ValueError(f"DoF index {dof!r} out of range [0, {self.n_dofs})")
        by_name = {info.get("dof"): info for info in self.fit_info}
        return PrimitiveSet(
            centers=self.centers[index],
            widths=self.widths[index],
            weights=self.weights[index],
            initial_states=self.initial_states[index],
            durations=self.durations,
            goals=self.goals[:, index],
            dof_names=tuple(self.dof_names[i] for i in index),
            config=self.config,
            fit_info=tuple(
                by_name[self.dof_names[i]] for i in index if self.dof_names[i] in by_name
            ),
        )

    def forcing(self, s: np.ndarray) -> np.ndarray:
        """Forcing terms u_fd(s) of all F x D systems, shape (S..., F, D).

        Raises:
            TypeError: If ``s`` holds other than real numbers.
            ValueError: If ``s`` is not finite.
        """
        if not (type(s) is np.ndarray and s.dtype == np.float64 and np.all(np.isfinite(s))):
            s = checks.real_array("s (phases)", s)
        psi = gaussian_basis(s[..., None], self.centers, self.widths)  # (S..., F, N)
        return np.einsum("...fn,fdn->...fd", psi, self.weights)

    def simulate_references(
        self,
        t_end: float = 1.0,
        *,
        step: float | None = None,
        demos: slice | list[int] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Integrate the learned DS from their own demonstrations' initial states.

        Args:
            t_end: Final normalised time (phase); values beyond 1 show the settling.
            step: Integration step in normalised time (default: a quarter of the
                narrowest basis width, at most 1e-3).
            demos: Which demonstrations to integrate (default: all D).

        Returns:
            ``(s, x)``: phases (S,) and states (S, F, D', 2) in normalised time.
        """
        t_end = checks.real_number("t_end", t_end, minimum=0.0, strict=True, what="phase")
        if step is None:
            step = min(1e-3, float(self.widths.min()) / 4)
        step = checks.real_number("step", step, minimum=0.0, strict=True, what="phase")
        index = slice(None) if demos is None else demos
        weights = self.weights[:, index]
        x0 = self.initial_states[:, index]
        F, D = weights.shape[:2]

        def forcing(s: np.ndarray) -> np.ndarray:
            psi = gaussian_basis(s[:, None], self.centers, self.widths)  # (S, F, N)
            return np.einsum("sfn,fdn->sfd", psi, weights).reshape(len(s), F * D)

        s, x = simulate(forcing, x0.reshape(F * D, 2), t_end, config=self.config, step=step)
        return s, x.reshape(len(s), F, D, 2)

    def reproduce(
        self, d: int, *, times: np.ndarray | None = None, n_samples: int = 200
    ) -> Trajectory:
        """Reproduce demonstration ``d`` by integrating its DS from its initial state.

        Args:
            d: Demonstration index.
            times: Query times in seconds (default: ``n_samples`` from 0 to its duration).
            n_samples: Number of samples when ``times`` is not given.

        Returns:
            The trajectory in the original units (goal added back) and time scale.
        """
        d = checks.integer("d", d, minimum=0)
        if not d < self.n_demos:
            raise ValueError(f"demonstration index d={d} out of range [0, {self.n_demos})")
        T = float(self.durations[d])
        if times is None:
            times = np.linspace(0.0, T, checks.integer("n_samples", n_samples, minimum=1))
        else:
            times = checks.real_array("times", times)
        if times.ndim != 1 or np.any(times < 0):
            raise ValueError("times must be a 1-D array of non-negative seconds")
        t_end = max(1.0, float(times.max()) / T) if times.size else 1.0
        s, x = self.simulate_references(t_end, demos=[d])
        xq = hermite_resample(s, x[:, :, 0, :], times / T)  # (Q, F, 2)
        return Trajectory(
            times=times,
            positions=xq[..., 0] + self.goals[d],
            velocities=xq[..., 1] / T,
            dof_names=self.dof_names,
        )

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The file contents of :meth:`save` as named arrays (``meta`` and the arrays)."""
        meta = {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "dof_names": list(self.dof_names),
            "config": self.config.to_dict(),
            "fit": [_jsonable(x) for x in self.fit_info],
        }
        return {"meta": np.array(json.dumps(meta)), **{k: getattr(self, k) for k in _ARRAYS}}

    def save(self, path: str | Path) -> None:
        """Write the primitives to an ``.npz`` file (see the module docstring).

        Raises:
            ValueError: If ``path`` does not end in ``.npz`` or its folder does not exist.
        """
        write_npz(path, self.to_arrays())

    @classmethod
    def load(cls, path: str | Path) -> PrimitiveSet:
        """Read primitives written by :meth:`save` (the saved DmpConfig included).

        Files hold exactly the entries of the module docstring: unknown extra arrays are
        rejected (a writer's typo or a different file type, not something to ignore). A
        ``config`` without ``ridge`` (written before the ridge term existed) loads with
        ``ridge=0``, the value it was fitted with.

        Raises:
            ValueError: If the file is missing, empty, truncated or not an ``.npz``, is not
                a drake-dmp primitives file, has another version, holds unknown arrays, or
                its contents are inconsistent.
        """
        return cls.from_arrays(read_npz(path), source=str(path))

    @classmethod
    def from_arrays(
        cls,
        contents: dict[str, np.ndarray],
        *,
        source: str,
        extra: Sequence[str] = (),
    ) -> PrimitiveSet:
        """Primitives from the named arrays of :meth:`to_arrays` (what :meth:`load` reads).

        Args:
            contents: The arrays by name.
            source: Prefix of the error messages (the file name).
            extra: Names of further arrays a containing format may add (e.g. the pose
                primitives' ``goal_orientations``); any other unknown array is an error.

        Raises:
            ValueError: See :meth:`load`.
        """
        path = source
        missing = [k for k in ("meta", *_ARRAYS) if k not in contents]
        if missing:
            raise ValueError(f"{path}: missing entries {missing}; not a drake-dmp primitives file")
        unknown = sorted(set(contents) - {"meta", *_ARRAYS, *extra})
        if unknown:
            raise ValueError(
                f"{path}: unknown arrays {unknown}; expected only meta and {list(_ARRAYS)}"
            )
        meta = read_meta(contents, "meta", FORMAT_NAME, FORMAT_VERSION, source=path)
        for key, kind in (("dof_names", list), ("config", dict), ("fit", list)):
            if key in meta and not isinstance(meta[key], kind):
                raise ValueError(
                    f"{path}: meta[{key!r}] must be a JSON "
                    f"{'array' if kind is list else 'object'}; got a JSON {_json_kind(meta[key])}"
                )
        try:
            return cls(
                **{k: contents[k] for k in _ARRAYS},
                dof_names=tuple(meta["dof_names"]),
                config=DmpConfig.from_dict({"ridge": 0.0, **meta["config"]}),
                fit_info=tuple(meta.get("fit", ())),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{path}: inconsistent primitives file ({exc})") from None


def write_npz(path: str | Path, arrays: dict[str, np.ndarray]) -> None:
    """Write named arrays to the ``.npz`` file ``path`` (no pickled objects).

    Raises:
        TypeError: If ``path`` is not a str or path.
        ValueError: If ``path`` does not end in ``.npz`` (a file named ``x.txt`` or
            ``x.json`` holding a zip archive would mislead whoever opens it) or its folder
            does not exist.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a str or path; got {type(path).__name__}")
    target = Path(path)
    if target.suffix.lower() != ".npz":
        raise ValueError(f"path must end in .npz; got {str(path)!r}")
    if not target.parent.is_dir():
        raise ValueError(f"path's folder {str(target.parent)!r} does not exist")
    with open(target, "wb") as f:
        np.savez(f, **arrays)


def read_npz(path: str | Path) -> dict[str, np.ndarray]:
    """All arrays of an ``.npz`` file, read with ``allow_pickle=False``.

    Raises:
        ValueError: If the file is missing, empty, truncated or not an ``.npz``.
    """
    try:
        with np.load(path, allow_pickle=False) as data:
            return {key: data[key] for key in data.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, KeyError) as exc:
        raise ValueError(
            f"{path}: not a readable drake-dmp primitives file ({type(exc).__name__}: {exc})"
        ) from None


def read_meta(
    contents: dict[str, np.ndarray], key: str, format_name: str, version: int, *, source: str
) -> dict[str, Any]:
    """The JSON object ``contents[key]``, checked to be of ``format_name`` and ``version``.

    Raises:
        ValueError: If it is missing, not a JSON object, or of another format or version.
    """
    if key not in contents:
        raise ValueError(f"{source}: no {key!r} entry; not a {format_name} file")
    try:
        meta = json.loads(str(contents[key]))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{source}: corrupt metadata ({exc})") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{source}: {key} must be a JSON object; got a JSON {_json_kind(meta)}")
    if meta.get("format") != format_name:
        raise ValueError(f"{source}: format is {meta.get('format')!r}; expected {format_name!r}")
    found = meta.get("version")
    if isinstance(found, bool) or found != version:
        raise ValueError(
            f"{source}: file format version {found!r} is not supported; expected {version}"
        )
    return meta


def _json_kind(value: Any) -> str:
    kinds = {dict: "object", list: "array", str: "string", bool: "boolean", type(None): "null"}
    return kinds.get(type(value), "number")


def _jsonable(info: dict[str, Any]) -> dict[str, Any]:
    out = {}
    for key, value in info.items():
        if isinstance(value, np.generic):
            value = value.item()
        out[key] = value
    return out
