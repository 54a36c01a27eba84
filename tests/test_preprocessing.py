import numpy as np
import pytest
from scipy.signal import savgol_filter

from drake_dmp.bench.noise import reproduction_rms
from drake_dmp.demonstrations.lasa import load_lasa
from drake_dmp.demonstrations.preprocessing import (
    default_window_length,
    find_motion_segment,
    resample_segment,
    select_window_length,
    smooth_and_differentiate,
    smooth_and_segment,
    smooth_and_segment_many,
)
from drake_dmp.demonstrations.recordings import Demonstration, DemonstrationSet
from drake_dmp.demonstrations.synthetic import minimum_jerk_set, with_rest, with_white_noise
from drake_dmp.demonstrations.window_choice import select_window_lengths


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


# --- Noise-adaptive smoothing and rest-independent segmentation (issue 9) -------------


def test_gcv_window_stays_at_the_floor_on_clean_lasa_and_grows_with_noise():
    clean = load_lasa("Sshape")
    windows = {}
    for level in (0.0, 0.01, 0.05):
        demos = with_white_noise(clean, level) if level else clean
        windows[level] = [smooth_and_segment(d.times, d.positions).window_length for d in demos]
    # Clean: the fixed default (2 % of the 1000 motion samples), so nothing changes.
    assert windows[0.0] == [default_window_length(1000)] * 7
    assert min(windows[0.01]) > 2 * windows[0.0][0]
    assert np.median(windows[0.05]) > np.median(windows[0.01])


@pytest.mark.parametrize("shape", ["Sshape", "Angle"])
def test_noisy_lasa_reproduces_within_3_percent_of_the_clean_result(shape):
    # Measured excess over the clean RMS (% of the range) at 1/2/5 % noise: Sshape
    # 0.79/0.92/1.42, Angle 0.32/0.42/0.18 (the fixed 2 % window: 6.6/15/36, 9.4/20/48).
    clean = load_lasa(shape)
    reference = reproduction_rms(clean, clean)
    for level in (0.01, 0.05):
        assert reproduction_rms(clean, with_white_noise(clean, level)) <= reference + 0.03


def test_noisy_synthetic_rest_to_rest_reproduces_within_3_percent():
    # Measured excess at 1/2/5 % noise: 0.08/0.18/0.43 % of the range.
    clean = minimum_jerk_set(
        [[0.0, 1.0], [0.3, 0.8], [-0.2, 1.2]],
        [1.0, 0.0],
        duration=[1.0, 1.5, 2.0],
        n_samples=500,
        via_points=[[0.8, 0.9]],
    )
    reference = reproduction_rms(clean, clean)
    assert reproduction_rms(clean, with_white_noise(clean, 0.05)) <= reference + 0.03


# Measured max change: Angle 0.1 %, GShape 0.6 %, WShape 1.0 %, Sshape 1.1 % (one demonstration
# whose speed dips below the threshold just after it starts); before: 1.5-3.4 %.
@pytest.mark.parametrize("shape", ["Angle", "GShape"])
def test_rest_padding_changes_lasa_durations_by_less_than_1_percent(shape):
    clean = load_lasa(shape)
    durations = clean.preprocess().durations
    for before, after in ((1.0, 1.0), (1.5, 1.5), (1.0, 1.5)):
        padded = with_rest(clean, before, after).preprocess().durations
        assert np.max(np.abs(padded / durations - 1)) <= 0.01


def test_rest_padding_does_not_change_the_window_or_the_synthetic_duration():
    demos = minimum_jerk_set(
        [[0.0, 1.0], [0.3, 0.8]], [1.0, 0.0], duration=[1.0, 2.0], n_samples=500
    )
    for d, demo in enumerate(demos):
        padded = with_rest(demos[d : d + 1], 1.5, 1.5)[0]
        a = smooth_and_segment(demo.times, demo.positions)
        b = smooth_and_segment(padded.times, padded.positions)
        assert a.window_length == b.window_length
        assert (b.segment.stop - b.segment.start) == pytest.approx(
            a.segment.stop - a.segment.start, abs=2
        )


