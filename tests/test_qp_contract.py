"""online.qp: the parts of the QP contract a sampled mutation run found unchecked.

The statuses a caller branches on (an unbounded problem is FAILED, not MAX_ITER or no
status), the raw status and the debug log a caller reads when a step fails, OSQP settings
passed through, the symmetry check's relative tolerance, a non-finite "solution", and a
lower-bound-only update that contradicts the upper bounds (rows that move between
inequality and equality: ``test_qp``, every backend). References: closed forms,
SciPy's SLSQP (``test_qp``), and the ``osqp`` package called directly.
"""

import logging
from types import SimpleNamespace

import numpy as np
import pytest
import scipy.sparse as sp
from test_qp import TOL, random_qp, scipy_qp

from drake_dmp.online.qp import QpStatus, make_qp_solver


def _unbounded():
    """min ½x₁² - x₂ with -1 ≤ x₁ ≤ 1 and x₂ free: no minimum (x₂ → ∞)."""
    P = sp.csc_matrix(np.diag([1.0, 0.0]))
    A = sp.csc_matrix(np.eye(2))
    return P, np.array([0.0, -1.0]), A, np.array([-1.0, -np.inf]), np.array([1.0, np.inf])


@pytest.mark.parametrize(("name", "raw"), [("osqp", "dual infeasible"), ("daqp", "exitflag -3")])
def test_an_unbounded_problem_is_failed_not_an_iteration_limit(name, raw):
    solver = make_qp_solver(name)
    solver.setup(*_unbounded())
    result = solver.solve()
    assert result.status is QpStatus.FAILED
    assert result.raw_status == raw
    assert not result.ok
    assert result.objective == np.inf
    np.testing.assert_array_equal(result.x, np.zeros(2))  # no ok solution yet


def test_osqp_raw_status_is_the_solvers_own_string():
    P, q, A, lo, hi = random_qp(1)
    solver = make_qp_solver("osqp")
    solver.setup(P, q, A, lo, hi)
    result = solver.solve()
    assert result.status is QpStatus.SOLVED
    assert result.raw_status == "solved"


def test_a_failed_solve_is_logged_at_debug_with_its_cause(caplog):
    P, q, A, lo, hi = random_qp(1)
    solver = make_qp_solver("daqp")
    solver.setup(P, q, A, lo, hi)
    solver.update(u=lo - 1.0)  # every row l > u
    with caplog.at_level(logging.DEBUG, logger="drake_dmp.online.qp"):
        result = solver.solve()
    assert result.status is QpStatus.INFEASIBLE
    messages = [r.getMessage() for r in caplog.records if r.name == "drake_dmp.online.qp"]
    assert messages == [f"daqp solve: INFEASIBLE (contradictory bounds: l[0] = {lo[0]} > u[0] = "
                        f"{lo[0] - 1.0})"]  # fmt: skip


def test_osqp_settings_reach_the_solver():
    """Settings beyond the named ones (here the relaxation α = 1) are OSQP's: the iteration count
    is that of the ``osqp`` package given the same settings, not that of its defaults."""
    import osqp

    P, q, A, lo, hi = random_qp(2)
    extra = {"alpha": 1.0}
    common = {"eps_abs": 1e-7, "eps_rel": 1e-7, "max_iter": 20000, "polishing": True,
              "verbose": False}  # fmt: skip

    def direct(settings):
        solver = osqp.OSQP()
        clip = 1e30
        solver.setup(sp.triu(P, format="csc"), q, A, np.clip(lo, -clip, clip),
                     np.clip(hi, -clip, clip), **common, **settings)  # fmt: skip
        return solver.solve(raise_error=False).info.iter

    assert direct(extra) != direct({})  # the setting matters for this problem
    ours = make_qp_solver("osqp", **extra)
    ours.setup(P, q, A, lo, hi)
    result = ours.solve()
    assert result.ok
    assert result.iterations == direct(extra)
    np.testing.assert_allclose(result.x, scipy_qp(P, q, A, lo, hi), atol=TOL)


def test_symmetry_is_checked_relative_to_the_size_of_p():
    """A large P assembled with rounding (|P - Pᵀ| = 1e-12 |P|) is symmetric; an asymmetry of
    1e-6 |P| is not."""
    base = np.array([[2.0, 1.0], [1.0, 3.0]]) * 1e6
    A = sp.csc_matrix(np.eye(2))
    rounded = base.copy()
    rounded[0, 1] += 1e-6  # 1e-12 relative
    solver = make_qp_solver("daqp")
    solver.setup(sp.csc_matrix(rounded), np.array([-2e6, -1e6]), A, -np.ones(2), np.ones(2))
    result = solver.solve()
    assert result.ok
    # min ½xᵀPx + qᵀx, box inactive: P x = -q
    np.testing.assert_allclose(result.x, np.linalg.solve(base, [2e6, 1e6]), atol=1e-9)
    skewed = base.copy()
    skewed[0, 1] += 1.0  # 1e-6 relative
    with pytest.raises(ValueError, match=r"P must be symmetric .* got max \|P - Pᵀ\| = 1"):
        solver.setup(sp.csc_matrix(skewed), np.zeros(2), A, -np.ones(2), np.ones(2))


def test_a_non_finite_solution_is_a_failure_with_the_last_good_x(monkeypatch):
    P, q, A, lo, hi = random_qp(3)
    solver = make_qp_solver("osqp")
    solver.setup(P, q, A, lo, hi)
    good = solver.solve()
    assert good.ok
    solve = solver._solver.solve

    def nan_solution(**kwargs):  # OSQP says "solved" but hands back NaNs
        res = solve(**kwargs)
        return SimpleNamespace(x=np.full_like(res.x, np.nan), y=res.y, info=res.info)

    monkeypatch.setattr(solver._solver, "solve", nan_solution)
    result = solver.solve()
    assert result.status is QpStatus.FAILED
    assert result.raw_status == "solved (non-finite solution)"
    np.testing.assert_array_equal(result.x, good.x)
    assert result.objective == np.inf


@pytest.mark.parametrize("name", ["daqp", "osqp"])
def test_a_lower_bound_update_alone_that_crosses_the_upper_bound_is_infeasible(name):
    P, q, A, lo, hi = random_qp(5)
    solver = make_qp_solver(name)
    solver.setup(P, q, A, lo, hi)
    first = solver.solve()
    assert first.ok
    crossed = lo.copy()
    crossed[-1] = hi[-1] + 0.1
    solver.update(l=crossed)
    result = solver.solve()
    assert result.status is QpStatus.INFEASIBLE
    assert result.raw_status.startswith(f"contradictory bounds: l[{len(lo) - 1}] = ")
    np.testing.assert_array_equal(result.x, first.x)
    solver.update(l=lo)  # consistent again: the original problem
    np.testing.assert_allclose(solver.solve().x, first.x, atol=TOL)


def test_an_empty_problem_solves_to_the_empty_vector():
    """No variables (DAQP accepts it): solve() returns, it does not raise."""
    solver = make_qp_solver("daqp")
    empty = sp.csc_matrix((0, 0))
    solver.setup(empty, np.zeros(0), empty, np.zeros(0), np.zeros(0))
    result = solver.solve()
    assert result.ok
    assert result.x.shape == (0,)
    assert result.objective == 0.0
