"""The Drake diagram's obstacle path keeps the core MPC's promises (issue 8).

``build_mpc_diagram`` gives its obstacles to the controller's core ``DmpMpc``: swept faces,
goal-aware face choice, the re-check of the solved plan, BLOCKED on the status port. The
paper's ``ObstacleConstraintExtractor`` path (``paper_extractor=True``) is the old
behaviour; on a seeded campaign scenario it clips an obstacle between samples by ~1 cm,
the default path does not.
"""

import numpy as np
import pytest

from drake_dmp.campaign import obstacle_trials as ot
from drake_dmp.campaign.config import Obstacle2dParams, trial_seed
from drake_dmp.campaign.geometry import PENETRATION_TOL, sample_depths, segment_depths
from drake_dmp.diagrams import obstacle_2d as o2
from drake_dmp.online.mpc import DmpMpc, MpcStatus
from drake_dmp.online.obstacles import Polytope
from drake_dmp.systems.status import STATUS_CODES

#: Trial 1 of the packaged obstacle_2d_10k campaign (seed 2026): three polygons, P = 10.
CLIPPING_TRIAL = trial_seed(2026, 1)


@pytest.fixture(scope="module")
def clipping_scenario():
    return ot.sample_scenario(Obstacle2dParams(), CLIPPING_TRIAL)


def _depths(scenario, **options):
    obstacles = scenario.polytopes()
    md = o2.build_mpc_diagram(
        o2.planar_primitives(), horizon=scenario.horizon, obstacles=obstacles,
        duration=1.0, **options,
    )  # fmt: skip
    run, _ = o2.simulate_mpc(md, scenario.start, t_end=1.5)
    at = max(sample_depths(ob, run.positions, run.times).max() for ob in obstacles)
    between = max(segment_depths(ob, run.positions, run.times).max() for ob in obstacles)
    return run, at, between


@pytest.mark.parametrize(
    "old", [{"paper_extractor": True}, {"swept": False, "recheck": False}, {"recheck": False}]
)
def test_old_paths_clip_between_samples(clipping_scenario, old):
    """The extractor (16), and the core without swept faces or re-check, clip (measured
    10.4, 10.4 and 11.1 mm; without the re-check a sample is 8.4 mm inside too)."""
    _, _, between = _depths(clipping_scenario, **old)
    assert between > 5e-3


def test_default_diagram_path_is_clear_between_samples(clipping_scenario):
    run, at, between = _depths(clipping_scenario)
    assert at <= PENETRATION_TOL
    assert between <= PENETRATION_TOL
    assert np.linalg.norm(run.positions[-1] - o2.planar_primitives().goal) < 1e-3
    assert np.all(run.status == STATUS_CODES[MpcStatus.SOLVED])


def test_diagram_equals_the_core_rollout(clipping_scenario):
    """Same obstacles, same options: the diagram's controller is the core step (bitwise
    here), so the promises of ``DmpMpc(obstacles=...)`` hold in the diagram."""
    sc = clipping_scenario
    run, _, _ = _depths(sc)
    x0 = np.column_stack([sc.start, np.zeros(2)])
    core = DmpMpc(
        o2.planar_primitives(), dt=o2.DT, horizon=sc.horizon, obstacles=sc.polytopes(),
        duration=1.0,
    ).run(x0, len(run.times) - 1)  # fmt: skip
    np.testing.assert_allclose(core.trajectory.positions, run.positions, rtol=0, atol=1e-12)


def test_blocking_wall_reports_blocked_on_the_status_port():
    """A wall across every path to the goal: the robot rests against it, status 5."""
    wall = Polytope.box([-0.35, -3.0], [-0.3, 3.0])
    md = o2.build_mpc_diagram(o2.planar_primitives(), horizon=5, obstacles=(wall,))
    run, _ = o2.simulate_mpc(md, [-0.85, 0.55], t_end=1.5)
    blocked = STATUS_CODES[MpcStatus.BLOCKED]
    assert run.status[-1] == blocked
    assert np.all(run.status[:60] == STATUS_CODES[MpcStatus.SOLVED])  # still moving
    assert np.all(wall.signed_distance(run.positions) >= 0.0)
    summary = o2.summary(o2.ScenarioResult("wall", md.mpc.primitives, md.mpc.goal, [run], [], 1.0))
    figures = summary["runs"][0]
    assert figures["fallback_steps"] == 0  # BLOCKED is not a fallback
    assert figures["blocked_steps"] == int(np.sum(run.status == blocked)) > 0


def test_obstacle_margin_validation():
    with pytest.raises(ValueError, match="obstacle_margin must be a finite number >= 0"):
        DmpMpc(o2.planar_primitives(), dt=o2.DT, horizon=3, obstacle_margin=-1.0)
