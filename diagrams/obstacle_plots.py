"""Figures of the 2-D scenarios in the paper's style (:mod:`drake_dmp.diagrams.obstacle_2d`).

Pink demonstrations, dashed black controller positions, grey obstacle / constraint. Each
function draws into the axes it is given (``ax=`` / ``axes=``) or into a new
:class:`matplotlib.figure.Figure` (no pyplot, no backend forced), and returns the figure;
:func:`plot_scenario` writes it to a file if asked.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from drake_dmp.diagrams.obstacle_2d import (
    DT,
    FIG11_OBSTACLE_VERTICES,
    ScenarioResult,
)
from drake_dmp.plotting import DEMO_COLOR, axes_grid

PINK = DEMO_COLOR


def _plot_demos(ax, curves, x: int, y: int | None = None) -> None:
    """Pink demonstration curves: ``x``/``y`` pick (times, q, q̇) columns as (index, dof)."""
    for c in curves:
        if y is None:
            ax.plot(c[0], x(c), color=PINK, lw=2.5, zorder=1)
        else:
            ax.plot(x(c), y(c), color=PINK, lw=2.5, zorder=1)


def plot_fig8(result: ScenarioResult, *, axes=None) -> Figure:
    """Fig. 8: (a) position, (b) velocity, (c) phase plane; (d)-(f) the same under pushes.

    Args:
        result: The ``fig8`` scenario.
        axes: A (2, 3) array of axes to draw into (default: a new figure).

    Returns:
        The figure of ``axes``.
    """
    fig, axes = axes_grid(axes, (2, 3), figsize=(13, 7.5))
    free = [r for r in result.runs if not r.pushes]
    pushed = [r for r in result.runs if r.pushes]
    for row, runs in ((0, free), (1, pushed)):
        ax_q, ax_v, ax_p = axes[row]
        _plot_demos(ax_q, result.demos, lambda c: c[1][:, 0])
        _plot_demos(ax_v, result.demos, lambda c: c[2][:, 0])
        _plot_demos(ax_p, result.demos, lambda c: c[1][:, 0], lambda c: c[2][:, 0])
        for r in runs:
            ax_q.plot(r.times, r.positions[:, 0], "k--", lw=1.2)
            ax_v.plot(r.times, r.velocities[:, 0], "k--", lw=1.2)
            ax_p.plot(r.positions[:, 0], r.velocities[:, 0], "k--", lw=1.2)
            ax_p.plot(r.positions[0, 0], r.velocities[0, 0], "ko", ms=3)
            for t in r.pushes:
                k = round(t / DT)
                for ax, y in ((ax_q, r.positions[k, 0]), (ax_v, r.velocities[k, 0])):
                    ax.plot(t, y, "kx", ms=7)
                ax_p.plot(r.positions[k, 0], r.velocities[k, 0], "kx", ms=7)
        ax_q.set(xlabel="t [s]", ylabel="q [rad]")
        ax_v.set(xlabel="t [s]", ylabel="q̇ [rad/s]")
        ax_p.set(xlabel="q [rad]", ylabel="q̇ [rad/s]")
    titles = [
        "(a) position",
        "(b) velocity",
        "(c) phase plane",
        "(d) pushes: position",
        "(e) pushes: velocity",
        "(f) pushes: phase plane",
    ]
    for ax, title in zip(axes.ravel(), titles, strict=True):
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
    fig.suptitle(
        "Fig. 8: implicit DS (8) from new starts and under pushes "
        "(pink: demonstrations, dashed: DS (8), x: push)",
        fontsize=11,
    )
    return fig


# -- the MPC diagram --------------------------------------------------------------------------


def _plane_axes(ax, result: ScenarioResult) -> None:
    for _, q, _ in result.demos:
        ax.plot(q[:, 0], q[:, 1], color=PINK, lw=2.5, zorder=1)
    ax.plot(*result.goal, "k*", ms=10, zorder=5)
    ax.set(xlabel="x", ylabel="y")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)


def plot_fig10(result: ScenarioResult, *, axes=None) -> Figure:
    """Fig. 10: (a) obstacle space with the constraint and predicted windows, (b) positions.

    Args:
        result: The ``fig10`` scenario.
        axes: Two axes to draw into (default: a new figure).

    Returns:
        The figure of ``axes``.
    """
    c = result.info["constraint"]
    fig, grid = axes_grid(axes, (1, 2), figsize=(13, 5.5), width_ratios=[1, 1.2])
    ax, axq = grid.ravel()
    _plane_axes(ax, result)
    # forbidden side h^T q + e > 0 of the constraint line, shaded
    xs = np.array([-1.3, 0.3])
    h, e = c.normal, c.offset
    ys = -(e + h[0] * xs) / h[1]
    far = 1.3 if h[1] > 0 else -0.15
    ax.fill_between(xs, ys, far, color="0.85", zorder=0, label="forbidden for t < 0.7 s")
    ax.plot(xs, ys, color="0.4", lw=1.5)
    for i, r in enumerate(result.runs):
        ax.plot(r.positions[:, 0], r.positions[:, 1], "k--", lw=1.3, zorder=3)
        ax.plot(r.positions[0, 0], r.positions[0, 1], "ko", ms=4)
        for t, w in result.info["windows"][i].items():
            ax.plot(w[:, 0], w[:, 1], "-", color="tab:blue", lw=1.5, alpha=0.8, zorder=4)
            k = round(t / DT)
            ax.plot(*r.positions[k], "o", color="tab:blue", ms=3, zorder=4)
    ax.plot([], [], "-", color="tab:blue", label="predicted window (P = 10)")
    ax.plot([], [], "k--", label="controller q")
    ax.plot([], [], color=PINK, lw=2.5, label="demonstrations q_d")
    ax.set(xlim=(-1.3, 0.3), ylim=(-0.15, 1.2), title="(a) obstacle space")
    ax.legend(loc="upper right", fontsize=8)
    for _, q, _ in result.demos:
        axq.plot(result.demos[0][0], q[:, 0], color=PINK, lw=2.5)
        axq.plot(result.demos[0][0], q[:, 1], color=PINK, lw=2.5)
    for r in result.runs:
        axq.plot(r.times, r.positions[:, 0], "k--", lw=1.2)
        axq.plot(r.times, r.positions[:, 1], "k:", lw=1.2)
    axq.axvspan(0.0, c.t_end, color="0.92", zorder=0)
    axq.axvline(c.t_end, color="0.4", lw=1)
    axq.text(c.t_end + 0.02, 0.9, "constraint released", fontsize=8)
    axq.plot([], [], "k--", label="x")
    axq.plot([], [], "k:", label="y")
    axq.legend(fontsize=8)
    axq.set(xlabel="t [s]", ylabel="q", title="(b) positions")
    axq.grid(alpha=0.3)
    fig.suptitle("Fig. 10: MPC (14) with one half-plane constraint, P = 10", fontsize=11)
    return fig


def plot_fig11(result: ScenarioResult, *, ax=None) -> Figure:
    """Fig. 11: obstacle avoidance with constraints from the ray cast (16), eight starts.

    Args:
        result: The ``fig11`` scenario.
        ax: Axes to draw into (default: a new figure).

    Returns:
        The figure of ``ax``.
    """
    fig, grid = axes_grid(None if ax is None else [[ax]], (1, 1), figsize=(7.5, 6.5))
    ax = grid[0, 0]
    _plane_axes(ax, result)
    ob = result.info["obstacle"]
    verts = FIG11_OBSTACLE_VERTICES
    ax.add_patch(Polygon(verts, closed=True, fc="0.75", ec="0.3", lw=1.5, zorder=2))
    for r in result.runs:
        ax.plot(r.positions[:, 0], r.positions[:, 1], "k--", lw=1.3, zorder=3)
        ax.plot(r.positions[0, 0], r.positions[0, 1], "ko", ms=4)
    ax.plot([], [], "k--", label="controller q")
    ax.plot([], [], color=PINK, lw=2.5, label="demonstrations q_d")
    ax.legend(loc="upper right", fontsize=8)
    ax.set(xlim=(-1.25, 0.25), ylim=(-0.15, 1.2))
    del ob
    tau = result.info["duration"]
    ax.set_title(f"Fig. 11: automatic constraint update by (16), P = 5, τ = {tau:g} s", fontsize=11)
    return fig


PLOTS = {"fig8": plot_fig8, "fig10": plot_fig10, "fig11": plot_fig11}


def plot_scenario(result: ScenarioResult, path: str | Path | None = None, *, dpi: int = 120):
    """Draw ``result`` in the paper's style; write it to ``path`` if given.

    Returns:
        The new :class:`~matplotlib.figure.Figure`.
    """
    fig = PLOTS[result.scenario](result)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=dpi)
    return fig
