"""demonstrations.savgol and .stages details the other tests left open (sampled mutation run)."""

import numpy as np
import pytest
from scipy.signal import savgol_coeffs

from drake_dmp.demonstrations.savgol import savgol_interior_gain, savgol_noise_gain
from drake_dmp.demonstrations.stages import add, stage_times


@pytest.mark.parametrize(("window", "order"), [(11, 3), (21, 5)])
def test_default_gain_is_the_smoothing_filters_norm(window, order):
    """Without ``deriv`` and ``delta``: the smoothing filter (deriv 0) per sample, whose
    noise gain is the 2-norm of SciPy's coefficients; with ``deriv=1`` alone, per sample."""
    expected = float(np.linalg.norm(savgol_coeffs(window, order)))
    assert savgol_interior_gain(window, order) == pytest.approx(expected, rel=1e-12)
    assert savgol_noise_gain(60, window, order)[30] == pytest.approx(expected, rel=1e-12)
    # deriv without delta: per sample (delta 1), SciPy's differentiator
    slope = float(np.linalg.norm(savgol_coeffs(window, order, deriv=1)))
    assert savgol_interior_gain(window, order, deriv=1) == pytest.approx(slope, rel=1e-12)
    assert savgol_noise_gain(60, window, order, deriv=1)[30] == pytest.approx(slope, rel=1e-12)


def test_stage_times_add_up_over_calls():
    """Each fixed-point round adds its time: two rounds of 0.25 s and 0.5 s make 0.75 s."""
    with stage_times() as seconds:
        add("smooth_segment", 0.25)
        add("smooth_segment", 0.5)
    assert seconds["smooth_segment"] == pytest.approx(0.75)
    assert seconds["resample"] == 0.0
