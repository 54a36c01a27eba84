import shutil
import subprocess

import numpy as np
import pytest

from drake_dmp.diagrams.grasp_runs import run_grasp, run_grasps
from drake_dmp.diagrams.grasping import GraspSettings
from drake_dmp.hand.banded_dmp import BandedDmp
from drake_dmp.hand.grasps import load_grasps
from drake_dmp.hand.primitives import learn_grasps
from drake_dmp.hand.scene import BACKGROUND_COLOR
from drake_dmp.online.references import ReferenceTable


@pytest.fixture(scope="module")
def library():
    return load_grasps()


@pytest.fixture(scope="module")
def learned(library):
    return learn_grasps(library=library)


def _check(result, library):
    assert result.final_joint_error_rad < 0.05
    assert result.max_joint_limit_violation_rad < 1e-3
    assert set(library.grasp(result.grasp).contact_fingers) <= set(result.fingers_in_contact)
    assert result.object_displacement_m < 0.02
    assert result.success, result.failures()  # the CLI's criteria agree with these


def _finish_times(result, fraction=0.05):
    """Time at which each moving DoF enters (for good) a band of 5 % of its motion.

    The band is centred on the goal and widened by the DoF's final residual (the squeeze
    increment of the contact fingers ends the motion slightly past the goal).
    """
    q, t = result.positions, result.times
    span = np.abs(q[0] - result.goal)
    residual = np.abs(q[-1] - result.goal)
    times = []
    for f in np.flatnonzero(span > 0.2):
        band = fraction * span[f] + residual[f]
        outside = np.flatnonzero(np.abs(q[:, f] - result.goal[f]) > band)
        times.append(t[min(outside[-1] + 1, len(t) - 1)] if len(outside) else t[0])
    return np.array(times)


@pytest.mark.parametrize("start", ["open", "closed"])
def test_inferior_pincer_reaches_grasp(library, learned, start):
    result = run_grasp("inferior_pincer", "large", start, primitives=learned["inferior_pincer"])
    _check(result, library)


@pytest.mark.parametrize("start", ["open", "closed"])
def test_joints_finish_together(learned, start):
    # The DMP part alone (no pre-grasp clearance or squeeze offsets on the joints).
    settings = GraspSettings(approach=False, squeeze_depth=0.0)
    result = run_grasp(
        "inferior_pincer", "large", start, primitives=learned["inferior_pincer"],
        settings=settings,
    )  # fmt: skip
    finish = _finish_times(result)
    assert len(finish) >= 3
    # common phase: every DoF settles within one window around the end of the motion τ
    assert np.all(finish > 0.4 * result.duration)
    assert np.all(finish < 1.2 * result.duration)
    assert np.ptp(finish) < 0.6 * result.duration


def test_pronated_start_converges(library, learned):
    result = run_grasp(
        "inferior_pincer", "large", "pronated", primitives=learned["inferior_pincer"]
    )
    _check(result, library)


def test_closed_loop_mode(library, learned):
    result = run_grasp(
        "inferior_pincer", "large", "closed", mode="closed-loop",
        primitives=learned["inferior_pincer"],
    )  # fmt: skip
    assert result.final_joint_error_rad < 0.05
    assert result.max_joint_limit_violation_rad < 1e-3


