"""Figures of learned primitives and generalised motions (matplotlib only, no Drake).

Every function draws into the axes it is given (``ax=``) or into a new
:class:`matplotlib.figure.Figure` (no pyplot, no backend forced: a notebook shows the
returned figure, a script calls ``fig.savefig(path)``), and returns the figure.

- :func:`plot_basis`: the Gaussian basis functions ψ_n(s) of one DoF and the forcing terms
  u_fd(s) = Σ_n w_fdn ψ_n(s) of its D demonstrations (Sec. 3 of the paper).
- :func:`plot_reproductions`: each demonstration against its learned system integrated
  from the same initial state, position over time per DoF (or the x-y plane for 2 DoF).
- :func:`plot_generalization`: a motion of the implicit DS (8) from a new start, with the
  convex-combination weights λ_d(t) of one DoF.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from drake_dmp.model.basis import gaussian_basis
from drake_dmp.model.primitives import PrimitiveSet
from drake_dmp.online.generalization import GeneralizationResult

__all__ = [
    "DEMO_COLOR",
    "axes_grid",
    "plot_basis",
    "plot_generalization",
    "plot_reproductions",
]

#: Colour of demonstrations (the paper's pink).
DEMO_COLOR = "#f4a6c6"


def axes_grid(
    axes, shape: tuple[int, int], *, figsize: tuple[float, float], **gridspec
) -> tuple[Figure, np.ndarray]:
    """``(figure, axes (rows, cols))``: the given axes, or a new figure with that grid.

    Args:
        axes: None, one :class:`~matplotlib.axes.Axes`, or an array-like of them with
            ``rows * cols`` entries.
        shape: ``(rows, cols)``.
        figsize: Size of a new figure, inches.
        **gridspec: ``width_ratios`` etc. of a new figure's grid.

    Raises:
        ValueError: If ``axes`` has the wrong number of axes or they lie in several figures.
    """
    if axes is None:
        fig = Figure(figsize=figsize)
        grid = fig.subplots(*shape, squeeze=False, gridspec_kw=gridspec or None)
        return fig, grid
    grid = np.asarray([axes] if isinstance(axes, Axes) else axes, dtype=object)
    if grid.size != shape[0] * shape[1] or not all(isinstance(a, Axes) for a in grid.flat):
        raise ValueError(f"axes must be {shape[0] * shape[1]} matplotlib Axes; got {axes!r}")
    figures = {id(a.figure) for a in grid.flat}
    if len(figures) != 1:
        raise ValueError("axes must all belong to one figure")
    return grid.flat[0].figure, grid.reshape(shape)


def _dof_index(primitives: PrimitiveSet, dof: int | str) -> int:
    if isinstance(dof, str):
        if dof not in primitives.dof_names:
            raise ValueError(f"dof must be one of {list(primitives.dof_names)}; got {dof!r}")
        return primitives.dof_names.index(dof)
    if not 0 <= int(dof) < primitives.n_dofs:
        raise ValueError(f"dof must be in [0, {primitives.n_dofs}); got {dof!r}")
    return int(dof)


def plot_basis(
    primitives: PrimitiveSet, dof: int | str = 0, *, ax: Axes | None = None, n: int = 400
) -> Figure:
    """The basis functions of one DoF (top) and its D forcing terms (bottom) over the phase.

    Args:
        primitives: The learned primitives.
        dof: DoF index or name.
        ax: Two axes (basis, forcing) to draw into; default a new figure.
        n: Phase samples on [0, 1].

    Returns:
        The figure.
    """
    f = _dof_index(primitives, dof)
    fig, grid = axes_grid(ax, (2, 1), figsize=(6, 5))
    ax_psi, ax_u = grid[:, 0]
    s = np.linspace(0.0, 1.0, n)
    psi = gaussian_basis(s, primitives.centers[f], primitives.widths[f])  # (n, N)
    for k in range(psi.shape[1]):
        ax_psi.plot(s, psi[:, k], lw=1.2, label=f"ψ{k + 1}")
    ax_psi.set(ylabel="ψ_n(s)", title=f"basis of {primitives.dof_names[f]} (N = {psi.shape[1]})")
    u = primitives.forcing(s)[:, f]  # (n, D)
    for d in range(u.shape[1]):
        ax_u.plot(s, u[:, d], color=DEMO_COLOR if d else "k", lw=1.2, label=f"demo {d}")
    ax_u.set(xlabel="phase s = t / τ", ylabel="u_fd(s)", title="forcing terms")
    for a in (ax_psi, ax_u):
        a.grid(alpha=0.3)
    return fig


def plot_reproductions(
    primitives: PrimitiveSet,
    times: Sequence[np.ndarray],
    positions: Sequence[np.ndarray],
    *,
    ax: Axes | Sequence[Axes] | None = None,
    plane: bool | None = None,
) -> Figure:
    """Demonstrations (pink) and the learned systems' reproductions (dashed black).

    Args:
        primitives: The learned primitives (D demonstrations of F DoF).
        times: D arrays (M_d,) of sample times, s (e.g. ``demos.raw_times``).
        positions: D arrays (M_d, F) (e.g. ``demos.raw_positions``).
        ax: One axes (plane) or F axes (one per DoF); default a new figure.
        plane: Draw the x-y plane (default: when F = 2).

    Returns:
        The figure.

    Raises:
        ValueError: If there are not D demonstrations of F DoF.
    """
    F, D = primitives.n_dofs, primitives.n_demos
    if len(times) != D or len(positions) != D:
        raise ValueError(f"times and positions must hold D={D} demonstrations; got {len(times)}")
    plane = F == 2 if plane is None else bool(plane)
    if plane and F != 2:
        raise ValueError(f"plane=True needs 2 DoF; the primitives have {F}")
    shape = (1, 1) if plane else (F, 1)
    fig, grid = axes_grid(ax, shape, figsize=(5.5, 4.5) if plane else (6, 2.2 * F))
    for d, (t, q) in enumerate(zip(times, positions, strict=True)):
        q = np.asarray(q, dtype=float).reshape(len(t), F)
        r = primitives.reproduce(d, times=np.asarray(t, dtype=float)).positions
        labels = ("demonstration", "reproduction") if d == 0 else (None, None)
        if plane:
            a = grid[0, 0]
            a.plot(q[:, 0], q[:, 1], color=DEMO_COLOR, lw=2.5, label=labels[0])
            a.plot(r[:, 0], r[:, 1], "k--", lw=1.2, label=labels[1])
        else:
            for f in range(F):
                grid[f, 0].plot(t, q[:, f], color=DEMO_COLOR, lw=2.5, label=labels[0])
                grid[f, 0].plot(t, r[:, f], "k--", lw=1.2, label=labels[1])
    names = primitives.dof_names
    if plane:
        grid[0, 0].set(xlabel=names[0], ylabel=names[1])
        grid[0, 0].set_aspect("equal", adjustable="datalim")
    else:
        for f in range(F):
            grid[f, 0].set(ylabel=names[f])
        grid[-1, 0].set(xlabel="t [s]")
    grid[0, 0].legend(loc="best", fontsize=8)
    return fig


def plot_generalization(
    result: GeneralizationResult,
    primitives: PrimitiveSet | None = None,
    *,
    dof: int = 0,
    ax: Sequence[Axes] | None = None,
) -> Figure:
    """A motion of the implicit DS (8): positions over time, and the weights λ of one DoF.

    Args:
        result: From :func:`drake_dmp.generalize`.
        primitives: Also draw their reference motions (pink), integrated from the
            demonstrations' own initial states, on the motion's time scale.
        dof: DoF whose weights λ_d(t) are drawn.
        ax: Two axes (positions, weights); default a new figure.

    Returns:
        The figure.
    """
    traj = result.trajectory
    F = traj.positions.shape[1]
    if not 0 <= dof < F:
        raise ValueError(f"dof must be in [0, {F}); got {dof!r}")
    fig, grid = axes_grid(ax, (2, 1), figsize=(6.5, 5.5))
    ax_q, ax_w = grid[:, 0]
    if primitives is not None:
        s, x = primitives.simulate_references(max(1.0, traj.times[-1] / result.duration))
        t_ref = s * result.duration
        for d in range(primitives.n_demos):
            for f in range(F):
                ax_q.plot(
                    t_ref, x[:, f, d, 0] + result.goal[f], color=DEMO_COLOR, lw=2.0,
                    label="references" if d == f == 0 else None,
                )  # fmt: skip
    for f in range(F):
        ax_q.plot(
            traj.times, traj.positions[:, f], "k--", lw=1.3, label="DS (8)" if f == 0 else None
        )
    ax_q.set(ylabel="q", title=f"generalised motion, τ = {result.duration:g} s")
    ax_q.legend(loc="best", fontsize=8)
    w = result.weights[:, dof]  # (K+1, D)
    for d in range(w.shape[1]):
        ax_w.plot(traj.times, w[:, d], lw=1.2, label=f"λ{d}")
    ax_w.set(xlabel="t [s]", ylabel="λ_d", ylim=(-0.05, 1.05), title=f"weights of DoF {dof}")
    ax_w.legend(loc="best", fontsize=8)
    for a in (ax_q, ax_w):
        a.grid(alpha=0.3)
    return fig
