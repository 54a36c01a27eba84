# ruff: noqa: E501  (tables of cases read best one per line)
"""Every bad input at the public boundary gets a TypeError/ValueError naming the argument.

One table per entry point: (case id, call, expected exception, regex the message must
match). The regex names the argument (and, for files, the file), so a raw numpy or
zipfile error, or a silently accepted value, fails the test.
"""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

import drake_dmp
from drake_dmp import Demonstration, DemonstrationSet, DmpConfig, PrimitiveSet, generalize, learn
from drake_dmp.demonstrations import io
from drake_dmp.demonstrations.lasa import load_lasa
from drake_dmp.demonstrations.synthetic import minimum_jerk_set
from drake_dmp.model import checks
from drake_dmp.online.obstacles import Polytope

T = np.linspace(0.0, 1.0, 10)
Q = np.column_stack([T**2, T])


@pytest.fixture(scope="module")
def demos():
    return minimum_jerk_set([[1.0, 0.5], [0.6, 0.4]], [0.0, 0.0], duration=1.0, n_samples=50)


@pytest.fixture(scope="module")
def prims(demos):
    return learn(demos, 3, progress=False)


@pytest.fixture(scope="module")
def files(tmp_path_factory, demos, prims):
    root = tmp_path_factory.mktemp("files")
    prims.save(root / "p.npz")
    io.save_npz(demos, root / "d.npz")
    return root


def _raises(call, kind, match):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(kind, match=match):
            call()


# --- learn ---------------------------------------------------------------------------

LEARN = [
    (
        "n_basis=None",
        {"n_basis": None},
        TypeError,
        r"n_basis must be an integer >= 1; got NoneType",
    ),
    (
        "n_basis=nan",
        {"n_basis": float("nan")},
        ValueError,
        r"n_basis must be an integer >= 1; got nan",
    ),
    (
        "n_basis=inf",
        {"n_basis": float("inf")},
        ValueError,
        r"n_basis must be an integer >= 1; got inf",
    ),
    ("n_basis=0", {"n_basis": 0}, ValueError, r"n_basis must be an integer >= 1; got 0"),
    ("n_basis=-1", {"n_basis": -1}, ValueError, r"n_basis must be an integer >= 1; got -1"),
    ("n_basis=2.5", {"n_basis": 2.5}, ValueError, r"n_basis must be an integer >= 1; got 2.5"),
    ("n_basis=True", {"n_basis": True}, TypeError, r"n_basis must be an integer >= 1; got bool"),
    ("n_basis='3'", {"n_basis": "3"}, TypeError, r"n_basis must be an integer >= 1; got str"),
    ("max_iter=0", {"max_iter": 0}, ValueError, r"max_iter must be an integer >= 1"),
    (
        "max_iter=1e300",  # (SLSQP's counter is a C int: SystemError from inside SciPy before)
        {"max_iter": 1e300},
        ValueError,
        r"max_iter must be an integer >= 1 and <= 2147483647; got 1e\+300",
    ),
    ("n_samples=1", {"n_samples": 1}, ValueError, r"n_samples must be an integer >= 2; got 1"),
    (
        "config=dict",
        {"config": {"alpha": -1.0}},
        TypeError,
        r"config must be a DmpConfig; got dict",
    ),
    ("refine='yes'", {"refine": "yes"}, TypeError, r"refine must be a bool"),
    ("progress=1", {"progress": 1}, TypeError, r"progress must be a bool"),
]


@pytest.mark.parametrize(
    ("options", "kind", "match"), [c[1:] for c in LEARN], ids=[c[0] for c in LEARN]
)
def test_learn(demos, options, kind, match):
    _raises(lambda: learn(demos, **{"n_basis": 3, **options}), kind, match)


def test_learn_rejects_non_demonstrations():
    _raises(lambda: learn([1, 2], 3), TypeError, r"demos must be a DemonstrationSet")


# --- demonstrations ------------------------------------------------------------------

DEMONSTRATION = [
    (
        "ragged positions",
        lambda: Demonstration(T[:4], [[1.0, 2.0], [3.0], [4.0, 5.0], [6.0, 7.0]]),
        ValueError,
        r"positions must be a rectangular array of real numbers; got a ragged",
    ),
    (
        "string positions",
        lambda: Demonstration(T, ["a"] * 10),
        TypeError,
        r"positions must be an array of real numbers; got string entries",
    ),
    (
        "complex positions",
        lambda: Demonstration(T, T + 1j),
        TypeError,
        r"positions must be an array of real numbers; got complex entries",
    ),
    (
        "object positions",
        lambda: Demonstration(T, np.array([None] * 10)),
        TypeError,
        r"positions must be an array of real numbers; got an entry NoneType",
    ),
    (
        "boolean positions",
        lambda: Demonstration(T, T > 0.5),
        TypeError,
        r"positions must be an array of real numbers; got boolean entries",
    ),
    (
        "string times",
        lambda: Demonstration(["0"] * 10, Q),
        TypeError,
        r"times must be an array of real numbers; got string entries",
    ),
    (
        "times=None",
        lambda: Demonstration(None, Q),
        TypeError,
        r"times must be an array of real numbers",
    ),
    (
        "3-D positions",
        lambda: Demonstration(T, np.zeros((10, 2, 2))),
        ValueError,
        r"positions must have shape \(T, F\) = \(10, F\)",
    ),
    (
        "complex velocities",
        lambda: Demonstration(T, Q, Q + 1j),
        TypeError,
        r"velocities must be an array of real numbers; got complex",
    ),
    (
        "wrong velocities shape",
        lambda: Demonstration(T, Q, Q[:, :1]),
        ValueError,
        r"velocities must have the shape of positions",
    ),
    (
        "nan positions",
        lambda: Demonstration(T, np.where(T > 0.5, np.nan, T)),
        ValueError,
        r"positions of DoF 0 is nan",
    ),
    (
        "from_arrays ragged",
        lambda: DemonstrationSet.from_arrays([T], [[[1.0], [2.0, 3.0]]]),
        ValueError,
        r"demonstration 0: positions must be a rectangular array",
    ),
    (
        "from_arrays lengths",
        lambda: DemonstrationSet.from_arrays([T, T], [Q]),
        ValueError,
        r"times_list has 2 entries but positions_list has 1",
    ),
    (
        "set of arrays",
        lambda: DemonstrationSet([Q]),
        TypeError,
        r"demonstration 0 must be a Demonstration; got ndarray",
    ),
    (
        "set of one Demonstration",
        lambda: DemonstrationSet(Demonstration(T, Q)),
        TypeError,
        r"demonstrations must be a sequence of Demonstration",
    ),
    (
        "dof_names string",
        lambda: DemonstrationSet([Demonstration(T, Q)], dof_names="xy"),
        ValueError,
        r"dof_names must be a sequence of strings",
    ),
    (
        "ends_at_rest=1",
        lambda: DemonstrationSet([Demonstration(T, Q)], ends_at_rest=1),
        TypeError,
        r"ends_at_rest must be a bool",
    ),
]


