"""PrimitiveSet's documented contract: forcing terms, defaults, validation and file errors.

The values are checked against the formulas of the docstrings written out in the test
(the forcing term u_fd(s) = Σ_n ψ_n(s) w_fdn with Gaussian ψ (3), solve_ivp for the DS
beyond the demonstration's duration); the errors against the messages they promise (the
argument named first, what was expected and what came).
"""

import json

import numpy as np
import pytest
import scipy.integrate

from drake_dmp.model.basis import fixed_basis
from drake_dmp.model.config import DmpConfig
from drake_dmp.model.dynamics import system_matrices
from drake_dmp.model.primitives import PrimitiveSet, read_meta

FIT_INFO = r"^fit_info must be a sequence of dicts \(one per DoF\)$"
UNKNOWN = (
    r"^f\.npz: unknown arrays \['notes'\]; expected only meta and "
    r"\['centers', 'widths', 'weights', 'initial_states', 'durations', 'goals'\]$"
)


def _arrays(F=2, D=3, N=4, seed=0):
    rng = np.random.default_rng(seed)
    c, s = fixed_basis(N, DmpConfig())
    return {
        "centers": np.tile(c, (F, 1)) + rng.uniform(-0.02, 0.02, (F, N)),
        "widths": np.tile(s, (F, 1)) * rng.uniform(0.8, 1.2, (F, N)),
        "weights": rng.normal(0, 200, (F, D, N)),
        "initial_states": rng.normal(0, 2, (F, D, 2)),
        "durations": rng.uniform(1, 3, D),
        "goals": rng.normal(0, 1, (D, F)),
    }


def _primitives(F=2, D=3, N=4, **kwargs):
    kwargs.setdefault("dof_names", tuple(f"j{i}" for i in range(F)))
    return PrimitiveSet(**_arrays(F, D, N), **kwargs)


