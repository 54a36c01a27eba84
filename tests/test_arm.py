"""The Panda: asset conversion, plant, differential IK, small systems, demonstrations, diagram."""

import shutil
import subprocess
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_dmp.arm.assets import PandaAssets, panda_model
from drake_dmp.arm.demonstrations import (
    PLANE_X,
    SHAPE_SIZE,
    TOOL_ORIENTATION,
    arm_demonstrations,
)
from drake_dmp.arm.diff_ik import FOLLOWING, INVALID_INPUT, DifferentialIk
from drake_dmp.arm.ik import solve_pose_ik
from drake_dmp.arm.plant import HOME_POSITIONS, JOINT_NAMES, add_panda
from drake_dmp.arm.systems import JointFeedforward, ObstacleGeometry, PoseCommand, StatusCounter
from drake_dmp.meshes import read_stl
from drake_dmp.model.orientation import angle_between, exp_map, from_tangent, multiply


def _quaternion(X):
    return X.rotation().ToQuaternion().wxyz()


# -- assets and plant ----------------------------------------------------------------------------
def _chain_ranges() -> dict:
    chain = ET.parse(PandaAssets.locate().directory / "chain.xml").getroot()
    return {
        j.get("name").removeprefix("robot:"): [float(x) for x in j.get("range").split()]
        for j in chain.iter("joint")
        if j.get("type") != "slide"
    }


def test_conversion_keeps_limits_meshes_and_licence():
    model = panda_model()
    assets = PandaAssets.locate()
    assert list(_chain_ranges()) == list(JOINT_NAMES)
    assert (model.directory / "LICENSE.md").read_text() == assets.license_file.read_text()
    assert "Apache" in (model.directory / "NOTICE.txt").read_text()
    stl = assets.mesh_dir / "collision" / "link4.stl"
    obj = (model.directory / "meshes" / "collision" / "link4.obj").read_text().splitlines()
    assert sum(line.startswith("v ") for line in obj) == len(read_stl(stl)[0])
    assert not list(model.directory.rglob("*.stl"))
    mjcf = ET.parse(model.mjcf).getroot()
    assert not [j for j in mjcf.iter("joint") if j.get("type") == "slide"]  # fingers welded


def test_plant_limits_gains_and_tool_tip(arm):
    np.testing.assert_array_equal(arm.position_limits, np.array(list(_chain_ranges().values())))
    actuators = ET.parse(PandaAssets.locate().directory / "actuator.xml").getroot()
    force = [float(a.get("forcerange").split()[1]) for a in actuators.iter("position")][:7]
    kp = [float(a.get("kp")) for a in actuators.iter("position")][:7]
    plant = arm.plant
    for i, name in enumerate(JOINT_NAMES):
        actuator = plant.GetJointActuatorByName(name, arm.model_instance)
        assert actuator.effort_limit() == force[i]
        assert actuator.get_controller_gains().p == kp[i]
    assert plant.num_positions() == 7
    # the tool tip is 0.26 m along link 7's z axis
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, HOME_POSITIONS)
    X_link7 = plant.GetBodyByName("panda0_link7").EvalPoseInWorld(context)
    X_tip = arm.end_effector.CalcPoseInWorld(context)
    np.testing.assert_allclose(
        X_tip.translation(), X_link7.translation() + 0.26 * X_link7.rotation().col(2), atol=1e-12
    )


def test_add_panda_rejects_bad_kd():
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 2e-3)
    with pytest.raises(ValueError, match="kd must be 7 finite gains >= 0"):
        add_panda(plant, kd=np.ones(6))


def test_pose_ik_reaches_and_rejects(arm):
    target_p, target_q = np.array([0.5, 0.1, 0.6]), TOOL_ORIENTATION
    q = solve_pose_ik(arm, target_p, target_q)
    X = arm.end_effector_pose(q)
    np.testing.assert_allclose(X.translation(), target_p, atol=1e-5)
    assert angle_between(_quaternion(X), target_q) < 1e-5
    assert np.all(q >= arm.position_limits[:, 0])
    assert np.all(q <= arm.position_limits[:, 1])
    with pytest.raises(ValueError, match="not reachable within the joint limits"):
        solve_pose_ik(arm, [2.0, 0.0, 0.5], target_q)
    with pytest.raises(ValueError, match=r"position must be a finite array of shape \(3,\)"):
        solve_pose_ik(arm, [0.5, 0.0], target_q)


