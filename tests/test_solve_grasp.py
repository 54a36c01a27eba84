"""solve_grasp (the IK that produced models/grasps.yaml), checked on the geometry."""

import numpy as np
import pytest

from drake_dmp.hand import grasp_ik
from drake_dmp.hand.grasps import CONTACT_MAX, CONTACT_MIN, load_grasps
from drake_dmp.hand.names import CONTROLLED_DOF_NAMES, FINGERS


@pytest.fixture(scope="module")
def scene():
    return grasp_ik.GraspScene("large")


def test_solve_grasp_reports_failure(scene):
    """One restart is not enough for the palmar pinch: the documented RuntimeError."""
    with pytest.raises(RuntimeError, match="IK failed for grasp 'palmar_pinch' on the large"):
        grasp_ik.solve_grasp(scene, "palmar_pinch", seed=0, attempts=1)


@pytest.mark.slow
def test_solve_grasp_reproduces_the_committed_grasp(scene):
    """The palmar pinch (30 restarts; ~2 min on 2 loaded cores): the committed YAML's
    configuration, and the constraints it promises hold on the geometry itself."""
    q, xy = grasp_ik.solve_grasp(scene, "palmar_pinch", seed=0)
    grasp = load_grasps().grasp("palmar_pinch")
    np.testing.assert_allclose(q, grasp.final("large"), atol=1e-4)  # YAML rounds to 1e-5
    np.testing.assert_allclose(xy, grasp.object_position("large"), atol=1e-4)
    scene.set_configuration(q, xy)
    hand = scene.hand
    assert np.all(q >= hand.position_lower - 1e-9)
    assert np.all(q <= hand.position_upper + 1e-9)
    assert len(q) == len(CONTROLLED_DOF_NAMES)
    pairs = scene.signed_distances(max_distance=0.05)
    obj = scene.names[scene.object_geometry]
    tip = {f: scene.names[scene.geometry(body)] for f, body in FINGERS.items()}
    to_object = {(a if b == obj else b): d for (a, b), d in pairs.items() if obj in (a, b)}
    for finger in grasp.contact_fingers:
        assert CONTACT_MIN - 1e-6 <= to_object[tip[finger]] <= CONTACT_MAX + 1e-6, finger
    for finger in set(FINGERS) - set(grasp.contact_fingers):
        d = to_object.get(tip[finger], np.inf)
        assert d >= grasp_ik.NON_CONTACT_CLEARANCE - 1e-6, finger
    others = [d for name, d in to_object.items() if name not in tip.values()]
    assert min(others, default=np.inf) >= grasp_ik.LINK_CLEARANCE - 1e-6
    assert all(q.ok for q in grasp_ik.contact_quality(scene, grasp.contact_fingers))
