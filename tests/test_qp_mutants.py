"""online.qp behaviours a caller relies on that test_qp.py left open (sampled mutation run).

Small QPs with closed-form solutions: the problem data copied at setup, integer input,
bounds-only updates on OSQP, a variable absent from P, DAQP's statuses and iteration
count, and the messages of malformed vectors.
"""

import numpy as np
import pytest
import scipy.sparse as sp

from drake_dmp.online.qp import QpStatus, make_qp_solver

BACKENDS = ["osqp", "daqp"]
TIGHT = {"osqp": {"eps_abs": 1e-10, "eps_rel": 1e-10, "polishing": True}, "daqp": {}}


def _box_qp():
    """min ½|x|² - [2, 1]ᵀx s.t. x₁ + x₂ ≤ 1, 0 ≤ x ≤ 5: x* = (1, 0)."""
    P = sp.csc_matrix(np.eye(2))
    q = np.array([-2.0, -1.0])
    A = sp.csc_matrix(np.array([[1.0, 1.0], [1.0, 0.0], [0.0, 1.0]]))
    l = np.array([-np.inf, 0.0, 0.0])  # noqa: E741
    u = np.array([1.0, 5.0, 5.0])
    return P, q, A, l, u


@pytest.mark.parametrize("name", BACKENDS)
def test_setup_keeps_its_own_copy_of_the_problem(name):
    """Overwriting the caller's arrays after setup does not change the problem solved."""
    P, q, A, l, u = _box_qp()  # noqa: E741
    solver = make_qp_solver(name, **TIGHT[name])
    solver.setup(P, q, A, l, u)
    P.data[:] = 100.0
    A.data[:] = -3.0
    q[:] = 7.0
    l[:] = -1.0
    u[:] = 0.5
    result = solver.solve()
    assert result.status is QpStatus.SOLVED
    np.testing.assert_allclose(result.x, [1.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(result.objective, -1.5, atol=1e-6)  # ½·1 - 2


@pytest.mark.parametrize("name", BACKENDS)
def test_integer_problem_data_is_read_as_floats(name):
    """min ½ xᵀ diag(2, 4) x - [2, 4]ᵀx, 0 ≤ x ≤ 3, given as integers: x* = (1, 1)."""
    P = sp.csc_matrix(np.array([[2, 0], [0, 4]], dtype=np.int64))
    A = sp.csc_matrix(np.eye(2, dtype=np.int64))
    solver = make_qp_solver(name, **TIGHT[name])
    solver.setup(P, np.array([-2, -4]), A, np.array([0, 0]), np.array([3, 3]))
    result = solver.solve()
    assert result.status is QpStatus.SOLVED
    np.testing.assert_allclose(result.x, [1.0, 1.0], atol=1e-6)
    np.testing.assert_allclose(result.objective, -3.0, atol=1e-6)


def test_osqp_update_of_the_lower_bounds_alone_is_applied():
    P, q, A, l, u = _box_qp()  # noqa: E741
    solver = make_qp_solver("osqp", **TIGHT["osqp"])
    solver.setup(P, q, A, l, u)
    np.testing.assert_allclose(solver.solve().x, [1.0, 0.0], atol=1e-6)
    solver.update(l=np.array([-np.inf, 0.0, 0.6]))  # x₂ ≥ 0.6: x* = (0.4, 0.6)
    np.testing.assert_allclose(solver.solve().x, [0.4, 0.6], atol=1e-6)
    solver.update(u=np.array([0.5, 5.0, 5.0]))  # x₁ + x₂ ≤ 0.5 against x₂ ≥ 0.6
    assert solver.solve().status is QpStatus.INFEASIBLE


def test_osqp_variable_missing_from_p_keeps_the_problem_size():
    """P with an empty last row and column (x₃ enters only linearly): an LP in x₃."""
    P = sp.csc_matrix(np.diag([1.0, 1.0, 0.0]))
    q = np.array([-1.0, -1.0, 1.0])
    A = sp.csc_matrix(np.eye(3))
    solver = make_qp_solver("osqp", **TIGHT["osqp"])
    solver.setup(P, q, A, np.array([-5.0, -5.0, -2.0]), np.array([5.0, 0.5, 2.0]))
    result = solver.solve()
    assert result.status is QpStatus.SOLVED
    np.testing.assert_allclose(result.x, [1.0, 0.5, -2.0], atol=1e-5)


def test_daqp_reports_its_iterations_and_an_iteration_limit():
    P, q, A, l, u = _box_qp()  # noqa: E741
    solver = make_qp_solver("daqp")
    solver.setup(P, q, A, l, u)
    result = solver.solve()
    assert result.status is QpStatus.SOLVED
    assert result.iterations >= 1  # the row x₁ + x₂ ≤ 1 and the bound x₂ ≥ 0 were added
    limited = make_qp_solver("daqp", iter_limit=1)
    limited.setup(P, q, A, l, u)
    out = limited.solve()
    assert out.status is QpStatus.MAX_ITER
    assert out.raw_status == "exitflag -4"


def test_daqp_refuses_a_non_convex_problem_at_setup():
    P = sp.csc_matrix(np.array([[1.0, 0.0], [0.0, -1.0]]))  # indefinite
    with pytest.raises(
        ValueError, match=r"DAQP setup failed with exitflag -5 \(is P positive definite"
    ):
        make_qp_solver("daqp").setup(
            P, np.zeros(2), sp.csc_matrix(np.eye(2)), -np.ones(2), np.ones(2)
        )


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"q": np.zeros(3)}, r"q must have shape \(2,\); got \(3,\)"),
        ({"q": np.array([0.0, np.inf])}, r"q must be finite; got"),
        ({"l": np.array([np.nan, 0.0, 0.0])}, r"l must be non-NaN; got"),
    ],
)
def test_malformed_vectors_are_named(change, match):
    P, q, A, l, u = _box_qp()  # noqa: E741
    data = {"P": P, "q": q, "A": A, "l": l, "u": u} | change
    with pytest.raises(ValueError, match=match):
        make_qp_solver("daqp").setup(**data)
