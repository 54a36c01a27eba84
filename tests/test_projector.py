"""Tests for drake_dmp.online.projector: the exact projector (10) against Clarabel and geometry."""

import numpy as np
import pytest

from drake_dmp.compiled import compiled, numba_enabled
from drake_dmp.online.projector import (
    project,
    project_numpy,
    project_qp,
    project_timed,
    support_kernel,
)


def _random_problem(rng, trial, F=3):
    D = int(rng.integers(1, 8))
    R = rng.standard_normal((F, D, 2)) * rng.uniform(0.01, 3.0)
    x = rng.standard_normal((F, 2)) * 2.0
    if trial % 3 == 0:  # inside the hull
        x = np.einsum("fd,fdi->fi", rng.dirichlet(np.ones(D), F), R)
    if trial % 7 == 0:  # coincident references (end of a motion)
        R[:] = R[:, :1]
    if trial % 5 == 0:  # collinear references
        R[..., 1] = 2.0 * R[..., 0]
    H = np.diag(rng.uniform(0.1, 100.0, 2)) if trial % 2 else np.eye(2)
    if trial % 4 == 1:  # a full SPD matrix (coupled x/v residuals)
        L = rng.standard_normal((2, 2))
        H = L @ L.T + 0.1 * np.eye(2)
    if trial % 11 == 0:
        H = np.diag([1.0, 0.0])  # PSD, singular
    kappa = [0.0, 1e-6, 1e-2, 1.0][trial % 4]
    return x, R, H, kappa


@pytest.mark.parametrize("solver", [project, project_numpy])
@pytest.mark.parametrize("seed", range(4))
def test_matches_clarabel(seed, solver):
    rng = np.random.default_rng(seed)
    for trial in range(40):
        x, R, H, kappa = _random_problem(rng, trial)
        ours = solver(x, R, H=H, kappa=kappa)
        ref = project_qp(x, R, H=H, kappa=kappa, backend="clarabel")
        np.testing.assert_allclose(ours.weights.sum(axis=1), 1.0, atol=1e-12)
        assert np.all(ours.weights >= 0)
        for out in (ours, ref):  # the reported values, recomputed here from the weights
            dist = np.linalg.norm(x[:, None, :] - R, axis=-1)
            residual = x - np.einsum("fd,fdi->fi", out.weights, R)
            J = np.einsum("fi,ij,fj->f", residual, H, residual) + kappa * np.sum(
                out.weights * dist, axis=1
            )
            np.testing.assert_allclose(out.distances, dist, rtol=1e-12, atol=1e-14)
            np.testing.assert_allclose(out.residual, residual, rtol=1e-9, atol=1e-12)
            np.testing.assert_allclose(out.objective, J, rtol=1e-9, atol=1e-12)
        # never worse than the interior-point optimum (up to its own accuracy)
        assert np.all(ours.objective <= ref.objective + 1e-9 * (1 + np.abs(ref.objective)))
        assert np.all(ours.objective >= ref.objective - 1e-6 * (1 + np.abs(ref.objective)))


def test_inside_hull_zero_residual_and_nearest_tie_break():
    R = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    x = np.array([0.5, 0.5])  # centre of the square: many exact combinations
    out = project(x, R, kappa=1e-3)
    np.testing.assert_allclose(out.residual, 0.0, atol=1e-12)
    # all four are equally far: the objective must equal κ·l for any exact combination
    np.testing.assert_allclose(out.objective, 1e-3 * np.sqrt(0.5))
    x = np.array([0.2, 0.1])
    np.testing.assert_allclose(project(x, R).residual, 0.0, atol=1e-12)  # κ = 0: exact
    out = project(x, R, kappa=1e-8)  # κ > 0 trades O(κ) residual for the nearest reference
    assert np.abs(out.residual).max() < 1e-7
    assert out.weights[0, 0] == pytest.approx(out.weights.max())


def test_outside_hull_projects_onto_segment():
    R = np.array([[0.0, 0.0], [2.0, 0.0]])
    out = project(np.array([0.5, 3.0]), R)
    np.testing.assert_allclose(out.weights, [[0.75, 0.25]])
    np.testing.assert_allclose(out.residual, [[0.0, 3.0]])


def test_single_dof_shapes():
    rng = np.random.default_rng(3)
    out = project(rng.standard_normal(2), rng.standard_normal((5, 2)))
    assert out.weights.shape == (1, 5)
    assert out.residual.shape == (1, 2)