def test_forcing_is_the_weighted_gaussian_sum():
    prims = _primitives(F=2, D=3, N=4)
    s = np.array([[0.0, 0.13, 0.5], [0.77, 1.0, 1.4]])
    u = prims.forcing(s)
    assert u.shape == (2, 3, 2, 3)
    expected = np.zeros((2, 3, 2, 3))
    for idx in np.ndindex(s.shape):
        for f in range(2):
            psi = np.exp(-0.5 * ((s[idx] - prims.centers[f]) / prims.widths[f]) ** 2)
            expected[idx][f] = prims.weights[f] @ psi
    np.testing.assert_allclose(u, expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(prims.forcing(0.5), expected[0, 2], rtol=1e-12)
    np.testing.assert_allclose(prims.forcing([1, 0]), expected[[1, 0], [1, 0]], rtol=1e-12)


def test_simulate_references_defaults():
    """Phase 0..1 by a quarter of the narrowest width (at most 1e-3), all demonstrations."""
    prims = _primitives(F=2, D=3, N=4)
    s, x = prims.simulate_references()
    assert x.shape == (len(s), 2, 3, 2)
    assert s[0] == 0.0
    assert s[-1] == pytest.approx(1.0)
    np.testing.assert_allclose(np.diff(s), 1e-3, rtol=1e-9)  # widths > 4e-3
    np.testing.assert_allclose(x[0], prims.initial_states)
    arrays = _arrays(F=1, D=1, N=4) | {"widths": np.full((1, 4), 0.002)}
    narrow = PrimitiveSet(**arrays, dof_names=("a",))
    s, _ = narrow.simulate_references(0.05)
    np.testing.assert_allclose(np.diff(s), 0.002 / 4, rtol=1e-9)
    s, x = prims.simulate_references(1.2, demos=[2, 0])
    assert s[-1] == pytest.approx(1.2)
    np.testing.assert_allclose(x[0], prims.initial_states[:, [2, 0]])


def test_reproduce_beyond_a_short_duration_matches_solve_ivp():
    """A 0.6 s demonstration queried to 1.5 x its duration: the DS keeps settling."""
    arrays = _arrays(F=1, D=1, N=4) | {"durations": np.array([0.6])}
    prims = PrimitiveSet(**arrays, dof_names=("a",))
    T = 0.6
    A, B = system_matrices(prims.config, T)

    def rhs(t, y):
        psi = np.exp(-0.5 * ((t / T - prims.centers[0]) / prims.widths[0]) ** 2)
        return A @ y + B * (prims.weights[0, 0] @ psi)

    times = np.linspace(0.0, 1.5 * T, 31)
    ref = scipy.integrate.solve_ivp(
        rhs, (0, times[-1]), prims.initial_states[0, 0] * [1, 1 / T], t_eval=times,
        rtol=1e-10, atol=1e-10, method="DOP853",
    )  # fmt: skip
    traj = prims.reproduce(0, times=times)
    np.testing.assert_allclose(traj.positions[:, 0], ref.y[0] + prims.goals[0, 0], atol=1e-6)
    np.testing.assert_allclose(traj.velocities[:, 0], ref.y[1], atol=1e-5)


def test_reproduce_defaults_and_time_checks():
    prims = _primitives(F=2, D=3)
    traj = prims.reproduce(0)  # index 0 is a demonstration
    assert traj.times.shape == (200,)
    assert traj.times[-1] == pytest.approx(prims.durations[0])
    np.testing.assert_allclose(traj.positions[0], prims.initial_states[:, 0, 0] + prims.goals[0])
    assert prims.reproduce(0, times=[0, 1]).times.dtype == float  # seconds, even from ints
    empty = prims.reproduce(1, times=[])
    assert empty.positions.shape == (0, 2)
    assert repr(empty).startswith("Trajectory(0 samples, empty,")
    with pytest.raises(ValueError, match=r"^times must be a 1-D array of non-negative seconds$"):
        prims.reproduce(1, times=[0.0, -0.1])
    with pytest.raises(ValueError, match=r"^times must be a 1-D array of non-negative seconds$"):
        prims.reproduce(1, times=[[0.0, 0.1]])


def _bad(**changes):
    arrays = _arrays(F=2, D=3, N=4)
    kwargs = {"dof_names": ("a", "b")} | {k: v for k, v in changes.items() if k not in arrays}
    return PrimitiveSet(**(arrays | {k: v for k, v in changes.items() if k in arrays}), **kwargs)


@pytest.mark.parametrize(
    ("changes", "error", "match"),
    [
        ({"config": {"alpha": -1}}, TypeError, r"^config must be a DmpConfig"),
        ({"dof_names": "ab"}, TypeError, r"^dof_names must be a sequence of strings; got str 'ab'"),
        ({"dof_names": 3}, TypeError, r"^dof_names must be a sequence of strings; got int 3"),
        ({"dof_names": ("a", "")}, TypeError, r"^dof_names must hold non-empty strings; got ''$"),
        ({"dof_names": ("a", 1)}, TypeError, r"^dof_names must hold non-empty strings; got 1$"),
        ({"dof_names": ("a",)}, ValueError, r"^dof_names has 1 names; expected 2$"),
        ({"fit_info": {"dof": "a"}}, TypeError, FIT_INFO),
        ({"fit_info": ("a",)}, TypeError, FIT_INFO),
        ({"centers": np.zeros(4)}, ValueError, r"^centers must have shape \(F, N\); got \(4,\)$"),
        (
            {"weights": np.zeros(4)},
            ValueError,
            r"^weights must have shape \(2, None, 4\); "
            r"got \(4,\)$",
        ),
        ({"weights": "w"}, TypeError, r"^weights must be an array of real numbers"),
        (
            {"goals": np.full((3, 2), np.nan)},
            ValueError,
            r"^goals must be finite; "
            r"got 6 NaN or infinite entries$",
        ),
        ({"widths": np.zeros((2, 4))}, ValueError, r"^widths must be positive$"),
        (
            {"durations": np.array([1.0, 0.0, 2.0])},
            ValueError,
            r"^durations must be positive; "
            r"got \[1\. 0\. 2\.\]$",
        ),
    ],
)
def test_construction_errors_name_the_argument(changes, error, match):
    with pytest.raises(error, match=match):
        _bad(**changes)


def test_valid_edges_are_accepted_and_stored_immutably():
    """Durations below 1 s are fine; names and fit info are stored as tuples of copies."""
    info = [{"dof": "a", "method": "nlp"}, {"dof": "b", "method": "ls"}]
    prims = _bad(durations=np.array([0.5, 0.2, 3.0]), dof_names=["a", "b"], fit_info=info)
    assert prims.dof_names == ("a", "b")
    assert prims.fit_info == tuple(info)
    info[0]["method"] = "changed"
    assert prims.fit_info[0]["method"] == "nlp"


def test_select_keeps_config_and_fit_info_of_the_selected_dofs():
    config = DmpConfig(alpha=-100.0, beta=-20.0)
    info = ({"dof": "j0", "objective": 1.0}, {"dof": "j1", "objective": 2.0})
    prims = _primitives(F=3, config=config, fit_info=info)  # no fit info for j2
    sub = prims.select(["j1", "j2", 0])
    assert sub.config == config
    assert sub.fit_info == (info[1], info[0])
    with pytest.raises(ValueError, match=r"^select needs at least one DoF$"):
        prims.select([])


def test_repr_names_the_fit_methods_and_at_most_six_names():
    info = tuple({"dof": f"j{i}", "method": m} for i, m in enumerate(["nlp", "ls", "nlp"]))
    text = repr(_primitives(F=3, fit_info=info))
    assert text.endswith(", fit=ls/nlp, dof_names=['j0', 'j1', 'j2'])")
    text = repr(_primitives(F=3, fit_info=({"dof": "j0"},)))
    assert ", fit=" not in text
    assert f"max |w|={np.abs(_primitives(F=3).weights).max():.3g}, dof_names=" in text
    assert text.endswith("dof_names=['j0', 'j1', 'j2'])")
    assert repr(_primitives(F=6)).endswith("'j5'])")
    assert repr(_primitives(F=7)).endswith("dof_names=7 names)")
    six = _primitives(F=6).reproduce(0, n_samples=3)
    assert repr(six).endswith("'j5'])")
    seven = _primitives(F=7).reproduce(0, n_samples=3)
    assert repr(seven).endswith("dof_names=7 DoF)")


def _contents(prims):
    return {key: np.array(value) for key, value in prims.to_arrays().items()}


def _meta(contents):
    return json.loads(str(contents["meta"]))


def test_round_trip_of_numpy_scalars_in_fit_info(tmp_path):
    info = ({"dof": "j0", "iterations": np.int64(7), "cost": np.float64(0.25)}, {"dof": "j1"})
    prims = _primitives(F=2, fit_info=info)
    prims.save(tmp_path / "p.npz")
    loaded = PrimitiveSet.load(tmp_path / "p.npz")
    assert loaded.fit_info[0] == {"dof": "j0", "iterations": 7, "cost": 0.25}


def test_optional_meta_entries_have_their_documented_defaults():
    """A file without ``fit`` and a config without ``ridge`` (older files): ``()``, 0."""
    contents = _contents(_primitives(F=2, config=DmpConfig(ridge=1e-5)))
    meta = _meta(contents)
    del meta["fit"]
    del meta["config"]["ridge"]
    contents["meta"] = np.array(json.dumps(meta))
    loaded = PrimitiveSet.from_arrays(contents, source="old.npz")
    assert loaded.fit_info == ()
    assert loaded.config.ridge == 0.0


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        (
            "dof_names",
            "j0",
            r"^f\.npz: meta\['dof_names'\] must be a JSON array; "
            r"got a JSON string$",
        ),
        ("dof_names", None, r"^f\.npz: meta\['dof_names'\] must be a JSON array; got a JSON null$"),
        ("config", [1], r"^f\.npz: meta\['config'\] must be a JSON object; got a JSON array$"),
        ("config", True, r"^f\.npz: meta\['config'\] must be a JSON object; got a JSON boolean$"),
        ("fit", {}, r"^f\.npz: meta\['fit'\] must be a JSON array; got a JSON object$"),
        ("fit", 2.5, r"^f\.npz: meta\['fit'\] must be a JSON array; got a JSON number$"),
    ],
)
def test_meta_entries_of_the_wrong_json_kind_are_named(key, value, match):
    contents = _contents(_primitives(F=2))
    contents["meta"] = np.array(json.dumps(_meta(contents) | {key: value}))
    with pytest.raises(ValueError, match=match):
        PrimitiveSet.from_arrays(contents, source="f.npz")


