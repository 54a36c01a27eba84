"""Tests for drake_dmp.online.generalization: the implicit DS (8), Proposition 1, reproduction."""

import numpy as np
import pytest

from drake_dmp import learn
from drake_dmp.demonstrations.synthetic import minimum_jerk_set
from drake_dmp.online.generalization import generalize
from drake_dmp.online.references import ReferenceTable

STARTS = np.array([[0.0, 0.0], [0.2, 0.5], [0.5, 0.1], [-0.2, 0.3], [0.3, -0.2], [0.1, 0.6]])
GOAL = np.array([1.0, 1.0])


@pytest.fixture(scope="module")
def primitives():
    demos = minimum_jerk_set(STARTS, GOAL, duration=1.0)
    return learn(demos, 5, optimize_basis=True)


@pytest.mark.parametrize("d", range(6))
def test_reproduces_demonstration_from_its_start(primitives, d):
    table = ReferenceTable(primitives, dt=0.01)
    x0 = primitives.initial_states[:, d]
    out = generalize(primitives, x0[:, 0] + GOAL, x0[:, 1], goal=GOAL, references=table)
    ref = table.reference_trajectory(d, len(out.trajectory.times) - 1, goal=GOAL)
    np.testing.assert_allclose(out.trajectory.positions, ref.positions, atol=1e-9)
    np.testing.assert_allclose(out.residuals, 0.0, atol=1e-9)
    # and the analytic minimum-jerk demonstration itself (learned with N = 5)
    t = out.trajectory.times
    s = np.clip(t, 0, 1)
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    q_true = STARTS[d] + shape[:, None] * (GOAL - STARTS[d])
    extent = np.abs(GOAL - STARTS[d]).max()
    assert np.abs(out.trajectory.positions - q_true).max() < 0.02 * extent + 1e-3


def test_proposition_1_residual_decays_with_A_bar(primitives):
    """x[k+1] - R[k+1] λ*[k] = Ā (x[k] - R[k] λ*[k]) at every step, from outside the hull."""
    table = ReferenceTable(primitives, dt=0.01)
    out = generalize(primitives, [2.0, -0.5], [1.0, -2.0], goal=GOAL, references=table, kappa=0.0)
    K = len(out.trajectory.times) - 1
    R = table.states(K)
    lam = out.weights
    pred = np.einsum("kfd,kfdi->kfi", lam[:-1], R[1:])  # R[k+1] λ*[k]
    lhs = out.states[1:] - pred
    rhs = out.residuals[:-1] @ table.A_d.T
    np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-12)
    assert np.abs(out.residuals[0]).max() > 0.1  # it did start outside
    # the re-optimised residual is never larger than the propagated one (H = I)
    assert np.all(
        np.linalg.norm(out.residuals[1:], axis=-1) <= np.linalg.norm(rhs, axis=-1) + 1e-12
    )


@pytest.mark.parametrize(("kappa", "tol"), [(0.0, 1e-10), (1e-6, 1e-5)])
def test_inside_hull_stays_convex_combination(primitives, kappa, tol):
    """Exact for κ = 0; κ > 0 trades an O(κ) residual for the distance term."""
    table = ReferenceTable(primitives, dt=0.01)
    lam0 = np.array([0.1, 0.3, 0.0, 0.2, 0.4, 0.0])
    x0 = np.einsum("d,fdi->fi", lam0, table.window(0)[0][0])
    out = generalize(
        primitives, x0[:, 0] + GOAL, x0[:, 1], goal=GOAL, references=table, kappa=kappa
    )
    K = len(out.trajectory.times) - 1
    np.testing.assert_allclose(out.residuals, 0.0, atol=tol)
    # x[k+1] = R[k+1] λ*[k]
    R = table.states(K)
    pred = np.einsum("kfd,kfdi->kfi", out.weights[:-1], R[1:])
    np.testing.assert_allclose(out.states[1:], pred, atol=tol)


