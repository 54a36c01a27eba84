"""learning.fit and learning.slsqp behaviours the other tests left open (sampled mutation run).

Each test checks what a user of ``fit_dof`` / ``learn`` relies on against an independent
reference: the ridge normal equations and central differences for the reduced objective,
a second run without numba, the fixed-basis refinement, SciPy's own SLSQP, the
constraints (5).
"""

import sys
import warnings

import numpy as np
import pytest
import scipy
import scipy.optimize

from drake_dmp.demonstrations.lasa import load_lasa
from drake_dmp.learning import fit as fit_module
from drake_dmp.learning import slsqp as slsqp_module
from drake_dmp.learning.fit import (
    FitWarning,
    _minimize,
    _Problem,
    acceleration_targets,
    fit_dof,
    repair_parameters,
)
from drake_dmp.learning.learn import learn
from drake_dmp.learning.slsqp import SlsqpResult, minimize_linear
from drake_dmp.model.basis import constraint_violation, fixed_basis, gaussian_basis
from drake_dmp.model.config import DmpConfig

CFG = DmpConfig()


@pytest.fixture(scope="module")
def line():
    """LASA "Line", 60 samples: a shape on which the refinement from the fixed basis wins."""
    return load_lasa("Line").preprocess(n_samples=60)


def _dof(demos, f):
    return demos.positions[f], demos.velocities[f], demos.accelerations[f], demos.phase


def _without_numba(monkeypatch):
    monkeypatch.setattr(fit_module, "compiled", lambda *a, **k: None)


def _reference_objective(phi, targets, ridge):
    """½ (‖Φ W - Y‖² + λ ‖W‖²) at the ridge solution W = (ΦᵀΦ + λI)⁻¹ ΦᵀY (stated afresh)."""
    n = phi.shape[1]
    # the augmented least squares: stable also when ΦᵀΦ is nearly singular
    aug = np.vstack([phi, np.sqrt(ridge) * np.eye(n)])
    rhs = np.vstack([targets, np.zeros((n, targets.shape[1]))])
    w = np.linalg.lstsq(aug, rhs, rcond=None)[0]
    r = phi @ w - targets
    return 0.5 * (np.sum(r * r) + ridge * np.sum(w * w))


def _central_differences(fun, p, h=1e-6):
    grad = np.empty_like(p)
    for k in range(len(p)):
        e = np.zeros_like(p)
        e[k] = h
        grad[k] = (fun(p + e) - fun(p - e)) / (2 * h)
    return grad


@pytest.mark.parametrize("with_operator", [False, True])
def test_numpy_reduced_objective_and_gradient_against_the_normal_equations(
    line, monkeypatch, with_operator
):
    """The objective SLSQP minimises without numba (and always for the refinement, whose
    basis passes through an operator): its value is the ridge least squares stated afresh,
    its gradient the central differences of that value."""
    _without_numba(monkeypatch)
    n = 5
    q, v, a, phase = _dof(line, 0)
    targets = acceleration_targets(q, v, a, CFG)
    rng = np.random.default_rng(4)
    nodes = phase
    operator = None
    if with_operator:  # positions from forcing values at 2M nodes, as the refinement has
        nodes = np.linspace(0.0, 1.0, 2 * len(phase))
        operator = rng.normal(0.0, 1.0, (len(phase), len(nodes))) / len(nodes)
    problem = _Problem(nodes, targets, n, operator)
    p0 = np.concatenate(fixed_basis(n, CFG, len(phase)))
    problem.set_ridge(p0, 1e-4)  # a ridge term that is not negligible in the value
    c0, s0 = p0[:n], p0[n:]
    p = np.concatenate([c0 + rng.normal(0, 0.01, n).clip(0, None), s0 * 0.9])

    def basis(x):
        phi = gaussian_basis(nodes, x[:n], x[n:])
        return phi if operator is None else operator @ phi

    phi0 = basis(p0)
    ridge = 1e-4 * np.sum(phi0 * phi0) / n

    def reference(x):
        return _reference_objective(basis(x), targets, ridge)

    f_ref = reference(p)
    assert problem.value(p) == pytest.approx(f_ref, rel=1e-9)
    problem.scale = 3.0
    f, grad = problem(p)
    assert f == pytest.approx(f_ref / 3.0, rel=1e-9)
    num = _central_differences(reference, p) / 3.0
    np.testing.assert_allclose(grad, num, rtol=1e-5, atol=1e-6 * np.abs(num).max())


def test_numpy_objective_with_a_tiny_ridge_on_nearly_collinear_gaussians(line, monkeypatch):
    """Six centres 0.01 apart with wide widths (ΦᵀΦ condition > 1e14) and a ridge of 1e-13
    of ‖Φ‖²/N (a user's small ``DmpConfig.ridge``): the value is still that of the stable
    least squares (Cholesky on the normal equations is off by ~3e-7 here)."""
    _without_numba(monkeypatch)
    n = 6
    q, v, a, phase = _dof(line, 1)
    targets = acceleration_targets(q, v, a, CFG)
    p = np.concatenate([0.3 + 0.01 * np.arange(n), np.full(n, 0.3)])
    problem = _Problem(phase, targets, n, None)
    problem.set_ridge(p, 1e-13)
    phi = gaussian_basis(phase, p[:n], p[n:])
    assert np.linalg.cond(phi.T @ phi) > 1e14
    f_ref = _reference_objective(phi, targets, 1e-13 * np.sum(phi * phi) / n)
    assert problem.value(p) == pytest.approx(f_ref, rel=1e-9)