@pytest.mark.parametrize(("call", "kind", "match"), [c[1:] for c in DEMONSTRATION],
                         ids=[c[0] for c in DEMONSTRATION])  # fmt: skip
def test_demonstrations(call, kind, match):
    _raises(call, kind, match)


PREPROCESS = [
    ("n_samples=1", {"n_samples": 1}, ValueError, r"n_samples must be an integer >= 2; got 1"),
    ("n_samples=None", {"n_samples": None}, ValueError, r"n_samples must be an integer >= 2"),
    ("velocity_threshold='a'", {"velocity_threshold": "a"}, TypeError, r"velocity_threshold must"),
    (
        "velocity_threshold=nan",
        {"velocity_threshold": float("nan")},
        ValueError,
        r"velocity_threshold must be a fraction",
    ),
    ("velocity_threshold=1", {"velocity_threshold": 1.0}, ValueError, r"velocity_threshold must"),
    ("smoothing='gauss'", {"smoothing": "gauss"}, ValueError, r"smoothing must be one of"),
    ("window_length=4", {"window_length": 4}, ValueError, r"window_length must be odd"),
    ("window_length=7.5", {"window_length": 7.5}, ValueError, r"window_length must be an integer"),
    ("window_length='7'", {"window_length": "7"}, TypeError, r"window_length must be an integer"),
    ("polyorder=2.5", {"polyorder": 2.5}, ValueError, r"polyorder must be an integer"),
    ("polyorder=1", {"polyorder": 1}, ValueError, r"polyorder must be >= 2"),
    (
        "spline_lambda=-1",
        {"smoothing": "spline", "spline_lambda": -1.0},
        ValueError,
        r"spline_lambda must be a finite number >= 0",
    ),
    ("segment='no'", {"segment": "no"}, TypeError, r"segment must be a bool"),
]


@pytest.mark.parametrize(("options", "kind", "match"), [c[1:] for c in PREPROCESS],
                         ids=[c[0] for c in PREPROCESS])  # fmt: skip
def test_preprocess(demos, options, kind, match):
    _raises(lambda: demos.preprocess(**options), kind, match)


def test_load_lasa_rejects_a_non_string_name():
    _raises(lambda: load_lasa(3), TypeError, r"name must be a LASA shape name \(str\); got int")


# --- loaders ---------------------------------------------------------------------------


def _write(root, name, data: bytes):
    path = root / name
    path.write_bytes(data)
    return path


LOAD_NPZ = [
    ("empty", lambda r: _write(r, "e.npz", b""), r"e\.npz: not a readable \.npz file \(EOFError"),
    (
        "truncated",
        lambda r: _write(r, "t.npz", (r / "d.npz").read_bytes()[:300]),
        r"t\.npz: not a readable \.npz file \(BadZipFile",
    ),
    (
        "cut tail",
        lambda r: _write(r, "c.npz", (r / "d.npz").read_bytes()[:-40]),
        r"c\.npz: not a readable \.npz file",
    ),
    (
        "garbage",
        lambda r: _write(r, "g.npz", b"garbage" * 30),
        r"g\.npz: not a readable \.npz file",
    ),
    ("missing file", lambda r: r / "nope.npz", r"nope\.npz: not a readable \.npz file"),
    ("primitives file", lambda r: r / "p.npz", r"p\.npz: no 'format' entry"),
]


@pytest.mark.parametrize(("make", "match"), [c[1:] for c in LOAD_NPZ], ids=[c[0] for c in LOAD_NPZ])
def test_load_npz(files, make, match):
    _raises(lambda: io.load_npz(make(files)), ValueError, match)


def test_load_npz_rejects_unknown_arrays(files, tmp_path):
    with np.load(files / "d.npz") as data:
        content = {k: data[k] for k in data.files}
    np.savez(tmp_path / "x.npz", **content, extra=np.zeros(2))
    _raises(
        lambda: io.load_npz(tmp_path / "x.npz"), ValueError, r"x\.npz: unknown arrays \['extra'\]"
    )


LOAD_CSV = [
    ("empty", "e.csv", b"", r"e\.csv: file is empty; expected a header row"),
    ("binary garbage", "b.csv", bytes(range(256)), r"b\.csv: not a text CSV file"),
    ("header only", "h.csv", b"t,x\n", r"h\.csv \(demonstration 0\): has 0 samples"),
    ("no time column", "n.csv", b"a,b\n1,2\n", r"n\.csv: no time column 't'"),
    ("text values", "v.csv", b"t,x\n0,a\n", r"v\.csv, line 2: non-numeric value"),
    ("missing file", None, None, r"nope\.csv: no such file"),
]


