"""Runs of the grasping diagram and their evaluation.

:func:`run_grasp` and :func:`run_grasps` build, simulate and score grasps; :class:`GraspResult`
holds the figures (the JSON of ``drake-dmp grasp``).
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity
from pydrake.systems.analysis import Simulator

from drake_dmp.diagrams.grasping import (
    MODES,
    GraspDiagram,
    GraspSettings,
    build_grasp_diagram,
)
from drake_dmp.hand.grasps import GraspLibrary, load_grasps
from drake_dmp.hand.names import CONTROLLED_DOF_NAMES, FINGERS, JOINT_PREFIX
from drake_dmp.hand.primitives import learn_grasps
from drake_dmp.hand.scene import CYLINDERS, frame_points, label_runs, set_camera
from drake_dmp.model import checks
from drake_dmp.model.primitives import PrimitiveSet

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class GraspCriteria:
    """When a simulated grasp counts as a success (the same in the CLI, the tests, the JSON).

    Attributes:
        max_final_error_rad: Largest |q(T) - final configuration| over the 20 DoF, rad.
        max_limit_violation_rad: Largest excursion beyond a joint limit, rad.
        max_object_displacement_m: Largest distance the cylinder may be pushed, m.
        all_contacts: Every contact fingertip of the grasp must touch the object.
    """

    max_final_error_rad: float = 0.05
    max_limit_violation_rad: float = 1e-3
    max_object_displacement_m: float = 0.02
    all_contacts: bool = True


#: The criteria of ``drake-dmp grasp`` / ``demo`` and of ``tests/test_grasping.py``.
SUCCESS_CRITERIA = GraspCriteria()


@dataclass(frozen=True)
class GraspResult:
    """Outcome of one simulated grasp (the first fields are the JSON of ``drake-dmp grasp``).

    Attributes:
        grasp: Grasp key.
        object: ``"large"`` or ``"small"``.
        start: Start configuration name (or ``"custom"``).
        final_joint_error_rad: Max over the 20 DoF of |q(T) - final configuration|.
        max_joint_limit_violation_rad: Largest excursion of any controlled DoF beyond its
            limits over the run (0 if none).
        fingers_in_contact: Fingertips within ``contact_distance`` of the object at the end.
        object_displacement_m: Distance the cylinder moved, m.
        sim_seconds: Simulated time, s.
        wall_seconds: Wall time of ``Simulator.AdvanceTo``, s.
        realtime_factor: sim_seconds / wall_seconds.
        mode: ``"open-loop"`` or ``"closed-loop"``.
        generator: ``"mpc"`` or ``"generalized-dmp"``.
        duration: τ used, s.
        contact_fingers: The grasp's contact fingertips (from the library).
        times: Log times (T,), s.
        positions: Measured controlled DoF (T, 20), rad.
        desired: Commanded controlled DoF (T, 20), rad.
        goal: Goal (20,), rad.
    """

    grasp: str
    object: str
    start: str
    final_joint_error_rad: float
    max_joint_limit_violation_rad: float
    fingers_in_contact: list[str]
    object_displacement_m: float
    sim_seconds: float
    wall_seconds: float
    realtime_factor: float
    mode: str = "open-loop"
    generator: str = "mpc"
    duration: float = 0.0
    contact_fingers: tuple[str, ...] = ()
    times: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    positions: np.ndarray = field(default_factory=lambda: np.zeros((0, 20)), repr=False)
    desired: np.ndarray = field(default_factory=lambda: np.zeros((0, 20)), repr=False)
    goal: np.ndarray = field(default_factory=lambda: np.zeros(20), repr=False)

    _JSON_FIELDS = (
        "grasp",
        "object",
        "start",
        "final_joint_error_rad",
        "max_joint_limit_violation_rad",
        "fingers_in_contact",
        "object_displacement_m",
        "sim_seconds",
        "wall_seconds",
        "realtime_factor",
    )

    def __repr__(self) -> str:
        """One line: the grasp, the start and the scored figures."""
        return (
            f"GraspResult({self.grasp} on {self.object} from {self.start}, {self.mode}, "
            f"{self.generator}: final error {self.final_joint_error_rad:.4f} rad, limit "
            f"violation {self.max_joint_limit_violation_rad:.2g} rad, contacts "
            f"{sorted(self.fingers_in_contact)} of {sorted(self.contact_fingers)}, object moved "
            f"{1e3 * self.object_displacement_m:.2f} mm, {self.sim_seconds:.2f} s simulated "
            f"at x{self.realtime_factor:.1f})"
        )

    @property
    def all_contacts(self) -> bool:
        """Whether every contact fingertip of the grasp touches the object."""
        return set(self.contact_fingers) <= set(self.fingers_in_contact)

    def failures(self, criteria: GraspCriteria = SUCCESS_CRITERIA) -> list[str]:
        """The criteria this run misses, one readable reason each (empty: a success)."""
        c, out = criteria, []
        if not self.final_joint_error_rad < c.max_final_error_rad:
            out.append(
                f"final joint error {self.final_joint_error_rad:.3f} rad "
                f">= {c.max_final_error_rad:g} rad"
            )
        if not self.max_joint_limit_violation_rad < c.max_limit_violation_rad:
            out.append(
                f"joint limit violation {self.max_joint_limit_violation_rad:.2g} rad "
                f">= {c.max_limit_violation_rad:g} rad"
            )
        if c.all_contacts and not self.all_contacts:
            missing = sorted(set(self.contact_fingers) - set(self.fingers_in_contact))
            out.append(f"contact fingers missing: {', '.join(missing)}")
        if not self.object_displacement_m < c.max_object_displacement_m:
            out.append(
                f"object moved {100 * self.object_displacement_m:.1f} cm "
                f">= {100 * c.max_object_displacement_m:g} cm"
            )
        return out

    @property
    def success(self) -> bool:
        """Whether the run meets :data:`SUCCESS_CRITERIA`."""
        return not self.failures()

    def to_json_dict(self) -> dict:
        """The JSON fields of issue 4, mode, generator, duration, success and failures."""
        data = asdict(self)
        out = {k: data[k] for k in self._JSON_FIELDS}
        out["fingers_in_contact"] = list(self.fingers_in_contact)
        out.update(mode=self.mode, generator=self.generator, duration=self.duration)
        out.update(success=self.success, failures=self.failures())
        return out

    def to_json(self) -> str:
        """JSON text of :meth:`to_json_dict`."""
        return json.dumps(self.to_json_dict(), indent=2)


@dataclass(frozen=True)
class JointPush:
    """A push of one controlled joint: at ``time`` (s) its position jumps by ``size`` (rad).

    The pushed position is clipped to the joint's limits (a push never starts a run
    outside them); the velocity is kept.
    """

    time: float
    joint: str
    size: float

    def __post_init__(self) -> None:
        if self.joint not in CONTROLLED_DOF_NAMES:
            raise ValueError(
                f"JointPush.joint must be a controlled DoF {CONTROLLED_DOF_NAMES}; "
                f"got {self.joint!r}"
            )
        if not (np.isfinite(self.time) and self.time >= 0 and np.isfinite(self.size)):
            raise ValueError(
                f"JointPush needs a finite time >= 0 s and size; got {self.time}, {self.size}"
            )

    def apply(self, gd: GraspDiagram, context) -> None:
        """Move the joint in the plant's state of ``context``."""
        plant_context = gd.plant.GetMyMutableContextFromRoot(context)
        instance = gd.hand.model_instance
        q = gd.hand.to_controlled(gd.plant.GetPositions(plant_context, instance))
        f = CONTROLLED_DOF_NAMES.index(self.joint)
        q[f] = np.clip(q[f] + self.size, gd.hand.position_lower[f], gd.hand.position_upper[f])
        gd.plant.SetPositions(plant_context, instance, gd.hand.to_positions(q))


