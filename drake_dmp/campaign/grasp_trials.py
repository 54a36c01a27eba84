"""``grasp`` trials: grasp x object x start x pushes on the simulated Shadow hand.

One trial (from its seed alone, :func:`sample_grasp_trial`): a grasp, a cylinder, a named
start perturbed joint by joint (within the limits), a mode (open or closed loop) and 0-2
pushes ``(time, joint, size)`` (:class:`~drake_dmp.diagrams.grasp_runs.JointPush`); then
:func:`~drake_dmp.diagrams.grasp_runs.run_grasp`, the diagram of ``drake-dmp grasp``. The row
holds the inputs, the command's figures (final joint error, joint-limit excursion, contacts,
object displacement) and ``success`` by the thresholds of
:class:`~drake_dmp.campaign.config.GraspParams` (those of ``tests/test_grasping.py``).
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass

import numpy as np
import pyarrow as pa
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from drake_dmp.campaign.config import GraspParams
from drake_dmp.diagrams.grasp_runs import GraspCriteria, JointPush, run_grasp
from drake_dmp.diagrams.grasping import MODES, GraspSettings
from drake_dmp.hand.grasps import GRASP_TYPES, OBJECTS, START_NAMES, load_grasps
from drake_dmp.hand.names import CONTROLLED_DOF_NAMES
from drake_dmp.hand.plant import add_shadow_hand
from drake_dmp.hand.primitives import learn_grasps

_I, _F, _B, _S = pa.int64(), pa.float64(), pa.bool_(), pa.string()
#: The kind's columns of the table.
COLUMNS: dict[str, pa.DataType] = {
    "grasp": _S,
    "object": _S,
    "start": _S,
    "mode": _S,
    "start_noise_max": _F,
    "n_pushes": _I,
    "pushes": _S,
    "final_joint_error_rad": _F,
    "max_joint_limit_violation_rad": _F,
    "fingers_in_contact": _S,
    "missing_contacts": _S,
    "object_displacement_m": _F,
    "sim_seconds": _F,
    "wall_grasp_seconds": _F,
    "has_nan": _B,
    "success": _B,
}


@dataclass(frozen=True)
class GraspTrial:
    """The inputs of one trial."""

    grasp: str
    object: str
    start: str
    start_q: np.ndarray
    mode: str
    pushes: tuple[JointPush, ...]


def check_params(params: GraspParams) -> None:
    """Raise ``ValueError`` for names outside the library (grasps, objects, ...)."""
    for key, values, valid in (
        ("grasps", params.grasps, GRASP_TYPES),
        ("objects", params.objects, OBJECTS),
        ("starts", params.starts, START_NAMES),
        ("modes", params.modes, MODES),
        ("push_joints", params.push_joints, CONTROLLED_DOF_NAMES),
    ):
        bad = [v for v in values if v not in valid]
        if bad:
            raise ValueError(f"campaign config: grasp.{key} has {bad}; valid: {list(valid)}")
    for key in ("objects", "starts", "modes"):
        if not getattr(params, key):
            raise ValueError(f"campaign config: grasp.{key} must not be empty")


@functools.cache
def _library():
    library = load_grasps()
    return library, learn_grasps(library=library)


@functools.cache
def _joint_limits() -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper limits (20,) of the controlled DoF, as the grasping plant has them."""
    plant, scene_graph = AddMultibodyPlantSceneGraph(DiagramBuilder(), 5e-3)
    hand = add_shadow_hand(plant, scene_graph, arm=False)
    return hand.position_lower, hand.position_upper


def sample_grasp_trial(params: GraspParams, seed: int) -> GraspTrial:
    """Draw the trial of ``seed`` (see the module docstring)."""
    check_params(params)
    rng = np.random.default_rng(seed)
    library, _ = _library()
    grasps = params.grasps or tuple(library.names)
    grasp = grasps[int(rng.integers(len(grasps)))]
    obj = params.objects[int(rng.integers(len(params.objects)))]
    start = params.starts[int(rng.integers(len(params.starts)))]
    mode = params.modes[int(rng.integers(len(params.modes)))]
    lower, upper = _joint_limits()
    noise = rng.uniform(-params.start_noise, params.start_noise, len(CONTROLLED_DOF_NAMES))
    start_q = np.clip(library.start(start) + noise, lower, upper)
    joints = params.push_joints or CONTROLLED_DOF_NAMES
    pushes = []
    for _ in range(int(rng.integers(params.n_pushes[0], params.n_pushes[1] + 1))):
        time = float(rng.uniform(*params.push_time))
        joint = joints[int(rng.integers(len(joints)))]
        size = float(rng.uniform(*params.push_size)) * (1.0 if rng.uniform() < 0.5 else -1.0)
        pushes.append(JointPush(round(time, 6), joint, size))
    return GraspTrial(grasp, obj, start, start_q, mode, tuple(pushes))


def run(params: GraspParams, seed: int) -> dict:
    """Simulate the trial of ``seed`` and measure its row."""
    trial = sample_grasp_trial(params, seed)
    library, learned = _library()
    result = run_grasp(
        trial.grasp, trial.object, trial.start_q, mode=trial.mode,
        primitives=learned[trial.grasp], library=library, settings=GraspSettings(),
        pushes=trial.pushes,
    )  # fmt: skip
    missing = sorted(set(result.contact_fingers) - set(result.fingers_in_contact))
    finite = bool(np.all(np.isfinite(result.positions)))
    criteria = GraspCriteria(
        max_final_error_rad=params.success_joint_error,
        max_limit_violation_rad=params.success_limit_violation,
        max_object_displacement_m=params.success_displacement,
    )
    ok = finite and not result.failures(criteria)
    return {
        "grasp": trial.grasp,
        "object": trial.object,
        "start": trial.start,
        "mode": trial.mode,
        "start_noise_max": float(np.max(np.abs(trial.start_q - library.start(trial.start)))),
        "n_pushes": len(trial.pushes),
        "pushes": json.dumps([[p.time, p.joint, p.size] for p in trial.pushes]),
        "final_joint_error_rad": result.final_joint_error_rad,
        "max_joint_limit_violation_rad": result.max_joint_limit_violation_rad,
        "fingers_in_contact": ",".join(result.fingers_in_contact),
        "missing_contacts": ",".join(missing),
        "object_displacement_m": result.object_displacement_m,
        "sim_seconds": result.sim_seconds,
        "wall_grasp_seconds": result.wall_seconds,
        "has_nan": not finite,
        "success": bool(ok),
    }
