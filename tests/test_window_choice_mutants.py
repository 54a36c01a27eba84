"""demonstrations.window_choice paths the other tests left open (sampled mutation run).

The oracle is GCV by its definition (``test_preprocessing._gcv_by_definition``: SciPy's
filter and the diagonal of its smoothing matrix).
"""

import numpy as np
import pytest
from test_preprocessing import _gcv_by_definition, _mixed_records

from drake_dmp.demonstrations import window_choice
from drake_dmp.demonstrations.window_choice import (
    default_window_length,
    select_window_length,
    select_window_lengths,
)


def test_window_choice_without_numba_is_gcv_by_definition(monkeypatch):
    """The numpy path (no numba): the residual sums and the uniformity check in numpy."""
    monkeypatch.setattr(window_choice, "compiled", lambda *a, **k: None)
    records = _mixed_records()
    expected = [_gcv_by_definition(t, q, seg) for t, q, seg in records]
    assert select_window_lengths(records) == expected
    assert len(set(expected)) > 1


def test_without_a_segment_the_whole_record_is_scored():
    t, q, _ = _mixed_records()[1]
    assert select_window_length(t, q) == _gcv_by_definition(t, q, (0, len(t) - 1))


@pytest.mark.parametrize("n", [31, 30])
def test_a_minimum_window_of_the_whole_record_is_the_largest_odd_window(n):
    """``min_window`` = the record's length: the largest odd window that fits (n or n - 1)."""
    t = np.linspace(0.0, 1.0, n)
    q = np.column_stack([np.sin(3 * t), t**2])
    assert select_window_length(t, q, min_window=n) == (n if n % 2 else n - 1)


@pytest.mark.parametrize(("n", "expected"), [(3, 3), (5, 5)])
def test_default_window_of_a_tiny_odd_record_is_the_record(n, expected):
    """``polyorder + 2 = 5`` samples wanted, at most the largest odd number <= n."""
    assert default_window_length(n) == expected
