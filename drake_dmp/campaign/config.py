"""Campaign configuration: a YAML file of seeded randomised trials, read into dataclasses.

A config names the trial ``kind``, the number of ``trials``, the campaign ``seed`` and one
section of parameters for that kind::

    name: smoke
    kind: obstacle_2d          # or: grasp
    trials: 8
    seed: 7
    obstacle_2d:               # the section of the kind (the other one must be absent)
      n_obstacles: [1, 3]
      horizon: [5, 10]

Ranges are ``[low, high]`` (inclusive for integers, uniform for floats). Every key is
checked: an unknown key, a wrong type or an empty range raises a ``ValueError`` that names
the key, what was expected and what came. Trial ``i`` draws its inputs from its own seed
(:func:`trial_seed`), so a trial is the same whichever worker runs it, in whatever order.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from drake_dmp.online.mpc.scenarios import ScenarioParams

KINDS: tuple[str, ...] = ("obstacle_2d", "grasp")


@dataclass(frozen=True)
class Obstacle2dParams(ScenarioParams):
    """Random 2-D obstacle scenarios around the planar demonstrations (Fig. 10/11 primitives).

    The distribution is a :class:`~drake_dmp.online.mpc.scenarios.ScenarioParams` (its
    attributes are this section's keys: polygons, horizon, start, τ, t_end, and the stress
    options families, slivers, start speed, τ range); the campaign adds:

    Attributes:
        margin: Clearance of the obstacle constraints; None: the diagram's default.
        goal_tolerance: A run reaches the goal when it ends within this fraction of the
            demonstrations' extent from it (the project's 1 % criterion).
        resolve_fallbacks: Re-solve every fallback step's hard QP with Clarabel (the
            false-infeasible count).
        grid: Cell size of the occupancy grid of the free-path test (units).
        clusters: The MPC's ``clusters`` option (touching obstacles gone round as one).
    """

    margin: float | None = None
    goal_tolerance: float = 0.01
    resolve_fallbacks: bool = True
    grid: float = 0.005
    clusters: bool = False

    def __post_init__(self) -> None:
        try:
            super().__post_init__()
        except ValueError as exc:
            raise ValueError(f"campaign config: obstacle_2d.{exc}") from None
        for key in ("grid", "goal_tolerance"):
            if getattr(self, key) <= 0:
                raise ValueError(
                    f"campaign config: obstacle_2d.{key} must be > 0; got {getattr(self, key)}"
                )


@dataclass(frozen=True)
class GraspParams:
    """Random grasps on the simulated Shadow hand with pushes of finger joints.

    A push at ``time`` (s) moves one controlled joint by ``size`` (rad, random sign),
    clipped to its limits, as in ``tests/test_grasping.py``.

    Attributes:
        grasps: Grasp keys to draw from (empty: all of the library).
        objects: Cylinders to draw from.
        starts: Named start configurations to draw from.
        modes: ``"open-loop"`` and/or ``"closed-loop"``.
        start_noise: Largest uniform perturbation of every joint of the start (rad).
        n_pushes: Range of the number of pushes per trial.
        push_time: Range of a push's time (s).
        push_size: Range of a push's magnitude (rad).
        push_joints: Joints that may be pushed (empty: all 20 controlled DoF).
        success_joint_error: Success needs the final joint error below this (rad).
        success_limit_violation: ... the joint-limit excursion below this (rad) ...
        success_displacement: ... the cylinder moved less than this (m), and every contact
            fingertip of the grasp touching the object.
    """

    grasps: tuple[str, ...] = ()
    objects: tuple[str, ...] = ("large", "small")
    starts: tuple[str, ...] = ("open", "closed", "pronated")
    modes: tuple[str, ...] = ("open-loop", "closed-loop")
    start_noise: float = 0.05
    n_pushes: tuple[int, int] = (0, 2)
    push_time: tuple[float, float] = (0.1, 1.2)
    push_size: tuple[float, float] = (0.1, 0.4)
    push_joints: tuple[str, ...] = ()
    success_joint_error: float = 0.05
    success_limit_violation: float = 1e-3
    success_displacement: float = 0.02


@dataclass(frozen=True)
class CampaignConfig:
    """One campaign: ``trials`` seeded trials of one ``kind``.

    Attributes:
        name: Label of the campaign (in the summary and the plot).
        kind: ``"obstacle_2d"`` or ``"grasp"``.
        trials: Number of trials (ids 0 .. trials-1).
        seed: Campaign seed; trial i uses :func:`trial_seed` ``(seed, i)``.
        obstacle_2d: Parameters of ``obstacle_2d`` trials.
        grasp: Parameters of ``grasp`` trials.
        fail_trials: Trial ids that raise on purpose (tests the exception rows).
    """

    name: str
    kind: str
    trials: int
    seed: int = 0
    obstacle_2d: Obstacle2dParams | None = None
    grasp: GraspParams | None = None
    fail_trials: tuple[int, ...] = field(default=())

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(
                f"campaign config: kind must be one of {list(KINDS)}; got {self.kind!r}"
            )
        if self.trials < 1:
            raise ValueError(f"campaign config: trials must be >= 1; got {self.trials}")
        if self.seed < 0:
            raise ValueError(f"campaign config: seed must be >= 0; got {self.seed}")
        other = "grasp" if self.kind == "obstacle_2d" else "obstacle_2d"
        if getattr(self, other) is not None:
            raise ValueError(
                f"campaign config: section {other!r} given for kind {self.kind!r}; "
                f"expected only {self.kind!r}"
            )
        if getattr(self, self.kind) is None:  # defaults for the kind's section
            section = Obstacle2dParams() if self.kind == "obstacle_2d" else GraspParams()
            object.__setattr__(self, self.kind, section)

    @property
    def params(self) -> Obstacle2dParams | GraspParams:
        """The section of :attr:`kind`."""
        return getattr(self, self.kind)

    def to_dict(self) -> dict[str, Any]:
        """Plain data (lists for tuples) that :func:`config_from_dict` reads back."""
        data = dataclasses.asdict(self)
        return _plain(data)


def trial_seed(campaign_seed: int, trial_id: int) -> int:
    """The seed of trial ``trial_id``: independent streams by ``numpy.random.SeedSequence``."""
    sequence = np.random.SeedSequence(campaign_seed, spawn_key=(trial_id,))
    return int(sequence.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))  # an int64


def load_config(path: str | Path) -> CampaignConfig:
    """Read a campaign YAML file (see the module docstring)."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:  # one line: the problem and where
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ValueError(f"campaign config {path}: not valid YAML{where}: {problem}") from exc
    if not isinstance(data, dict):
        raise ValueError(f"campaign config {path}: expected a mapping; got {type(data).__name__}")
    try:
        return config_from_dict(data)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from exc


