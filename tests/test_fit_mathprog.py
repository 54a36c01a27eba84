import types
import warnings

import numpy as np
import pytest
import scipy.optimize
from pydrake.autodiffutils import InitializeAutoDiff
from pydrake.solvers import SnoptSolver, SolutionResult

import drake_dmp.mathprog.fit as fm
from drake_dmp.learning.fit import FitWarning, acceleration_targets, fit_dof
from drake_dmp.mathprog.fit import fit_dof_mathprog
from drake_dmp.model.basis import constraint_violation, fixed_basis, gaussian_basis
from drake_dmp.model.config import DmpConfig
from drake_dmp.model.dynamics import hermite_resample, simulate

CFG = DmpConfig()
M = 100
PHASE = np.linspace(0.0, 1.0, M)
TRUE_C = np.array([0.05, 0.3, 0.62, 0.85])  # a feasible basis (as in test_fit.py)
TRUE_S = np.array([0.12, 0.08, 0.06, 0.03])

needs_snopt = pytest.mark.skipif(
    not SnoptSolver().available(), reason="SNOPT is not available in this Drake build"
)


@pytest.fixture(scope="module")
def data():
    """Exact data of 3 DMPs sharing the basis (TRUE_C, TRUE_S)."""
    rng = np.random.default_rng(0)
    weights = rng.normal(0, 300, size=(3, 4))
    x0 = np.column_stack([rng.normal(0, 3, 3), rng.normal(0, 5, 3)])

    def forcing(s):
        return gaussian_basis(s, TRUE_C, TRUE_S) @ weights.T

    t, x = simulate(forcing, x0, 1.0, config=CFG, step=1e-4)
    xs = hermite_resample(t, x, PHASE)
    q, v = xs[..., 0].T, xs[..., 1].T
    a = CFG.alpha * q + CFG.beta * v + forcing(PHASE).T
    return q, v, a


@pytest.fixture(scope="module")
def varpro(data):
    # The MathematicalProgram NLP solves the plain (6): compare without the ridge term.
    return fit_dof(*data, PHASE, n_basis=4, config=DmpConfig(ridge=0.0))


@pytest.fixture(scope="module")
def ipopt_fit(data):
    return fit_dof_mathprog(*data, PHASE, n_basis=4, config=CFG, solver="ipopt")


def _check_guarantees(fit):
    assert constraint_violation(fit.centers, fit.widths, CFG, M) <= 1e-9
    assert fit.objective <= fit.fixed_objective
    assert fit.weights.shape == (3, 4)


@needs_snopt
def test_snopt_reaches_the_variable_projection_objective(data, varpro):
    fit = fit_dof_mathprog(*data, PHASE, n_basis=4, config=CFG, solver="snopt")
    assert fit.success, fit.status
    assert fit.method == "optimized"
    assert fit.fixed_objective == pytest.approx(varpro.fixed_objective, rel=1e-12)
    _check_guarantees(fit)
    # Both drive (6) to (numerically) zero on exact data of a feasible 4-basis DMP.
    assert abs(fit.objective - varpro.objective) <= 1e-9 * fit.fixed_objective
    np.testing.assert_allclose(fit.centers, TRUE_C, atol=1e-6)
    np.testing.assert_allclose(fit.widths, TRUE_S, atol=1e-6)
    # The returned weights are the least-squares weights of the returned basis.
    phi = gaussian_basis(PHASE, fit.centers, fit.widths)
    r = phi @ fit.weights.T - acceleration_targets(*data, CFG)
    assert fit.objective == pytest.approx(0.5 * np.sum(r**2), rel=1e-9, abs=1e-12)


def test_ipopt_keeps_the_guarantees(ipopt_fit):
    _check_guarantees(ipopt_fit)
    assert "IPOPT status" in ipopt_fit.status


@pytest.mark.xfail(
    strict=True,
    reason="measured: IPOPT (limited-memory Hessian, the only one Drake gives it) stalls "
    "about 1e-3 of the fixed objective above the variable-projection optimum",
)
def test_ipopt_reaches_the_variable_projection_objective(ipopt_fit, varpro):
    assert abs(ipopt_fit.objective - varpro.objective) <= 1e-9 * ipopt_fit.fixed_objective


def _objective(data):
    c, s = fixed_basis(4, CFG, M)
    phi0 = gaussian_basis(PHASE, c, s)
    transform = np.linalg.inv(np.linalg.qr(phi0, mode="r"))
    obj = fm._FullObjective(PHASE, acceleration_targets(*data, CFG), 4, transform)
    rng = np.random.default_rng(2)
    w = rng.normal(0, 100, size=(3, 4))
    return obj, obj.to_solver(w, np.concatenate([TRUE_C + 0.01, TRUE_S * 1.1]))