@pytest.mark.parametrize(("name", "data", "match"), [c[1:] for c in LOAD_CSV],
                         ids=[c[0] for c in LOAD_CSV])  # fmt: skip
def test_load_csv(tmp_path, name, data, match):
    path = tmp_path / "nope.csv" if name is None else _write(tmp_path, name, data)
    _raises(lambda: io.load_csv(path), ValueError, match)


def test_load_csv_options(tmp_path):
    path = _write(tmp_path, "ok.csv", b"t,x\n0,1\n")
    _raises(lambda: io.load_csv(path, delimiter=";;"), TypeError, r"delimiter must be a one-char")
    _raises(
        lambda: io.load_csv(path, time_column=None), TypeError, r"time_column must be a non-empty"
    )


# --- PrimitiveSet.load / save ------------------------------------------------------------


def _with_meta(root, name, meta, **extra):
    with np.load(root / "p.npz") as data:
        content = {k: data[k] for k in data.files}
    text = meta if isinstance(meta, str) else json.dumps(meta)
    np.savez(root / name, **{**content, "meta": np.array(text), **extra})
    return root / name


def _meta(root):
    with np.load(root / "p.npz") as data:
        return json.loads(str(data["meta"]))


LOAD_PRIMITIVES = [
    (
        "empty",
        lambda r: _write(r, "e.npz", b""),
        r"e\.npz: not a readable drake-dmp primitives file \(EOFError",
    ),
    (
        "truncated",
        lambda r: _write(r, "t.npz", (r / "p.npz").read_bytes()[:-40]),
        r"t\.npz: not a readable drake-dmp primitives file \(BadZipFile",
    ),
    (
        "meta is a list",
        lambda r: _with_meta(r, "m1.npz", [1, 2]),
        r"m1\.npz: meta must be a JSON object; got a JSON array",
    ),
    (
        "meta is a string",
        lambda r: _with_meta(r, "m2.npz", '"abc"'),
        r"meta must be a JSON object; got a JSON string",
    ),
    (
        "meta is null",
        lambda r: _with_meta(r, "m3.npz", "null"),
        r"meta must be a JSON object; got a JSON null",
    ),
    ("meta not JSON", lambda r: _with_meta(r, "m4.npz", "{oops"), r"m4\.npz: corrupt metadata"),
    (
        "no version",
        lambda r: _with_meta(r, "v1.npz", {k: v for k, v in _meta(r).items() if k != "version"}),
        r"v1\.npz: file format version None is not supported; expected 1",
    ),
    (
        "version 0",
        lambda r: _with_meta(r, "v2.npz", {**_meta(r), "version": 0}),
        r"version 0 is not supported",
    ),
    (
        "future version",
        lambda r: _with_meta(r, "v3.npz", {**_meta(r), "version": 2}),
        r"version 2 is not supported",
    ),
    (
        "version true",
        lambda r: _with_meta(r, "v4.npz", {**_meta(r), "version": True}),
        r"version True is not supported",
    ),
    (
        "config a list",
        lambda r: _with_meta(r, "c1.npz", {**_meta(r), "config": [1]}),
        r"c1\.npz: meta\['config'\] must be a JSON object; got a JSON array",
    ),
    (
        "config unknown key",
        lambda r: _with_meta(r, "c2.npz", {**_meta(r), "config": {"gain": 1}}),
        r"c2\.npz: inconsistent primitives file \(unknown DmpConfig keys \['gain'\]",
    ),
    (
        "dof_names a number",
        lambda r: _with_meta(r, "d1.npz", {**_meta(r), "dof_names": 3}),
        r"meta\['dof_names'\] must be a JSON array; got a JSON number",
    ),
    (
        "fit of numbers",
        lambda r: _with_meta(r, "f1.npz", {**_meta(r), "fit": [1, 2]}),
        r"f1\.npz: inconsistent primitives file \(fit_info must be a sequence of dicts",
    ),
    (
        "unknown array",
        lambda r: _with_meta(r, "x1.npz", _meta(r), extra=np.zeros(3)),
        r"x1\.npz: unknown arrays \['extra'\]",
    ),
]


@pytest.mark.parametrize(("make", "match"), [c[1:] for c in LOAD_PRIMITIVES],
                         ids=[c[0] for c in LOAD_PRIMITIVES])  # fmt: skip
def test_primitive_set_load(files, make, match):
    _raises(lambda: PrimitiveSet.load(make(files)), ValueError, match)


def test_save_load_round_trips_a_non_default_config(demos, tmp_path):
    config = DmpConfig(alpha=-100.0, beta=-20.0, epsilon=1e-3, delta_c=0.04, min_width=0.02,
                       ridge=1e-5)  # fmt: skip
    prims = learn(demos, 3, config=config, progress=False)
    prims.save(tmp_path / "c.npz")
    loaded = PrimitiveSet.load(tmp_path / "c.npz")
    assert loaded.config == config
    np.testing.assert_array_equal(loaded.weights, prims.weights)
    # A file written before the ridge term existed loads with ridge 0 (how it was fitted).
    meta = json.loads(str(np.load(tmp_path / "c.npz")["meta"]))
    del meta["config"]["ridge"]
    with np.load(tmp_path / "c.npz") as data:
        content = {k: data[k] for k in data.files}
    np.savez(tmp_path / "old.npz", **{**content, "meta": np.array(json.dumps(meta))})
    assert PrimitiveSet.load(tmp_path / "old.npz").config.ridge == 0.0


SAVE_PATHS = [
    (
        "txt suffix",
        lambda root: root / "p.txt",
        ValueError,
        r"path must end in \.npz; got '.*p\.txt'",
    ),
    ("no suffix", lambda root: root / "p", ValueError, r"path must end in \.npz"),
    (
        "missing folder",
        lambda root: root / "no" / "p.npz",
        ValueError,
        r"path's folder '.*no' does not exist",
    ),
    ("not a path", lambda root: 3, TypeError, r"path must be a str or path; got int"),
]


