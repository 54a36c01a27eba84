"""The demonstrations layer's documented contract beyond its own test files.

LASA: names in the documented (case-insensitive) order, the "did you mean" hints pinned
for known inputs. Savitzky-Golay: the defaults and integer input against SciPy.
"""

import numpy as np
import pytest
from scipy.signal import savgol_filter

from drake_dmp.demonstrations.lasa import lasa_names, load_lasa
from drake_dmp.demonstrations.savgol import savgol_interp, savgol_smooth_many


def test_lasa_names_are_sorted_ignoring_case():
    names = lasa_names()
    assert names == sorted(names, key=str.lower)
    assert names.index("heee") < names.index("JShape")  # not plain sorting (upper first)


@pytest.mark.parametrize(
    ("name", "hint"),
    [
        ("sshape", " (did you mean 'Sshape', 'Zshape', 'WShape'?)"),  # same name first
        ("Shape", " (did you mean 'WShape', 'Sshape', 'RShape'?)"),  # the 3 closest
        ("xyz", ""),  # nothing close: no hint
    ],
)
def test_unknown_lasa_names_hint_at_the_closest(name, hint):
    expected = f"unknown LASA shape {name!r}{hint}; expected one of {lasa_names()}"
    with pytest.raises(ValueError, match=r"^unknown LASA shape") as info:
        load_lasa(name)
    assert str(info.value) == expected


def test_savgol_defaults_and_integer_samples_match_scipy():
    """deriv=0, delta=1 by default; integer samples are filtered as floats, like SciPy."""
    x = np.arange(40) ** 2 % 7  # integers
    ours = savgol_interp(x, 9, 2)
    assert ours.dtype == float
    np.testing.assert_allclose(ours, savgol_filter(x, 9, 2), rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        savgol_interp(x, 9, 2, deriv=1), savgol_filter(x, 9, 2, deriv=1), rtol=0, atol=1e-12
    )


def test_savgol_window_must_exceed_the_order():
    match = r"^window must be odd with polyorder \(3\) < window <= 9 samples; got 3$"
    with pytest.raises(ValueError, match=match):
        savgol_interp(np.zeros(9), 3, 3)
    with pytest.raises(ValueError, match=match):
        list(savgol_smooth_many(np.zeros((9, 1)), [3], 3))
    assert list(savgol_smooth_many(np.zeros((9, 1)), [], 3)) == []  # no window, nothing
