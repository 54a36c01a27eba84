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


@pytest.fixture
def loops(monkeypatch):
    """``project`` on its kernel branch with the kernel as Python loops (numba on or off)."""
    import drake_dmp.online.projector as projector

    monkeypatch.setattr(projector, "compiled", lambda kernel: kernel)
    return projector


def test_kernel_branch_of_project_is_the_qp_optimum(loops):
    rng = np.random.default_rng(7)
    for trial in range(24):
        x, R, H, kappa = _random_problem(rng, trial)
        out, sections = loops.project_timed(x, R, H=H, kappa=kappa)
        ref = project_qp(x, R, H=H, kappa=kappa, backend="clarabel")
        assert len(sections) == 3
        assert min(sections) >= 0.0
        scale = 1 + np.abs(ref.objective)
        assert np.all(out.objective <= ref.objective + 1e-9 * scale)
        assert np.all(out.objective >= ref.objective - 1e-6 * scale)
        np.testing.assert_allclose(out.weights.sum(axis=1), 1.0, atol=1e-12)
    # no H is the identity; one DoF keeps a leading axis
    x, R = rng.standard_normal(2), rng.standard_normal((4, 2))
    plain = loops.project(x, R, kappa=0.1)
    np.testing.assert_array_equal(
        plain.weights, loops.project(x, R, H=np.eye(2), kappa=0.1).weights
    )
    assert plain.weights.shape == (1, 4)


@pytest.mark.parametrize(
    ("args", "kind", "match"),
    [
        ({"x": [["1", "0"]]}, TypeError, r"^x must be an array of real numbers; got"),
        ({"R": np.ones((1, 3, 2), dtype=complex)}, TypeError, r"^R must be an array of real"),
        ({"H": np.eye(2, dtype=complex)}, TypeError, r"^H must be an array of real numbers"),
        ({"H": np.diag([1.0, -1.0])}, ValueError, r"^H must be positive semidefinite"),
        ({"kappa": float("nan")}, ValueError, r"^kappa must be a finite number >= 0; got nan"),
        ({"x": np.zeros((1, 3))}, ValueError, r"^x must have shape \(F, 2\) or \(2,\)"),
        ({"R": np.zeros((1, 0, 2))}, ValueError, r"^R must have shape \(F, D, 2\)"),
        ({"x": [[np.inf, 0.0]]}, ValueError, r"^x and R must be finite$"),
    ],
)
def test_kernel_branch_errors_name_the_argument(loops, args, kind, match):
    call = {"x": np.zeros((1, 2)), "R": np.ones((1, 3, 2))} | args
    with pytest.raises(kind, match=match):
        loops.project(call.pop("x"), call.pop("R"), **call)


def test_exact_ties_keep_the_first_support_on_both_paths(loops):
    """The centre of a square is the midpoint of both diagonals and lies in four triangles
    (objective 0 for each, κ = 0): the first support in the enumeration order, the
    diagonal {0, 2}, is kept by the kernel and by the numpy path alike."""
    R = np.array([[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]])
    x = np.array([[0.5, 0.5]])
    for out in (loops.project(x, R), loops.project_numpy(x, R)):
        np.testing.assert_array_equal(out.weights, [[0.5, 0.0, 0.5, 0.0]])
        assert out.objective[0] == 0.0


def test_a_failed_reference_solve_names_the_backend_and_its_status(monkeypatch):
    from drake_dmp.online.qp import OsqpBackend

    def fail(self, t0):
        raise RuntimeError("boom")

    monkeypatch.setattr(OsqpBackend, "_solve_backend", fail)
    with pytest.raises(
        RuntimeError, match=r"^projection QP with backend 'osqp' failed: RuntimeError: boom$"
    ):
        project_qp(np.zeros((1, 2)), np.ones((1, 3, 2)), backend="osqp")


def test_a_reference_that_is_also_a_midpoint_is_its_own_weight(loops):
    """x = r₃ = (r₁ + r₂)/2 (κ = 0): λ = e₃ (objective 0 from the single support) ties with
    λ = (0, ½, ½, 0); the earlier, smaller support is kept by the kernel and numpy path."""
    R = np.array([[[0.0, 1.0], [-1.0, -1.0], [1.0, -1.0], [0.0, -1.0]]])
    x = np.array([[0.0, -1.0]])
    for out in (loops.project(x, R), loops.project_numpy(x, R)):
        np.testing.assert_array_equal(out.weights, [[0.0, 0.0, 0.0, 1.0]])
        assert out.objective[0] == 0.0
