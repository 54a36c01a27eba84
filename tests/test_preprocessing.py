import numpy as np
import pytest
from scipy.signal import savgol_filter

from drake_dmp.demonstrations.preprocessing import (
    default_window_length,
    find_motion_segment,
    resample_segment,
    smooth_and_differentiate,
)


@pytest.mark.parametrize(("n", "expected"), [(30, 5), (101, 5), (1000, 21), (6, 5), (4, 3)])
def test_default_window_length(n, expected):
    assert default_window_length(n) == expected


def test_savgol_matches_scipy_and_is_exact_on_cubics():
    t = np.linspace(0.0, 2.0, 51)
    q = np.column_stack([t**3 - t, 2 * t**2])
    qs, v, a = smooth_and_differentiate(t, q, window_length=7)
    np.testing.assert_allclose(qs, q, atol=1e-12)
    np.testing.assert_allclose(v, np.column_stack([3 * t**2 - 1, 4 * t]), atol=1e-10)
    np.testing.assert_allclose(a, np.column_stack([6 * t, 4 + 0 * t]), atol=1e-9)
    ref = savgol_filter(q, 7, 3, deriv=1, delta=t[1] - t[0], axis=0)
    np.testing.assert_allclose(v, ref, atol=1e-12)


def test_spline_and_none_on_cubic():
    t = np.linspace(0.0, 1.0, 41)
    q = (t**3)[:, None]
    _, v, _ = smooth_and_differentiate(t, q, smoothing="none")
    np.testing.assert_allclose(v[:, 0], 3 * t**2, atol=2e-3)  # O(h^2) differences
    _, v, a = smooth_and_differentiate(t, q, smoothing="spline", spline_lambda=1e-12)
    # Natural end conditions (zero second derivative) bias the last few samples.
    np.testing.assert_allclose(v[:-4, 0], 3 * t[:-4] ** 2, atol=2e-3)
    assert abs(a[-1, 0]) < 1e-6
    with pytest.raises(ValueError, match="smoothing='spline' needs at least 5 samples; got 4"):
        smooth_and_differentiate(t[:4], q[:4], smoothing="spline")


def test_find_motion_segment_cuts_at_rest():
    speed = np.r_[np.zeros(10), np.sin(np.linspace(0, np.pi, 21)), np.zeros(10)]
    seg = find_motion_segment(np.column_stack([speed, 0.001 * speed]), threshold=0.05)
    assert (seg.start, seg.stop) == (10, 30)  # the zero-speed samples bounding the motion
    assert seg.starts_at_rest
    assert seg.ends_at_rest
    assert find_motion_segment(np.zeros((5, 2)), threshold=0.05) is None


def test_find_motion_segment_flags_motion_at_end():
    speed = np.r_[np.zeros(5), np.linspace(0, 1, 10)]
    seg = find_motion_segment(speed[:, None], threshold=0.02)
    assert seg.stop == 14
    assert not seg.ends_at_rest
    assert seg.stop_speed_ratio == 1.0


def test_resample_segment_is_exact_on_cubics_and_scales_derivatives():
    t = np.linspace(1.0, 3.0, 9)  # duration 2 s, any origin
    q = ((t - 1) ** 3)[:, None]
    v = (3 * (t - 1) ** 2)[:, None]
    a = (6 * (t - 1))[:, None]
    qm, vm, am = resample_segment(t, q, v, a, 11)
    tbar = np.linspace(0, 1, 11)
    np.testing.assert_allclose(qm[:, 0], (2 * tbar) ** 3, atol=1e-12)
    np.testing.assert_allclose(vm[:, 0], 3 * (2 * tbar) ** 2 * 2, atol=1e-12)
    np.testing.assert_allclose(am[:, 0], 6 * (2 * tbar) * 4, atol=1e-12)
