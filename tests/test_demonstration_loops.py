"""Compiled preprocessing loops (drake_dmp.demonstrations.loops) against their numpy twins."""

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from drake_dmp.compiled import numba_enabled
from drake_dmp.demonstrations import preprocessing, resampling
from drake_dmp.demonstrations.loops import hermite_loops


def test_spline_values_equal_scipy_cubic_spline_bit_for_bit(kernel_run, monkeypatch):
    monkeypatch.setattr(resampling, "compiled", lambda fn, *a: kernel_run(fn))
    rng = np.random.default_rng(0)
    for T in (4, 5, 7, 60, 1000):
        for spacing in ("uniform", "random", "wild"):
            steps = {
                "uniform": np.full(T, 0.01),
                "random": rng.uniform(0.05, 1.0, T),
                "wild": 10.0 ** rng.uniform(-3, 3, T),  # may need dgtsv's row interchanges
            }[spacing]
            x = np.cumsum(steps)
            y = np.cumsum(rng.standard_normal((T, 3)), axis=0) * rng.uniform(0.01, 100)
            query = np.sort(rng.uniform(x[0], x[-1], 100))
            query[0], query[-1] = x[0], x[-1]
            query[1] = x[1]  # a knot: the interval on its right
            ref = CubicSpline(x, y, axis=0)(query)
            np.testing.assert_array_equal(resampling._spline_values(x, y, query), ref)


def test_spline_values_of_short_records_use_scipy(monkeypatch):
    monkeypatch.setattr(resampling, "compiled", lambda *a, **k: pytest.fail("no kernel"))
    x = np.array([0.0, 0.5, 1.0])
    y = np.array([[0.0], [1.0], [0.0]])
    np.testing.assert_allclose(
        resampling._spline_values(x, y, np.array([0.25])), [[0.75]], atol=1e-15
    )  # the parabola through the three points


def test_hermite_loops_equal_the_numpy_interpolant(kernel_run):
    loops = kernel_run(hermite_loops)
    rng = np.random.default_rng(1)
    for T in (2, 3, 50, 700):
        x = np.cumsum(rng.uniform(0.05, 1.0, T))
        y, dydx = rng.standard_normal((2, T, 4))
        query = np.sort(rng.uniform(x[0], x[-1], 100))
        query[0], query[-1] = x[0], x[-1]
        ref = resampling._hermite(x, y, dydx, query)
        np.testing.assert_array_equal(resampling._hermite(x, y, dydx, query, loops), ref)


def test_noise_level_and_uniformity_loops_equal_the_numpy_twins(kernel_run, monkeypatch):
    from drake_dmp.demonstrations import window_choice
    from drake_dmp.demonstrations.loops import is_uniform_loops, noise_level_loops

    rng = np.random.default_rng(2)
    for trial in range(20):
        T = int(rng.integers(5, 400))
        t = np.linspace(0.0, 2.0, T)
        if trial % 4 == 1:
            t = np.cumsum(rng.uniform(0.5, 1.5, T))  # not uniform
        q = np.cumsum(rng.standard_normal((T, 2)), axis=0) * 0.01
        q[: T // 3] = q[T // 3]  # held rest: left out of the estimate
        if trial % 5 == 2:
            q[:] = 1.0  # no motion at all: zero
        fast_noise, fast_uniform = kernel_run(noise_level_loops), kernel_run(is_uniform_loops)
        monkeypatch.setattr(preprocessing, "compiled", lambda fn, *a, f=fast_noise: f)
        monkeypatch.setattr(window_choice, "compiled", lambda fn, *a, f=fast_uniform: f)
        ours = preprocessing.estimate_noise(t, q)
        uniform = window_choice._is_uniform(t)
        monkeypatch.setattr(preprocessing, "compiled", lambda *a, **k: None)
        monkeypatch.setattr(window_choice, "compiled", lambda *a, **k: None)
        np.testing.assert_array_equal(ours, preprocessing.estimate_noise(t, q))
        assert uniform == window_choice._is_uniform(t) == (trial % 4 != 1)


def test_stage_times_are_collected_only_inside_the_context():
    import time

    from drake_dmp.demonstrations.lasa import load_lasa
    from drake_dmp.demonstrations.stages import STAGES, add, stage_times

    raw = load_lasa("Angle")
    add("resample", 1.0)  # outside: nothing to add to, no error
    with stage_times() as seconds:
        t0 = time.perf_counter()
        raw.preprocess()
        wall = time.perf_counter() - t0
    assert set(seconds) == set(STAGES)
    assert all(v > 0 for v in seconds.values())
    assert sum(seconds.values()) <= wall
    with stage_times() as again:
        pass
    assert all(v == 0 for v in again.values())


@pytest.mark.skipif(not numba_enabled(), reason="numba not installed or DRAKE_DMP_NUMBA=0")
def test_preprocessing_with_the_kernels_equals_the_numpy_path_bit_for_bit(monkeypatch):
    """Same windows, segments and resampled arrays: the kernels change only the time."""
    from drake_dmp.demonstrations import window_choice
    from drake_dmp.demonstrations.lasa import load_lasa
    from drake_dmp.demonstrations.synthetic import with_rest, with_white_noise

    raw = load_lasa("WShape")
    sets = [raw, with_white_noise(raw, 0.01), with_rest(load_lasa("JShape"), 1.0, 1.5)]
    fast = [s.preprocess() for s in sets]
    for module in (preprocessing, resampling, window_choice):
        monkeypatch.setattr(module, "compiled", lambda *a, **k: None)
    for s, f in zip(sets, fast, strict=True):
        ref = s.preprocess()
        for name in ("positions", "velocities", "accelerations", "durations", "goals"):
            np.testing.assert_array_equal(getattr(f, name), getattr(ref, name), err_msg=name)