def _savers(prims, demos):
    from drake_dmp.demonstrations.poses import POSE_DOF_NAMES
    from drake_dmp.learning.poses import PosePrimitives

    six = minimum_jerk_set([np.linspace(0.1, 0.6, 6), np.linspace(0.2, 0.5, 6)], np.zeros(6),
                           duration=1.0, n_samples=50, dof_names=POSE_DOF_NAMES)  # fmt: skip
    poses = PosePrimitives(learn(six, 3, progress=False), np.tile([1.0, 0.0, 0.0, 0.0], (2, 1)))
    return {
        "PrimitiveSet.save": prims.save,
        "save_npz": lambda path: io.save_npz(demos, path),
        "PosePrimitives.save": poses.save,
    }


@pytest.mark.parametrize(
    ("case", "make", "kind", "match"), SAVE_PATHS, ids=[c[0] for c in SAVE_PATHS]
)
def test_savers_reject_a_path_that_is_not_an_npz_file(
    prims, demos, tmp_path, case, make, kind, match
):
    # before: PrimitiveSet.save("p.txt") wrote a zip archive named p.txt, silently
    for name, save in _savers(prims, demos).items():
        folder = tmp_path / name
        folder.mkdir()
        _raises(lambda save=save, folder=folder: save(make(folder)), kind, match)
        assert list(folder.iterdir()) == [], name  # nothing written
        save(folder / "ok.NPZ")  # the suffix in any case
        assert (folder / "ok.NPZ").is_file(), name


PRIMITIVE_CALLS = [
    ("forcing strings", lambda p: p.forcing(["0.1", "0.2"]), TypeError, r"s \(phases\) must be an array of real numbers; got string"),
    ("forcing nan", lambda p: p.forcing([0.1, np.nan]), ValueError, r"s \(phases\) must be finite"),
    ("forcing None", lambda p: p.forcing(None), TypeError, r"s \(phases\) must be an array of real numbers; got NoneType"),
    ("reproduce d string", lambda p: p.reproduce("0"), TypeError, r"d must be an integer >= 0; got str"),
    ("reproduce d negative", lambda p: p.reproduce(-1), ValueError, r"d must be an integer >= 0; got -1"),
    ("reproduce d too large", lambda p: p.reproduce(2), ValueError, r"index d=2 out of range \[0, 2\)"),
    ("reproduce n_samples 0", lambda p: p.reproduce(0, n_samples=0), ValueError, r"n_samples must be an integer >= 1"),
    ("reproduce times complex", lambda p: p.reproduce(0, times=[0.0, 1j]), TypeError, r"times must be an array of real"),
    ("simulate t_end 0", lambda p: p.simulate_references(0.0), ValueError, r"t_end must be a finite number > 0 \(phase\)"),
    ("simulate step negative", lambda p: p.simulate_references(1.0, step=-1e-3), ValueError, r"step must be a finite number > 0"),
]  # fmt: skip


@pytest.mark.parametrize(
    ("call", "kind", "match"), [c[1:] for c in PRIMITIVE_CALLS], ids=[c[0] for c in PRIMITIVE_CALLS]
)
def test_primitive_set_calls(prims, call, kind, match):
    """Before: reproduce(-1) indexed from the end, forcing('0.1') parsed, forcing(NaN) gave NaN."""
    _raises(lambda: call(prims), kind, match)


def _prims_kwargs(prims, **changes):
    names = ("centers", "widths", "weights", "initial_states", "durations", "goals", "dof_names")
    return {**{k: getattr(prims, k) for k in names}, "config": prims.config, **changes}


PRIMITIVE_SET = [
    (
        "string weights",
        {"weights": "w"},
        TypeError,
        r"weights must be an array of real numbers; got str",
    ),
    (
        "complex weights",
        {"weights": lambda p: p.weights + 1j},
        TypeError,
        r"weights must be an array of real numbers; got complex entries",
    ),
    ("nan goals", {"goals": lambda p: p.goals * np.nan}, ValueError, r"goals must be finite"),
    (
        "wrong centers",
        {"centers": lambda p: p.centers[:, :2]},
        ValueError,
        r"widths must have shape",
    ),
    (
        "dof_names a string",
        {"dof_names": "xy"},
        TypeError,
        r"dof_names must be a sequence of strings; got str",
    ),
    (
        "dof_names numbers",
        {"dof_names": (1, 2)},
        TypeError,
        r"dof_names must hold non-empty strings; got 1",
    ),
    ("config a dict", {"config": {}}, TypeError, r"config must be a DmpConfig; got dict"),
    ("fit_info a dict", {"fit_info": {"a": 1}}, TypeError, r"fit_info must be a sequence of dicts"),
]


@pytest.mark.parametrize(("changes", "kind", "match"), [c[1:] for c in PRIMITIVE_SET],
                         ids=[c[0] for c in PRIMITIVE_SET])  # fmt: skip
def test_primitive_set(prims, changes, kind, match):
    changes = {k: v(prims) if callable(v) else v for k, v in changes.items()}
    _raises(lambda: PrimitiveSet(**_prims_kwargs(prims, **changes)), kind, match)


CONFIG = [
    ("alpha string", {"alpha": "a"}, TypeError, r"DmpConfig.alpha must be a real number; got str"),
    ("alpha positive", {"alpha": 1.0}, ValueError, r"DmpConfig.alpha must be a finite negative"),
    ("ridge nan", {"ridge": float("nan")}, ValueError, r"DmpConfig.ridge must be in \[0, 1\)"),
    ("ridge None", {"ridge": None}, TypeError, r"DmpConfig.ridge must be a real number"),
    ("epsilon bool", {"epsilon": True}, TypeError, r"DmpConfig.epsilon must be a real number"),
]