@pytest.mark.parametrize("n", [3, 5])
def test_fit_without_numba_is_the_fit_with_numba(line, monkeypatch, n):
    """A user without numba (or with DRAKE_DMP_NUMBA=0) gets the same basis and objective."""
    q, v, a, phase = _dof(line, 0)
    fast = fit_dof(q, v, a, phase, n_basis=n, config=CFG)
    _without_numba(monkeypatch)
    slow = fit_dof(q, v, a, phase, n_basis=n, config=CFG)
    assert fast.method == slow.method == "optimized"
    assert slow.objective == pytest.approx(fast.objective, rel=1e-7)
    np.testing.assert_allclose(slow.centers, fast.centers, atol=1e-5)
    np.testing.assert_allclose(slow.widths, fast.widths, atol=1e-5)
    assert constraint_violation(slow.centers, slow.widths, CFG, len(phase)) <= 1e-9


@pytest.mark.parametrize("numba", [True, False])
def test_a_slightly_infeasible_better_iterate_is_repaired_before_it_is_kept(
    line, monkeypatch, numba
):
    """SLSQP's iterates may leave (5): an optimiser that visits the optimum with its widths
    5 % above the bound σ̂ (1 - c) (a lower objective, violation ~1e-2) must not make the
    fit return it; the fit returns a feasible point with its own objective."""
    if not numba:
        _without_numba(monkeypatch)
    q, v, a, phase = _dof(line, 1)
    n, M = 4, len(phase)
    best = fit_dof(q, v, a, phase, n_basis=n, config=CFG)
    wide = np.concatenate([best.centers, best.widths * 1.05])
    assert 1e-3 < constraint_violation(wide[:n], wide[n:], CFG, M) < 0.5

    def visits_wide(fun, x0, G, g, *, callback, **kwargs):
        callback(wide.copy())
        return SlsqpResult(wide.copy(), 0.0, 1, 0, "ok", True)

    targets = acceleration_targets(q, v, a, CFG)
    problem = _Problem(phase, targets, n, None)
    p0 = np.concatenate(fixed_basis(n, CFG, M))
    problem.set_ridge(p0, CFG.ridge)
    assert problem.value(wide) < problem.value(np.concatenate([best.centers, best.widths]))
    monkeypatch.setattr(fit_module, "minimize_linear", visits_wide)
    p, f, _res, improved = _minimize(problem, p0, CFG, M, 10)
    assert improved
    assert constraint_violation(p[:n], p[n:], CFG, M) <= 1e-12
    np.testing.assert_allclose(p, repair_parameters(wide, n, CFG, M), atol=1e-15)
    assert f == pytest.approx(problem.value(p), rel=1e-12)
    assert f < problem.value(p0)
    fit = fit_dof(q, v, a, phase, n_basis=n, config=CFG)  # the same optimiser inside fit_dof
    assert fit.method == "optimized"
    assert constraint_violation(fit.centers, fit.widths, CFG, M) <= 1e-9


def test_repair_separates_the_first_two_centres():
    """The second centre 0.01 after the first (Δc = 0.05 apart expected): moved to c₀ + Δc."""
    n, n_samples = 3, 100
    c = np.array([0.2, 0.21, 0.6])
    sig = 0.5 * CFG.sigma_hat * (1.0 - c)
    repaired = repair_parameters(np.concatenate([c, sig]), n, CFG, n_samples)
    assert repaired[1] == pytest.approx(0.2 + CFG.delta_c, abs=1e-15)
    assert constraint_violation(repaired[:n], repaired[n:], CFG, n_samples) <= 1e-12


def test_refinement_keeps_the_better_of_its_two_starts(line):
    """The refinement starts from the acceleration fit and from the fixed basis; on LASA
    Line (DoF 0, N = 3) the fixed-basis start wins: the result is at least as good as the
    refinement of the fixed basis alone, and far better than the acceleration fit."""
    q, v, a, phase = _dof(line, 0)
    refined = fit_dof(q, v, a, phase, n_basis=3, config=CFG, refine=True)
    from_fixed = fit_dof(q, v, a, phase, n_basis=3, config=CFG, refine=True, optimize_basis=False)
    assert refined.method == from_fixed.method == "refined"
    assert refined.trajectory_objective <= from_fixed.trajectory_objective * (1 + 1e-9)
    assert refined.trajectory_objective < 0.5 * refined.fixed_trajectory_objective


