import numpy as np
import pytest
from pydrake.geometry import Meshcat
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_dmp import meshes
from drake_dmp.hand import assets
from drake_dmp.hand import names as hand_names
from drake_dmp.hand import plant as sh
from drake_dmp.hand.scene import CYLINDERS, add_scene, object_pose, set_camera


def _build(*, contact_solver="sap", time_step=1e-3, object=None):
    builder = DiagramBuilder()
    config = MultibodyPlantConfig(
        time_step=time_step, discrete_contact_approximation=contact_solver
    )
    plant, scene_graph = AddMultibodyPlant(config, builder)
    hand = sh.add_shadow_hand(plant, scene_graph)
    body = add_scene(plant, object=object) if object else None
    plant.Finalize()
    diagram = builder.Build()
    return diagram, plant, scene_graph, hand, body


@pytest.fixture(scope="module")
def hand_scene():
    return _build(object="large")


def test_stl_reader_binary_and_ascii_agree(tmp_path):
    tri = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float32)
    faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    record = np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    data = np.zeros(len(faces), record)
    data["v"] = tri[faces]
    (tmp_path / "b.stl").write_bytes(b"\0" * 80 + np.uint32(len(faces)).tobytes() + data.tobytes())
    text = "solid t\n" + "".join(
        "facet normal 0 0 0\nouter loop\n"
        + "".join(f"vertex {x} {y} {z}\n" for x, y, z in tri[f])
        + "endloop\nendfacet\n"
        for f in faces
    )
    (tmp_path / "a.stl").write_text(text + "endsolid t\n")
    vb, fb = meshes.read_stl(tmp_path / "b.stl")
    va, fa = meshes.read_stl(tmp_path / "a.stl")
    assert vb.shape == (4, 3)
    assert fb.shape == (4, 3)
    np.testing.assert_array_equal(vb, va)
    np.testing.assert_array_equal(fb, fa)
    np.testing.assert_array_equal(vb[fb], tri[faces])
    (tmp_path / "bad.stl").write_bytes(b"garbage")
    with pytest.raises(ValueError, match="not a binary STL"):
        meshes.read_stl(tmp_path / "bad.stl")


def test_model_cached_with_license():
    model = assets.shadow_hand_model()
    assert model.mjcf.read_text().count('model="shadow_hand"') == 1
    assert (model.directory / "LICENSE.md").read_text().startswith("# Fetch Robotics")
    assert len(list((model.directory / "meshes").glob("*.obj"))) == 12
    assert assets.shadow_hand_model() == model  # second call reuses the cache


def test_plant_sizes_and_names(hand_scene):
    _, plant, _, hand, _ = hand_scene
    assert plant.num_positions(hand.model_instance) == 24
    assert plant.num_actuators(hand.model_instance) == 20
    actuators = [
        plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices(hand.model_instance)
    ]
    assert [a.joint().name() for a in actuators] == [
        hand_names.JOINT_PREFIX + n for n in hand_names.CONTROLLED_DOF_NAMES
    ]
    assert sorted(hand.position_names) == sorted(hand_names.JOINT_NAMES)
    assert len(hand_names.CONTROLLED_DOF_NAMES) == 20


def test_effort_limits_and_gains_from_mjcf(hand_scene):
    _, plant, _, hand, _ = hand_scene
    forcerange = {
        "WRJ1": 4.785,
        "WRJ0": 2.175,
        "FFJ3": 0.9,
        "FFJ1": 0.7245,
        "THJ4": 2.3722,
        "THJ0": 0.81,
    }
    for name, limit in forcerange.items():
        actuator = plant.GetJointActuatorByName(f"{hand_names.JOINT_PREFIX}A_{name}")
        assert actuator.effort_limit() == pytest.approx(limit)
        i = hand_names.CONTROLLED_DOF_NAMES.index(name)
        assert hand.effort_limits[i] == pytest.approx(limit)
    assert plant.GetJointActuatorByName("robot0:A_WRJ1").get_controller_gains().p == 5.0
    assert plant.GetJointActuatorByName("robot0:A_FFJ2").get_controller_gains().p == 1.0


