"""The grasp library: nine grasp types (Feix et al. taxonomy, paper Sec. 6) on two cylinders.

Data lives in ``models/grasps.yaml`` and is read with ``yaml.safe_load`` into frozen
dataclasses. Each grasp has, per object (``"large"``: 65 mm, ``"small"``: 33 mm), a final hand
configuration over the 20 controlled DoF (:data:`drake_dmp.hand.names.CONTROLLED_DOF_NAMES`,
rad) and the (x, y) where the cylinder stands on the table for it (world frame, m; see
:mod:`drake_dmp.hand.scene`), plus the fingertips that touch the object and, for some power
grasps, how close the palm is.
Three start configurations (``open``, ``closed``, ``pronated``) are stored beside them.

The final configurations are generated, not hand-typed: ``python -m
drake_dmp.hand.regenerate --regenerate`` solves one Drake ``InverseKinematics`` problem per
grasp and object (couplers
J0 = ρ J1 as linear equalities, joint limits, contact fingertips within
[:data:`CONTACT_MIN`, :data:`CONTACT_MAX`] of the cylinder, every other collision pair at
least :data:`CONTACT_MIN` apart, cost = distance to a taxonomy-like pre-shape) and rewrites
the YAML, which is committed. ``tests/test_grasps.py`` checks the committed numbers against
the geometry with signed-distance queries.
"""

from __future__ import annotations

import functools
import math
import types
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from drake_dmp import models
from drake_dmp.hand.names import CONTROLLED_DOF_NAMES, FINGERS

__all__ = [
    "CONTACT_MAX",
    "CONTACT_MIN",
    "GRASP_TYPES",
    "OBJECTS",
    "START_NAMES",
    "Grasp",
    "GraspLibrary",
    "GraspTarget",
    "clear_cache",
    "grasp_key",
    "load_grasps",
]


#: Grasp keys and display names, in the paper's order.
GRASP_TYPES: dict[str, str] = {
    "tripod": "Tripod",
    "parallel_extension": "Parallel Extension",
    "palmar_pinch": "Palmar Pinch",
    "large_diameter": "Large Diameter",
    "small_diameter": "Small Diameter",
    "lateral": "Lateral",
    "precision_sphere": "Precision Sphere",
    "power_sphere": "Power Sphere",
    "inferior_pincer": "Inferior Pincer",
}
#: Object keys (see :data:`drake_dmp.hand.scene.CYLINDERS`).
OBJECTS: tuple[str, ...] = ("large", "small")
#: Start configurations stored with the grasps.
START_NAMES: tuple[str, ...] = ("open", "closed", "pronated")
#: Contact band for a contact fingertip's signed distance to the object, m.
CONTACT_MIN, CONTACT_MAX = 0.0002, 0.0015


def grasp_key(name: str) -> str:
    """Normalises a grasp name: ``"Palmar Pinch"``, ``"palmar-pinch"`` -> ``"palmar_pinch"``."""
    return name.strip().lower().replace("-", "_").replace(" ", "_")


@dataclass(frozen=True)
class GraspTarget:
    """A grasp's final configuration on one object.

    Attributes:
        q: The 20 controlled DoF, rad.
        object_position: (x, y) of the cylinder's axis on the table, world frame, m.
    """

    q: tuple[float, ...]
    object_position: tuple[float, float]


@dataclass(frozen=True)
class Grasp:
    """One grasp type.

    Attributes:
        key: Snake-case key, e.g. ``"palmar_pinch"``.
        name: Display name, e.g. ``"Palmar Pinch"``.
        contact_fingers: Fingertips that touch the object (keys of
            :data:`drake_dmp.hand.plant.FINGERS`: th, ff, mf, rf, lf).
        palm_gap_max: Largest palm-object distance, m, for power grasps that wrap close to
            the palm; None for the others.
        targets: {object: :class:`GraspTarget`}.
    """

    key: str
    name: str
    contact_fingers: tuple[str, ...]
    palm_gap_max: float | None
    targets: Mapping[str, GraspTarget]

    def _target(self, object: str) -> GraspTarget:
        if object not in self.targets:
            raise ValueError(f"object must be one of {sorted(self.targets)}; got {object!r}")
        return self.targets[object]

    def final(self, object: str) -> np.ndarray:
        """Final configuration on ``object``, shape (20,), rad."""
        return np.array(self._target(object).q)

    def object_position(self, object: str) -> np.ndarray:
        """Where ``object`` stands for this grasp: (x, y), world frame, m."""
        return np.array(self._target(object).object_position)


