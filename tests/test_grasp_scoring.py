"""Grasp scoring recomputed from the plant's final state with Drake's own queries.

:func:`~drake_dmp.diagrams.grasp_runs.run_grasp` scores a run (final joint error, contact
fingertips, joint-limit violation, object displacement). Here the same numbers are
computed again from the diagram's final Context, captured when the run scores itself,
through different Drake calls (``GetOneJointPosition``-style joint reads instead of the
selection matrix, ``ComputeSignedDistancePairwiseClosestPoints`` over all pairs instead of
per-pair queries, the plant's own joint limits, the object's pose in a fresh default
Context), and one known run's values are pinned.
"""

import numpy as np
import pytest

import drake_dmp.diagrams.grasp_runs as grasp_runs
from drake_dmp.hand.grasps import load_grasps
from drake_dmp.hand.names import CONTROLLED_DOF_NAMES, FINGERS, JOINT_NAMES, JOINT_PREFIX
from drake_dmp.hand.primitives import learn_grasps

CONTACT = 1e-3  # m: the README's and GraspSettings' "touching"


@pytest.fixture(scope="module")
def library():
    return load_grasps()


@pytest.fixture(scope="module")
def lateral_run(library):
    """One run of the lateral grasp on the large cylinder from the open hand, with the
    diagram and its final Context (captured where the run scores itself). Its three
    non-contact fingertips end 10-16 mm from the object: inside any looser "touching"."""
    captured = {}
    original = grasp_runs._fingertip_distances

    def capture(gd, context):
        captured["gd"], captured["context"] = gd, context.Clone()
        return original(gd, context)

    mp = pytest.MonkeyPatch()
    mp.setattr(grasp_runs, "_fingertip_distances", capture)
    try:
        result = grasp_runs.run_grasp(
            "lateral",
            "large",
            "open",
            library=library,
            primitives=learn_grasps(library=library)["lateral"],
        )
    finally:
        mp.undo()
    return result, captured["gd"], captured["context"]


def _independent_scores(gd, context):
    plant = gd.plant
    pc = plant.GetMyContextFromRoot(context)
    instance = gd.hand.model_instance
    joint = {n: plant.GetJointByName(JOINT_PREFIX + n, instance) for n in JOINT_NAMES}
    q = {n: joint[n].GetOnePosition(pc) for n in JOINT_NAMES}
    q_controlled = np.array([q[n] for n in CONTROLLED_DOF_NAMES])
    over = [
        max(joint[n].position_lower_limits()[0] - q[n], q[n] - joint[n].position_upper_limits()[0])
        for n in JOINT_NAMES
    ]
    # all fingertip-object distances below 5 cm in one broad-phase query
    query = plant.get_geometry_query_input_port().Eval(pc)
    object_ids = set(plant.GetCollisionGeometriesForBody(gd.object_body))
    finger_of = {}
    for finger, body_name in FINGERS.items():
        body = plant.GetBodyByName(JOINT_PREFIX + body_name, instance)
        for g in plant.GetCollisionGeometriesForBody(body):
            finger_of[g] = finger
    distance = dict.fromkeys(FINGERS, np.inf)
    for pair in query.ComputeSignedDistancePairwiseClosestPoints(max_distance=0.05):
        for a, b in ((pair.id_A, pair.id_B), (pair.id_B, pair.id_A)):
            if a in finger_of and b in object_ids:
                distance[finger_of[a]] = min(distance[finger_of[a]], pair.distance)
    default = plant.CreateDefaultContext()
    start = plant.EvalBodyPoseInWorld(default, gd.object_body).translation()
    now = plant.EvalBodyPoseInWorld(pc, gd.object_body).translation()
    return {
        "q": q_controlled,
        "final_error": float(np.max(np.abs(q_controlled - gd.goal))),
        "final_violation": float(max(0.0, max(over))),
        "distance": distance,
        "displacement": float(np.linalg.norm(now - start)),
    }


def test_scores_match_an_independent_computation(lateral_run, library):
    result, gd, context = lateral_run
    mine = _independent_scores(gd, context)
    np.testing.assert_allclose(result.positions[-1], mine["q"], atol=1e-12)  # the same state
    assert result.final_joint_error_rad == pytest.approx(mine["final_error"], rel=1e-12)
    touching = {f for f, d in mine["distance"].items() if d <= CONTACT}
    assert set(result.fingers_in_contact) == touching
    contact = set(library.grasp("lateral").contact_fingers)
    assert contact <= touching  # the grasp's fingertips touch ...
    for finger in set(FINGERS) - contact:  # ... and the others stay clear of the object
        assert mine["distance"][finger] > CONTACT, finger
    assert result.object_displacement_m == pytest.approx(mine["displacement"], rel=1e-9, abs=1e-12)
    assert result.max_joint_limit_violation_rad >= mine["final_violation"] - 1e-12


def test_known_run_values(lateral_run):
    """The values of this run, measured at the commit that added the test.

    The simulation is deterministic; the tolerances (about 3 % of the final error, 0.1 mm
    of displacement, 1 mm of the clearances) leave room for solver and platform rounding
    and are far below what a change in scoring or control does (the mean instead of the
    max joint error is 0.0043 rad here, a 21 mm contact threshold counts five fingers).
    """
    result, gd, context = lateral_run
    mine = _independent_scores(gd, context)
    assert result.final_joint_error_rad == pytest.approx(0.03637, abs=1e-3)
    assert result.object_displacement_m == pytest.approx(0.05e-3, abs=0.1e-3)
    assert result.max_joint_limit_violation_rad < 1e-6
    assert sorted(result.fingers_in_contact) == ["ff", "th"]
    clearance = {f: 1e3 * mine["distance"][f] for f in ("mf", "rf", "lf")}  # mm
    assert clearance == pytest.approx({"mf": 9.60, "rf": 11.33, "lf": 15.60}, abs=1.0)
    assert abs(1e3 * mine["distance"]["th"]) < 0.5  # touching: within half a millimetre
    assert abs(1e3 * mine["distance"]["ff"]) < 0.5
