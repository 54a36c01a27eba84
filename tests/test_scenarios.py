"""The one random 2-D scenario generator (campaigns and stress runs) keeps its promises."""

import numpy as np
import pytest

from drake_dmp.campaign.config import Obstacle2dParams, trial_seed
from drake_dmp.online.mpc.scenarios import (
    N_FAMILIES,
    STRESS_PARAMS,
    ScenarioParams,
    family_paths,
    family_primitives,
    sample_scenario,
)
from drake_dmp.online.mpc.stress import random_scenario
from drake_dmp.online.obstacles import Polytope, segment_depths


def _check(params, sc):
    lo, hi = params.n_obstacles
    assert lo <= len(sc.polygons) <= hi
    assert params.horizon[0] <= sc.horizon <= params.horizon[1]
    goal = family_primitives(sc.family).goal
    r = np.linalg.norm(sc.start - goal)
    assert params.start_radius[0] - 1e-12 <= r <= params.start_radius[1] + 1e-12
    speed = np.linalg.norm(sc.start_velocity)
    assert params.start_speed[0] - 1e-12 <= speed <= params.start_speed[1] + 1e-12
    for ob in sc.polytopes():
        # the start is start_clearance outside at t = 0, the goal goal_clearance outside all run
        assert np.max(ob.face_residuals(sc.start)) >= params.start_clearance - 1e-12
        grown = Polytope(ob.normals, ob.offsets + params.goal_clearance, ob.velocity)
        depth = segment_depths(grown, np.array([goal, goal]), np.array([0.0, sc.t_end]))
        assert depth[0] <= 1e-12


@pytest.mark.parametrize("params", [ScenarioParams(), STRESS_PARAMS], ids=["campaign", "stress"])
def test_scenarios_respect_their_distribution(params):
    scenarios = [sample_scenario(params, seed) for seed in range(40)]
    for sc in scenarios:
        _check(params, sc)
    families = {sc.family for sc in scenarios}
    moving_starts = sum(np.any(sc.start_velocity != 0) for sc in scenarios)
    if params is STRESS_PARAMS:
        assert len(families) > 4
        assert moving_starts == len(scenarios)
        assert len({sc.duration for sc in scenarios}) == len(scenarios)
        for sc in scenarios:
            assert sc.t_end == pytest.approx(round(1.5 * sc.duration + 0.5, 2))
        heights = []  # of the triangles over their longest edge: slivers are <= 0.01 high
        for v in (v for sc in scenarios for v, _ in sc.polygons if len(v) == 3):
            e = np.roll(v, -1, axis=0) - v
            area = 0.5 * abs(e[0, 0] * e[1, 1] - e[0, 1] * e[1, 0])
            heights.append(2 * area / np.linalg.norm(e, axis=1).max())
        assert min(heights) <= 0.01
    else:
        assert families == {0}
        assert moving_starts == 0
        assert {(sc.duration, sc.t_end) for sc in scenarios} == {(1.0, 1.5)}


def test_moving_polygons_reach_the_path_when_the_demonstration_does():
    """A moving polygon's centre (of its hull points) is on a demonstration's path, within
    the jitter, at the time that demonstration gets there."""
    params = ScenarioParams(moving_probability=1.0)
    paths, _ = family_paths(0)
    times = np.arange(paths.shape[1]) * 0.01
    for seed in range(10):
        for vertices, velocity in sample_scenario(params, seed).polygons:
            assert np.linalg.norm(velocity) > 0
            best = np.inf
            for k, t in enumerate(times):
                c = (vertices + t * velocity).mean(axis=0)
                best = min(best, np.min(np.linalg.norm(paths[:, k] - c, axis=1)))
            assert best < params.center_jitter + params.radius[1]


def test_campaign_and_stress_draw_from_the_same_generator():
    seed = trial_seed(2026, 3)
    a = sample_scenario(Obstacle2dParams(), seed)
    b = sample_scenario(ScenarioParams(), seed)  # the campaign keys beyond it do not draw
    np.testing.assert_array_equal(a.start, b.start)
    assert a.to_json() == b.to_json()
    c, d = random_scenario(7), sample_scenario(STRESS_PARAMS, 7)
    np.testing.assert_array_equal(c.start_state, d.start_state)
    assert c.to_json() == d.to_json()
    assert c.family in range(N_FAMILIES)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"families": 0}, r"families must be in \[1, 8\]; got 0"),
        ({"sliver_probability": 1.5}, r"sliver_probability must be in \[0, 1\]; got 1.5"),
        ({"start_speed": (-1.0, 1.0)}, r"start_speed must be >= 0; got \(-1.0, 1.0\)"),
        ({"duration_range": (0.0, 1.0)}, r"duration_range must be > 0; got \(0.0, 1.0\)"),
        ({"n_obstacles": (0, 2)}, r"n_obstacles must be >= 1; got \(0, 2\)"),
    ],
)
def test_scenario_params_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ScenarioParams(**kwargs)


def test_campaign_params_errors_name_the_section():
    with pytest.raises(ValueError, match=r"campaign config: obstacle_2d.families must be in"):
        Obstacle2dParams(families=9)
    with pytest.raises(ValueError, match="seed must be a non-negative integer"):
        sample_scenario(ScenarioParams(), -3)