def test_select_window_length_ignores_samples_outside_the_segment():
    t = np.linspace(0, 1, 400)
    q = np.column_stack([np.sin(3 * t), t**2])
    noise = 0.01 * np.random.default_rng(1).standard_normal(q.shape)
    inside = select_window_length(t, q + noise, segment=(100, 299))
    noisier = (q + noise).copy()
    # Beyond the reach of the widest candidate window (a third of the segment, 67 samples).
    noisier[:60] += 0.2 * np.random.default_rng(2).standard_normal((60, 2))
    noisier[340:] = 5.0
    assert select_window_length(t, noisier, segment=(100, 299)) == inside
    assert select_window_length(t, q, segment=(100, 299), min_window=11) == 11


def _gcv_by_definition(t, q, segment, polyorder=3):
    """GCV from scipy's filter and its smoothing matrix (diagonal: the leverages)."""
    n, (i0, i1) = len(t), segment
    m = i1 - i0 + 1
    floor = default_window_length(m, polyorder)
    cap = max(floor, min(round(m / 3), n))
    grid = np.unique(np.clip(np.round(np.geomspace(floor, cap, 40)).astype(int) | 1, floor, n))
    best, best_score = floor, np.inf
    for w in grid:
        smoothing = savgol_filter(np.eye(n), int(w), polyorder, axis=0, mode="interp")
        r = savgol_filter(q, int(w), polyorder, axis=0, mode="interp")[i0 : i1 + 1] - q[i0 : i1 + 1]
        dof = np.trace(smoothing[i0 : i1 + 1, i0 : i1 + 1]) / m
        score = np.sum(r * r) / m / (1 - dof) ** 2
        if score < best_score:
            best, best_score = int(w), score
    return best


def _mixed_records():
    rng = np.random.default_rng(3)
    out = []
    cases = [(200, 0.0, (0, 199)), (200, 0.03, (0, 199)), (200, 0.02, (20, 180))]
    cases.append((151, 0.05, (0, 150)))
    for n, level, segment in cases:  # the first two are scored together
        t = np.linspace(0.0, 2.0, n)
        q = np.column_stack([np.sin(2 * t), t**3 - t]) + level * rng.standard_normal((n, 2))
        out.append((t, q, segment))
    return out


def test_batched_window_choice_is_gcv_by_definition():
    records = _mixed_records()
    expected = [_gcv_by_definition(t, q, seg) for t, q, seg in records]
    assert select_window_lengths(records) == expected
    assert [select_window_length(t, q, segment=seg) for t, q, seg in records] == expected
    assert len(set(expected)) > 1  # the noisy records get wider windows


def test_smooth_and_segment_many_equals_one_by_one():
    demos = load_lasa("Sshape")
    records = [(d.times, d.positions, None, None) for d in demos]
    motion = minimum_jerk_set([[0.0, 1.0]], [1.0, 0.0], duration=1.0, n_samples=300)
    noisy = with_white_noise(with_rest(motion, 1.0, 1.0), 0.01)
    records += [(d.times, d.positions, None, None) for d in noisy]  # other length, noisy path
    together = smooth_and_segment_many(records)
    for (t, q, _v, _a), many in zip(records, together, strict=True):
        one = smooth_and_segment(t, q)
        assert many.segment == one.segment
        assert many.window_length == one.window_length
        np.testing.assert_array_equal(many.velocities, one.velocities)


def test_preprocess_names_the_demonstration_that_fails_in_the_batch():
    t = np.linspace(0.0, 1.0, 400)
    long = Demonstration(t, np.column_stack([t**2, t]))
    short = Demonstration(t[:9], np.column_stack([t[:9], t[:9]]))
    with pytest.raises(ValueError, match=r"demonstration 1: window_length must be odd.*got 21"):
        DemonstrationSet([long, short]).preprocess(window_length=21)