@pytest.mark.parametrize(
    ("options", "kind", "match"), [c[1:] for c in CONFIG], ids=[c[0] for c in CONFIG]
)
def test_dmp_config(options, kind, match):
    _raises(lambda: DmpConfig(**options), kind, match)


# --- generalize ---------------------------------------------------------------------------

GENERALIZE = [
    (
        "q0 strings",
        {"q0": ["a", "b"]},
        TypeError,
        r"q0 must be an array of real numbers; got string",
    ),
    (
        "q0 complex",
        {"q0": [1j, 0.0]},
        TypeError,
        r"q0 must be an array of real numbers; got complex",
    ),
    ("q0 None", {"q0": None}, TypeError, r"q0 must be an array of real numbers; got NoneType"),
    ("q0 ragged", {"q0": [[1.0], [1.0, 2.0]]}, ValueError, r"q0 must be a rectangular array"),
    (
        "q0 shape",
        {"q0": [1.0, 2.0, 3.0]},
        ValueError,
        r"q0 must have shape \(2,\); got shape \(3,\)",
    ),
    ("qd0 nan", {"qd0": [np.nan, 0.0]}, ValueError, r"qd0 must be finite"),
    ("goal strings", {"goal": ["a", "b"]}, TypeError, r"goal must be an array of real numbers"),
    ("dt 0", {"dt": 0}, ValueError, r"dt must be a finite number > 0 \(seconds\); got 0"),
    ("dt string", {"dt": "a"}, TypeError, r"dt must be a finite number > 0 \(seconds\); got str"),
    ("duration -1", {"duration": -1.0}, ValueError, r"duration must be a finite number > 0"),
    ("duration 1e-300", {"duration": 1e-300}, ValueError, r"tau \(the motion duration\) must be"),
    ("t_end inf", {"t_end": float("inf")}, ValueError, r"t_end must be a finite number > 0"),
    ("kappa nan", {"kappa": float("nan")}, ValueError, r"kappa must be a finite number >= 0"),
    ("kappa string", {"kappa": "0"}, TypeError, r"kappa must be a finite number >= 0; got str"),
    (
        "references wrong",
        {"references": "table"},
        ValueError,
        r"references must be a ReferenceTable",
    ),
]


@pytest.mark.parametrize(("options", "kind", "match"), [c[1:] for c in GENERALIZE],
                         ids=[c[0] for c in GENERALIZE])  # fmt: skip
def test_generalize(prims, options, kind, match):
    _raises(lambda: generalize(prims, **{"q0": [1.0, 0.5], **options}), kind, match)


def test_generalize_rejects_non_primitives():
    _raises(
        lambda: generalize("prims", [1.0, 2.0]), TypeError, r"primitives must be a PrimitiveSet"
    )


# --- DmpMpc and the systems (argument validation only) -------------------------------------


class _constraint:  # noqa: N801 (a deferred StateConstraint: built when the case runs)
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def _mpc(prims, **options):
    from drake_dmp.online.mpc import DmpMpc, StateConstraint

    if "constraints" in options:  # built here, so that the error is raised inside the case
        options["constraints"] = [
            StateConstraint(*c.args, **c.kwargs) for c in options["constraints"]
        ]
    return DmpMpc(**{"primitives": prims, "dt": 0.01, "horizon": 5, **options})


MPC = [
    (
        "primitives string",
        {"primitives": "p"},
        TypeError,
        r"primitives must be a PrimitiveSet; got str",
    ),
    ("dt string", {"dt": "a"}, TypeError, r"dt must be a finite number \(seconds\); got str"),
    ("dt 0", {"dt": 0.0}, ValueError, r"dt must be a positive number of seconds; got 0"),
    (
        "horizon None",
        {"horizon": None},
        TypeError,
        r"horizon must be an integer >= 1; got NoneType",
    ),
    ("horizon 2.5", {"horizon": 2.5}, ValueError, r"horizon must be an integer >= 1; got 2.5"),
    ("kappa string", {"kappa": "a"}, TypeError, r"kappa must be a finite number >= 0; got str"),
    ("nu 0", {"nu": 0.0}, ValueError, r"nu must be a finite number > 0 \(λ̃ is otherwise free\); got 0"),
    ("soft_penalty nan", {"soft_penalty": float("nan")}, ValueError, r"soft_penalty must be a finite number > 0"),
    ("soft_penalty 0", {"soft_penalty": 0.0}, ValueError, r"soft_penalty must be a finite number > 0 \(breaking"),
    ("soft_penalty -1", {"soft_penalty": -1.0}, ValueError, r"soft_penalty must be a finite number > 0"),
    ("soft_penalty inf", {"soft_penalty": float("inf")}, ValueError, r"soft_penalty must be a finite number > 0"),
    ("soft_penalty string", {"soft_penalty": "1e6"}, TypeError, r"soft_penalty must be a finite number > 0.*got str"),
    ("n_extra inf", {"n_extra_constraints": float("inf")}, ValueError, r"n_extra_constraints must be an integer >= 0; got inf"),
    ("n_extra 1.5", {"n_extra_constraints": 1.5}, ValueError, r"n_extra_constraints must be an integer >= 0; got 1.5"),
    ("n_extra string", {"n_extra_constraints": "2"}, TypeError, r"n_extra_constraints must be an integer >= 0; got str"),
    ("backend_options unknown", {"backend_options": {"primal_tolerance": 1e-9}}, ValueError,
     r"backend_options: DAQP has no setting 'primal_tolerance'; its settings are \[.*'primal_tol'"),
    ("backend_options nan", {"backend_options": {"primal_tol": float("nan")}}, ValueError,
     r"backend_options\['primal_tol'\] must be a finite number; got nan"),
    ("backend_options string", {"backend_options": {"iter_limit": "10"}}, TypeError,
     r"backend_options\['iter_limit'\] must be a finite number; got str"),
    ("backend_options tikhonov -1", {"backend_options": {"tikhonov": -1.0}}, ValueError,
     r"backend_options\['tikhonov'\] must be a finite number >= 0; got -1"),
    ("duration 1e-300", {"duration": 1e-300}, ValueError, r"tau \(the motion duration\) must be a positive number whose square"),
    ("duration 1e300", {"duration": 1e300}, ValueError, r"tau \(the motion duration\) must be a positive number whose square"),
    ("dt 1e300", {"dt": 1e300}, ValueError, r"dt = 1e\+300 s is too long for these dynamics"),
    (
        "limits strings",
        {"position_limits": [["a", "b"], ["c", "d"]]},
        TypeError,
        r"position_limits must be an array of real numbers; got string",
    ),
    (
        "limits shape",
        {"position_limits": [1.0, 2.0]},
        ValueError,
        r"position_limits must have shape \(2, 2\)",
    ),
    ("formulation", {"formulation": "dense"}, ValueError, r"formulation must be one of"),
    ("goal complex", {"goal": [0.0, 1j]}, TypeError, r"goal must be an array of real numbers; got complex"),
    ("goal strings", {"goal": ["0", "0"]}, TypeError, r"goal must be an array of real numbers; got string"),
    ("constraint normal complex", {"constraints": [_constraint([1j, 0.0], 0.1)]}, TypeError,
     r"normal must be an array of real numbers; got complex"),
    ("constraint offset string", {"constraints": [_constraint([1.0, 0.0], "0.1")]}, TypeError,
     r"offset must be a finite number; got str"),
    ("constraint offset bool", {"constraints": [_constraint([1.0, 0.0], True)]}, TypeError,
     r"offset must be a finite number; got bool"),
    ("constraint t_start None", {"constraints": [_constraint([1.0, 0.0], 0.1, t_start=None)]}, TypeError,
     r"t_start must be a finite number \(seconds\); got NoneType"),
    ("constraint t_end string", {"constraints": [_constraint([1.0, 0.0], 0.1, t_end="1")]}, TypeError,
     r"t_end must be a number of seconds or inf; got '1'"),
]  # fmt: skip


