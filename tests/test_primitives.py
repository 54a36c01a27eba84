import json

import numpy as np
import pytest
import scipy.integrate

from drake_dmp.model.basis import fixed_basis, gaussian_basis
from drake_dmp.model.config import DmpConfig
from drake_dmp.model.dynamics import system_matrices
from drake_dmp.model.primitives import PrimitiveSet


def _primitives(F=2, D=3, N=4, seed=0):
    rng = np.random.default_rng(seed)
    cfg = DmpConfig()
    c, s = fixed_basis(N, cfg)
    return PrimitiveSet(
        centers=np.tile(c, (F, 1)),
        widths=np.tile(s, (F, 1)),
        weights=rng.normal(0, 200, (F, D, N)),
        initial_states=rng.normal(0, 2, (F, D, 2)),
        durations=rng.uniform(1, 3, D),
        goals=rng.normal(0, 1, (D, F)),
        dof_names=tuple(f"j{i}" for i in range(F)),
        config=cfg,
        fit_info=tuple({"dof": f"j{i}", "objective": 1.5} for i in range(F)),
    )


def test_save_load_round_trip_is_exact(tmp_path):
    prims = _primitives()
    path = tmp_path / "p.npz"
    prims.save(path)
    loaded = PrimitiveSet.load(path)
    for name in ("centers", "widths", "weights", "initial_states", "durations", "goals"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(prims, name))
    assert loaded.dof_names == prims.dof_names
    assert loaded.config == prims.config
    assert loaded.fit_info == prims.fit_info


def test_arrays_are_read_only():
    prims = _primitives()
    with pytest.raises(ValueError, match="read-only"):
        prims.weights[0, 0, 0] = 1.0


def test_reproduce_matches_solve_ivp():
    prims = _primitives(F=2, D=2)
    d = 1
    T = prims.durations[d]
    tau = T
    A, B = system_matrices(prims.config, tau)

    def rhs(t, y):
        psi = gaussian_basis(np.array(t / tau), prims.centers, prims.widths)  # (F, N)
        u = np.einsum("fn,fn->f", psi, prims.weights[:, d])
        x = y.reshape(2, 2)  # (F, 2)
        return (x @ A.T + np.outer(u, B)).ravel()

    x0 = prims.initial_states[:, d].copy()
    x0[:, 1] /= T  # normalised-time velocity -> per second
    times = np.linspace(0, 1.3 * T, 57)
    sol = scipy.integrate.solve_ivp(
        rhs, (0, times[-1]), x0.ravel(), t_eval=times, method="DOP853", rtol=1e-11, atol=1e-12
    )
    ref = sol.y.T.reshape(len(times), 2, 2)
    traj = prims.reproduce(d, times=times)
    scale_q = np.abs(ref[..., 0]).max()
    scale_v = np.abs(ref[..., 1]).max()
    np.testing.assert_allclose(traj.positions, ref[..., 0] + prims.goals[d], atol=1e-7 * scale_q)
    np.testing.assert_allclose(traj.velocities, ref[..., 1], atol=1e-6 * scale_v)
    assert traj.dof_names == ("j0", "j1")


def test_reproduce_rejects_bad_index():
    with pytest.raises(ValueError, match=r"d=3 out of range \[0, 3\)"):
        _primitives().reproduce(3)


def test_shape_validation_names_the_array():
    prims = _primitives()
    with pytest.raises(ValueError, match=r"goals must have shape \(3, 2\)"):
        PrimitiveSet(
            centers=prims.centers,
            widths=prims.widths,
            weights=prims.weights,
            initial_states=prims.initial_states,
            durations=prims.durations,
            goals=np.zeros((2, 2)),
            dof_names=prims.dof_names,
        )


def _rewrite(path, src, **changes):
    with np.load(src, allow_pickle=False) as data:
        contents = {k: data[k] for k in data.files}
    contents.update(changes)
    np.savez(path, **contents)


def test_load_rejects_wrong_version_and_format(tmp_path):
    src = tmp_path / "p.npz"
    _primitives().save(src)
    with np.load(src, allow_pickle=False) as data:
        meta = json.loads(str(data["meta"]))
    bad = tmp_path / "v2.npz"
    _rewrite(bad, src, meta=np.array(json.dumps({**meta, "version": 2})))
    with pytest.raises(ValueError, match="version 2 is not supported; expected 1"):
        PrimitiveSet.load(bad)
    other = tmp_path / "other.npz"
    _rewrite(other, src, meta=np.array(json.dumps({**meta, "format": "something"})))
    with pytest.raises(ValueError, match="format is 'something'"):
        PrimitiveSet.load(other)


def test_load_rejects_corrupt_files(tmp_path):
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"\x00not a zip file at all")
    with pytest.raises(ValueError, match="not a readable drake-dmp primitives file"):
        PrimitiveSet.load(junk)
    src = tmp_path / "p.npz"
    _primitives().save(src)
    truncated = tmp_path / "t.npz"
    truncated.write_bytes(src.read_bytes()[:200])
    with pytest.raises(ValueError, match="drake-dmp primitives file"):
        PrimitiveSet.load(truncated)
    missing = tmp_path / "m.npz"
    np.savez(missing, centers=np.zeros((1, 1)))
    with pytest.raises(ValueError, match="missing entries"):
        PrimitiveSet.load(missing)
    inconsistent = tmp_path / "i.npz"
    _rewrite(inconsistent, src, weights=np.zeros((2, 5, 4)))
    with pytest.raises(ValueError, match="inconsistent primitives file"):
        PrimitiveSet.load(inconsistent)


def test_load_never_unpickles(tmp_path):
    evil = tmp_path / "evil.npz"
    np.savez(evil, meta=np.array([{"format": "drake-dmp-primitives"}], dtype=object))
    with pytest.raises(ValueError, match="drake-dmp primitives file"):
        PrimitiveSet.load(evil)


def test_select_picks_dofs_by_name_and_index():
    prims = _primitives(F=3)
    sub = prims.select(["j2", 0])
    assert sub.dof_names == ("j2", "j0")
    np.testing.assert_array_equal(sub.weights, prims.weights[[2, 0]])
    np.testing.assert_array_equal(sub.goals, prims.goals[:, [2, 0]])
    full, part = prims.reproduce(1), sub.reproduce(1)
    np.testing.assert_allclose(part.positions, full.positions[:, [2, 0]])
    with pytest.raises(ValueError, match="unknown DoF 'x'"):
        prims.select(["x"])
    with pytest.raises(ValueError, match=r"DoF index 3 out of range \[0, 3\)"):
        prims.select([3])
    with pytest.raises(ValueError, match="at least one DoF"):
        prims.select([])


def test_repr_is_a_compact_summary():
    prims = _primitives(F=3, D=4, N=5)
    text = repr(prims)
    assert text.startswith("PrimitiveSet(F=3 DoF x D=4 demonstrations, N=5 basis functions")
    assert f"duration={prims.duration:.3g} s" in text
    assert f"max |w|={np.abs(prims.weights).max():.3g}" in text
    assert "array(" not in text
    assert len(text) < 250
    many = _primitives(F=24, D=2, N=3)
    assert "24 names" in repr(many)
    assert len(repr(many)) < 250
    traj = prims.reproduce(1, n_samples=50)
    text = repr(traj)
    assert text == (
        f"Trajectory(50 samples, 0..{prims.durations[1]:.3g} s, positions (50, 3), "
        "dof_names=['j0', 'j1', 'j2'])"
    )
