"""The demonstrations layer's documented contract beyond its own test files.

LASA: names in the documented (case-insensitive) order, the "did you mean" hints pinned
for known inputs.
"""

import pytest

from drake_dmp.demonstrations.lasa import lasa_names, load_lasa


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
    with pytest.raises(ValueError, match="^unknown LASA shape") as info:
        load_lasa(name)
    assert str(info.value) == expected
