"""drake_dmp.plotting and the figure helpers: artists and their data, never pixels."""

import numpy as np
import pytest
from matplotlib.figure import Figure

from drake_dmp import generalize
from drake_dmp.demonstrations.synthetic import minimum_jerk_set
from drake_dmp.learning.learn import learn
from drake_dmp.model.basis import gaussian_basis
from drake_dmp.plotting import (
    DEMO_COLOR,
    axes_grid,
    plot_basis,
    plot_generalization,
    plot_reproductions,
)


@pytest.fixture(scope="module")
def demos():
    starts = np.array([[1.0, 0.5, -0.3], [0.6, 1.0, 0.2], [1.2, -0.4, 0.5]])
    return minimum_jerk_set(starts, np.zeros(3), duration=[1.0, 1.2, 0.9])


@pytest.fixture(scope="module")
def prims(demos):
    return learn(demos, 5, optimize_basis=False, progress=False)


def _raw(demos):
    return [d.times for d in demos], [d.positions for d in demos]


def test_basis_lines_are_the_basis_and_the_forcing_terms(prims):
    fig = plot_basis(prims, 1)
    assert isinstance(fig, Figure)
    ax_psi, ax_u = fig.axes
    assert len(ax_psi.lines) == prims.n_basis
    s = ax_psi.lines[0].get_xdata()
    psi = gaussian_basis(s, prims.centers[1], prims.widths[1])
    for k, line in enumerate(ax_psi.lines):
        np.testing.assert_allclose(line.get_ydata(), psi[:, k])
    assert len(ax_u.lines) == prims.n_demos
    np.testing.assert_allclose(ax_u.lines[2].get_ydata(), prims.forcing(s)[:, 1, 2])
    with pytest.raises(ValueError, match="dof must be in"):
        plot_basis(prims, 7)


def test_reproductions_per_dof_match_reproduce(prims, demos):
    times, positions = _raw(demos)
    fig = plot_reproductions(prims, times, positions)
    assert len(fig.axes) == 3
    for f, ax in enumerate(fig.axes):
        assert len(ax.lines) == 2 * prims.n_demos
        demo, repro = ax.lines[2], ax.lines[3]  # demonstration 1
        assert demo.get_color() == DEMO_COLOR
        np.testing.assert_allclose(demo.get_ydata(), positions[1][:, f])
        expected = prims.reproduce(1, times=times[1]).positions[:, f]
        np.testing.assert_allclose(repro.get_ydata(), expected)
        # the learned system reproduces the demonstration closely (independent of plotting)
        assert np.abs(repro.get_ydata() - demo.get_ydata()).max() < 0.05


def test_reproductions_in_given_axes_and_plane(prims, demos):
    times, positions = _raw(demos)
    two = prims.select([0, 1])
    fig = Figure()
    ax = fig.add_subplot()
    out = plot_reproductions(two, times, [q[:, :2] for q in positions], ax=ax)
    assert out is fig
    assert len(ax.lines) == 2 * two.n_demos  # x-y plane for 2 DoF
    np.testing.assert_allclose(ax.lines[0].get_xdata(), positions[0][:, 0])
    np.testing.assert_allclose(ax.lines[0].get_ydata(), positions[0][:, 1])
    with pytest.raises(ValueError, match="must hold D=3 demonstrations"):
        plot_reproductions(prims, times[:2], positions[:2])
    with pytest.raises(ValueError, match="plane=True needs 2 DoF"):
        plot_reproductions(prims, times, positions, plane=True)


def test_generalization_weights_are_convex(prims):
    result = generalize(prims, np.array([0.9, 0.2, 0.0]))
    fig = plot_generalization(result, prims, dof=2)
    ax_q, ax_w = fig.axes
    dashed = [line for line in ax_q.lines if line.get_linestyle() == "--"]
    assert len(dashed) == 3
    np.testing.assert_allclose(dashed[0].get_ydata(), result.trajectory.positions[:, 0])
    weights = np.array([line.get_ydata() for line in ax_w.lines])  # (D, K+1)
    assert weights.shape[0] == prims.n_demos
    np.testing.assert_allclose(weights.sum(axis=0), 1.0, atol=1e-6)
    assert weights.min() > -1e-6


def test_axes_grid_checks_what_it_gets():
    fig = Figure()
    axes = fig.subplots(1, 2)
    out, grid = axes_grid(axes, (2, 1), figsize=(1, 1))
    assert out is fig
    assert grid.shape == (2, 1)
    with pytest.raises(ValueError, match="axes must be 3 matplotlib Axes"):
        axes_grid(axes, (3, 1), figsize=(1, 1))
    with pytest.raises(ValueError, match="one figure"):
        axes_grid([axes[0], Figure().add_subplot()], (2, 1), figsize=(1, 1))
