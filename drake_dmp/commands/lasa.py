"""``drake-dmp lasa``: learn one LASA shape with a fixed and an optimised basis, plot both.

Each of the 7 demonstrations (2 DoF) is reproduced by integrating its learned system from
its initial state; the position and velocity MSE are measured against the raw segmented
demonstration in its original units (mm) at its sample times, as in
``drake-dmp bench learning``.
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from drake_dmp.argtypes import add_png_options, n_basis_argument, name_of
from drake_dmp.demonstrations.lasa import lasa_names, load_lasa
from drake_dmp.demonstrations.recordings import DemonstrationWarning, ProcessedDemonstrations
from drake_dmp.learning.learn import learn
from drake_dmp.model.primitives import PrimitiveSet
from drake_dmp.plotting import plot_reproductions

DEFAULT_SHAPE = "Angle"
#: Samples per demonstration after preprocessing.
N_SAMPLES = 100


def reproduction_errors(
    primitives: PrimitiveSet, demos: ProcessedDemonstrations
) -> tuple[float, float]:
    """Mean position and velocity MSE of the reproductions against the raw demonstrations."""
    pos, vel = [], []
    for d, (t, q) in enumerate(zip(demos.raw_times, demos.raw_positions, strict=True)):
        trajectory = primitives.reproduce(d, times=t)
        pos.append(np.mean((trajectory.positions - q) ** 2))
        vel.append(np.mean((trajectory.velocities - np.gradient(q, t, axis=0)) ** 2))
    return float(np.mean(pos)), float(np.mean(vel))


def plot(demos: ProcessedDemonstrations, fits: dict[str, PrimitiveSet], title: str) -> Figure:
    """The demonstrations (x-y) and each fit's reproductions, one panel per fit."""
    fig = Figure(figsize=(5 * len(fits), 4.5))
    axes = fig.subplots(1, len(fits), squeeze=False)[0]
    for ax, (label, primitives) in zip(axes, fits.items(), strict=True):
        plot_reproductions(primitives, demos.raw_times, demos.raw_positions, ax=ax)
        ax.set(title=label, xlabel="x (mm)", ylabel="y (mm)")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``drake-dmp lasa``."""
    parser.add_argument(
        "--shape",
        default=DEFAULT_SHAPE,
        type=name_of(lasa_names(), "LASA shape"),
        metavar="NAME",
        help=f"LASA shape name, case-sensitive (default: {DEFAULT_SHAPE})",
    )
    parser.add_argument(
        "--n-basis",
        type=n_basis_argument(N_SAMPLES),
        default=5,
        metavar="N",
        help="basis functions per DoF, 1 to 20 (default: 5)",
    )
    add_png_options(parser, "write the plot to FILE (default: lasa_SHAPE.png)")


def run(args: argparse.Namespace) -> int:
    """Learn, print the MSEs, write the plot."""
    with warnings.catch_warnings():
        # LASA demonstrations end while still moving; the benchmark reports it.
        warnings.simplefilter("ignore", DemonstrationWarning)
        demos = load_lasa(args.shape).preprocess(n_samples=N_SAMPLES)
    fits = {
        "fixed basis": learn(demos, args.n_basis, optimize_basis=False),
        "optimised basis": learn(demos, args.n_basis),
        "refined": learn(demos, args.n_basis, refine=True),
    }
    print(f"LASA {args.shape}: {demos.n_demos} demonstrations, N={args.n_basis}")
    print(f"{'method':<16}{'position MSE (mm²)':>20}{'velocity MSE ((mm/s)²)':>26}")
    for label, primitives in fits.items():
        pos, vel = reproduction_errors(primitives, demos)
        print(f"{label:<16}{pos:>20.4g}{vel:>26.4g}")
    path = args.png or Path(f"lasa_{args.shape}.png")
    plot(demos, fits, f"LASA {args.shape}, N = {args.n_basis}").savefig(path, dpi=args.dpi)
    print(f"wrote {path}")
    return 0