@dataclass(frozen=True)
class GraspLibrary:
    """All grasps and start configurations.

    Attributes:
        dof_names: The 20 controlled DoF, in the order of every configuration.
        starts: {start name: configuration, 20 values, rad}.
        grasps: {grasp key: :class:`Grasp`}, in the paper's order.
    """

    dof_names: tuple[str, ...]
    starts: Mapping[str, tuple[float, ...]]
    grasps: Mapping[str, Grasp]

    @property
    def names(self) -> tuple[str, ...]:
        """Grasp keys, in the paper's order."""
        return tuple(self.grasps)

    def grasp(self, name: str) -> Grasp:
        """The grasp called ``name`` (key or display name, any case).

        Raises:
            ValueError: If unknown; the message lists the valid names.
        """
        key = grasp_key(name)
        if key not in self.grasps:
            raise ValueError(f"unknown grasp {name!r}; valid grasps: {', '.join(self.grasps)}")
        return self.grasps[key]

    def start(self, name: str) -> np.ndarray:
        """Start configuration ``name`` (open, closed, pronated), shape (20,), rad.

        Raises:
            ValueError: If unknown; the message lists the valid names.
        """
        if name not in self.starts:
            raise ValueError(f"unknown start {name!r}; valid starts: {', '.join(self.starts)}")
        return np.array(self.starts[name])


def _vector(value: object, what: str, n: int) -> tuple[float, ...]:
    if not isinstance(value, list | tuple) or len(value) != n:
        size = len(value) if isinstance(value, list | tuple) else type(value).__name__
        raise ValueError(f"{what} must be a list of {n} numbers; got {size}")
    try:
        result = tuple(float(v) for v in value)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{what} must hold numbers; got {value!r}") from err
    if not all(math.isfinite(v) for v in result):
        raise ValueError(f"{what} must be finite; got {value!r}")
    return result


def _parse(data: object, source: str) -> GraspLibrary:
    if not isinstance(data, dict):
        raise ValueError(f"{source}: expected a mapping at the top level")
    for field in ("dof_names", "starts", "grasps"):
        if field not in data:
            raise ValueError(f"{source}: missing field {field!r}")
    dof = tuple(data["dof_names"])
    if dof != CONTROLLED_DOF_NAMES:
        raise ValueError(f"{source}: dof_names must be {list(CONTROLLED_DOF_NAMES)}; got {dof}")
    n = len(dof)
    starts_in = data["starts"]
    missing = [s for s in START_NAMES if s not in starts_in]
    if missing:
        raise ValueError(f"{source}: starts is missing {missing}; expected {list(START_NAMES)}")
    starts = {s: _vector(v, f"{source}: starts.{s}", n) for s, v in starts_in.items()}
    grasps_in = data["grasps"]
    unknown = [g for g in grasps_in if g not in GRASP_TYPES]
    if unknown:
        raise ValueError(f"{source}: unknown grasp {unknown}; valid: {', '.join(GRASP_TYPES)}")
    missing = [g for g in GRASP_TYPES if g not in grasps_in]
    if missing:
        raise ValueError(f"{source}: grasps is missing {missing}")
    grasps = {}
    for key in GRASP_TYPES:
        entry, where = grasps_in[key], f"{source}: grasps.{key}"
        fingers = tuple(entry.get("contact_fingers", ()))
        bad = [f for f in fingers if f not in FINGERS]
        if not fingers or bad:
            raise ValueError(f"{where}.contact_fingers must be a non-empty subset of "
                             f"{list(FINGERS)}; got {list(fingers)}")  # fmt: skip
        gap = entry.get("palm_gap_max")
        targets = {}
        for obj in OBJECTS:
            if obj not in entry.get("final", {}):
                raise ValueError(f"{where}.final is missing object {obj!r}")
            t = entry["final"][obj]
            targets[obj] = GraspTarget(
                q=_vector(t.get("q"), f"{where}.final.{obj}.q", n),
                object_position=_vector(
                    t.get("object_position"), f"{where}.final.{obj}.object_position", 2
                ),
            )
        grasps[key] = Grasp(
            key=key,
            name=str(entry.get("name", GRASP_TYPES[key])),
            contact_fingers=fingers,
            palm_gap_max=None if gap is None else float(gap),
            targets=types.MappingProxyType(targets),
        )
    return GraspLibrary(
        dof_names=dof,
        starts=types.MappingProxyType(starts),
        grasps=types.MappingProxyType(grasps),
    )


def default_path() -> Path:
    """``models/grasps.yaml`` in the installed package."""
    return models.DIRECTORY / "grasps.yaml"


def load_grasps(path: str | Path | None = None) -> GraspLibrary:
    """Reads and validates a grasp library (default: the packaged ``models/grasps.yaml``).

    Raises:
        ValueError: If the file's content is malformed (the message names the field).
    """
    if path is None:
        return _load_default()
    path = Path(path)
    return _parse(yaml.safe_load(path.read_text()), str(path))


@functools.cache
def _load_default() -> GraspLibrary:
    path = default_path()
    return _parse(yaml.safe_load(path.read_text()), str(path))


def clear_cache() -> None:
    """Forget the parsed packaged library (after :mod:`drake_dmp.hand.regenerate` rewrote it)."""
    _load_default.cache_clear()
