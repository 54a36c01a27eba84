"""The projector's support kernel, run as Python loops and compiled, against Clarabel.

:func:`~drake_dmp.online.projector.support_kernel` is what :func:`project` runs (numba);
``test_projector`` compares the compiled kernel with the numpy path only, which leaves the
kernel's own arithmetic unchecked when numba is off (as in a mutation run: mutmut's
trampoline cannot be compiled). Here the kernel itself, with the arguments
:func:`~drake_dmp.online.projector.project_timed` gives it, is compared with the
interior-point optimum of the same QP (10) and its outputs are recomputed from its weights.
"""

import numpy as np
import pytest
from test_projector import _random_problem

from drake_dmp.online.projector import _support_table, project_qp, support_kernel


def _run(kernel, x, R, H, kappa):
    F, D = R.shape[:2]
    lam, dist, residual, obj = np.empty((F, D)), np.empty((F, D)), np.empty((F, 2)), np.empty(F)
    finite = kernel(x, R, np.ascontiguousarray(H, dtype=float), float(kappa),
                    _support_table(D), lam, obj, residual, dist)  # fmt: skip
    return finite, lam, obj, residual, dist


@pytest.mark.parametrize("seed", range(3))
def test_kernel_is_the_qp_optimum(kernel_run, seed):
    kernel = kernel_run(support_kernel)
    rng = np.random.default_rng(100 + seed)
    for trial in range(30):
        x, R, H, kappa = _random_problem(rng, trial)
        finite, lam, obj, residual, dist = _run(kernel, x, R, H, kappa)
        assert finite
        ref = project_qp(x, R, H=H, kappa=kappa, backend="clarabel")
        np.testing.assert_allclose(lam.sum(axis=1), 1.0, atol=1e-12)
        assert np.all(lam >= 0)
        assert np.count_nonzero(lam > 0, axis=1).max() <= 3  # a vertex of the optimal face
        d = np.linalg.norm(x[:, None, :] - R, axis=-1)
        r = x - np.einsum("fd,fdi->fi", lam, R)
        J = np.einsum("fi,ij,fj->f", r, H, r) + kappa * np.sum(lam * d, axis=1)
        np.testing.assert_allclose(dist, d, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(residual, r, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(obj, J, rtol=1e-9, atol=1e-12)
        scale = 1 + np.abs(ref.objective)
        assert np.all(obj <= ref.objective + 1e-9 * scale)
        assert np.all(obj >= ref.objective - 1e-6 * scale)


def test_kernel_analytic_cases(kernel_run):
    """Three references (0, 0), (1, 0), (0, 1) (H = I, κ = 0): inside, a vertex, an edge."""
    kernel = kernel_run(support_kernel)
    tri = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    x = np.array([[0.2, 0.3], [-1.0, -2.0], [1.0, 1.0], [0.5, -1.0]])
    R = np.broadcast_to(tri, (4, 3, 2)).copy()
    finite, lam, obj, residual, _ = _run(kernel, x, R, np.eye(2), 0.0)
    assert finite
    np.testing.assert_allclose(lam[0], [0.5, 0.2, 0.3], atol=1e-12)  # barycentric
    np.testing.assert_allclose(lam[1], [1.0, 0.0, 0.0], atol=1e-12)  # nearest vertex
    np.testing.assert_allclose(lam[2], [0.0, 0.5, 0.5], atol=1e-12)  # onto the hypotenuse
    np.testing.assert_allclose(lam[3], [0.5, 0.5, 0.0], atol=1e-12)  # onto the x axis
    np.testing.assert_allclose(obj, [0.0, 5.0, 0.5, 1.0], atol=1e-12)
    np.testing.assert_allclose(residual[2], [0.5, 0.5], atol=1e-12)


def test_kernel_distance_term_picks_the_nearer_of_equal_points(kernel_run):
    """x on the segment between two references: κ > 0 pulls λ to the nearer one
    (min over t of κ (t l₁ + (1-t) l₂) with the residual 0 only at the true point, so
    the optimum trades residual against distance: λ on the nearer end grows)."""
    kernel = kernel_run(support_kernel)
    R = np.array([[[0.0, 0.0], [1.0, 0.0]]])
    x = np.array([[0.25, 0.0]])
    _, lam0, obj0, *_ = _run(kernel, x, R, np.eye(2), 0.0)
    np.testing.assert_allclose(lam0, [[0.75, 0.25]], atol=1e-12)
    assert obj0[0] == pytest.approx(0.0, abs=1e-15)
    kappa = 0.1
    _, lam, obj, *_ = _run(kernel, x, R, np.eye(2), kappa)
    # one DoF on the x axis: J(t) = (0.25 - t)² + κ (0.25 (1 - t) + 0.75 t), t = λ₂
    t = 0.25 - kappa * 0.5 / 2
    np.testing.assert_allclose(lam, [[1 - t, t]], atol=1e-12)
    np.testing.assert_allclose(obj, (0.25 - t) ** 2 + kappa * (0.25 + 0.5 * t), atol=1e-12)


@pytest.mark.parametrize("where", ["x", "R"])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_kernel_reports_non_finite_input(kernel_run, where, bad):
    kernel = kernel_run(support_kernel)
    x = np.zeros((2, 2))
    R = np.ones((2, 3, 2))
    (x if where == "x" else R)[1, 0] = bad
    assert not _run(kernel, x, R, np.eye(2), 0.0)[0]
