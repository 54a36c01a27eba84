"""Rest padding does not change the segmentation of clean recordings (issue 9).

Rest of 1/1, 1.5/1.5 and 1/1.5 s is added before/after every demonstration (held end
positions) and the detected durations are compared with the unpadded recording's.
Measured before the held-rest clamp: JShape 1.83 %, RShape 1.50 %, Multi_Models_2 1.30 %
(the smoothed speed leaked half a window into the padding, and an abrupt LASA start or end
turned into a spread ramp); after: 0.00 / 0.10 / 0.00 %, synthetic rest-to-rest 0.00 %.
"""

import json

import numpy as np
import pytest

from drake_dmp.bench.padding import (
    PADDING_TARGET,
    PADDINGS,
    SYNTHETIC,
    _unpadded,
    duration_changes,
    synthetic_set,
)
from drake_dmp.commands.cli import main
from drake_dmp.demonstrations.lasa import load_lasa
from drake_dmp.demonstrations.synthetic import rest_samples, with_rest


@pytest.mark.parametrize("shape", ["JShape", "RShape", "Multi_Models_2", "Sshape", SYNTHETIC])
def test_clean_padding_keeps_the_durations_within_one_percent(shape):
    demos = synthetic_set() if shape == SYNTHETIC else load_lasa(shape)
    assert duration_changes(demos, [])["clean"] <= PADDING_TARGET


def test_clean_padding_keeps_the_segment_on_the_same_samples():
    # Stronger than the durations: the padded segment is the unpadded one shifted by the
    # padding, sample for sample (JShape ends at full speed into the padding).
    demos = load_lasa("JShape")
    plain = [demo.n_samples for demo in demos]
    reference = demos.preprocess()
    for before, after in PADDINGS:
        padded = with_rest(demos, before, after).preprocess()
        shift = np.array([rest_samples(d, before, after)[0] for d in demos])
        dt = np.array([d.duration / (n - 1) for d, n in zip(demos, plain, strict=True)])
        np.testing.assert_allclose(
            padded.start_times - shift * dt, reference.start_times, rtol=0, atol=1.01 * dt.max()
        )
        np.testing.assert_allclose(padded.durations, reference.durations, rtol=0.002)


def test_unpadded_noisy_comparison_cuts_exactly_the_padding():
    # The 'vs unpadded' column compares with the same noisy samples: cutting the padding
    # off a padded clean set gives back the clean set.
    demos = synthetic_set()
    for before, after in PADDINGS:
        back = _unpadded(with_rest(demos, before, after), demos, before)
        for a, b in zip(back, demos, strict=True):
            np.testing.assert_array_equal(a.positions, b.positions)
            np.testing.assert_allclose(a.times, b.times - b.times[0], atol=1e-12)


def test_bench_padding_command(tmp_path, capsys):
    path = tmp_path / "padding.json"
    argv = ["bench", "learning", "--padding", "--shapes", "JShape", "--noise", "0.01"]
    assert main([*argv, "--json", str(path)]) == 0
    out = capsys.readouterr().out
    assert "noisy 0.01 vs unpadded" in out
    assert "clean padding changes durations by <= 1 %: met" in out
    data = json.loads(path.read_text())["padding"]
    assert data["levels"] == [0.01]
    assert set(data["changes"]) == {"JShape", SYNTHETIC}
    assert data["changes"]["JShape"]["clean"] <= PADDING_TARGET
