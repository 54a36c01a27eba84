"""demonstrations.io behaviours the other tests left open (sampled mutation run)."""

from pathlib import Path

import numpy as np
import pytest

from drake_dmp.demonstrations.io import load_csv


def test_a_csv_saved_by_a_spreadsheet_with_a_byte_order_mark_loads(tmp_path):
    """Excel's "CSV UTF-8" starts with a BOM; the time column is still found, and a DoF
    named with a non-ASCII letter keeps its name."""
    path = tmp_path / "demo.csv"
    rows = "t,Gelenk_ä\n0.0,1.0\n0.5,0.6\n1.0,0.2\n1.5,0.0\n"
    path.write_bytes(rows.encode("utf-8-sig"))
    demos = load_csv(path)
    assert demos.dof_names == ("Gelenk_ä",)
    np.testing.assert_array_equal(demos[0].times, [0.0, 0.5, 1.0, 1.5])
    np.testing.assert_array_equal(demos[0].positions[:, 0], [1.0, 0.6, 0.2, 0.0])


def test_something_that_is_not_a_path_is_named_by_its_type():
    with pytest.raises(
        TypeError,
        match=r"^path_or_paths must be a path \(str or os\.PathLike\) or a sequence of paths;"
        r" got int$",
    ):
        load_csv(3)


def test_a_non_path_in_the_sequence_is_named_by_index_and_type(tmp_path):
    with pytest.raises(
        TypeError, match=r"^path_or_paths\[1\] must be a path \(str or os\.PathLike\); got float$"
    ):
        load_csv([Path(tmp_path) / "a.csv", 2.5])
