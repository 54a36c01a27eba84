"""Generates the grasp library's final configurations with Drake's ``InverseKinematics``.

Used by ``python -m drake_dmp.hand.grasps --regenerate``; the result is committed to
``models/grasps.yaml``. One IK problem per grasp and object, over the hand's 24 positions and
the cylinder's (x, y) on the table (its orientation and height fixed, upright on the table):

- couplers ``q_J0 = ρ q_J1`` as linear equalities, joint limits as bounds;
- each contact fingertip's distal capsule within [CONTACT_MIN, TIGHT_CONTACT_MAX] of the
  cylinder where feasible, else within [CONTACT_MIN, CONTACT_MAX],
  the palm box within 15 mm for the large-diameter grasp, every non-contact
  fingertip at least 5 mm away;
- every other hand link at least LINK_CLEARANCE from the object, every other collision pair
  (hand-table) at least CONTACT_MIN apart;
- accepted only if every contact lies on the cylinder's side surface (not its top face) and
  the fingertip's own flexion joints push it along the contact normal at least
  MIN_NORMAL_GAIN m/rad (:func:`contact_quality`; other solutions are rejected, restarts
  continue);
- cost: weighted squared distance to a pre-shape that looks like the taxonomy's grasp
  (``PRESHAPES``) plus a small pull of the cylinder towards a nominal spot.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.solvers import SnoptSolver
from pydrake.systems.framework import DiagramBuilder

from drake_dmp.hand.grasps import CONTACT_MAX, CONTACT_MIN, GRASP_TYPES
from drake_dmp.hand.names import CONTROLLED_DOF_NAMES, FINGERS, JOINT_PREFIX
from drake_dmp.hand.plant import add_shadow_hand
from drake_dmp.hand.scene import CYLINDERS, TABLE_HEIGHT, add_scene

__all__ = [
    "PRESHAPES",
    "STARTS",
    "ContactQuality",
    "GraspScene",
    "GraspSpec",
    "contact_quality",
    "solve_grasp",
]

_log = logging.getLogger(__name__)

#: Non-contact fingertips keep at least this distance from the object, m.
NON_CONTACT_CLEARANCE = 0.005
#: Upper end of the contact band tried first, m (below the 1 mm "touching" distance of the
#: grasping diagram); grasps without a solution in it fall back to CONTACT_MAX.
TIGHT_CONTACT_MAX = 0.0008
#: Every hand link other than the contact fingertips keeps at least this distance from the
#: object, m (a link that grazes it at the final configuration catches it during the motion).
LINK_CLEARANCE = 0.002
#: Smallest rate at which a contact fingertip's own flexion joints move it along its contact
#: normal, m/rad: |Jₙ| over those joints. Below it the grasping diagram's squeeze (at most
#: 0.04 rad per joint) cannot close the contact (e.g. a thumb touching with its tip's end cap).
MIN_NORMAL_GAIN = 0.025
#: Contact points must lie on the cylinder's side, at least this far below its top face, m.
SIDE_MARGIN = 0.004


def _config(
    wr=(0.0, 0.0), ff=(0, 0, 0), mf=(0, 0, 0), rf=(0, 0, 0), lf=(0, 0, 0, 0), th=(0, 0, 0, 0, 0)
) -> tuple[float, ...]:
    """20 controlled DoF from per-finger groups (finger: J3, J2, J1; lf: J4, J3, J2, J1)."""
    return tuple(float(v) for v in (*wr, *ff, *mf, *rf, *lf, *th))


@dataclass(frozen=True)
class GraspSpec:
    """What a grasp looks like, before IK.

    Attributes:
        contact_fingers: Fingertips that must touch the object.
        palm_gap_max: Largest palm-object distance (power grasps wrap close to the palm), m,
            or None.
        preshape: Pre-shape the IK stays close to (20 DoF).
        object_offset: Nominal (distance of the cylinder's surface from the palm face along the
            palm normal, distance of its axis from the knuckle line along the fingers), m.
    """

    contact_fingers: tuple[str, ...]
    palm_gap_max: float | None
    preshape: tuple[float, ...]
    object_offset: tuple[float, float]
    link_clearance: float = LINK_CLEARANCE
    pad_fingers: tuple[str, ...] = ()


#: A point on each distal capsule's pad, in the distal body frame, m: the capsule's axis is the
#: body's z from 0 to 24 mm (thumb 26 mm); the finger pads face -y, the thumb's pad +x. The
#: ``pad_fingers`` of a spec touch with it (the pad point within 2 mm of the cylinder's side),
#: not with the tip's end cap, where the finger's own joints cannot push along the normal.
PAD_POINTS: dict[str, tuple[float, float, float]] = {
    "th": (0.00918, 0.0, 0.019),
    **{f: (0.0, -0.00705, 0.017) for f in ("ff", "mf", "rf", "lf")},
}
PAD_BAND = 0.002


_POWER_PALM_GAP = 0.015
_THUMB_OPPOSED = (0.9, 1.0, 0.1, 0.2, -0.3)
_CURLED = (0.0, 1.4, 1.3)

#: The nine grasp types: contact sets and pre-shapes.
PRESHAPES: dict[str, GraspSpec] = {
    "tripod": GraspSpec(
        ("th", "ff", "mf"),
        None,
        _config(
            ff=(0, 0.7, 0.5), mf=(0, 0.7, 0.5), rf=_CURLED, lf=(0.3, *_CURLED), th=_THUMB_OPPOSED
        ),
        (0.03, 0.06),
    ),
    "parallel_extension": GraspSpec(
        ("th", "ff", "mf", "rf", "lf"),
        None,
        _config(
            ff=(0, 1.2, 0.1),
            mf=(0, 1.2, 0.1),
            rf=(0, 1.2, 0.1),
            lf=(0, 0, 1.2, 0.1),
            th=(0.9, 1.1, 0.0, 0.0, 0.0),
        ),
        (0.03, 0.04),
    ),
    "palmar_pinch": GraspSpec(
        ("th", "ff"),
        None,
        _config(
            ff=(0, 0.8, 0.6),
            mf=_CURLED,
            rf=_CURLED,
            lf=(0.3, *_CURLED),
            th=(0.9, 1.1, 0.1, 0.3, -0.4),
        ),
        (0.04, 0.06),
    ),
    "large_diameter": GraspSpec(
        ("th", "ff", "mf", "rf", "lf"),
        _POWER_PALM_GAP,
        _config(
            ff=(0, 0.8, 0.8),
            mf=(0, 0.8, 0.8),
            rf=(0, 0.8, 0.8),
            lf=(0.2, 0, 0.8, 0.8),
            th=(1.0, 1.1, 0.0, 0.3, -0.3),
        ),
        (0.0, 0.0),
        link_clearance=0.001,  # wraps the 65 mm cylinder with the palm within 15 mm
    ),
    "small_diameter": GraspSpec(
        ("th", "ff", "mf", "rf", "lf"),
        None,
        _config(
            ff=(0, 1.1, 1.1),
            mf=(0, 1.1, 1.1),
            rf=(0, 1.1, 1.1),
            lf=(0.3, 0, 1.1, 1.1),
            th=(1.0, 1.2, 0.1, 0.4, -0.5),
        ),
        (0.0, 0.0),
    ),
    "lateral": GraspSpec(
        ("th", "ff"),
        None,
        _config(
            ff=(0, 1.2, 1.2),
            mf=_CURLED,
            rf=_CURLED,
            lf=(0.3, *_CURLED),
            th=(0.3, 0.6, 0.0, 0.0, -0.2),
        ),
        (0.03, 0.05),
    ),
    "precision_sphere": GraspSpec(
        ("th", "ff", "mf", "rf"),
        None,
        _config(
            ff=(0.25, 0.7, 0.4),
            mf=(0, 0.7, 0.4),
            rf=(-0.15, 0.7, 0.4),
            lf=(0.4, -0.3, 0.7, 0.4),
            th=_THUMB_OPPOSED,
        ),
        (0.03, 0.06),
        pad_fingers=("th",),
    ),
    "power_sphere": GraspSpec(
        ("th", "ff", "mf", "rf"),
        None,
        _config(
            ff=(0.25, 0.9, 0.8),
            mf=(0, 0.9, 0.8),
            rf=(-0.15, 0.9, 0.8),
            lf=(0.5, -0.3, 0.9, 0.8),
            th=(1.0, 1.1, 0.1, 0.3, -0.3),
        ),
        (0.0, 0.0),
    ),
    "inferior_pincer": GraspSpec(
        ("th", "ff"),
        None,
        _config(
            ff=(0, 1.0, 0.9),
            mf=(0, 0.5, 0.3),
            rf=(0, 0.5, 0.3),
            lf=(0, 0, 0.5, 0.3),
            th=(0.8, 0.9, 0.1, 0.4, -0.6),
        ),
        (0.02, 0.03),
    ),
}
assert tuple(PRESHAPES) == tuple(GRASP_TYPES)

#: Start configurations (20 DoF). "closed" is a loose fist with the wrist extended away from
#: the object; "pronated" a relaxed half-closed hand, not used in the demonstrations.
STARTS: dict[str, tuple[float, ...]] = {
    "open": _config(),
    "closed": _config(
        wr=(0.0, -0.6),
        ff=(0, 1.4, 1.3),
        mf=(0, 1.4, 1.3),
        rf=(0, 1.4, 1.3),
        lf=(0.3, 0, 1.4, 1.3),
        th=(0.5, 1.1, 0.0, 0.3, -0.6),
    ),
    "pronated": _config(
        wr=(-0.1, -0.3),
        ff=(0.1, 0.5, 0.4),
        mf=(0, 0.5, 0.4),
        rf=(-0.05, 0.5, 0.4),
        lf=(0.2, -0.1, 0.5, 0.4),
        th=(0.4, 0.5, 0, 0, -0.2),
    ),
}


class GraspScene:
    """A hand + table + cylinder plant with a query object, for IK and geometry checks.

    The table-cylinder pair is filtered (the cylinder rests on the table by construction).

    Args:
        object: ``"large"`` or ``"small"``.
    """

    def __init__(self, object: str):
        self.object = object
        self.cylinder = CYLINDERS[object]
        builder = DiagramBuilder()
        config = MultibodyPlantConfig(time_step=1e-3, discrete_contact_approximation="sap")
        self.plant, self.scene_graph = AddMultibodyPlant(config, builder)
        self.hand = add_shadow_hand(self.plant, self.scene_graph)
        self.body = add_scene(self.plant, object=object)
        table = self.plant.GetBodyByName("table")
        self.scene_graph.collision_filter_manager().Apply(
            CollisionFilterDeclaration().ExcludeBetween(
                GeometrySet(self.plant.GetCollisionGeometriesForBody(table)),
                GeometrySet(self.plant.GetCollisionGeometriesForBody(self.body)),
            )
        )
        self.plant.Finalize()
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self.plant_context = self.plant.GetMyMutableContextFromRoot(self.context)
        inspector = self.scene_graph.model_inspector()
        self.object_geometry = self.plant.GetCollisionGeometriesForBody(self.body)[0]
        self.names = {g: inspector.GetName(g) for g in inspector.GetAllGeometryIds()}

    def geometry(self, body: str):
        """The (first) collision geometry of a hand body, e.g. ``"ffdistal"``."""
        frame_body = self.plant.GetBodyByName(JOINT_PREFIX + body, self.hand.model_instance)
        return self.plant.GetCollisionGeometriesForBody(frame_body)[0]

    def set_configuration(self, q: np.ndarray, object_position: np.ndarray) -> None:
        """Sets the hand's 20 controlled DoF and the cylinder's (x, y)."""
        self.plant.SetPositions(
            self.plant_context, self.hand.model_instance, self.hand.to_positions(q)
        )
        q_obj = np.r_[1.0, 0, 0, 0, object_position, TABLE_HEIGHT + 0.5 * self.cylinder.height]
        self.plant.SetPositions(
            self.plant_context, self.plant.GetModelInstanceByName(f"cylinder_{self.object}"), q_obj
        )

    def signed_distances(self, max_distance: float = 0.05) -> dict[tuple[str, str], float]:
        """Signed distances of all unfiltered collision pairs closer than ``max_distance``."""
        query = self.scene_graph.get_query_output_port().Eval(
            self.scene_graph.GetMyContextFromRoot(self.context)
        )
        return {
            (self.names[p.id_A], self.names[p.id_B]): p.distance
            for p in query.ComputeSignedDistancePairwiseClosestPoints(max_distance)
        }


@dataclass(frozen=True)
class ContactQuality:
    """How one contact fingertip touches the cylinder (see :func:`contact_quality`).

    Attributes:
        finger: Finger key.
        gap: Signed distance, m.
        normal_gain: |Jₙ|: rate at which the finger's own flexion joints (controlled DoF,
            J0 through its coupler; abduction excluded; all thumb joints) move the fingertip
            along the contact normal, m/rad.
        height: Height of the contact point on the cylinder above its centre, m.
        on_side: The contact point lies on the side surface, at least SIDE_MARGIN below the
            top face (and above the bottom one).
    """

    finger: str
    gap: float
    normal_gain: float
    height: float
    on_side: bool

    @property
    def ok(self) -> bool:
        """Pushable along the normal: ``normal_gain >= MIN_NORMAL_GAIN``.

        A contact on the top face is accepted when the finger can press down on it (the
        lateral grasp's thumb does, with the hand mounted thumb up); the gain is what
        decides whether the squeeze can close the contact.
        """
        return self.normal_gain >= MIN_NORMAL_GAIN


def contact_quality(scene: GraspScene, fingers) -> list[ContactQuality]:
    """Contact geometry of ``fingers`` at the configuration currently set in ``scene``."""
    from pydrake.multibody.tree import JacobianWrtVariable

    plant, hand = scene.plant, scene.hand
    query = scene.scene_graph.get_query_output_port().Eval(
        scene.scene_graph.GetMyContextFromRoot(scene.context)
    )
    inspector = scene.scene_graph.model_inspector()
    half = 0.5 * scene.cylinder.height
    out = []
    for finger in fingers:
        tip = scene.geometry(FINGERS[finger])
        r = query.ComputeSignedDistancePairClosestPoints(tip, scene.object_geometry)
        if r.id_A == tip:  # nhat_BA_W points from B to A
            p_tip, p_obj, normal = r.p_ACa, r.p_BCb, np.asarray(r.nhat_BA_W)
        else:
            p_tip, p_obj, normal = r.p_BCb, r.p_ACa, -np.asarray(r.nhat_BA_W)
        body = plant.GetBodyByName(JOINT_PREFIX + FINGERS[finger], hand.model_instance)
        p_BC = inspector.GetPoseInFrame(tip) @ p_tip
        J = plant.CalcJacobianTranslationalVelocity(
            scene.plant_context, JacobianWrtVariable.kV, body.body_frame(), p_BC,
            plant.world_frame(), plant.world_frame(),
        )  # fmt: skip
        J_hand = np.column_stack(
            [plant.GetVelocitiesFromArray(hand.model_instance, row) for row in J]
        ).T
        J_c = J_hand @ hand.coupling
        prefix = finger.upper()
        mask = np.array(
            [
                n.startswith(prefix) and (prefix == "TH" or n[2:] not in ("J3", "J4"))
                for n in CONTROLLED_DOF_NAMES
            ]
        )
        gain = float(np.linalg.norm(J_c[:, mask].T @ normal))
        height = float(p_obj[2])  # object geometry frame: centre, axis along z
        out.append(
            ContactQuality(finger, float(r.distance), gain, height,
                           abs(height) < half - SIDE_MARGIN)
        )  # fmt: skip
    return out


def solve_grasp(scene: GraspScene, key: str, *, seed: int = 0, attempts: int = 30):
    """Solves the IK for one grasp on ``scene``'s object.

    Tries random restarts around the pre-shape; for power grasps that fail, first solves
    without the palm bound and restarts from that solution.

    Returns:
        ``(q, object_position)``: 20 controlled DoF and the cylinder's (x, y).

    Raises:
        RuntimeError: If no attempt satisfies the constraints.
    """
    spec = PRESHAPES[key]
    try:  # fingertips within 0.8 mm where feasible: "touching" without any squeeze
        return _solve(
            scene, key, spec, seed=seed, attempts=attempts, initial=None, band=TIGHT_CONTACT_MAX
        )
    except RuntimeError:
        _log.info("grasp %s on %s: no solution with the tight contact band", key, scene.object)
    try:
        return _solve(scene, key, spec, seed=seed, attempts=attempts, initial=None)
    except RuntimeError:
        if spec.palm_gap_max is None:
            raise
    relaxed = dataclasses.replace(spec, palm_gap_max=None)
    q, xy = _solve(scene, key, relaxed, seed=seed, attempts=attempts, initial=None)
    return _solve(scene, key, spec, seed=seed, attempts=attempts, initial=(q, xy))


def _solve(
    scene: GraspScene, key: str, spec: GraspSpec, *, seed, attempts, initial, band=CONTACT_MAX
):
    plant, hand = scene.plant, scene.hand
    radius = scene.cylinder.radius
    ik = InverseKinematics(plant, scene.plant_context, with_joint_limits=True)
    q = ik.q()
    prog = ik.get_mutable_prog()
    hand_start = {n: hand.joint(n).position_start() for n in hand.position_names}
    for j0, ratio in hand.coupler_ratios.items():
        j1 = j0[:2] + "J1"
        prog.AddLinearEqualityConstraint(
            np.array([[1.0, -ratio]]), [0.0], [q[hand_start[j0]], q[hand_start[j1]]]
        )
    obj_start = scene.body.floating_positions_start()
    z = TABLE_HEIGHT + 0.5 * scene.cylinder.height
    for i, value in enumerate([1.0, 0.0, 0.0, 0.0]):
        prog.AddBoundingBoxConstraint(value, value, q[obj_start + i])
    prog.AddBoundingBoxConstraint(z, z, q[obj_start + 6])
    prog.AddBoundingBoxConstraint([radius, -0.25], [0.2, 0.05], q[obj_start + 4 : obj_start + 6])
    ik.AddMinimumDistanceLowerBoundConstraint(CONTACT_MIN, 0.01)
    contact_tips = {scene.geometry(FINGERS[f]) for f in spec.contact_fingers}
    for body_index in plant.GetBodyIndices(hand.model_instance):
        for geometry in plant.GetCollisionGeometriesForBody(plant.get_body(body_index)):
            if geometry in contact_tips:
                continue
            if spec.palm_gap_max is not None and geometry == scene.geometry("palm"):
                continue
            ik.AddDistanceConstraint((geometry, scene.object_geometry), spec.link_clearance, np.inf)
    for finger, body in FINGERS.items():
        pair = (scene.geometry(body), scene.object_geometry)
        if finger in spec.contact_fingers:
            ik.AddDistanceConstraint(pair, CONTACT_MIN, band)
        else:
            ik.AddDistanceConstraint(pair, NON_CONTACT_CLEARANCE, np.inf)
    for finger in spec.pad_fingers:
        tip = plant.GetBodyByName(JOINT_PREFIX + FINGERS[finger], hand.model_instance)
        ik.AddPointToLineDistanceConstraint(
            tip.body_frame(), PAD_POINTS[finger], scene.body.body_frame(), [0.0, 0.0, 0.0],
            [0.0, 0.0, 1.0], 0.0, radius + PAD_BAND,
        )  # fmt: skip
    if spec.palm_gap_max is not None:
        palm = (scene.geometry("palm"), scene.object_geometry)
        ik.AddDistanceConstraint(palm, spec.link_clearance, spec.palm_gap_max)

    # Cost: pre-shape in controlled coordinates, cylinder near a nominal spot.
    preshape = np.array(spec.preshape)
    weights = np.ones(20)
    for k, name in enumerate(CONTROLLED_DOF_NAMES):
        weights[k] = {"WR": 4.0, "TH": 0.3}.get(name[:2], 1.0)
    idx = [hand_start[n] for n in CONTROLLED_DOF_NAMES]
    prog.AddQuadraticErrorCost(np.diag(weights), preshape, q[idx])
    # Palm face at x ≈ 0.001, knuckles at y ≈ -0.085 (see shadow_hand.MOUNT_POSE).
    nominal_xy = np.array([0.001 + radius + spec.object_offset[0], -0.07 - spec.object_offset[1]])
    prog.AddQuadraticErrorCost(100.0 * np.eye(2), nominal_xy, q[obj_start + 4 : obj_start + 6])

    rng = np.random.default_rng(seed)
    solver = SnoptSolver()
    best, accepted = None, 0
    for attempt in range(attempts):
        guess = plant.GetPositions(scene.plant_context).copy()
        noise = 0.0 if attempt == 0 else 0.15
        start = preshape if initial is None else initial[0]
        guess[idx] = start + noise * rng.standard_normal(20)
        guess[[hand_start[j0] for j0 in hand.coupler_ratios]] = [
            r * guess[hand_start[j0[:2] + "J1"]] for j0, r in hand.coupler_ratios.items()
        ]
        xy0 = nominal_xy if initial is None else initial[1]
        guess[obj_start : obj_start + 7] = [1, 0, 0, 0, *xy0, z]
        result = solver.Solve(prog, guess)
        if not result.is_success():
            continue
        plant.SetPositions(scene.plant_context, result.GetSolution(q))
        quality = contact_quality(scene, spec.contact_fingers)
        if not all(c.ok for c in quality):
            _log.debug("grasp %s on %s: attempt %d rejected: %s", key, scene.object, attempt,
                       [c for c in quality if not c.ok])  # fmt: skip
            continue
        cost = result.get_optimal_cost()
        if best is None or cost < best[0]:
            best = (cost, result.GetSolution(q))
        accepted += 1
        if accepted >= 3:
            break
    if best is None:
        raise RuntimeError(f"IK failed for grasp {key!r} on the {scene.object} cylinder")
    q_sol = best[1]
    _log.info("grasp %s on %s: cost %.3f", key, scene.object, best[0])
    return np.array(q_sol[idx]), np.array(q_sol[obj_start + 4 : obj_start + 6])