# -- differential IK -----------------------------------------------------------------------------
def _run_ik(arm, pose, steps, q0=None):
    ik = DifferentialIk(arm, dt=0.01, initial_positions=q0)
    context = ik.CreateDefaultContext()
    ik.GetInputPort("pose").FixValue(context, pose)
    statuses = []
    for _ in range(steps):
        context.SetDiscreteState(ik.EvalUniquePeriodicDiscreteUpdate(context))
        statuses.append(ik.GetOutputPort("status").Eval(context).copy())
    return ik, ik.GetOutputPort("desired_state").Eval(context), np.array(statuses)


def test_diff_ik_converges_to_a_nearby_pose(arm):
    X0 = arm.end_effector_pose(HOME_POSITIONS)
    target_q = multiply(exp_map(np.array([0.0, 0.2, 0.1])), _quaternion(X0))
    pose = np.r_[X0.translation() + np.array([0.02, -0.03, 0.02]), target_q]
    _, state, statuses = _run_ik(arm, pose, 60)
    X = arm.end_effector_pose(state[:7])
    np.testing.assert_allclose(X.translation(), pose[:3], atol=1e-6)
    assert angle_between(_quaternion(X), target_q) < 1e-6
    assert statuses[-1, 0] == FOLLOWING  # (the joints may still move in the null space)


def test_diff_ik_out_of_reach_reports_and_respects_limits(arm):
    pose = np.r_[[1.5, 0.0, 0.5], TOOL_ORIENTATION]  # 1.5 m away: out of reach
    _, state, statuses = _run_ik(arm, pose, 200)
    assert np.all(np.isfinite(state))
    assert np.all(np.isfinite(statuses))
    assert statuses[-1, 0] != FOLLOWING
    assert statuses[-1, 1] > 0.5  # the position error it reports
    lo, hi = arm.position_limits[:, 0], arm.position_limits[:, 1]
    assert np.all(state[:7] >= lo)
    assert np.all(state[:7] <= hi)
    assert np.all(np.abs(state[7:]) <= arm.velocity_limits + 1e-9)


def test_diff_ik_holds_on_invalid_input(arm):
    pose = np.r_[[np.nan, 0.0, 0.5], TOOL_ORIENTATION]
    _, state, statuses = _run_ik(arm, pose, 3)
    np.testing.assert_array_equal(state, np.r_[HOME_POSITIONS, np.zeros(7)])
    assert statuses[-1, 0] == INVALID_INPUT
    with pytest.raises(ValueError, match="initial_positions must be 7 finite joint positions"):
        DifferentialIk(arm, dt=0.01, initial_positions=np.full(7, 5.0))
    with pytest.raises(ValueError, match=r"dt must be a finite number > 0 \(seconds\)"):
        DifferentialIk(arm, dt=0.0)


# -- small systems -------------------------------------------------------------------------------
def test_pose_command_maps_the_tangent_state():
    G = multiply(exp_map(np.array([0.1, -0.4, 0.3])), TOOL_ORIENTATION)
    system = PoseCommand(G)
    context = system.CreateDefaultContext()
    x = np.array([0.5, 0.1, 0.2, -0.1, 0.6, 0.0, 0.3, 1.0, -0.2, 0.0, 0.1, 0.0])
    system.GetInputPort("task_state").FixValue(context, x)
    pose = system.GetOutputPort("pose").Eval(context)
    np.testing.assert_array_equal(pose[:3], [0.5, 0.2, 0.6])
    assert angle_between(pose[3:], from_tangent(np.array([0.3, -0.2, 0.1]), G)) < 1e-12
    with pytest.raises(ValueError, match="goal_orientation"):
        system.set_goal_orientation(context, np.zeros(4))


