"""Save/load of primitives (versions, the saved DmpConfig) and literal basis values."""

import json

import numpy as np
import pytest

from drake_dmp.model.basis import fixed_basis, linear_constraints, max_centers
from drake_dmp.model.config import DmpConfig
from drake_dmp.model.primitives import PrimitiveSet

CUSTOM = DmpConfig(alpha=-100.0, beta=-20.0, epsilon=1e-3, delta_c=0.08, min_width=0.02)


def _primitives(config):
    rng = np.random.default_rng(3)
    c, s = fixed_basis(4, config)
    F, D = 2, 3
    return PrimitiveSet(
        centers=np.tile(c, (F, 1)),
        widths=np.tile(s, (F, 1)),
        weights=rng.normal(0, 50, (F, D, 4)),
        initial_states=rng.normal(0, 1, (F, D, 2)),
        durations=rng.uniform(1, 2, D),
        goals=rng.normal(0, 1, (D, F)),
        dof_names=("a", "b"),
        config=config,
    )


def _with_meta(tmp_path, src, name, change):
    """A copy of ``src`` whose JSON metadata is ``change(meta)``."""
    with np.load(src, allow_pickle=False) as data:
        contents = {key: data[key] for key in data.files}
    meta = json.loads(str(contents["meta"]))
    contents["meta"] = np.array(json.dumps(change(meta)))
    out = tmp_path / name
    with open(out, "wb") as f:
        np.savez(f, **contents)
    return out


def test_non_default_config_round_trips(tmp_path):
    prims = _primitives(CUSTOM)
    path = tmp_path / "p.npz"
    prims.save(path)
    loaded = PrimitiveSet.load(path)
    assert loaded.config == CUSTOM
    assert loaded.config != DmpConfig()
    # the loaded config is the one its dynamics use: the same reproduction
    np.testing.assert_array_equal(loaded.reproduce(1).positions, prims.reproduce(1).positions)
    default = PrimitiveSet(
        **{k: getattr(prims, k) for k in ("centers", "widths", "weights", "initial_states")},
        durations=prims.durations,
        goals=prims.goals,
        dof_names=prims.dof_names,
    )
    assert np.abs(default.reproduce(1).positions - prims.reproduce(1).positions).max() > 1e-3


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (lambda m: {k: v for k, v in m.items() if k != "version"}, "version None is not supported"),
        (lambda m: m | {"version": 0}, "version 0 is not supported; expected 1"),
        (lambda m: m | {"version": "1"}, "version '1' is not supported; expected 1"),
        (lambda m: m | {"version": 1.5}, "version 1.5 is not supported"),
    ],
)
def test_load_rejects_missing_and_other_versions(tmp_path, change, match):
    src = tmp_path / "p.npz"
    _primitives(CUSTOM).save(src)
    bad = _with_meta(tmp_path, src, "bad.npz", change)
    with pytest.raises(ValueError, match=match):
        PrimitiveSet.load(bad)


def test_load_rejects_a_bad_saved_config(tmp_path):
    src = tmp_path / "p.npz"
    _primitives(CUSTOM).save(src)
    unknown = _with_meta(tmp_path, src, "u.npz", lambda m: m | {"config": {"gamma": 1.0}})
    with pytest.raises(ValueError, match="unknown DmpConfig keys"):
        PrimitiveSet.load(unknown)
    invalid = _with_meta(
        tmp_path, src, "i.npz", lambda m: m | {"config": m["config"] | {"alpha": 5.0}}
    )
    with pytest.raises(ValueError, match="alpha must be a finite negative number"):
        PrimitiveSet.load(invalid)


def test_width_floor_literal_values():
    """The floor is one sample spacing of the normalised time, 1/(M-1) (README Conventions)."""
    cfg = DmpConfig()
    assert cfg.width_floor(100) == pytest.approx(0.01010101010101, rel=1e-12)
    assert cfg.width_floor(11) == pytest.approx(0.1, rel=1e-12)
    assert cfg.width_floor(2) == 1.0
    assert cfg.width_floor(1) == 1.0  # no spacing: the floor never exceeds 1
    assert CUSTOM.width_floor(100) == 0.02  # min_width overrides it
    assert cfg.sigma_hat == pytest.approx(0.2329953009, rel=1e-9)  # sqrt(-1/(2 ln 1e-4))


def test_fixed_basis_literal_values():
    """The paper's initial basis for N = 5, M = 100, computed by hand from (5) and the floor:
    c_max = 1 - (1/99)/σ̂, widths σ̂(1 - c)."""
    c, s = fixed_basis(5, DmpConfig(), 100)
    np.testing.assert_allclose(
        c, [0.0, 0.2391617877, 0.4783235755, 0.7174853632, 0.9566471510], rtol=0, atol=1e-10
    )
    np.testing.assert_allclose(
        s,
        [0.2329953009, 0.1772717282, 0.1215481555, 0.0658245828, 0.0101010101],
        rtol=0,
        atol=1e-10,
    )
    assert max_centers(DmpConfig(), 100) == pytest.approx(0.9566471510, rel=1e-9)
    # the last width sits exactly on the floor
    assert s[-1] == pytest.approx(1 / 99, rel=1e-12)


def test_linear_constraints_hold_the_floor_literally():
    G, g = linear_constraints(3, DmpConfig(), 100)
    p = np.r_[[0.1, 0.5, 0.8], [0.2, 1 / 99, 0.04]]  # the middle width exactly on the floor
    assert np.all(G @ p <= g + 1e-15)
    p[4] = 1 / 99 - 1e-6  # just below it
    assert np.any(G @ p > g)
    assert np.isclose(g, -1 / 99, rtol=1e-12, atol=0).sum() == 3  # σ_i ≥ 1/99, one row each