@pytest.mark.parametrize("start", [[2.0, -0.5], [-1.0, 2.0], [0.3, 0.4]])
def test_settles_at_goal(primitives, start):
    goal = np.array([0.5, -2.0])  # a goal other than the demonstrations'
    out = generalize(primitives, start, [0.0, 0.0], goal=goal, duration=0.8)
    assert out.trajectory.times[-1] == pytest.approx(1.2)
    np.testing.assert_allclose(out.trajectory.positions[-1], goal, atol=1e-2)
    assert np.all(np.isfinite(out.weights))
    np.testing.assert_allclose(out.weights.sum(axis=-1), 1.0, atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"q0": [1.0]}, r"q0 must have shape \(2,\); got shape \(1,\)"),
        ({"q0": [1.0, 1.0], "qd0": [np.nan, 0.0]}, "qd0 must be finite"),
        ({"q0": [1.0, 1.0], "t_end": -1.0}, r"t_end must be a finite number > 0 \(seconds\)"),
    ],
)
def test_errors(primitives, kwargs, match):
    with pytest.raises(ValueError, match=match):
        generalize(primitives, **kwargs)


def test_result_repr_is_a_compact_summary(primitives):
    result = generalize(primitives, primitives.goal + 0.5)
    text = repr(result)
    K1, F, D = result.weights.shape
    assert text.startswith(f"GeneralizationResult({K1} steps over ")
    assert f"F={F} DoF, D={D} demonstrations" in text
    error = np.max(np.abs(result.trajectory.positions[-1] - result.goal))
    assert f"final |q - goal|={error:.3g}" in text
    assert "array(" not in text
    assert len(text) < 250


def test_one_step_at_a_time_with_a_weight_matrix(primitives):
    """generalize is (8) step by step: ZOH of u(λ) with λ from (10) with the H and κ given,
    recomputed here from the projector and the exact discrete dynamics."""
    from drake_dmp.online.projector import project

    H, kappa = np.array([[4.0, 0.8], [0.8, 0.5]]), 0.02
    q0 = np.array([0.9, -0.3])
    out = generalize(primitives, q0, [0.5, 0.2], H=H, kappa=kappa, t_end=0.3)
    assert out.trajectory.dof_names == primitives.dof_names
    table = ReferenceTable(primitives, dt=0.01)
    K = len(out.trajectory.times) - 1
    x = out.states[0]
    for k in range(K):
        R, u = table.window(k)
        lam = project(x, R[0], H=H, kappa=kappa).weights
        np.testing.assert_allclose(out.weights[k], lam, atol=1e-12)
        drive = np.sum(u[0] * lam, axis=-1)
        x = x @ table.A_d.T + drive[:, None] * table.B_d
        np.testing.assert_allclose(out.states[k + 1], x, rtol=1e-12, atol=1e-12)
    # and H matters: the identity gives another motion from this start
    plain = generalize(primitives, q0, [0.5, 0.2], kappa=kappa, t_end=0.3)
    assert np.abs(plain.weights - out.weights).max() > 1e-3


def test_more_argument_errors(primitives):
    other = learn(minimum_jerk_set(STARTS[:3], GOAL, duration=1.0), 4, optimize_basis=False)
    with pytest.raises(ValueError, match="references must be a ReferenceTable built from primi"):
        generalize(primitives, [1.0, 1.0], references=ReferenceTable(other, dt=0.01))
    with pytest.raises(ValueError, match=r"qd0 must have shape \(2,\); got shape \(3,\)"):
        generalize(primitives, [1.0, 1.0], [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"goal must have shape \(2,\)"):
        generalize(primitives, [1.0, 1.0], goal=[1.0])
    with pytest.raises(ValueError, match=r"kappa must be a finite number >= 0; got -1"):
        generalize(primitives, [1.0, 1.0], kappa=-1.0)
    with pytest.raises(TypeError, match="primitives must be a PrimitiveSet"):
        generalize("p", [1.0, 1.0])
    for name in ("dt", "duration", "t_end"):
        with pytest.raises(TypeError, match=f"{name} must be a finite number"):
            generalize(primitives, [1.0, 1.0], **{name: "1"})
