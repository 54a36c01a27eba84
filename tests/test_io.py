import warnings

import numpy as np
import pytest

from drake_dmp.demonstrations.io import NPZ_FORMAT, load_csv, load_npz, save_csv, save_npz
from drake_dmp.demonstrations.lasa import load_lasa
from drake_dmp.demonstrations.recordings import Demonstration, DemonstrationSet
from drake_dmp.demonstrations.synthetic import minimum_jerk_set


@pytest.fixture
def demos():
    return minimum_jerk_set(
        [[1.0, -2.0, 0.3], [0.5, 1.0, 0.1]],
        [0.0, 0.5, 0.2],
        duration=[1.0, 1.3],
        n_samples=31,
        noise_std=1e-3,
        seed=1,
        dof_names=["FFJ3", "FFJ2", "WRJ1"],
    )


def _assert_same(a: DemonstrationSet, b: DemonstrationSet, *, derivatives=True):
    assert a.dof_names == b.dof_names
    assert a.n_demos == b.n_demos
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.times, y.times)
        np.testing.assert_array_equal(x.positions, y.positions)
        if derivatives:
            for name in ("velocities", "accelerations"):
                u, v = getattr(x, name), getattr(y, name)
                assert (u is None) == (v is None)
                if u is not None:
                    np.testing.assert_array_equal(u, v)


def test_csv_round_trip_is_exact(demos, tmp_path):
    paths = save_csv(demos, tmp_path / "out")
    assert [p.name for p in paths] == ["demo_0.csv", "demo_1.csv"]
    assert paths[0].read_text().splitlines()[0] == "t,FFJ3,FFJ2,WRJ1"
    _assert_same(demos, load_csv(paths), derivatives=False)
    _assert_same(demos, load_csv(tmp_path / "out"), derivatives=False)  # directory
    _assert_same(demos[:1], load_csv(paths[0]), derivatives=False)  # single file


def test_csv_time_column_anywhere_and_custom_name(tmp_path):
    path = tmp_path / "a.csv"
    path.write_text("x;time;y\n1;0;4\n2;1;5\n3;2;6\n4;3;7\n\n")
    demos = load_csv(path, time_column="time", delimiter=";")
    assert demos.dof_names == ("x", "y")
    np.testing.assert_array_equal(demos[0].times, [0, 1, 2, 3])
    np.testing.assert_array_equal(demos[0].positions[:, 1], [4, 5, 6, 7])


def _write(path, text):
    path.write_text(text)
    return path


ROWS = "0,1,2\n1,1,2\n2,1,2\n3,1,2\n"


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("", "a.csv: file is empty; expected a header row"),
        ("x,y\n" + ROWS, r"a.csv: no time column 't'; header is \['x', 'y'\]"),
        ("t\n0\n1\n", "has no DoF column besides 't'"),
        ("t,x,x\n" + ROWS, r"duplicate column names \['x'\]"),
        ("t,x,y\n0,1\n", "a.csv, line 2: 2 values; expected 3"),
        ("t,x,y\n0,1,abc\n", "a.csv, line 2: non-numeric value"),
        (
            "t,x,y\n0,1,2\n0,1,2\n1,1,2\n2,1,2\n",
            r"a.csv \(demonstration 0\): times must be strictly",
        ),
        ("t,x,y\n0,1,2\n1,nan,2\n2,1,2\n3,1,2\n", "demonstration 0.*positions of DoF 0 is nan"),
    ],
)
def test_csv_errors_name_the_file(tmp_path, text, match):
    with pytest.raises(ValueError, match=match):
        load_csv(_write(tmp_path / "a.csv", text))


def test_csv_inconsistent_headers_name_the_file(tmp_path):
    a = _write(tmp_path / "a.csv", "t,x,y\n" + ROWS)
    b = _write(tmp_path / "b.csv", "t,y,x\n" + ROWS)
    with pytest.raises(
        ValueError, match=r"b.csv: DoF columns \['y', 'x'\] differ from \['x', 'y'\] in .*a.csv"
    ):
        load_csv([a, b])


def test_csv_missing_inputs(tmp_path):
    with pytest.raises(ValueError, match="no such file"):
        load_csv(tmp_path / "missing.csv")
    with pytest.raises(ValueError, match=r"directory holds no \*.csv files"):
        load_csv(tmp_path)
    with pytest.raises(ValueError, match="path_or_paths is empty"):
        load_csv([])


