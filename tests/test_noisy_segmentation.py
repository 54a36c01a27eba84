"""Segmentation of noisy recordings padded with rest (issue 9): noise level, floor, boundaries."""

import numpy as np
import pytest

from drake_dmp.bench.padding import synthetic_set
from drake_dmp.demonstrations.lasa import load_lasa
from drake_dmp.demonstrations.preprocessing import estimate_noise, smooth_and_segment
from drake_dmp.demonstrations.recordings import DemonstrationSet, DemonstrationWarning
from drake_dmp.demonstrations.savgol import (
    savgol_interior_gain,
    savgol_interp,
    savgol_noise_gain,
)
from drake_dmp.demonstrations.segmentation import find_motion_segment, rest_boundary
from drake_dmp.demonstrations.synthetic import with_rest, with_white_noise


@pytest.mark.parametrize("deriv", [0, 1])
def test_noise_gain_is_the_row_norm_of_the_filter_matrix(deriv):
    n, window, order, delta = 40, 11, 3, 0.1
    matrix = savgol_interp(np.eye(n), window, order, deriv=deriv, delta=delta)  # column j: e_j
    gain = savgol_noise_gain(n, window, order, deriv=deriv, delta=delta)
    np.testing.assert_allclose(gain, np.linalg.norm(matrix, axis=1), rtol=1e-12)
    assert savgol_interior_gain(window, order, deriv=deriv, delta=delta) == pytest.approx(
        gain[n // 2], rel=1e-12
    )
    assert gain[0] > gain[n // 2]  # the edge rows amplify noise more


def test_estimate_noise_recovers_white_noise_and_ignores_held_rest():
    t = np.linspace(0.0, 3.0, 2000)
    q = np.column_stack([np.sin(2 * t), 5 * t**2])
    sigma = np.array([0.01, 0.2])
    noisy = q + sigma * np.random.default_rng(0).standard_normal(q.shape)
    np.testing.assert_allclose(estimate_noise(t, noisy), sigma, rtol=0.08)
    assert np.all(estimate_noise(t, q) < 1e-3 * sigma)  # a clean record: about rounding
    # Held (exactly constant) padding is left out of the estimate.
    padded = np.vstack([np.repeat(noisy[:1], 500, axis=0), noisy])
    times = np.linspace(0.0, 3.0 + 500 * (t[1] - t[0]), len(padded))
    np.testing.assert_allclose(estimate_noise(times, padded), estimate_noise(t, noisy), rtol=0.01)


@pytest.mark.parametrize("side", ["start", "stop"])
def test_rest_boundary_finds_an_abrupt_start_or_stop(side):
    n, k0 = 200, 83
    u = np.maximum(np.arange(n) - k0, 0.0)  # rest until k0, then moving at constant speed
    q = np.column_stack([0.02 * u, -0.01 * u])
    if side == "stop":  # moving until n - 1 - k0, then rest
        q = q[::-1].copy()
    expected = k0 if side == "start" else n - 1 - k0
    assert rest_boundary(q, 0, n - 1, side=side) == expected
    noisy = q + 0.05 * np.random.default_rng(1).standard_normal(q.shape)  # 2.5 steps
    assert abs(rest_boundary(noisy, 0, n - 1, side=side) - expected) <= 5


def test_noise_floor_keeps_noise_in_rest_out_of_the_segment():
    rng = np.random.default_rng(2)
    v = np.zeros((300, 2))
    v[100:200, 0] = np.sin(np.linspace(0, np.pi, 100))
    v += 0.05 * rng.standard_normal(v.shape)  # 5 % of the peak: above a 2 % threshold
    assert (
        find_motion_segment(v, threshold=0.02).stop - find_motion_segment(v, threshold=0.02).start
        > 250
    )  # without a floor the noise is motion
    seg = find_motion_segment(v, threshold=0.02, noise_floor=np.full(2, 5 * 0.05))
    assert 90 <= seg.start <= 115
    assert 185 <= seg.stop <= 210


def test_noisy_padded_rest_to_rest_motions_keep_their_duration():
    # Before: the noisy rest counted as motion and the whole record was the segment
    # (durations x2-3). Measured worst change against the clean motion at 1 % noise:
    # 18.6/18.0/16.4 % (seeds 0/1/2), all shorter: the minimum-jerk tails, 10 τ³ of the
    # range, stay below the noise for τ < 0.1 at each end and cannot be told from rest.
    clean = synthetic_set()
    for before, after in ((1.0, 1.0), (1.5, 1.5), (1.0, 1.5)):
        padded = with_white_noise(with_rest(clean, before, after), 0.01, seed=0)
        for demo, reference in zip(padded, clean, strict=True):
            smoothed = smooth_and_segment(demo.times, demo.positions)
            seg = smoothed.segment
            duration = demo.times[seg.stop] - demo.times[seg.start]
            assert 0.75 <= duration / reference.duration <= 1.01


def test_a_record_that_ends_in_motion_keeps_its_end_under_noise():
    # LASA ends in motion by design (ends_at_rest=False). Line's last ~190 samples move
    # less than 1 % noise; trimmed as held rest they shortened demonstration 4 by 19 %.
    # Measured with the end kept: worst demonstration 4.4 % (its start), before 19.2 %.
    clean = load_lasa("Line")
    noisy = with_white_noise(clean, 0.01, seed=0)
    durations = noisy.preprocess().durations / clean.preprocess().durations
    assert np.max(np.abs(durations - 1)) <= 0.06
    as_if_at_rest = DemonstrationSet(list(noisy), dof_names=noisy.dof_names, ends_at_rest=True)
    with pytest.warns(DemonstrationWarning, match="do not come to rest at the end"):
        trimmed = as_if_at_rest.preprocess().durations
    assert trimmed[4] / clean.preprocess().durations[4] < 0.9