def test_feedforward_removes_the_gravity_sag():
    """Holding a posture: PD alone sags under gravity, PD + feed-forward does not."""
    errors = []
    for with_feedforward in (False, True):
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 2e-3)
        arm = add_panda(plant, scene_graph)
        from pydrake.systems.primitives import ConstantVectorSource

        desired = builder.AddSystem(ConstantVectorSource(np.r_[HOME_POSITIONS, np.zeros(7)]))
        builder.Connect(
            desired.get_output_port(), plant.get_desired_state_input_port(arm.model_instance)
        )
        if with_feedforward:
            ff = builder.AddSystem(JointFeedforward(arm, dt=0.01))
            builder.Connect(plant.get_state_output_port(), ff.GetInputPort("state"))
            builder.Connect(desired.get_output_port(), ff.GetInputPort("desired_state"))
            builder.Connect(
                ff.GetOutputPort("generalized_force"),
                plant.get_applied_generalized_force_input_port(),
            )
        diagram = builder.Build()
        simulator = Simulator(diagram)
        plant_context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
        plant.SetPositions(plant_context, HOME_POSITIONS)
        simulator.AdvanceTo(1.0)
        errors.append(np.abs(plant.GetPositions(plant_context) - HOME_POSITIONS).max())
    assert errors[0] > 0.01  # measured 0.03 rad without feed-forward
    assert errors[1] < 1e-4


def test_status_counter_and_obstacle_geometry():
    counter = StatusCounter(3, 2, dt=0.01)
    context = counter.CreateDefaultContext()
    for code in (0, 0, 2, 7, np.nan):
        counter.GetInputPort("status").FixValue(context, [code, 0.0])
        context.SetDiscreteState(counter.EvalUniquePeriodicDiscreteUpdate(context))
    np.testing.assert_array_equal(counter.counts(context), [2, 0, 1, 2])
    builder = DiagramBuilder()
    _, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    geometry = ObstacleGeometry(scene_graph, [([0.5, 0.0, 0.5], [0.1, 0.2, 0.3], [0, 0, 0.1])])
    gc = geometry.CreateDefaultContext()
    gc.SetTime(2.0)
    poses = geometry.GetOutputPort("geometry_pose").Eval(gc)
    (frame,) = poses.ids()
    np.testing.assert_allclose(poses.value(frame).translation(), [0.5, 0.0, 0.7])


# -- demonstrations ------------------------------------------------------------------------------
def test_arm_demonstrations_on_the_plane():
    demos = arm_demonstrations("Sshape", max_tilt=0.4, seed=3)
    assert not demos.ends_at_rest  # LASA ends in motion: preprocessing logs, does not warn
    P = np.vstack([d.positions for d in demos])
    np.testing.assert_array_equal(P[:, 0], PLANE_X)
    assert np.max(P.max(axis=0) - P.min(axis=0)) == pytest.approx(SHAPE_SIZE)
    for demo in demos:
        assert angle_between(demo.quaternions[-1], TOOL_ORIENTATION) < 1e-9
        assert 0.2 - 1e-9 <= angle_between(demo.quaternions[0], TOOL_ORIENTATION) <= 0.4 + 1e-9
    with pytest.raises(ValueError, match=r"max_tilt must be in \[0, π\) rad"):
        arm_demonstrations("Sshape", max_tilt=4.0)


# -- the diagram ---------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def primitives():
    from drake_dmp.diagrams.arm_reach import arm_primitives

    return arm_primitives("Sshape")


def test_short_run_reports_statuses_without_nan(primitives):
    from drake_dmp.diagrams.arm_reach import build_arm_diagram, scenario_obstacles
    from drake_dmp.diagrams.arm_runs import run_arm, start_poses

    ad = build_arm_diagram(primitives, obstacles=scenario_obstacles(primitives, "moving"))
    start = start_poses(primitives)[0]
    result = run_arm(ad, start, t_end=0.5)
    assert not result.has_nan
    assert sum(result.mpc_status_counts.values()) == 50
    assert sum(result.ik_status_counts.values()) == len(result.times)
    np.testing.assert_allclose(result.ee_positions[0], start.position, atol=1e-4)
    assert result.max_joint_limit_violation < 0
    assert result.min_obstacle_distance >= 0


