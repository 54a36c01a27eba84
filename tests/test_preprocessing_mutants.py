"""demonstrations.preprocessing options the other tests left open (sampled mutation run).

The oracles: a minimum-jerk motion is a quintic in time, which a Savitzky-Golay filter of
order 5 reproduces exactly with its derivatives (interior and "interp" edges alike), and
``scipy.signal.savgol_filter`` for a given window.
"""

import numpy as np
import pytest
from scipy.signal import savgol_filter

from drake_dmp.demonstrations.preprocessing import (
    default_window_length,
    smooth_and_differentiate,
    smooth_and_segment,
)
from drake_dmp.demonstrations.recordings import Demonstration, DemonstrationSet
from drake_dmp.demonstrations.synthetic import minimum_jerk_set, with_rest


def _quintic(n_samples):
    demos = minimum_jerk_set(
        [[0.0, 1.0]], [1.0, -0.5], duration=1.5, n_samples=n_samples, include_derivatives=True
    )
    return demos[0]


@pytest.mark.parametrize("smoothing", ["auto", "savgol"])
def test_order_five_on_a_short_quintic_is_exact(smoothing):
    """100 samples, polyorder 5: the windows (2 % of the samples is 2) are at least 7, and
    positions, velocities and accelerations are the quintic's."""
    demo = _quintic(100)
    out = smooth_and_segment(demo.times, demo.positions, smoothing=smoothing, polyorder=5)
    assert out.window_length >= 7
    scale = np.abs(demo.accelerations).max()
    np.testing.assert_allclose(out.positions, demo.positions, atol=1e-9)
    np.testing.assert_allclose(out.velocities, demo.velocities, atol=1e-8 * scale)
    np.testing.assert_allclose(out.accelerations, demo.accelerations, atol=1e-7 * scale)


def test_a_given_window_is_the_window_used():
    """``window_length=31`` on a noisy record: that window, not a GCV choice, and the
    smoothing is SciPy's Savitzky-Golay filter with it."""
    demo = _quintic(400)
    rng = np.random.default_rng(5)
    noisy = demo.positions + rng.normal(0, 0.01, demo.positions.shape)
    out = smooth_and_segment(demo.times, noisy, window_length=31)
    assert out.window_length == 31
    np.testing.assert_allclose(out.positions, savgol_filter(noisy, 31, 3, axis=0), atol=1e-12)


def test_savgol_without_a_window_is_not_changed_by_rest_padding():
    """``smoothing="savgol"``: the default window of the motion's own samples, so 1 s of
    rest at each end changes neither the window nor the motion's length (to 2 samples)."""
    demos = minimum_jerk_set([[0.0, 1.0]], [1.0, -0.5], duration=1.5, n_samples=600)
    padded = with_rest(demos, 1.0, 1.0)[0]
    a = smooth_and_segment(demos[0].times, demos[0].positions, smoothing="savgol")
    b = smooth_and_segment(padded.times, padded.positions, smoothing="savgol")
    assert a.window_length == b.window_length
    assert b.segment.stop - b.segment.start == pytest.approx(
        a.segment.stop - a.segment.start, abs=2
    )
    assert len(padded.times) > 1.5 * len(demos[0].times)


def test_a_loop_back_to_the_start_says_what_was_expected():
    """A record that returns to its start: the error names the DoF and what a
    demonstration must do (the project's error rule), in full."""
    t = np.linspace(0, 1, 50)
    loop = np.column_stack([np.sin(np.pi * t) ** 2, np.sin(2 * np.pi * t) ** 2])
    demos = DemonstrationSet([Demonstration(t, loop)], dof_names=("x", "y"))
    with pytest.raises(
        ValueError,
        match=r"^demonstration 0: start equals goal in every DoF \('x', 'y'\) within 1e-9 of the"
        r" position scale; expected at least one DoF to move from its start to its goal$",
    ):
        demos.preprocess()


def test_jittered_timestamps_on_a_cubic_are_exact():
    """Non-uniform times (a logger's jitter): the record is splined onto a uniform grid,
    filtered and splined back; on a cubic every step is exact."""
    rng = np.random.default_rng(8)
    t = np.linspace(0.0, 2.0, 120) + rng.uniform(-3e-3, 3e-3, 120) * np.r_[0, np.ones(118), 0]
    q = np.column_stack([t**3 - 2 * t, 0.5 * t**2])
    v = np.column_stack([3 * t**2 - 2, t])
    a = np.column_stack([6 * t, np.ones_like(t)])
    qs, vs, acc = smooth_and_differentiate(t, q, smoothing="savgol", window_length=11)
    np.testing.assert_allclose(qs, q, atol=1e-9)
    np.testing.assert_allclose(vs, v, atol=1e-8)
    np.testing.assert_allclose(acc, a, atol=1e-6)


def test_auto_smoothing_of_a_whole_record_takes_the_gcv_window():
    """``smooth_and_differentiate(smoothing="auto")``: SciPy's filter with the window GCV
    (by its definition) picks over the whole record; ``"savgol"``: the default window."""
    from test_preprocessing import _gcv_by_definition, _mixed_records

    t, q, _ = _mixed_records()[1]
    w = _gcv_by_definition(t, q, (0, len(t) - 1))
    assert w != default_window_length(len(t))
    smoothed, _, _ = smooth_and_differentiate(t, q, smoothing="auto")
    np.testing.assert_allclose(smoothed, savgol_filter(q, w, 3, axis=0), atol=1e-12)
    smoothed, _, _ = smooth_and_differentiate(t, q, smoothing="savgol")
    w0 = default_window_length(len(t))
    np.testing.assert_allclose(smoothed, savgol_filter(q, w0, 3, axis=0), atol=1e-12)


def test_given_integer_derivatives_come_back_as_floats():
    """Measured velocities and accelerations in integer counts: used as they are, as floats."""
    t = np.linspace(0.0, 1.0, 30)
    q = np.column_stack([t, t**2])
    v = np.ones((30, 2), dtype=int)
    a = np.zeros((30, 2), dtype=int)
    _, vs, acc = smooth_and_differentiate(t, q, velocities=v, accelerations=a, window_length=7)
    assert vs.dtype == acc.dtype == np.float64
    np.testing.assert_array_equal(vs, v)
    np.testing.assert_array_equal(acc, a)