@pytest.mark.parametrize(
    ("options", "kind", "match"), [c[1:] for c in MPC], ids=[c[0] for c in MPC]
)
def test_dmp_mpc(prims, options, kind, match):
    _raises(lambda: _mpc(prims, **options), kind, match)


MPC_CALLS = [
    ("step k array (swapped)", lambda m: m.step(np.zeros((2, 2)), 0), TypeError,
     r"k \(the step index; call step\(k, x\)\) must be an integer >= 0; got ndarray"),
    ("step k fraction", lambda m: m.step(2.5, np.zeros((2, 2))), ValueError, r"k .* got 2\.5"),
    ("step k negative", lambda m: m.step(-1, np.zeros((2, 2))), ValueError, r"k must be a non"),
    ("step x shape", lambda m: m.step(0, np.zeros(3)), ValueError,
     r"x must be a finite array of shape \(2, 2\); got \(3,\)"),
    ("step x nan", lambda m: m.step(0, np.full((2, 2), np.nan)), ValueError, r"x must be a finite .* got 4 NaN/inf"),
    ("step x huge", lambda m: m.step(0, np.array([[1e160, 0.0], [0.0, 0.0]])), ValueError,
     r"x must have entries of magnitude <= 1e\+100 \(the QP squares them\); got 1e\+160"),
    ("run x0 huge", lambda m: m.run(np.array([[0.0, 0.0], [-1e300, 0.0]]), 3), ValueError,
     r"x must have entries of magnitude <= 1e\+100 .* got 1e\+300"),
    ("step x complex", lambda m: m.step(0, np.zeros((2, 2), dtype=complex)), TypeError,
     r"x must be an array of real numbers; got complex entries"),
    ("step x strings", lambda m: m.step(0, [["0", "0"], ["0", "0"]]), TypeError, r"x must be an array of real numbers; got string"),
    ("run x0 complex", lambda m: m.run(np.zeros((2, 2), dtype=complex), 3), TypeError, r"x0 must be an array of real numbers"),
    ("run n_steps fraction", lambda m: m.run(np.zeros((2, 2)), 1.5), ValueError,
     r"n_steps must be an integer >= 0; got 1\.5"),
    ("run n_steps negative", lambda m: m.run(np.zeros((2, 2)), -3), ValueError,
     r"n_steps must be an integer >= 0; got -3"),
    ("run n_steps string", lambda m: m.run(np.zeros((2, 2)), "10"), TypeError,
     r"n_steps must be an integer >= 0; got str"),
    ("run k0 negative", lambda m: m.run(np.zeros((2, 2)), 3, k0=-1), ValueError,
     r"k0 must be an integer >= 0; got -1"),
]  # fmt: skip


@pytest.mark.parametrize(
    ("call", "kind", "match"), [c[1:] for c in MPC_CALLS], ids=[c[0] for c in MPC_CALLS]
)
def test_dmp_mpc_calls(prims, call, kind, match):
    _raises(lambda: call(_mpc(prims)), kind, match)