def test_banded_dmp_restarts_only_outside_the_band(learned):
    prim = learned["inferior_pincer"]
    dmp = BandedDmp(ReferenceTable(prim, dt=0.01, duration=prim.duration), band=0.1)
    context = dmp.CreateDefaultContext()
    F = dmp.n_dofs
    x = np.column_stack([np.linspace(-0.5, 0.5, F), np.full(F, 0.3)])
    dmp.set_state(context, x[:, 0] + prim.goal, x[:, 1])
    measured = x.copy()
    measured[0] = [-0.5 + 0.25, -1.0]  # DS 0.25 rad below the measurement
    measured[1, 0] += 0.05  # inside the band
    dmp.GetInputPort("measured").FixValue(context, measured.ravel())
    expected = x.copy()
    expected[0] = [measured[0, 0] - 0.1, 0.3]  # band edge, the DS's own velocity
    out = dmp.GetOutputPort("feedback_state").Eval(context).reshape(F, 2)
    np.testing.assert_allclose(out, expected, atol=1e-15)
    task = dmp.GetOutputPort("feedback_task_state").Eval(context).reshape(F, 2)
    np.testing.assert_allclose(task[:, 0], expected[:, 0] + prim.goal, atol=1e-12)
    with pytest.raises(ValueError, match="band must be >= 0 rad; got -1"):
        BandedDmp(ReferenceTable(prim, dt=0.01, duration=prim.duration), band=-1.0)
    with pytest.raises(ValueError, match="feedback_band must be >= 0 rad"):
        GraspSettings(feedback_band=float("nan"))


def test_banded_dmp_compares_with_the_filtered_measurement(learned):
    """The band acts on the measurement through q_f <- q_f + α (q_m - q_f), α = dt/(T+dt),
    starting at the DS's position; a sustained deviation moves the restart point by α of it
    per step, a deviation that the filter has not yet seen beyond the band leaves the DS."""
    from pydrake.systems.analysis import Simulator

    prim = learned["inferior_pincer"]
    table = ReferenceTable(prim, dt=0.01, duration=prim.duration)
    dmp = BandedDmp(table, band=0.1, filter_time=0.05)
    alpha = 0.01 / (0.05 + 0.01)
    F, D = dmp.n_dofs, dmp.n_demos
    simulator = Simulator(dmp)
    context = simulator.get_mutable_context()
    q0 = np.linspace(-0.5, 0.5, F)
    dmp.set_state(context, q0 + prim.goal)
    offset = np.zeros(F)
    offset[0], offset[1] = 0.9, 0.5  # held: beyond the band after one step / after several
    measured = np.column_stack([q0 + offset, np.zeros(F)])
    dmp.GetInputPort("measured").FixValue(context, measured.ravel())
    dmp.GetInputPort("weights").FixValue(context, np.full(F * D, 1.0 / D))
    dmp.GetInputPort("forcing").FixValue(context, np.zeros(F * D))
    lag = offset * (1 - alpha)  # the filter's lag behind the measurement, this step
    expected = q0 + offset - lag
    np.testing.assert_allclose(dmp.filtered_measurement(context), expected, atol=1e-15)
    out = dmp.feedback_state(context)
    assert out[0, 0] == pytest.approx(expected[0] - 0.1, abs=1e-15)  # 0.15 out: band's edge
    assert out[1, 0] == q0[1]  # 0.083 out: inside the band, the DS keeps its state
    for k in range(1, 4):
        simulator.AdvanceTo(k * 0.01 - 1e-12)  # the updates at t = 0 .. (k - 1) dt
        lag = offset * (1 - alpha) ** (k + 1)
        np.testing.assert_allclose(dmp.filtered_measurement(context), q0 + offset - lag)
    with pytest.raises(ValueError, match="filter_time must be a finite number >= 0 s; got -1"):
        BandedDmp(table, band=0.1, filter_time=-1.0)
    with pytest.raises(ValueError, match="feedback_filter_time must be a finite number >= 0"):
        GraspSettings(feedback_filter_time=float("inf"))


def test_closed_loop_feedback_engages(library, learned):
    # A band below the servo's peak lag (≈ 0.06 rad on this grasp): the feedback acts during
    # the motion and the grasp still succeeds.
    result = run_grasp(
        "small_diameter", "small", "closed", mode="closed-loop",
        primitives=learned["small_diameter"], settings=GraspSettings(feedback_band=0.05),
    )  # fmt: skip
    _check(result, library)
    lag = np.abs(result.desired - result.positions).max()
    assert lag > 0.05