def test_coupling_maps(hand_scene):
    _, _, _, hand, _ = hand_scene
    assert hand.coupler_ratios == pytest.approx(
        dict.fromkeys(("FFJ0", "MFJ0", "RFJ0", "LFJ0"), 0.00805 / 0.00705)
    )
    rng = np.random.default_rng(0)
    q20 = rng.uniform(hand.position_lower, hand.position_upper)
    q24 = hand.to_positions(q20)
    np.testing.assert_allclose(hand.to_controlled(q24), q20)
    names = hand.position_names
    assert q24[names.index("FFJ0")] == pytest.approx(hand.coupler_ratios["FFJ0"] * q20[4])
    # Tightened J1 limit keeps the coupled J0 within its own limit (1.571).
    assert hand.position_upper[hand_names.CONTROLLED_DOF_NAMES.index("FFJ1")] == pytest.approx(
        1.571 / hand.coupler_ratios["FFJ0"]
    )
    with pytest.raises(ValueError, match="q_controlled has shape"):
        hand.to_positions(np.zeros(24))
    with pytest.raises(ValueError, match="q_positions has shape"):
        hand.to_controlled(np.zeros(20))


def test_couplers_keep_j0_following_j1():
    diagram, plant, _, hand, _ = _build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    target = np.zeros(20)
    for k, finger in enumerate(("FF", "MF", "RF", "LF")):
        target[hand_names.CONTROLLED_DOF_NAMES.index(f"{finger}J1")] = 0.3 + 0.25 * k
    plant.get_desired_state_input_port(hand.model_instance).FixValue(
        plant_context, np.r_[target, np.zeros(20)]
    )
    Simulator(diagram, context).AdvanceTo(0.5)
    q = plant.GetPositions(plant_context, hand.model_instance)
    names = hand.position_names
    for finger in ("FF", "MF", "RF", "LF"):
        j1, j0 = q[names.index(f"{finger}J1")], q[names.index(f"{finger}J0")]
        assert j1 > 0.2  # the finger did move
        assert j0 == pytest.approx(hand.coupler_ratios[f"{finger}J0"] * j1, abs=5e-3)


def test_rejects_non_sap_or_continuous_plant():
    with pytest.raises(ValueError, match="SAP"):
        _build(contact_solver="tamsi")
    with pytest.raises(ValueError, match="discrete"):
        _build(time_step=0.0)


def test_no_self_collision_in_open_pose(hand_scene):
    diagram, plant, scene_graph, hand, _ = hand_scene
    context = diagram.CreateDefaultContext()
    query = scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(context))
    inspector = query.inspector()
    bodies = [plant.get_body(i) for i in plant.GetBodyIndices(hand.model_instance)]
    hand_geometries = {g for b in bodies for g in plant.GetCollisionGeometriesForBody(b)}
    assert len(hand_geometries) == 22
    pairs = inspector.GetCollisionCandidates()
    assert not [p for p in pairs if p[0] in hand_geometries and p[1] in hand_geometries]
    assert [p for p in pairs if p[0] in hand_geometries or p[1] in hand_geometries]
    assert query.ComputePointPairPenetration() == []  # open hand, table, default cylinder


def test_scene_cylinder_rests_on_table(hand_scene):
    diagram, plant, _, _, body = hand_scene
    context = diagram.CreateDefaultContext()
    X = plant.EvalBodyPoseInWorld(plant.GetMyContextFromRoot(context), body)
    assert X.translation()[2] == pytest.approx(0.5 * CYLINDERS["large"].height)
    assert body.is_floating_base_body()
    with pytest.raises(ValueError, match="object must be one of"):
        object_pose("medium", (0, 0))
    with pytest.raises(ValueError, match="position must be finite"):
        object_pose("small", (0, np.nan))


def test_set_camera():
    meshcat = Meshcat()
    set_camera(meshcat)
    with pytest.raises(ValueError, match="distance must be > 0"):
        set_camera(meshcat, distance=0.0)
