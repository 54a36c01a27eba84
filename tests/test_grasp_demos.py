import warnings

import numpy as np
import pytest

from drake_dmp.hand.demonstrations import (
    DEMO_ORDER,
    GloveConfig,
    all_grasp_demonstrations,
    controlled_limits,
    grasp_demonstrations,
    preprocess_grasp_demos,
)
from drake_dmp.hand.grasps import load_grasps
from drake_dmp.hand.primitives import learn_grasps


@pytest.fixture(scope="module")
def library():
    return load_grasps()


def test_four_recordings_at_glove_rate_within_limits(library):
    demos = grasp_demonstrations("tripod", library=library)
    assert demos.n_demos == 4
    assert demos.n_dofs == 20
    lower, upper = controlled_limits()
    g = library.grasp("tripod")
    for (obj, start), demo in zip(DEMO_ORDER, demos, strict=True):
        np.testing.assert_allclose(np.diff(demo.times), 1 / 30, rtol=1e-9)
        assert np.all(demo.positions >= lower - 1e-12)
        assert np.all(demo.positions <= upper + 1e-12)
        # ends at the grasp's final configuration on that object (up to the sensor noise)
        np.testing.assert_allclose(demo.positions[-5:].mean(0), g.final(obj), atol=0.003)
        np.testing.assert_allclose(demo.positions[:3].mean(0), library.start(start), atol=0.06)


def test_closed_start_opens_before_closing(library):
    demos = grasp_demonstrations("tripod", library=library, config=GloveConfig(noise_std=0.0))
    f = demos.dof_names.index("MFJ2")
    closed = demos[0].positions[:, f]  # large / closed
    # the MCP first opens (decreases below both ends) and then closes to the final value
    assert closed.min() < min(closed[0], closed[-1]) - 0.2


def test_seeded_and_deterministic(library):
    a = grasp_demonstrations("lateral", library=library, seed=3)
    b = grasp_demonstrations("lateral", library=library, seed=3)
    c = grasp_demonstrations("lateral", library=library, seed=4)
    np.testing.assert_array_equal(a[1].positions, b[1].positions)
    assert not np.array_equal(a[1].positions, c[1].positions)


def test_preprocessing_segments_without_warnings(library):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        processed = all_grasp_demonstrations(library=library)
    assert len(processed) == 9
    for p in processed.values():
        assert p.positions.shape == (20, 4, 100)
        np.testing.assert_allclose(p.positions[..., -1], 0.0)
        # the rest before and after is cut: segments are shorter than the recordings
        assert np.all(p.durations < 2.2)
        assert np.all(p.durations > 0.8)


def test_glove_config_validation():
    with pytest.raises(ValueError, match="sample_rate must be > 0"):
        GloveConfig(sample_rate=0.0)
    with pytest.raises(ValueError, match="preshape_time must be in"):
        GloveConfig(preshape_time=1.5)
    with pytest.raises(ValueError, match="object must be one of"):
        GloveConfig().aperture("huge")


def test_unknown_grasp(library):
    with pytest.raises(ValueError, match="unknown grasp"):
        grasp_demonstrations("fist", library=library)


def test_learning_reproduces_and_caches(library, tmp_path):
    first = learn_grasps(["tripod", "lateral"], library=library, cache_dir=tmp_path)
    assert not first.from_cache
    assert first.n_problems == 40
    again = learn_grasps(["tripod", "lateral"], library=library, cache_dir=tmp_path)
    assert again.from_cache
    assert again.key == first.key
    np.testing.assert_array_equal(again["tripod"].weights, first["tripod"].weights)
    other = learn_grasps(["tripod", "lateral"], library=library, cache_dir=tmp_path, seed=1)
    assert other.key != first.key
    p = first.demonstrations["tripod"]
    prims = first["tripod"]
    extent = np.ptp(np.concatenate(p.raw_positions), axis=0).max()
    for d in range(4):
        traj = prims.reproduce(d, times=p.raw_times[d])
        assert np.abs(traj.positions - p.raw_positions[d]).max() < 0.1 * extent


def test_preprocess_uses_config(library):
    demos = grasp_demonstrations("tripod", library=library)
    assert preprocess_grasp_demos(demos, GloveConfig(n_samples=50)).n_samples == 50
