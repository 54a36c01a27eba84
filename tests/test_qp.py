"""Tests for drake_dmp.online.qp: every backend against Clarabel and scipy on seeded random QPs."""

import numpy as np
import pytest
import scipy.optimize as so
import scipy.sparse as sp

from drake_dmp.online.qp import QpStatus, make_qp_solver

BACKENDS = ["osqp", "daqp", "mathprog", "clarabel"]
TOL = 1e-5  # OSQP at eps 1e-7 + polishing; solutions are O(1)


def random_qp(seed, n=12, m_eq=2, m_in=6, density=0.5):
    """Feasible strictly convex QP with equalities, two-sided/one-sided rows and bounds."""
    rng = np.random.default_rng(seed)
    M = sp.random(n, n, density=density, random_state=rng).toarray()
    P = M @ M.T + 0.5 * np.eye(n)
    q = rng.standard_normal(n)
    z0 = rng.standard_normal(n)  # a strictly feasible point
    A_eq = rng.standard_normal((m_eq, n))
    A_in = sp.random(m_in, n, density=density, random_state=rng).toarray() + np.eye(m_in, n)
    slack = rng.uniform(0.1, 1.0, m_in)
    l_in = A_in @ z0 - slack
    u_in = A_in @ z0 + slack
    l_in[: m_in // 2] = -np.inf  # one-sided rows
    A = np.vstack([A_eq, A_in, np.eye(n)])
    lo = np.r_[A_eq @ z0, l_in, z0 - 0.3]
    hi = np.r_[A_eq @ z0, u_in, z0 + 0.3]
    return sp.csc_matrix(P), q, sp.csc_matrix(A), lo, hi


def scipy_qp(P, q, A, lo, hi):
    """Independent reference: SLSQP (active set) on the same QP."""
    P, A = P.toarray(), A.toarray()
    eq = lo == hi
    up = ~eq & np.isfinite(hi)
    dn = ~eq & np.isfinite(lo)
    cons = [
        {"type": "eq", "fun": lambda z: A[eq] @ z - hi[eq], "jac": lambda z: A[eq]},
        {"type": "ineq", "fun": lambda z: hi[up] - A[up] @ z, "jac": lambda z: -A[up]},
        {"type": "ineq", "fun": lambda z: A[dn] @ z - lo[dn], "jac": lambda z: A[dn]},
    ]
    res = so.minimize(
        lambda z: 0.5 * z @ P @ z + q @ z,
        np.zeros(len(q)),
        jac=lambda z: P @ z + q,
        constraints=cons,
        method="SLSQP",
        options={"ftol": 1e-12, "maxiter": 1000},
    )
    assert res.success, res.message
    return res.x


def clarabel_x(P, q, A, lo, hi):
    s = make_qp_solver("clarabel")
    s.setup(P, q, A, lo, hi)
    r = s.solve()
    assert r.status is QpStatus.SOLVED
    return r.x


def test_clarabel_matches_scipy():
    for seed in range(3):
        prob = random_qp(seed)
        np.testing.assert_allclose(clarabel_x(*prob), scipy_qp(*prob), atol=1e-5)


@pytest.mark.parametrize("name", BACKENDS)
def test_random_qps_agree_with_clarabel(name):
    for seed in range(10):
        P, q, A, lo, hi = random_qp(seed)
        s = make_qp_solver(name)
        s.setup(P, q, A, lo, hi)
        r = s.solve()
        assert r.ok, r.raw_status
        x_ref = clarabel_x(P, q, A, lo, hi)
        np.testing.assert_allclose(r.x, x_ref, atol=TOL)
        assert r.objective == pytest.approx(0.5 * x_ref @ P @ x_ref + q @ x_ref, abs=TOL)
        Ax = A @ r.x
        assert np.all(Ax >= lo - TOL)
        assert np.all(Ax <= hi + TOL)
        assert r.solve_ms >= 0.0


@pytest.mark.parametrize("name", BACKENDS)
def test_upper_triangular_p_is_accepted(name):
    P, q, A, lo, hi = random_qp(3)
    s = make_qp_solver(name)
    s.setup(sp.triu(P).tocsc(), q, A, lo, hi)
    np.testing.assert_allclose(s.solve().x, clarabel_x(P, q, A, lo, hi), atol=TOL)


@pytest.mark.parametrize("name", BACKENDS)
def test_updates_agree_with_fresh_solve(name):
    rng = np.random.default_rng(42)
    P, q, A, lo, hi = random_qp(7)
    s = make_qp_solver(name)
    s.setup(P, q, A, lo, hi)
    assert s.solve().ok
    for step in range(4):
        q = q + 0.3 * rng.standard_normal(q.shape)
        shift = 0.05 * rng.standard_normal(lo.shape)
        lo, hi = lo + shift, hi + shift
        kw = {"q": q, "l": lo, "u": hi}
        if step >= 2:  # values of P and A, same pattern
            P = P.copy()
            P.data *= 1.0 + 0.1 * step
            A = A.copy()
            A.data *= 1.0 + 0.05 * rng.standard_normal(A.nnz)
            kw.update(P=P, A=A)
        s.update(**kw)
        r = s.solve()
        assert r.ok, r.raw_status
        np.testing.assert_allclose(r.x, clarabel_x(P, q, A, lo, hi), atol=TOL)


@pytest.mark.parametrize("name", BACKENDS)
def test_infeasible_reports_status_and_finite_x(name):
    P, q, A, lo, hi = random_qp(1)
    s = make_qp_solver(name)
    s.setup(P, q, A, lo, hi)
    good = s.solve()
    assert good.ok
    # row 0 is an equality; |a0 . z| <= 1e3 is out of reach inside the box |z - z0| <= 0.3
    lo_bad, hi_bad = lo.copy(), hi.copy()
    lo_bad[0] = hi_bad[0] = 1e3
    n = P.shape[0]
    s.update(l=lo_bad, u=hi_bad)
    r = s.solve()
    assert r.status is QpStatus.INFEASIBLE, r.raw_status
    assert not r.ok
    assert np.all(np.isfinite(r.x))
    assert r.x.shape == (n,)
    np.testing.assert_array_equal(r.x, good.x)  # last good solution
    # recovers once the data is feasible again
    s.update(l=lo, u=hi)
    r = s.solve()
    assert r.ok
    np.testing.assert_allclose(r.x, good.x, atol=TOL)


@pytest.mark.parametrize("name", BACKENDS)
def test_contradictory_bounds_are_infeasible_not_an_exception(name):
    P, q, A, lo, hi = random_qp(2)
    s = make_qp_solver(name)
    s.setup(P, q, A, lo, hi)
    bad = hi.copy()
    bad[6] = lo[6] - 1.0  # a two-sided row
    s.update(u=bad)
    r = s.solve()
    assert r.status is QpStatus.INFEASIBLE
    assert "l[6]" in r.raw_status
    np.testing.assert_array_equal(r.x, np.zeros(P.shape[0]))  # no good solution yet
    s.update(u=hi)
    assert s.solve().ok


@pytest.mark.parametrize("name", BACKENDS)
def test_pattern_change_is_rejected(name):
    P, q, A, lo, hi = random_qp(4)
    s = make_qp_solver(name)
    s.setup(P, q, A, lo, hi)
    A2 = A.toarray()
    A2[-1, A2[-1] == 0] = 1.0  # fill a bound row
    with pytest.raises(ValueError, match="A must keep the sparsity pattern"):
        s.update(A=sp.csc_matrix(A2))
    with pytest.raises(ValueError, match="P must keep the setup shape"):
        s.update(P=sp.eye(3, format="csc"))
    with pytest.raises(ValueError, match=r"q must have shape \(12,\)"):
        s.update(q=np.zeros(3))


def test_explicit_zeros_reserve_pattern():
    """A row reserved with explicit zeros can be activated later by a value update."""
    P, q, A, lo, hi = random_qp(5)
    n = P.shape[0]
    m = A.shape[0]
    coo = A.tocoo()
    rows = np.r_[coo.row, np.full(n, m)]
    cols = np.r_[coo.col, np.arange(n)]
    A_res = sp.csc_matrix((np.r_[coo.data, np.zeros(n)], (rows, cols)), shape=(m + 1, n))
    assert A_res.nnz == A.nnz + n  # explicit zeros kept
    s = make_qp_solver("osqp")
    s.setup(P, q, A_res, np.r_[lo, -np.inf], np.r_[hi, np.inf])
    x_off = s.solve().x
    A_on = A_res.copy()
    A_on.data[A_on.indices == m] = 1.0 / np.sqrt(n)
    cap = np.sum(x_off) / np.sqrt(n) - 0.05  # cuts off the old optimum: active at the new one
    x_on = clarabel_x(P, q, A_on, np.r_[lo, -np.inf], np.r_[hi, cap])
    s.update(A=A_on, u=np.r_[hi, cap])
    r = s.solve()
    assert r.ok
    assert np.sum(r.x) / np.sqrt(n) == pytest.approx(cap, abs=TOL)
    np.testing.assert_allclose(r.x, x_on, atol=TOL)


def test_solver_exception_maps_to_failed(monkeypatch):
    P, q, A, lo, hi = random_qp(6)
    s = make_qp_solver("osqp")
    s.setup(P, q, A, lo, hi)

    def boom(*args, **kwargs):
        raise RuntimeError("kaboom")

    monkeypatch.setattr(s._solver, "solve", boom)
    r = s.solve()
    assert r.status is QpStatus.FAILED
    assert "kaboom" in r.raw_status
    assert np.all(np.isfinite(r.x))


def test_invalid_inputs():
    P, q, A, lo, hi = random_qp(0)
    with pytest.raises(ValueError, match="name must be one of"):
        make_qp_solver("gurobi")
    s = make_qp_solver("osqp")
    with pytest.raises(TypeError, match=r"P must be a scipy\.sparse matrix"):
        s.setup(P.toarray(), q, A, lo, hi)
    with pytest.raises(ValueError, match="P must be symmetric"):
        s.setup(P + sp.csc_matrix(np.tril(np.ones(P.shape), -1)), q, A, lo, hi)
    with pytest.raises(ValueError, match="A must have 12 columns"):
        s.setup(P, q, A[:, :5], lo, hi)
    with pytest.raises(ValueError, match="l must be <= u"):
        s.setup(P, q, A, hi + 1.0, hi)
    with pytest.raises(RuntimeError, match="before setup"):
        make_qp_solver("daqp").solve()


@pytest.mark.parametrize("name", BACKENDS)
def test_backends_follow_rows_that_become_equalities_and_back(name):
    """A bound update that moves a row between the two kinds (an equality is a separate
    constraint in the Drake programs, a sense per row in DAQP) is followed (scipy's SLSQP)."""
    P, q, A, lo, hi = random_qp(4)
    s = make_qp_solver(name)
    s.setup(P, q, A, lo, hi)
    assert s.solve().ok
    lo2, hi2 = lo.copy(), hi.copy()
    lo2[0] -= 0.5  # equality -> two-sided row
    hi2[5] = lo2[5] = 0.5 * (lo[5] + hi[5])  # two-sided row -> equality
    for bounds in ((lo2, hi2), (lo, hi)):
        s.update(l=bounds[0], u=bounds[1])
        r = s.solve()
        assert r.ok, r.raw_status
        np.testing.assert_allclose(r.x, scipy_qp(P, q, A, *bounds), atol=TOL)


@pytest.mark.parametrize("bad", [-1, 1.5, True, "3"])
def test_clarabel_retries_must_be_a_non_negative_int(bad):
    with pytest.raises(ValueError, match="retries must be a non-negative int; got"):
        make_qp_solver("clarabel", retries=bad)