def _systems(prims):
    from drake_dmp.online.references import ReferenceTable
    from drake_dmp.systems import CanonicalSystem, DmpBank, DmpMpcController, GeneralizedDmp

    table = ReferenceTable(prims, dt=0.01)
    return [
        ("CanonicalSystem duration 0", lambda: CanonicalSystem(duration=0.0), ValueError,
         r"duration must be a positive number of seconds"),
        ("CanonicalSystem duration string", lambda: CanonicalSystem(duration="1"), TypeError,
         r"duration must be a finite number \(seconds\); got str"),
        ("CanonicalSystem phase nan", lambda: CanonicalSystem(duration=1.0, initial_phase=np.nan),
         ValueError, r"initial_phase must be a finite number"),
        ("DmpBank primitives", lambda: DmpBank("p", dt=0.01), TypeError, r"primitives must be a PrimitiveSet"),
        ("DmpBank dt string", lambda: DmpBank(prims, dt="a"), TypeError, r"dt must be a finite number"),
        ("DmpBank horizon -1", lambda: DmpBank(prims, dt=0.01, horizon=-1), ValueError,
         r"horizon must be an integer >= 0"),
        ("GeneralizedDmp references", lambda: GeneralizedDmp("t"), TypeError,
         r"references must be a ReferenceTable"),
        ("GeneralizedDmp goal strings", lambda: GeneralizedDmp(table, goal=["a", "b"]), TypeError,
         r"goal must be an array of real numbers"),
        ("GeneralizedDmp goal shape", lambda: GeneralizedDmp(table, goal=[1.0]), ValueError,
         r"goal must be a finite array of shape \(2,\)"),
        ("DmpMpcController mpc", lambda: DmpMpcController("mpc"), TypeError, r"mpc must be a DmpMpc"),
    ]  # fmt: skip


SYSTEM_IDS = [
    "CanonicalSystem duration 0", "CanonicalSystem duration string", "CanonicalSystem phase nan",
    "DmpBank primitives", "DmpBank dt string", "DmpBank horizon -1", "GeneralizedDmp references",
    "GeneralizedDmp goal strings", "GeneralizedDmp goal shape", "DmpMpcController mpc",
]  # fmt: skip


@pytest.mark.parametrize("case", SYSTEM_IDS)
def test_system_constructors(prims, case):
    _, call, kind, match = next(c for c in _systems(prims) if c[0] == case)
    _raises(call, kind, match)


RUN_GRASP = [
    ("grasp number", (3, "large", "open"), {}, TypeError, r"grasp must be a str; got int"),
    ("object unknown", ("tripod", "huge", "open"), {}, ValueError, r"object must be one of \['large', 'small'\]"),
    ("mode unknown", ("tripod", "large", "open"), {"mode": "fast"}, ValueError, r"mode must be one of"),
    ("realtime_rate -1", ("tripod", "large", "open"), {"realtime_rate": -1}, ValueError,
     r"realtime_rate must be a finite number >= 0"),
    ("settings dict", ("tripod", "large", "open"), {"settings": {}}, TypeError,
     r"settings must be a GraspSettings; got dict"),
    ("start strings", ("tripod", "large", ["a"] * 20), {}, TypeError,
     r"start must be an array of real numbers; got string"),
    ("html without meshcat", ("tripod", "large", "open"), {"html": "x.html"}, ValueError,
     r"html needs a meshcat instance"),
]  # fmt: skip


@pytest.mark.parametrize(("args", "options", "kind", "match"), [c[1:] for c in RUN_GRASP],
                         ids=[c[0] for c in RUN_GRASP])  # fmt: skip
def test_run_grasp_arguments(args, options, kind, match):
    from drake_dmp.diagrams.grasp_runs import run_grasp

    _raises(lambda: run_grasp(*args, **options), kind, match)


# --- the checks themselves ---------------------------------------------------------------


def test_checks_accept_what_they_should():
    np.testing.assert_array_equal(checks.real_array("x", [1, 2]), [1.0, 2.0])
    np.testing.assert_array_equal(checks.real_array("x", np.array([1, 2], dtype=object)), [1, 2])
    assert checks.integer("n", np.int64(3)) == 3
    assert checks.integer("n", 4.0) == 4
    assert checks.real_number("t", np.float32(0.5), minimum=0.0) == 0.5
    assert drake_dmp.learn is learn


# --- obstacles -----------------------------------------------------------------------------
def _box():
    from drake_dmp.online.obstacles import Polytope

    return Polytope.box([0.0, 0.0], [1.0, 1.0], velocity=[0.1, 0.0])


def _mpc_with(**options):
    from planar import learn_planar

    return _mpc(learn_planar(), **options)


def _extractor(obstacles, dt=0.01):
    from drake_dmp.systems import ObstacleConstraintExtractor

    return ObstacleConstraintExtractor(obstacles, dt=dt, horizon=5)


def _ray(q, qdot):
    from drake_dmp.online.obstacles import ray_cast

    return ray_cast(_box(), q, qdot)


