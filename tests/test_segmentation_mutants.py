"""demonstrations.segmentation on properties the other tests left open (sampled mutation run)."""

import numpy as np
import pytest

from drake_dmp.demonstrations.segmentation import find_motion_segment, rest_boundary


def _bell(n=300):
    v = np.zeros((n, 2))
    v[80:220, 0] = np.sin(np.linspace(0, np.pi, 140)) ** 2
    v[100:200, 1] = -0.5 * np.sin(np.linspace(0, np.pi, 100))
    return v


@pytest.mark.parametrize("scale", [1e-3, 250.0])
def test_segment_does_not_depend_on_the_velocity_units(scale):
    """Degrees or radians, mm or m: the same samples, the same speed ratios."""
    v = _bell()
    ref = find_motion_segment(v, threshold=0.05)
    seg = find_motion_segment(scale * v, threshold=0.05)
    assert (seg.start, seg.stop) == (ref.start, ref.stop)
    assert seg.start_speed_ratio == pytest.approx(ref.start_speed_ratio, rel=1e-12)
    assert seg.stop_speed_ratio == pytest.approx(ref.stop_speed_ratio, rel=1e-12)
    assert seg.peak_speed == pytest.approx(scale * ref.peak_speed, rel=1e-12)
    assert 60 < seg.start < 110 < 190 < seg.stop < 240


def test_all_below_the_noise_floor_keeps_the_fastest_sample():
    """A record whose every speed is under its noise floor: the segment holds the fastest
    sample (the documented fallback), not an error."""
    v = _bell()
    seg = find_motion_segment(v, threshold=0.05, noise_floor=np.array([2.0, 2.0]))
    fastest = int(np.argmax(np.max(np.abs(v), axis=1)))
    assert seg.start <= fastest <= seg.stop
    assert seg.peak_speed == pytest.approx(1.0, abs=1e-3)


def test_rest_boundary_does_not_depend_on_a_large_offset():
    """Positions 1e6 from the origin (raw encoder counts): the same boundary as at the
    origin; the offset is taken out before the least squares (left in, the sums of squares
    cancel catastrophically and the boundary moves by 15 samples)."""
    n, k0 = 120, 47
    u = np.maximum(np.arange(n) - k0, 0.0)
    q = np.column_stack([0.003 * u, -0.002 * u])
    q = q + 1e-3 * np.random.default_rng(4).standard_normal(q.shape)
    expected = rest_boundary(q, 0, n - 1, side="start")
    assert abs(expected - k0) <= 3
    assert rest_boundary(q + 1e6, 0, n - 1, side="start") == expected


def test_rest_boundary_finds_a_start_at_the_last_candidate():
    """The motion leaves rest 3 samples before the end of the search interval (the last
    index a line can still be fitted after): found there."""
    n = 40
    k0 = n - 4
    q = np.maximum(np.arange(n) - k0, 0.0)[:, None] * 0.1
    assert rest_boundary(q, 0, n - 1, side="start") == k0


@pytest.mark.parametrize("scale", [1e-3, 1.0, 250.0])
def test_a_record_cut_in_motion_reports_its_speed_ratios(scale):
    """A record that starts at 30 % and ends at 10 % of its peak speed: the ratios are
    those fractions in any units, and neither end is at rest."""
    v = np.zeros((200, 1))
    v[:, 0] = np.interp(np.arange(200), [0, 100, 199], [0.3, 1.0, 0.1])
    seg = find_motion_segment(scale * v, threshold=0.05)
    assert (seg.start, seg.stop) == (0, 199)
    assert seg.start_speed_ratio == pytest.approx(0.3, rel=1e-12)
    assert seg.stop_speed_ratio == pytest.approx(0.1, rel=1e-12)
    assert not seg.starts_at_rest
    assert not seg.ends_at_rest