def _fingertip_distances(gd: GraspDiagram, context) -> dict[str, float]:
    """Signed distance of each fingertip body's collision geometry to the object, m."""
    plant, sg = gd.plant, gd.scene_graph
    query = plant.get_geometry_query_input_port().Eval(plant.GetMyContextFromRoot(context))
    inspector = query.inspector()
    object_ids = plant.GetCollisionGeometriesForBody(gd.object_body)
    del sg
    result = {}
    for finger, body_name in FINGERS.items():
        body = plant.GetBodyByName(JOINT_PREFIX + body_name, gd.hand.model_instance)
        distances = [
            query.ComputeSignedDistancePairClosestPoints(a, b).distance
            for a in plant.GetCollisionGeometriesForBody(body)
            for b in object_ids
            if inspector.GetProximityProperties(a) is not None
        ]
        result[finger] = min(distances) if distances else np.inf
    return result


def _reset(gd: GraspDiagram, context, q0: np.ndarray, X_WO) -> None:
    """Start a new motion at the current time: hand at ``q0``, object at ``X_WO``, phase 0."""
    gd.initialize(context, q0)
    plant_context = gd.plant.GetMyMutableContextFromRoot(context)
    gd.plant.SetFreeBodyPose(plant_context, gd.object_body, X_WO)
    gd.plant.SetFreeBodySpatialVelocity(plant_context, gd.object_body, SpatialVelocity.Zero())
    canonical_context = gd.canonical.GetMyMutableContextFromRoot(context)
    canonical_context.get_mutable_continuous_state_vector().SetAtIndex(0, 0.0)
    if gd.controller is not None:
        gd.controller.reset(gd.controller.GetMyMutableContextFromRoot(context))