def test_save_csv_rejects_time_column_clash(tmp_path):
    demos = DemonstrationSet([Demonstration(np.arange(4.0), np.zeros((4, 1)))], dof_names=["t"])
    with pytest.raises(ValueError, match="time_column 't' clashes with a DoF name"):
        save_csv(demos, tmp_path)


def test_npz_round_trip_is_exact(demos, tmp_path):
    path = tmp_path / "demos.npz"
    save_npz(demos, path)
    _assert_same(demos, load_npz(path))
    with np.load(path, allow_pickle=False) as data:
        assert str(data["format"]) == NPZ_FORMAT
        assert int(data["version"]) == 2
        assert data["ends_at_rest"].item() is True
        assert set(data.files) >= {"dof_names", "n_demos", "times_0", "positions_1"}


def test_npz_round_trip_keeps_derivatives(tmp_path):
    demos = minimum_jerk_set([[1.0], [2.0]], [0.0], duration=1.0, include_derivatives=True)
    save_npz(demos, tmp_path / "d.npz")
    _assert_same(demos, load_npz(tmp_path / "d.npz"))


def test_npz_rejects_foreign_and_corrupt_files(demos, tmp_path):
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(ValueError, match="no 'format' entry; not a drake-dmp demonstration file"):
        load_npz(tmp_path / "other.npz")
    np.savez(tmp_path / "v3.npz", format=np.array(NPZ_FORMAT), version=np.array(3))
    with pytest.raises(ValueError, match="version 3 is not supported; expected 1 or 2"):
        load_npz(tmp_path / "v3.npz")
    np.savez(
        tmp_path / "short.npz",
        format=np.array(NPZ_FORMAT),
        version=np.array(1),
        dof_names=np.array(["a"]),
        n_demos=np.array(2),
        times_0=np.arange(4.0),
        positions_0=np.zeros((4, 1)),
    )
    with pytest.raises(ValueError, match="missing array 'times_1'"):
        load_npz(tmp_path / "short.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip file")
    with pytest.raises(ValueError, match=r"junk.npz: not a readable .npz file"):
        load_npz(tmp_path / "junk.npz")
    np.savez(tmp_path / "obj.npz", format=np.array([{"a": 1}], dtype=object))
    with pytest.raises(ValueError, match=r"not a readable \.npz file"):
        load_npz(tmp_path / "obj.npz")


def test_npz_round_trip_keeps_ends_at_rest(tmp_path):
    """Before: a set that ends in motion (LASA) came back as ends_at_rest=True, so its
    reload preprocessed differently (ends trimmed, a DemonstrationWarning)."""
    lasa = load_lasa("Angle")
    assert lasa.ends_at_rest is False
    save_npz(lasa, tmp_path / "angle.npz")
    back = load_npz(tmp_path / "angle.npz")
    assert back.ends_at_rest is False
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        again = back.preprocess()
    np.testing.assert_array_equal(again.positions, lasa.preprocess().positions)


def test_version_1_npz_loads_as_ending_at_rest(demos, tmp_path):
    save_npz(demos, tmp_path / "d.npz")
    with np.load(tmp_path / "d.npz", allow_pickle=False) as data:
        old = {k: data[k] for k in data.files if k != "ends_at_rest"}
    np.savez(tmp_path / "v1.npz", **{**old, "version": np.array(1)})
    back = load_npz(tmp_path / "v1.npz")
    assert back.ends_at_rest is True
    _assert_same(demos, back)
    np.savez(tmp_path / "v2.npz", **old)  # version 2 without the flag
    with pytest.raises(ValueError, match="missing array 'ends_at_rest'"):
        load_npz(tmp_path / "v2.npz")
    np.savez(tmp_path / "v2s.npz", **old, ends_at_rest=np.array("no"))
    with pytest.raises(ValueError, match="ends_at_rest must be a bool; got 'no'"):
        load_npz(tmp_path / "v2s.npz")


def test_load_csv_takes_ends_at_rest(demos, tmp_path):
    save_csv(demos, tmp_path)
    assert load_csv(tmp_path).ends_at_rest is True
    assert load_csv(tmp_path, ends_at_rest=False).ends_at_rest is False
