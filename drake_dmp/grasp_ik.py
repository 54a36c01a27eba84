"""Generates the grasp library's final configurations with Drake's ``InverseKinematics``.

Used by ``python -m drake_dmp.grasps --regenerate``; the result is committed to
``models/grasps.yaml``. One IK problem per grasp and object, over the hand's 24 positions and
the cylinder's (x, y) on the table (its orientation and height fixed, upright on the table):

- couplers ``q_J0 = ρ q_J1`` as linear equalities, joint limits as bounds;
- each contact fingertip's distal capsule within [CONTACT_MIN, TIGHT_CONTACT_MAX] of the
  cylinder where feasible, else within [CONTACT_MIN, CONTACT_MAX],
  the palm box within 15 mm for the large-diameter grasp, every non-contact
  fingertip at least 5 mm away;
- every other collision pair (hand-object, hand-table) at least CONTACT_MIN apart;
- cost: weighted squared distance to a pre-shape that looks like the taxonomy's grasp
  (``PRESHAPES``) plus a small pull of the cylinder towards a nominal spot.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.solvers import SnoptSolver
from pydrake.systems.framework import DiagramBuilder

from drake_dmp.grasps import CONTACT_MAX, CONTACT_MIN, GRASP_TYPES
from drake_dmp.scene import CYLINDERS, TABLE_HEIGHT, add_scene
from drake_dmp.shadow_hand import CONTROLLED_DOF_NAMES, FINGERS, JOINT_PREFIX, add_shadow_hand

__all__ = ["PRESHAPES", "STARTS", "GraspScene", "GraspSpec", "solve_grasp"]

_log = logging.getLogger(__name__)

#: Non-contact fingertips keep at least this distance from the object, m.
NON_CONTACT_CLEARANCE = 0.005
#: Upper end of the contact band tried first, m (below the 1 mm "touching" distance of the
#: grasping diagram); grasps without a solution in it fall back to CONTACT_MAX.
TIGHT_CONTACT_MAX = 0.0008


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


def solve_grasp(scene: GraspScene, key: str, *, seed: int = 0, attempts: int = 12):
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
    relaxed = GraspSpec(spec.contact_fingers, None, spec.preshape, spec.object_offset)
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
    for finger, body in FINGERS.items():
        pair = (scene.geometry(body), scene.object_geometry)
        if finger in spec.contact_fingers:
            ik.AddDistanceConstraint(pair, CONTACT_MIN, band)
        else:
            ik.AddDistanceConstraint(pair, NON_CONTACT_CLEARANCE, np.inf)
    if spec.palm_gap_max is not None:
        palm = (scene.geometry("palm"), scene.object_geometry)
        ik.AddDistanceConstraint(palm, CONTACT_MIN, spec.palm_gap_max)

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
    best = None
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
        if result.is_success():
            cost = result.get_optimal_cost()
            if best is None or cost < best[0]:
                best = (cost, result.GetSolution(q))
            if attempt >= 2:
                break
    if best is None:
        raise RuntimeError(f"IK failed for grasp {key!r} on the {scene.object} cylinder")
    q_sol = best[1]
    _log.info("grasp %s on %s: cost %.3f", key, scene.object, best[0])
    return np.array(q_sol[idx]), np.array(q_sol[obj_start + 4 : obj_start + 6])