def _check_arguments(grasp, object, mode, realtime_rate, settings, primitives, meshcat) -> None:
    """Validate the arguments of :func:`run_grasps` before anything is built."""
    checks.instance("grasp", grasp, str)
    checks.instance("object", object, str)
    if object not in CYLINDERS:
        raise ValueError(f"object must be one of {sorted(CYLINDERS)}; got {object!r}")
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}; got {mode!r}")
    checks.real_number("realtime_rate", realtime_rate, minimum=0.0)
    if settings is not None:
        checks.instance("settings", settings, GraspSettings)
    if primitives is not None:
        checks.instance("primitives", primitives, PrimitiveSet)
    if meshcat is not None:
        checks.instance("meshcat", meshcat, Meshcat)


#: Replay camera: from the fingertips' side (-y) and high above, so that the thumb closing
#: on the far side of the cylinder is seen from above rather than hidden behind it.
CAMERA_AZIMUTH_DEG, CAMERA_ELEVATION_DEG = -110.0, 60.0


def _hand_points(gd: GraspDiagram, configurations, X_WO) -> np.ndarray:
    """World origins of the hand's bodies in each configuration (20,), and the cylinder."""
    plant, hand = gd.plant, gd.hand
    context = plant.CreateDefaultContext()
    bodies = [plant.get_body(b) for b in plant.GetBodyIndices(hand.model_instance)]
    bodies = [b for b in bodies if not b.name().endswith("hand mount")]
    points = []
    for q in configurations:
        plant.SetPositions(context, hand.model_instance, hand.to_positions(np.asarray(q)))
        points += [plant.EvalBodyPoseInWorld(context, b).translation() for b in bodies]
    height = max(c.height for c in CYLINDERS.values())
    center = X_WO.translation()
    points += [center + np.array([0.0, 0.0, 0.5 * height * s]) for s in (-1.0, 1.0)]
    return np.array(points)


def frame_runs(meshcat: Meshcat, gd: GraspDiagram, configurations, X_WO) -> None:
    """Point the camera so that the hand in every configuration and the object are in view.

    Body origins only: the margin of :func:`drake_dmp.hand.scene.frame_points` (1.3 here)
    leaves room for the fingertips beyond their distal joints.
    """
    view = dict(azimuth_deg=CAMERA_AZIMUTH_DEG, elevation_deg=CAMERA_ELEVATION_DEG)
    target, distance = frame_points(_hand_points(gd, configurations, X_WO), margin=1.3, **view)
    set_camera(meshcat, target=target, distance=distance, **view)