def config_from_dict(data: dict[str, Any]) -> CampaignConfig:
    """Build a :class:`CampaignConfig` from plain data; every key and value is checked."""
    return _build(CampaignConfig, data, "")


# -- typed construction ------------------------------------------------------------------------
def _plain(value):
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


def _build(cls, data, where: str):
    if not isinstance(data, dict):
        raise ValueError(f"campaign config: {where or 'top level'} must be a mapping; got {data!r}")
    hints = typing.get_type_hints(cls)
    known = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(data) - set(known))
    if unknown:
        place = f"in {where!r}" if where else "at the top level"
        raise ValueError(
            f"campaign config: unknown key(s) {unknown} {place}; expected a subset of {known}"
        )
    missing = [
        f.name
        for f in dataclasses.fields(cls)
        if f.name not in data
        and f.default is dataclasses.MISSING
        and f.default_factory is dataclasses.MISSING
    ]
    if missing:
        raise ValueError(f"campaign config: missing key(s) {missing} {where}".rstrip())
    values = {k: _value(hints[k], v, f"{where}.{k}" if where else k) for k, v in data.items()}
    return cls(**values)


def _value(hint, value, key: str):
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return _value(inner, value, key)
    if dataclasses.is_dataclass(hint):
        return _build(hint, {} if value is None else value, key)
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise ValueError(f"campaign config: {key} must be a list; got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_value(args[0], v, key) for v in value)
        if len(value) != len(args):
            raise ValueError(
                f"campaign config: {key} must be a list of {len(args)} values "
                f"[low, high]; got {value!r}"
            )
        out = tuple(_value(a, v, key) for a, v in zip(args, value, strict=True))
        if len(out) == 2 and args[0] in (int, float) and out[0] > out[1]:
            raise ValueError(f"campaign config: {key} must satisfy low <= high; got {list(out)}")
        return out
    if hint is bool:
        if not isinstance(value, bool):
            raise ValueError(f"campaign config: {key} must be true or false; got {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"campaign config: {key} must be an integer; got {value!r}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"campaign config: {key} must be a number; got {value!r}")
        if not np.isfinite(value):
            raise ValueError(f"campaign config: {key} must be finite; got {value!r}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ValueError(f"campaign config: {key} must be a string; got {value!r}")
        return value
    raise TypeError(f"campaign config: no reader for {key} of type {hint}")  # pragma: no cover
