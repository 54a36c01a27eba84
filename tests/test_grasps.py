"""Checks the committed grasp YAML against the geometry (signed distances), not by re-running IK."""

import numpy as np
import pytest
import yaml

from drake_dmp.hand import grasps as g
from drake_dmp.hand.grasp_ik import GraspScene
from drake_dmp.hand.names import CONTROLLED_DOF_NAMES, FINGERS

TOL_PENETRATION = 5e-4  # m: YAML rounding (1e-5 rad) and solver tolerance stay far below
TOL_CONTACT = 2e-3  # m: "within a couple of mm"


@pytest.fixture(scope="module")
def library():
    return g.load_grasps()


@pytest.fixture(scope="module")
def scenes():
    return {obj: GraspScene(obj) for obj in g.OBJECTS}


def test_library_contents(library):
    assert library.names == tuple(g.GRASP_TYPES)
    assert library.dof_names == CONTROLLED_DOF_NAMES
    assert set(library.starts) == set(g.START_NAMES)
    grasp = library.grasp("Palmar Pinch")
    assert grasp is library.grasp("palmar-pinch")
    assert grasp.final("large").shape == (20,)
    assert grasp.object_position("small").shape == (2,)
    assert set(grasp.contact_fingers) == {"th", "ff"}
    for grasp in library.grasps.values():
        assert set(grasp.contact_fingers) <= set(FINGERS)


def test_unknown_names(library):
    with pytest.raises(
        ValueError, match=r"unknown grasp 'hook'; valid grasps: tripod, parallel_extension"
    ):
        library.grasp("hook")
    with pytest.raises(
        ValueError, match="unknown start 'fist'; valid starts: open, closed, pronated"
    ):
        library.start("fist")
    with pytest.raises(ValueError, match="object must be one of"):
        library.grasp("tripod").final("medium")


def _raw():
    return yaml.safe_load(g.default_path().read_text())


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d["grasps"].pop("lateral"), r"grasps is missing \['lateral'\]"),
        (lambda d: d["grasps"].update(hook=d["grasps"]["lateral"]), "unknown grasp"),
        (
            lambda d: d["grasps"]["tripod"]["final"]["large"]["q"].pop(),
            r"tripod.final.large.q must be a list of 20",
        ),
        (
            lambda d: d["grasps"]["tripod"].update(contact_fingers=["toe"]),
            "contact_fingers must be a non-empty subset",
        ),
        (lambda d: d["starts"].pop("closed"), "starts is missing"),
        (lambda d: d["dof_names"].reverse(), "dof_names must be"),
        (
            lambda d: d["grasps"]["tripod"]["final"]["small"].update(object_position=[0, "x"]),
            "must hold numbers",
        ),
    ],
)
def test_validation_errors(tmp_path, edit, message):
    data = _raw()
    edit(data)
    path = tmp_path / "grasps.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match=message):
        g.load_grasps(path)


def _limits(scene):
    return scene.hand.position_lower, scene.hand.position_upper


@pytest.mark.parametrize("obj", g.OBJECTS)
@pytest.mark.parametrize("key", list(g.GRASP_TYPES))
def test_final_configuration_matches_geometry(library, scenes, key, obj):
    scene, grasp = scenes[obj], library.grasp(key)
    q, xy = grasp.final(obj), grasp.object_position(obj)
    lower, upper = _limits(scene)
    assert np.all(q >= lower - 1e-6)
    assert np.all(q <= upper + 1e-6)
    scene.set_configuration(q, xy)
    distances = scene.signed_distances(0.05)
    assert min(distances.values()) > -TOL_PENETRATION, "something penetrates"
    to_object = {}
    for (a, b), d in distances.items():
        other = a if "cylinder" in b else b if "cylinder" in a else None
        if other is not None:
            to_object[other.split(":")[-1]] = d
    for finger, body in FINGERS.items():
        d = to_object.get("C_" + body.removesuffix("distal") + "distal", np.inf)
        if finger in grasp.contact_fingers:
            assert -TOL_PENETRATION < d < TOL_CONTACT, f"{finger} tip is {d * 1e3:.2f} mm away"
        else:
            assert d > 3e-3, f"non-contact {finger} tip is {d * 1e3:.2f} mm away"
    if grasp.palm_gap_max is not None:
        assert to_object["C_palm0"] < grasp.palm_gap_max + 1e-4


#: Retreat height of the approach arm (drake_dmp.diagrams.grasping.GraspSettings).
APPROACH_HEIGHT = 0.12


def _lower_object(scene, xy, dz):
    """Cylinder at (x, y), dz below the table: the hand dz above its grasp pose."""
    instance = scene.plant.GetModelInstanceByName(f"cylinder_{scene.object}")
    z = scene.cylinder.height / 2 - dz
    scene.plant.SetPositions(scene.plant_context, instance, np.r_[1.0, 0, 0, 0, xy, z])


def _hand_object_min(scene):
    distances = scene.signed_distances(0.05)
    pairs = [d for (a, b), d in distances.items() if ("cylinder" in a) != ("cylinder" in b)]
    return min(pairs, default=np.inf)


@pytest.mark.parametrize("start", g.START_NAMES)
def test_starts_within_limits_and_clear_of_objects_at_the_retreat(library, scenes, start):
    """The hand starts at the arm's retreat height, where no start reaches either cylinder."""
    q = library.start(start)
    for obj, scene in scenes.items():
        lower, upper = _limits(scene)
        assert np.all(q >= lower - 1e-9)
        assert np.all(q <= upper + 1e-9)
        for grasp in library.grasps.values():
            xy = grasp.object_position(obj)
            scene.set_configuration(q, xy)
            _lower_object(scene, xy, APPROACH_HEIGHT)
            worst = _hand_object_min(scene)
            assert worst > 0.01, f"start {start!r} within 1 cm of the {obj} cylinder ({grasp.key})"


@pytest.mark.parametrize("obj", g.OBJECTS)
def test_descent_with_final_configuration_is_clear(library, scenes, obj):
    """Lowering the hand along the cylinder's axis in its final configuration never penetrates."""
    scene = scenes[obj]
    for grasp in library.grasps.values():
        xy = grasp.object_position(obj)
        scene.set_configuration(grasp.final(obj), xy)
        for dz in np.linspace(0.0, APPROACH_HEIGHT, 13):
            _lower_object(scene, xy, dz)
            assert _hand_object_min(scene) > -TOL_PENETRATION, f"{grasp.key} at {dz:.3f} m"