def test_file_errors_start_with_the_file_name(tmp_path):
    contents = _contents(_primitives(F=2))
    extra = contents | {"notes": np.zeros(1)}
    with pytest.raises(ValueError, match=UNKNOWN):
        PrimitiveSet.from_arrays(extra, source="f.npz")
    assert PrimitiveSet.from_arrays(extra, source="f.npz", extra=["notes"]).n_dofs == 2
    path = tmp_path / "v.npz"
    np.savez(path, **(contents | {"meta": np.array(json.dumps(_meta(contents) | {"version": 0}))}))
    with pytest.raises(ValueError, match=rf"^{path}: file format version 0 is not supported"):
        PrimitiveSet.load(path)
    missing = tmp_path / "absent.npz"
    unreadable = rf"^{missing}: not a readable drake-dmp primitives file \(FileNotFoundError: "
    with pytest.raises(ValueError, match=unreadable):
        PrimitiveSet.load(missing)


@pytest.mark.parametrize(
    ("contents", "match"),
    [
        ({}, r"^src: no 'meta' entry; not a fmt file$"),
        ({"meta": np.array("{not json")}, r"^src: corrupt metadata \("),
        ({"meta": np.array("[1, 2]")}, r"^src: meta must be a JSON object; got a JSON array$"),
    ],
)
def test_read_meta_errors(contents, match):
    with pytest.raises(ValueError, match=match):
        read_meta(contents, "meta", "fmt", 1, source="src")
