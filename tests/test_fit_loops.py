"""The compiled loops of the basis fit against their numpy twins (drake_dmp.learning.fit_loops)."""

import numpy as np
import pytest

from drake_dmp.compiled import numba_enabled
from drake_dmp.demonstrations.lasa import load_lasa
from drake_dmp.learning import fit as fit_module
from drake_dmp.learning.fit import (
    NORMAL_EQUATIONS_MIN_RIDGE,
    _consider_numpy,
    _Problem,
    acceleration_targets,
    fit_dof,
)
from drake_dmp.learning.fit_loops import feasibility_loops, reduced_objective_loops
from drake_dmp.model.basis import fixed_basis, linear_constraints
from drake_dmp.model.config import DmpConfig

CFG = DmpConfig()
needs_numba = pytest.mark.skipif(
    not numba_enabled(), reason="numba not installed or DRAKE_DMP_NUMBA=0"
)


@pytest.fixture(scope="module")
def lasa():
    return load_lasa("Sshape").preprocess(n_samples=100)


def _numpy_problem(monkeypatch, phase, targets, n):
    monkeypatch.setattr(fit_module, "compiled", lambda *a, **k: None)
    problem = _Problem(phase, targets, n, None)
    monkeypatch.undo()
    return problem


def _points(rng, n, count):
    c0, s0 = fixed_basis(n, CFG, 100)
    for _ in range(count):
        c = np.sort(np.clip(c0 + rng.normal(0, 0.03, n), 0, 0.95))
        s = np.clip(s0 * rng.uniform(0.5, 1.5, n), 0.011, None)
        yield np.concatenate([c, s])


@pytest.mark.parametrize("n", [3, 7])
def test_reduced_objective_loops_match_the_numpy_evaluation(lasa, monkeypatch, kernel_run, n):
    loops = kernel_run(reduced_objective_loops)
    rng = np.random.default_rng(n)
    for f in range(2):
        targets = acceleration_targets(
            lasa.positions[f], lasa.velocities[f], lasa.accelerations[f], CFG
        )
        ref = _numpy_problem(monkeypatch, lasa.phase, targets, n)
        p0 = np.concatenate(fixed_basis(n, CFG, 100))
        ref.set_ridge(p0, CFG.ridge)
        for p in _points(rng, n, 4 if kernel_run.python else 40):
            f_ref, g_ref = ref._evaluate(p, with_gradient=True)
            grad = np.empty(2 * n)
            value, ok = loops(
                lasa.phase, p, np.ascontiguousarray(targets.T), ref.ridge,
                NORMAL_EQUATIONS_MIN_RIDGE, grad, True,
            )  # fmt: skip
            assert ok
            assert value == pytest.approx(f_ref, rel=1e-12)
            np.testing.assert_allclose(grad, g_ref, rtol=1e-9, atol=1e-11 * np.abs(g_ref).max())


def test_reduced_objective_loops_decline_a_small_ridge(lasa):
    targets = acceleration_targets(
        lasa.positions[0], lasa.velocities[0], lasa.accelerations[0], CFG
    )
    p = np.concatenate(fixed_basis(7, CFG, 100))
    grad = np.zeros(14)
    _value, ok = reduced_objective_loops(
        lasa.phase, p, np.ascontiguousarray(targets.T), 0.0, NORMAL_EQUATIONS_MIN_RIDGE, grad, True
    )
    assert not ok  # the caller then takes the stable least squares of the numpy path


def test_feasibility_loops_match_the_numpy_check(kernel_run):
    loops = kernel_run(feasibility_loops)
    rng = np.random.default_rng(3)
    n = 6
    G, g = linear_constraints(n, CFG, 100)
    floor = CFG.width_floor(100)
    points = list(_points(rng, n, 200))
    points += [p + rng.normal(0, 0.05, 2 * n) for p in points[:100]]  # mostly infeasible
    for p in points:
        repaired = np.empty(2 * n)
        violation, fixed_violation, moved = loops(p, CFG.sigma_hat, CFG.delta_c, floor, repaired)
        v_ref, r_ref, fv_ref, m_ref = _consider_numpy(p, G, g, n, CFG, 100)
        assert violation == pytest.approx(v_ref, abs=1e-15)
        assert fixed_violation == pytest.approx(fv_ref, abs=1e-15)
        assert moved == pytest.approx(m_ref, abs=1e-15)
        np.testing.assert_allclose(repaired, r_ref, rtol=0, atol=1e-15)
    bad = points[0].copy()
    bad[2] = np.nan
    assert loops(bad, CFG.sigma_hat, CFG.delta_c, floor, np.empty(2 * n))[0] == np.inf
    assert _consider_numpy(bad, G, g, n, CFG, 100) is None


@needs_numba
def test_compiled_and_numpy_fits_agree_on_a_well_posed_problem(monkeypatch):
    """Exact data of a 4-basis DMP: both paths find the same optimum (rounding aside)."""
    from test_fit import PHASE, TRUE_C, TRUE_S, _demos

    rng = np.random.default_rng(0)
    q, v, a = _demos(rng.normal(0, 300, size=(3, 4)), np.column_stack(
        [rng.normal(0, 3, 3), rng.normal(0, 5, 3)]
    ))  # fmt: skip
    fast = fit_dof(q, v, a, PHASE, n_basis=4, config=CFG)
    monkeypatch.setattr(fit_module, "compiled", lambda *a, **k: None)
    ref = fit_dof(q, v, a, PHASE, n_basis=4, config=CFG)
    assert fast.objective == pytest.approx(ref.objective, rel=1e-6, abs=1e-9)
    np.testing.assert_allclose(fast.centers, ref.centers, atol=1e-6)
    np.testing.assert_allclose(fast.widths, ref.widths, atol=1e-6)
    assert TRUE_C.shape == TRUE_S.shape == fast.centers.shape