def test_scenario_obstacles_error(primitives):
    from drake_dmp.diagrams.arm_reach import scenario_obstacles

    with pytest.raises(ValueError, match="obstacle must be one of"):
        scenario_obstacles(primitives, "wall")


def test_cli_list_and_errors(capsys):
    from drake_dmp.commands.cli import main

    assert main(["arm", "--list"]) == 0
    out = capsys.readouterr().out
    assert "far+5cm" in out
    assert "moving" in out
    for argv, message in [
        (["arm", "--start", "nowhere"], "unknown --start ['nowhere']"),
        (["arm", "--shape", "Circle"], "--shape: unknown LASA shape 'Circle'"),
    ]:
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 2
        assert message in capsys.readouterr().err


# -- the sweep (the targets) -------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("obstacle", ["none", "box"])
def test_sweep_eight_starts(primitives, obstacle):
    from drake_dmp.diagrams.arm_reach import build_arm_diagram, scenario_obstacles
    from drake_dmp.diagrams.arm_runs import run_arm, start_poses

    obstacles = scenario_obstacles(primitives, obstacle)
    ad = build_arm_diagram(primitives, obstacles=obstacles)
    starts = start_poses(primitives)
    assert len(starts) >= 8
    assert any(s.inside for s in starts)
    assert any(not s.inside for s in starts)
    for start in starts:
        r = run_arm(ad, start)
        assert not r.has_nan, start.name
        assert r.max_joint_limit_violation <= 1e-3, start.name
        if obstacle == "none":
            assert r.final_position_error <= 5e-3, (start.name, r.final_position_error)
            assert r.final_orientation_error_deg <= 2.0, start.name
            # the demonstrated path goes through the box used in the other case
            box = scenario_obstacles(primitives, "box")[0]
            assert min(box.signed_distance(p) for p in r.ee_positions) < 0, start.name
        else:
            assert r.final_position_error <= 1e-2, (start.name, r.final_position_error)
            assert r.min_obstacle_distance >= 0.0, (start.name, r.min_obstacle_distance)
        assert r.mpc_status_counts["other"] == 0


@pytest.mark.slow
def test_html_replay_shows_the_whole_arm(tmp_path, primitives):
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("chromium not installed (apt-get install -y chromium)")
    from pydrake.geometry import StartMeshcat

    from drake_dmp.diagrams.arm_reach import build_arm_diagram, scenario_obstacles
    from drake_dmp.diagrams.arm_runs import run_arm, start_poses, write_html
    from drake_dmp.hand.scene import BACKGROUND_COLOR

    ad = build_arm_diagram(
        primitives, obstacles=scenario_obstacles(primitives, "box"), meshcat=StartMeshcat()
    )
    run_arm(ad, start_poses(primitives)[0], t_end=0.3, record=True)
    html = tmp_path / "arm.html"
    write_html(ad, html)
    png = tmp_path / "shot.png"
    subprocess.run(
        [
            chromium, "--headless", "--no-sandbox", "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader", "--disable-background-networking",
            f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1200,900",
            "--virtual-time-budget=15000", f"--screenshot={png}", html.as_uri(),
        ],
        check=True, timeout=120, capture_output=True,
    )  # fmt: skip
    import matplotlib.image

    image = matplotlib.image.imread(png)[30:, :, :3]  # below Meshcat's "Open Controls" bar
    arm_pixels = np.abs(image - np.array(BACKGROUND_COLOR)).sum(axis=-1) > 0.15
    rows, cols = np.flatnonzero(arm_pixels.any(axis=1)), np.flatnonzero(arm_pixels.any(axis=0))
    # measured with the default camera (distance 1.0 m): 4.8 % of the pixels, 53 % of the height
    assert arm_pixels.mean() > 0.03, f"the arm covers {arm_pixels.mean():.1%} of the view"
    assert rows.max() - rows.min() > 0.35 * len(image), "the arm is framed too small"
    # fully in frame: nothing of it touches the image border
    h, w = arm_pixels.shape
    assert rows.min() > 0
    assert rows.max() < h - 1
    assert cols.min() > 0
    assert cols.max() < w - 1