def test_json_fields(learned):
    result = run_grasp("inferior_pincer", "small", "open", primitives=learned["inferior_pincer"])
    data = result.to_json_dict()
    for key in (
        "grasp", "object", "start", "final_joint_error_rad", "max_joint_limit_violation_rad",
        "fingers_in_contact", "object_displacement_m", "sim_seconds", "wall_seconds",
        "realtime_factor",
    ):  # fmt: skip
        assert key in data
    assert data["sim_seconds"] > 0
    assert data["realtime_factor"] > 0


def test_invalid_arguments(learned):
    with pytest.raises(ValueError, match="mode must be one of"):
        run_grasp("tripod", "large", "open", mode="sideways", primitives=learned["tripod"])
    with pytest.raises(ValueError, match="html needs a meshcat"):
        run_grasp("tripod", "large", "open", html="x.html", primitives=learned["tripod"])
    with pytest.raises(ValueError, match="generator must be one of"):
        GraspSettings(generator="magic")


@pytest.mark.slow
@pytest.mark.parametrize("grasp", sorted(load_grasps().names))
@pytest.mark.parametrize("obj", ["large", "small"])
def test_every_grasp_from_every_start(library, learned, grasp, obj):
    for result in run_grasps(grasp, obj, ["open", "closed", "pronated"], primitives=learned[grasp]):
        _check(result, library)


def _screenshot(chromium, html, png, profile, budget_ms):
    """Headless chromium after ``budget_ms`` of virtual time (= replay time, measured)."""
    subprocess.run(
        [
            chromium,
            "--headless",
            "--no-sandbox",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--disable-background-networking",
            f"--user-data-dir={profile}",
            "--window-size=1200,900",
            f"--virtual-time-budget={budget_ms}",
            f"--screenshot={png}",
            html.as_uri(),
        ],
        check=True,
        timeout=180,
        capture_output=True,
    )
    import matplotlib.image

    return matplotlib.image.imread(png)[..., :3]


def _classify(image):
    """Masks of the hand (bright, unsaturated), the cylinder (orange), the run markers."""
    differs = np.abs(image - np.array(BACKGROUND_COLOR)).sum(axis=-1) > 0.15
    top, bottom = image.max(axis=-1), image.min(axis=-1)
    saturation = (top - bottom) / np.maximum(top, 1e-6)
    hand = differs & (saturation < 0.12) & (top > 0.45)
    hand[:25, -300:] = False  # Meshcat's "Open Controls" bar (white text on black)
    cylinder = differs & (saturation > 0.55) & (image[..., 0] >= top - 1e-6)
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    marker = [  # RUN_COLORS[0] green, [1] blue (nothing else in the scene is either)
        differs & (g > r + 0.25) & (g > b + 0.25),
        differs & (b > r + 0.25) & (b > g + 0.1),
    ]
    return differs, hand, cylinder, marker


@pytest.mark.slow
def test_html_replay_frames_and_labels_every_run(tmp_path, learned):
    """The replay shows the whole hand at the start and end of each run, and which run plays."""
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("chromium not installed (apt-get install -y chromium)")
    from pydrake.geometry import StartMeshcat

    html = tmp_path / "replay.html"
    results = run_grasps(
        "tripod", "large", ["open", "closed"], meshcat=StartMeshcat(), html=html,
        primitives=learned["tripod"], settings=GraspSettings(settle_time=0.1),
    )  # fmt: skip
    segment = results[0].sim_seconds
    moments = {  # run -> (start, end) replay times, s
        0: (0.3, segment - 0.2),
        1: (segment + 0.3, 2 * segment + 1.0),
    }
    for run, times in moments.items():
        for when, t in zip(("start", "end"), times, strict=True):
            what = f"run {run + 1} {when}"
            # Chromium's virtual time reaches the replay late when the machine is loaded (the
            # 7 MB page loads in real time): a frame may show a neighbouring moment. A real
            # regression (hand cut off, marker gone) fails every attempt; timing noise does not.
            problems = []
            for attempt in range(3):
                shot = tmp_path / f"run{run}_{when}_{attempt}.png"
                image = _screenshot(chromium, html, shot, tmp_path / "profile", int(1e3 * t))
                problems = _frame_problems(what, run, *_classify(image)[1:])
                if not problems:
                    break
            assert not problems, problems