@pytest.mark.parametrize("backend", ["osqp", "daqp", "mathprog"])
def test_qp_backends_agree_with_clarabel(backend):
    rng = np.random.default_rng(7)
    R = rng.standard_normal((4, 5, 2))
    x = rng.standard_normal((4, 2))
    ref = project_qp(x, R, kappa=1e-2, backend="clarabel")
    out = project_qp(x, R, kappa=1e-2, backend=backend)
    np.testing.assert_allclose(out.objective, ref.objective, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(project(x, R, kappa=1e-2).objective, ref.objective, rtol=1e-6)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"H": np.eye(3)}, r"H must be a finite \(2, 2\)"),
        ({"H": np.array([[1.0, 2.0], [0.0, 1.0]])}, "H must be symmetric"),
        ({"H": np.diag([1.0, -1.0])}, "H must be positive semidefinite"),
        ({"kappa": -1.0}, "kappa must be a finite number >= 0"),
    ],
)
def test_option_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        project(np.zeros((1, 2)), np.ones((1, 3, 2)), **kwargs)


@pytest.mark.parametrize("solver", [project, project_numpy, project_qp])
@pytest.mark.parametrize(
    ("name", "bad"),
    [
        ("x", np.array([[1 + 1j, 0.0]])),
        ("x", np.array([["1", "0"]])),
        ("x", np.array([[True, False]])),
        ("R", np.ones((1, 3, 2), dtype=complex)),
        ("H", np.eye(2, dtype=complex)),
    ],
)
def test_non_real_inputs_are_rejected(solver, name, bad):
    """Before: complex values lost their imaginary part, strings were parsed, bools taken as 0/1."""
    args = {"x": np.zeros((1, 2)), "R": np.ones((1, 3, 2))} | {name: bad}
    H = args.pop("H", None)
    with pytest.raises(TypeError, match=f"{name} must be an array of real numbers; got"):
        solver(args["x"], args["R"], H=H)


def test_weight_matrix_scale_trades_against_kappa():
    """H and κ are weighed against each other: H → 4H is κ → κ/4 (a 1/4 of the objective)."""
    R = np.array([[[0.0, 0.0], [1.0, 0.0], [0.3, 0.9]]])
    x = np.array([[0.4, 0.5]])  # inside the hull, nearest to the third reference
    H = np.array([[2.0, 0.5], [0.5, 1.0]])
    a, b = project(x, R, H=4 * H, kappa=0.3), project(x, R, H=H, kappa=0.3 / 4)
    np.testing.assert_allclose(a.weights, b.weights, atol=1e-12)
    np.testing.assert_allclose(a.objective, 4 * b.objective, rtol=1e-12)
    c = project(x, R, H=H, kappa=0.3)  # a different trade: more weight on the nearest
    assert c.weights[0, 2] > b.weights[0, 2] + 1e-3


def test_shape_errors():
    with pytest.raises(ValueError, match=r"x must have shape \(F, 2\)"):
        project(np.zeros((2, 3)), np.zeros((2, 4, 2)))
    with pytest.raises(ValueError, match=r"R must have shape \(F, D, 2\)"):
        project(np.zeros((2, 2)), np.zeros((3, 4, 2)))
    with pytest.raises(ValueError, match="must be finite"):
        project(np.full((1, 2), np.nan), np.zeros((1, 4, 2)))


@pytest.mark.skipif(not numba_enabled(), reason="numba not installed or DRAKE_DMP_NUMBA=0")
def test_compiled_kernel_matches_numpy_path():
    """The compiled kernel and the vectorised numpy path: same optimum, same weights."""
    assert compiled(support_kernel) is not None
    rng = np.random.default_rng(11)
    for trial in range(300):
        x, R, H, kappa = _random_problem(rng, trial, F=4)
        fast, sections = project_timed(x, R, H=H, kappa=kappa)
        ref = project_numpy(x, R, H=H, kappa=kappa)
        assert len(sections) == 3
        assert all(t >= 0 for t in sections)
        np.testing.assert_allclose(fast.objective, ref.objective, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(fast.distances, ref.distances, rtol=1e-14, atol=1e-14)
        if kappa > 0 and trial % 11 and trial % 5:
            # unique weights (κ > 0, H regular, references not collinear)
            np.testing.assert_allclose(fast.weights, ref.weights, atol=1e-8)
            np.testing.assert_allclose(fast.residual, ref.residual, atol=1e-8)


def test_numpy_path_errors_match():
    with pytest.raises(ValueError, match="must be finite"):
        project_numpy(np.full((1, 2), np.nan), np.zeros((1, 4, 2)))
    with pytest.raises(ValueError, match=r"R must have shape \(F, D, 2\)"):
        project(np.zeros((2, 2)), np.zeros((2, 4, 3)))
    with pytest.raises(ValueError, match="must be finite"):
        project(np.zeros((1, 2)), np.full((1, 4, 2), np.inf))