def run_grasps(
    grasp: str,
    object: str,
    starts: Sequence[str | np.ndarray],
    *,
    mode: str = "open-loop",
    meshcat: Meshcat | None = None,
    html: str | Path | None = None,
    primitives: PrimitiveSet | None = None,
    goal: np.ndarray | None = None,
    settings: GraspSettings | None = None,
    library: GraspLibrary | None = None,
    realtime_rate: float = 0.0,
    pushes: Sequence[JointPush] = (),
) -> list[GraspResult]:
    """Simulate one grasp from several starts, one after the other in one diagram.

    Each motion runs for τ + ``settle_time`` (rounded up to the control period); then hand,
    object and phase are reset for the next start, so a Meshcat recording (and the HTML
    replay) shows all motions in sequence.

    Args:
        grasp: Grasp key or name.
        object: ``"large"`` or ``"small"``.
        starts: Each ``"open"``, ``"closed"``, ``"pronated"`` or a configuration (20,).
        mode: ``"open-loop"`` or ``"closed-loop"``.
        meshcat: Show the runs in this Meshcat (recorded; see ``html``).
        html: Write a self-contained HTML replay here (needs ``meshcat``).
        primitives: The grasp's primitives (default: learned/cached by
            :func:`drake_dmp.hand.primitives.learn_grasps`).
        goal: Goal (20,); default the grasp's final configuration on ``object``.
        settings: Simulation settings.
        library: Grasp library.
        realtime_rate: Simulator target realtime rate (0: as fast as possible).
        pushes: Disturbances applied in every run, at their time after the run's start.

    Returns:
        One :class:`GraspResult` per start.

    Raises:
        ValueError: For ``html`` without ``meshcat``, no starts or a bad start.
    """
    _check_arguments(grasp, object, mode, realtime_rate, settings, primitives, meshcat)
    if html is not None and meshcat is None:
        raise ValueError("html needs a meshcat instance to record; got meshcat=None")
    if isinstance(starts, str | np.ndarray) or len(starts) == 0:
        raise ValueError(
            f"starts must be a non-empty sequence of start names or (20,) arrays; got {starts!r}"
        )
    starts = [s if isinstance(s, str) else checks.real_array("start", s) for s in starts]
    settings = GraspSettings() if settings is None else settings
    library = load_grasps() if library is None else library
    g = library.grasp(grasp)
    if primitives is None:
        primitives = learn_grasps(library=library)[g.key]
    named = []
    for start in starts:
        if isinstance(start, str):
            named.append((start, library.start(start)))
        else:
            q = np.asarray(start, dtype=float)
            if q.shape != (len(CONTROLLED_DOF_NAMES),) or not np.all(np.isfinite(q)):
                raise ValueError(f"start must be a start name or a finite (20,) array; got {q}")
            named.append(("custom", q))
    gd = build_grasp_diagram(
        primitives, g.key, object, mode=mode, goal=goal, settings=settings, library=library,
        meshcat=meshcat,
    )  # fmt: skip
    context = gd.diagram.CreateDefaultContext()
    plant = gd.plant
    X_WO = plant.EvalBodyPoseInWorld(plant.GetMyContextFromRoot(context), gd.object_body)
    X_WO = RigidTransform(X_WO)
    simulator = Simulator(gd.diagram, context)
    simulator.set_target_realtime_rate(realtime_rate)
    if meshcat is not None:
        frame_runs(meshcat, gd, [q for _, q in named] + [gd.goal], X_WO)
        gd.visualizer.StartRecording(True)
    period = settings.control_period
    motion = gd.references.duration * settings.motion_phase
    segment = np.ceil((motion + settings.settle_time) / period - 1e-9) * period
    hand = gd.hand
    n = hand.selection.shape[1]
    results = []
    for i, (start_name, q0) in enumerate(named):
        t0 = i * segment
        _reset(gd, context, q0, X_WO)
        if i == 0:
            simulator.Initialize()
        wall = time.perf_counter()
        for push in sorted(pushes, key=lambda p: p.time):
            simulator.AdvanceTo(t0 + min(push.time, segment))
            push.apply(gd, context)
        simulator.AdvanceTo(t0 + segment)
        wall = time.perf_counter() - wall
        plant_context = plant.GetMyContextFromRoot(context)
        X1 = plant.EvalBodyPoseInWorld(plant_context, gd.object_body).translation()
        q_end = hand.to_controlled(plant.GetPositions(plant_context, hand.model_instance))
        # The sample at t0 of a later run was logged before the reset (the previous run's
        # final state): start after it.
        first = t0 - 1e-9 if i == 0 else t0 + 1e-9
        log = gd.state_log.FindLog(context)
        keep = (log.sample_times() >= first) & (log.sample_times() <= t0 + segment + 1e-9)
        q_log = (hand.selection @ log.data()[:n, keep]).T
        desired_log = gd.desired_log.FindLog(context)
        keep_d = (desired_log.sample_times() >= first) & (
            desired_log.sample_times() <= t0 + segment + 1e-9
        )
        desired = desired_log.data()[: len(CONTROLLED_DOF_NAMES), keep_d].T
        over = np.maximum(hand.position_lower - q_log, q_log - hand.position_upper)
        violation = float(max(0.0, over.max())) if over.size else 0.0
        distances = _fingertip_distances(gd, context)
        touching = [f for f, d in distances.items() if d <= settings.contact_distance]
        results.append(
            GraspResult(
                grasp=g.key,
                object=object,
                start=start_name,
                final_joint_error_rad=float(np.max(np.abs(q_end - gd.goal))),
                max_joint_limit_violation_rad=violation,
                fingers_in_contact=touching,
                object_displacement_m=float(np.linalg.norm(X1 - X_WO.translation())),
                sim_seconds=float(segment),
                wall_seconds=float(wall),
                realtime_factor=float(segment / wall) if wall > 0 else float("inf"),
                mode=mode,
                generator=gd.generator_name,
                duration=float(gd.references.duration),
                contact_fingers=tuple(g.contact_fingers),
                times=log.sample_times()[keep] - t0,
                positions=q_log,
                desired=desired,
                goal=gd.goal.copy(),
            )
        )
    if meshcat is not None:
        gd.visualizer.StopRecording()
        # the whole logged motion of every run in view; which run plays: 1, 2, ... balls
        every = np.concatenate([r.positions[:: max(1, len(r.positions) // 25)] for r in results])
        frame_runs(meshcat, gd, every, X_WO)
        label_runs(
            meshcat,
            gd.visualizer.get_mutable_recording(),
            [(i * segment, (i + 1) * segment) for i in range(len(results))],
            position=X_WO.translation() + np.array([0.05, -0.08, 0.5 * CYLINDERS[object].height]),
        )
        gd.visualizer.PublishRecording()
        if html is not None:
            Path(html).write_text(meshcat.StaticHtml())
    return results


def run_grasp(
    grasp: str,
    object: str,
    start: str | np.ndarray,
    *,
    mode: str = "open-loop",
    meshcat: Meshcat | None = None,
    html: str | Path | None = None,
    **kwargs,
) -> GraspResult:
    """Simulate one grasp from one start and evaluate it (see :func:`run_grasps`).

    Args:
        grasp: Grasp key or name.
        object: ``"large"`` or ``"small"``.
        start: ``"open"``, ``"closed"``, ``"pronated"`` or a configuration (20,).
        mode: ``"open-loop"`` or ``"closed-loop"``.
        meshcat: Show the run in this Meshcat.
        html: Write a self-contained HTML replay here (needs ``meshcat``).
        **kwargs: ``primitives``, ``goal``, ``settings``, ``library``, ``realtime_rate``,
            ``pushes`` of
            :func:`run_grasps`.

    Returns:
        The evaluation, with the JSON fields of ``drake-dmp grasp``.
    """
    return run_grasps(grasp, object, [start], mode=mode, meshcat=meshcat, html=html, **kwargs)[0]