def test_no_improvement_warnings_are_fit_warnings_at_the_callers_line(line, monkeypatch):
    """An optimiser that never moves: both stages warn with FitWarning, and the warning
    points at the line that called ``learn`` (not inside the library)."""

    def stuck(fun, x0, G, g, **kwargs):
        return SlsqpResult(np.array(x0, dtype=float), 0.0, 0, 9, "Iteration limit reached", False)

    monkeypatch.setattr(fit_module, "minimize_linear", stuck)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        prims = learn(line, 3, refine=True)
    messages = [w for w in caught if "no feasible improvement" in str(w.message)]
    assert len(messages) == 2 * line.n_dofs
    assert {w.category for w in messages} == {FitWarning}
    if "mutmut" not in sys.modules:  # under mutmut its trampolines add stack frames
        assert {w.filename for w in messages} == {__file__}
    assert any("trajectory refinement" in str(w.message) for w in messages)
    assert all(info["method"] == "fixed" for info in prims.fit_info)


@pytest.mark.skipif(
    tuple(int(x) for x in scipy.__version__.split(".")[:2]) < (1, 16),
    reason="SciPy before 1.16 has no state-dict slsqp",
)
def test_direct_loop_is_used_on_this_scipy(monkeypatch):
    """On SciPy >= 1.16 the fits do not go through ``scipy.optimize.minimize`` (the
    per-iteration wrapper the direct loop exists to avoid)."""

    def refuse(*args, **kwargs):
        raise AssertionError("scipy.optimize.minimize called")

    monkeypatch.setattr(slsqp_module.scipy.optimize, "minimize", refuse)
    G = np.array([[1.0, 1.0], [1.0, 0.0]])
    res = minimize_linear(
        lambda x: (0.5 * float(np.sum((x - 2.0) ** 2)), x - 2.0),
        np.zeros(2), G, np.array([1.0, 0.2]), maxiter=50, ftol=1e-12,
    )  # fmt: skip
    np.testing.assert_allclose(res.x, [0.2, 0.8], atol=1e-9)


@pytest.mark.parametrize("direct", [True, False])
def test_minimize_linear_takes_integer_data(direct):
    """Integer start, matrix and bounds (a user's lists): the same solution as SciPy's
    SLSQP on the float data, min ½‖x - (2, 2)‖² s.t. x₁ + x₂ <= 1, x₁ <= 0."""
    G = [[1, 1], [1, 0]]
    g = [1, 0]
    res = minimize_linear(
        lambda x: (0.5 * float(np.sum((x - 2.0) ** 2)), x - 2.0),
        np.array([0, 0]), np.array(G), np.array(g), maxiter=50, ftol=1e-12, direct=direct,
    )  # fmt: skip
    ref = scipy.optimize.minimize(
        lambda x: 0.5 * float(np.sum((x - 2.0) ** 2)),
        np.zeros(2),
        method="SLSQP",
        constraints=[{"type": "ineq", "fun": lambda x: np.array(g) - np.array(G) @ x}],
    )
    assert res.success
    np.testing.assert_allclose(res.x, [0.0, 1.0], atol=1e-9)
    np.testing.assert_allclose(res.x, ref.x, atol=1e-6)


@pytest.mark.parametrize(("version", "direct"), [("1.16.0", True), ("1.15.3", False)])
def test_direct_loop_from_scipy_1_16(monkeypatch, version, direct):
    """SciPy 1.16 introduced the state-dict ``slsqp`` the direct loop calls: from 1.16 on
    it is used, before it the fits go through ``scipy.optimize.minimize``."""
    pytest.importorskip("scipy.optimize._slsqplib")
    monkeypatch.setattr(slsqp_module.scipy, "__version__", version)
    assert (slsqp_module._direct_slsqp() is not None) is direct


def test_learn_validates_the_basis_with_the_demonstrations_samples():
    """21 centres Δc = 0.049 apart fit into [0, c_max] with 1000 samples per demonstration
    (c_max = 0.9957, spacing 0.0498) but not with 100 (c_max = 0.9566, 0.0478): learning
    from 1000 samples works."""
    from drake_dmp.demonstrations.synthetic import minimum_jerk_set

    config = DmpConfig(delta_c=0.049)
    demos = minimum_jerk_set([[0.0], [0.2]], [1.0], duration=1.0, n_samples=200)
    with pytest.raises(ValueError, match=r"n_basis=21 basis functions cannot be delta_c=0.049"):
        fixed_basis(21, config, 100)
    prims = learn(demos, 21, optimize_basis=False, config=config, n_samples=1000)
    assert prims.n_basis == 21
    assert constraint_violation(prims.centers[0], prims.widths[0], config, 1000) <= 1e-12


@pytest.mark.parametrize("progress", [True, False])
def test_progress_bar_is_shown_only_when_asked(line, monkeypatch, progress):
    """``progress=False`` never shows a bar (also for fits longer than a second);
    ``progress=True`` shows one once the fit has taken a second."""
    from drake_dmp.learning import learn as learn_module

    calls = []
    real = learn_module.tqdm

    def recording(*args, **kwargs):
        calls.append(kwargs)
        return real(*args, **kwargs)

    monkeypatch.setattr(learn_module, "tqdm", recording)
    learn(line, 3, optimize_basis=False, progress=progress)
    assert len(calls) == 1
    assert calls[0]["disable"] is (not progress)
    assert calls[0]["delay"] == 1.0