OBSTACLE_CALLS = [
    ("at_time nan", lambda: _box().at_time(float("nan")), ValueError, r"t must be a finite time"),
    ("at_time string", lambda: _box().at_time("1"), TypeError, r"t must be a real number .* str"),
    ("contains shape", lambda: _box().contains(np.zeros(3)), ValueError,
     r"q must have shape \(2,\) or \(K, 2\); got \(3,\)"),
    ("residuals shape", lambda: _box().face_residuals(np.zeros((4, 3))), ValueError,
     r"q must have shape \(2,\) or \(K, 2\); got \(4, 3\)"),
    ("ray q nan", lambda: _ray([np.nan, 0.0], [1.0, 0.0]), ValueError, r"q must be finite"),
    ("ray qdot inf", lambda: _ray([2.0, 0.0], [np.inf, 0.0]), ValueError,
     r"qdot must be finite; got \[inf  0\.\]"),
    ("mpc one obstacle", lambda: _mpc_with(obstacles=_box()), TypeError,
     r"obstacles must be a sequence of Polytope; got one Polytope"),
    ("mpc obstacle list", lambda: _mpc_with(obstacles=[[0.0, 1.0]]), TypeError,
     r"obstacles\[0\] must be a Polytope; got list"),
    ("mpc obstacle 3-D", lambda: _mpc_with(obstacles=[_box().embed(3, [0, 1])]), ValueError,
     r"obstacles\[0\] must be a Polytope of dimension 2; got 3"),
    ("extractor obstacle", lambda: _extractor([_box(), "box"]), TypeError,
     r"obstacles\[1\] must be a Polytope; got str"),
    ("extractor dt", lambda: _extractor([_box()], dt="0.01"), TypeError,
     r"dt must be a finite number > 0 \(seconds\); got str"),
    ("distance nan", lambda: _box().signed_distance([0.5, np.nan]), ValueError, r"q must be finite"),
    # complex, string and boolean values (before: the imaginary part dropped, '0.1' parsed)
    ("box complex", lambda: Polytope.box([0.0, 1j], [1.0, 1.0]), TypeError,
     r"lower must be an array of real numbers; got complex entries"),
    ("box strings", lambda: Polytope.box([0, 0], ["1", "1"]), TypeError, r"upper must be an array of real numbers; got string"),
    ("velocity bool", lambda: Polytope.box([0, 0], [1, 1], velocity=[True, False]), TypeError,
     r"velocity must be an array of real numbers; got boolean"),
    ("velocity nan", lambda: Polytope.box([0, 0], [1, 1], velocity=[np.nan, 0.0]), ValueError,
     r"velocity must be finite; got \[nan, 0\.0\]"),
    ("normals complex", lambda: Polytope(np.eye(2) * (1 + 0j), np.ones(2)), TypeError, r"normals must be an array of real"),
    ("offsets strings", lambda: Polytope(np.eye(2), ["1", "1"]), TypeError, r"offsets must be an array of real"),
    ("vertices complex", lambda: Polytope.from_vertices_2d(np.eye(3)[:, :2] * (1 + 0j)), TypeError,
     r"vertices must be an array of real"),
    ("polygon center strings", lambda: Polytope.regular_polygon(["0", "0"], 1.0, 4), TypeError, r"center must be an array of real"),
    ("oriented box rotation complex", lambda: Polytope.oriented_box([0, 0], [1, 1], rotation=np.eye(2) * (1 + 0j)),
     TypeError, r"rotation must be an array of real"),
    ("ray qdot complex", lambda: _ray([2.0, 0.0], [1j, 0.0]), TypeError, r"qdot must be an array of real"),
    ("contains strings", lambda: _box().contains(["0", "0"]), TypeError, r"q must be an array of real"),
]  # fmt: skip


@pytest.mark.parametrize(
    ("call", "kind", "match"),
    [c[1:] for c in OBSTACLE_CALLS],
    ids=[c[0] for c in OBSTACLE_CALLS],
)
def test_obstacle_calls(call, kind, match):
    _raises(call, kind, match)


def _diagram(**options):
    from drake_dmp.diagrams.obstacle_2d import build_mpc_diagram, planar_primitives

    return build_mpc_diagram(planar_primitives(), **{"horizon": 5, **options})


def _simulate(q0, qd0=None, t_end=0.05):
    from drake_dmp.diagrams.obstacle_2d import simulate_mpc

    return simulate_mpc(_diagram(), q0, qd0, t_end=t_end)


DIAGRAM_CALLS = [
    ("build duration string", lambda: _diagram(duration="1"), TypeError, r"duration must be a finite number > 0 \(seconds\); got str"),
    ("build duration 0", lambda: _diagram(duration=0.0), ValueError, r"duration must be a finite number > 0"),
    ("build one obstacle", lambda: _diagram(obstacles=Polytope.box([0, 0], [0.1, 0.1])), TypeError,
     r"obstacles must be a sequence of Polytope; got one Polytope"),
    ("simulate q0 strings", lambda: _simulate(["0", "0"]), TypeError, r"q0 must be an array of real numbers; got string"),
    ("simulate q0 shape", lambda: _simulate(np.zeros(3)), ValueError, r"q0 must have shape \(2,\); got shape \(3,\)"),
    ("simulate qd0 nan", lambda: _simulate(np.zeros(2), [np.nan, 0.0]), ValueError, r"qd0 must be finite"),
    ("simulate t_end string", lambda: _simulate(np.zeros(2), t_end="1"), TypeError, r"t_end must be a finite number >= 0 \(seconds\); got str"),
    ("simulate t_end negative", lambda: _simulate(np.zeros(2), t_end=-1.0), ValueError, r"t_end must be a finite number >= 0"),
]  # fmt: skip


@pytest.mark.parametrize(
    ("call", "kind", "match"), [c[1:] for c in DIAGRAM_CALLS], ids=[c[0] for c in DIAGRAM_CALLS]
)
def test_mpc_diagram_calls(call, kind, match):
    """Before: duration '1' parsed, a lone Polytope 'not iterable', t_end '1' numpy's TypeError."""
    _raises(call, kind, match)


def _trajectory(T=3, positions=(3, 2), velocities=(3, 2), times=None, dof_names=()):
    from drake_dmp import Trajectory

    times = np.arange(float(T)) if times is None else np.asarray(times, dtype=float)
    return Trajectory(times, np.zeros(positions), np.zeros(velocities), dof_names)


TRAJECTORY = [
    ("positions rows", {"positions": (4, 2)}, r"positions must have shape \(3, F\); got \(4, 2\)"),
    ("velocities shape", {"velocities": (3, 1)}, r"velocities must have the positions' shape"),
    ("times 2-D", {"times": np.zeros((3, 1))}, r"times must have shape \(T,\); got \(3, 1\)"),
    ("times decreasing", {"times": [0.0, 2.0, 1.0]}, r"times must be strictly increasing"),
    ("dof names", {"dof_names": ("x",)}, r"dof_names must name the 2 DoF; got 1"),
]


@pytest.mark.parametrize(
    ("options", "match"), [c[1:] for c in TRAJECTORY], ids=[c[0] for c in TRAJECTORY]
)
def test_trajectory(options, match):
    _raises(lambda: _trajectory(**options), ValueError, match)