def _frame_problems(what, run, hand, cylinder, marker) -> list[str]:
    """What is wrong with one frame of run ``run`` (empty: the frame is right)."""
    problems = []
    if hand.mean() <= 0.05:
        problems.append(f"{what}: hand covers {hand.mean():.1%} of the view")
    if cylinder.mean() <= 0.01:
        problems.append(f"{what}: cylinder {cylinder.mean():.1%}")
    # fully inside the frame: no hand pixel within 3 px of any border
    edge = np.zeros_like(hand)
    edge[:3], edge[-3:], edge[:, :3], edge[:, -3:] = True, True, True, True
    if (hand & edge).any():
        problems.append(f"{what}: the hand touches the frame's border")
    # the marker of this run (1 green ball, 2 blue balls), not the other one's
    if marker[run].sum() <= 20:
        problems.append(f"{what}: run marker missing")
    if marker[1 - run].sum() >= 5:
        problems.append(f"{what}: the other run's marker shows")
    return problems


def test_runs_in_sequence_log_their_own_motion(library, learned):
    results = run_grasps(
        "inferior_pincer", "large", ["open", "closed"], primitives=learned["inferior_pincer"]
    )
    for result in results:  # the first logged sample is the run's own start, not the last end
        start = library.start(result.start)
        assert np.abs(result.positions[0] - start).max() < 0.01


@pytest.mark.slow
@pytest.mark.parametrize("grasp", sorted(load_grasps().names))
@pytest.mark.parametrize("obj", ["large", "small"])
def test_every_grasp_closed_loop(library, learned, grasp, obj):
    for result in run_grasps(
        grasp, obj, ["open", "closed"], mode="closed-loop", primitives=learned[grasp]
    ):
        _check(result, library)


@pytest.mark.parametrize("mode", ["open-loop", "closed-loop"])
def test_recovers_from_a_push(library, learned, mode):
    """A finger joint knocked 0.4 rad off mid-motion still ends at the grasp."""
    from pydrake.systems.analysis import Simulator

    from drake_dmp.diagrams.grasping import build_grasp_diagram
    from drake_dmp.hand.names import CONTROLLED_DOF_NAMES

    settings = GraspSettings()
    gd = build_grasp_diagram(
        learned["tripod"], "tripod", "large", mode=mode, library=library, settings=settings
    )
    context = gd.diagram.CreateDefaultContext()
    gd.initialize(context, library.start("open"))
    simulator = Simulator(gd.diagram, context)
    simulator.Initialize()
    simulator.AdvanceTo(0.3)
    plant_context = gd.plant.GetMyMutableContextFromRoot(context)
    instance = gd.hand.model_instance
    q = gd.hand.to_controlled(gd.plant.GetPositions(plant_context, instance))
    f = CONTROLLED_DOF_NAMES.index("MFJ2")
    q[f] -= 0.4
    gd.plant.SetPositions(plant_context, instance, gd.hand.to_positions(q))
    simulator.AdvanceTo(gd.references.duration * settings.motion_phase + settings.settle_time)
    q_end = gd.hand.to_controlled(gd.plant.GetPositions(plant_context, instance))
    assert np.abs(q_end - gd.goal).max() < 0.05
    # The command right after the push: the band compares the DS with the filtered
    # measurement (GraspSettings.feedback_filter_time), so the servo's rebound, which
    # overshoots the band for a few tens of ms, does not drag the command along. Measured
    # per 10 ms sample of the commanded MFJ2: open loop 0.008 rad; closed loop 0.008 rad
    # (0.118 on the raw measurement, 0.185 when the restart also took the measured
    # velocity); the command's largest velocity 0.83 rad/s (12.0 raw).
    log = gd.desired_log.FindLog(context)
    t, q_cmd = log.sample_times(), log.data()[f]
    after = (t >= 0.3 - 1e-9) & (t <= 0.4)
    jump = np.abs(np.diff(q_cmd[after])).max()
    assert jump < 0.02, f"commanded jump {jump:.3f} rad"