def test_analytic_gradient_matches_central_differences(data):
    obj, x = _objective(data)
    _, grad = obj.value_and_gradient(x)
    h = 1e-6 * np.maximum(1.0, np.abs(x))
    num = np.array(
        [
            (obj.value_and_gradient(x + h[i] * e)[0] - obj.value_and_gradient(x - h[i] * e)[0])
            / (2 * h[i])
            for i, e in enumerate(np.eye(len(x)))
        ]
    )
    np.testing.assert_allclose(grad, num, rtol=1e-5, atol=1e-7 * np.abs(num).max())


def test_autodiff_callback_applies_the_chain_rule(data):
    obj, x = _objective(data)
    seed = np.random.default_rng(3).normal(size=(len(x), 2))  # derivatives w.r.t. 2 parameters
    out = obj(InitializeAutoDiff(x, seed))
    f, grad = obj.value_and_gradient(x)
    assert out.value() == pytest.approx(f, rel=1e-14)
    np.testing.assert_allclose(out.derivatives(), grad @ seed, rtol=1e-12)
    assert obj(x) == pytest.approx(f, rel=1e-12)  # the float path gives the same value
    assert scipy.optimize.check_grad(
        lambda z: obj.value_and_gradient(z)[0], lambda z: obj.value_and_gradient(z)[1], x
    ) <= 1e-3 * np.linalg.norm(grad)


class _FakeResult:
    """A failed MathematicalProgramResult returning the given solution."""

    def __init__(self, x):
        self.x = x

    def is_success(self):
        return False

    def get_solution_result(self):
        return SolutionResult.kIterationLimit

    def get_solver_details(self):
        return types.SimpleNamespace(
            info=32, status=1, ConvertStatusToString=lambda: "Max iteration exceeded"
        )

    def GetSolution(self, variables):
        return self.x


@pytest.mark.parametrize("solver", ["snopt", "ipopt"])
def test_solver_failure_is_reported_and_keeps_the_fixed_basis(data, monkeypatch, solver):
    def broken(engine, prog, x0, options):
        return _FakeResult(np.full_like(x0, np.nan))

    monkeypatch.setattr(fm, "_run_solver", broken)
    status = "SNOPT info 32" if solver == "snopt" else r"IPOPT status 1 \(Max iteration exceeded\)"
    with pytest.warns(FitWarning, match=rf"DoF 'wrist'.*kIterationLimit, {status}.*fixed basis"):
        fit = fit_dof_mathprog(*data, PHASE, n_basis=4, config=CFG, solver=solver, name="wrist")
    assert fit.method == "fixed"
    assert not fit.success
    assert fit.objective == fit.fixed_objective
    np.testing.assert_array_equal(fit.centers, fixed_basis(4, CFG, M)[0])
    assert np.all(np.isfinite(fit.weights))


def test_infeasible_solver_output_is_never_returned(data, monkeypatch):
    def wild(engine, prog, x0, options):  # centres out of order, widths far above σ̂ (1 - c)
        x = x0.copy()
        x[-8:-4] = x0[-8:-4][::-1]
        x[-4:] = 5.0
        return _FakeResult(x)

    monkeypatch.setattr(fm, "_run_solver", wild)
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        fit = fit_dof_mathprog(*data, PHASE, n_basis=4, config=CFG, solver="ipopt")
    _check_guarantees(fit)


def test_worse_solver_output_is_never_returned(data, monkeypatch):
    def worse(engine, prog, x0, options):  # strictly feasible basis, zero weights
        return _FakeResult(np.concatenate([np.zeros(12), TRUE_C, 0.5 * TRUE_S]))

    monkeypatch.setattr(fm, "_run_solver", worse)
    with pytest.warns(FitWarning, match="no feasible improvement"):
        fit = fit_dof_mathprog(*data, PHASE, n_basis=4, config=CFG, solver="ipopt")
    assert fit.method == "fixed"
    assert fit.objective == fit.fixed_objective


def test_motionless_dof_learns_zero_weights():
    zeros = np.zeros((2, M))
    fit = fit_dof_mathprog(zeros, zeros, zeros, PHASE, n_basis=5, config=CFG, solver="ipopt")
    assert fit.objective == 0.0
    assert fit.method == "fixed"
    np.testing.assert_array_equal(fit.weights, 0.0)


def test_unknown_solver_is_rejected(data):
    with pytest.raises(ValueError, match=r"solver must be one of \('snopt', 'ipopt'\); got 'osqp'"):
        fit_dof_mathprog(*data, PHASE, n_basis=4, config=CFG, solver="osqp")
