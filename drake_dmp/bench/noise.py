"""``drake-dmp bench learning --noise``: how the reproduction degrades with noisy recordings.

For each LASA shape and noise level σ (a fraction of each DoF's range), white Gaussian
noise of standard deviation σ·range is added to the positions
(:func:`~drake_dmp.demonstrations.synthetic.with_white_noise`, seed 0), the default
pipeline learns from the noisy recordings (``preprocess()`` defaults, M = 100, the paper's
optimised basis), and each demonstration is reproduced from its own learned start. The
score is the RMS over the demonstrations of the reproduction error against the *noise-free*
recording, over the whole recorded time span (before the detected start the reproduction
holds its start position), relative to each DoF's range: :func:`reproduction_rms`.

The issue-9 target: up to 5 % noise, the score stays within 3 % of the range of the clean
score (``excess`` = score(σ) - score(0)).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from drake_dmp.demonstrations.lasa import lasa_names, load_lasa
from drake_dmp.demonstrations.recordings import DemonstrationSet, DemonstrationWarning
from drake_dmp.demonstrations.synthetic import with_white_noise
from drake_dmp.learning.learn import learn

#: Largest excess over the clean score (fraction of the range) the target allows.
EXCESS_TARGET = 0.03


def reproduction_rms(
    clean: DemonstrationSet,
    recorded: DemonstrationSet,
    *,
    n_basis: int = 5,
    optimize_basis: bool = True,
) -> float:
    """RMS of (reproduction learned from ``recorded``) - ``clean``, relative to the range.

    Args:
        clean: The noise-free recordings (same times as ``recorded``).
        recorded: What the pipeline learns from (e.g. ``clean`` with noise).
        n_basis: Basis functions per DoF.
        optimize_basis: The paper's optimised basis, or the fixed one.

    Returns:
        ``sqrt(mean_d mean_{t,f} ((q̂_d - q_d) / range_{d,f})²)`` as a fraction.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DemonstrationWarning)
        processed = recorded.preprocess()
    prims = learn(processed, n_basis, optimize_basis=optimize_basis, progress=False)
    errors = []
    for d, demo in enumerate(clean):
        t = demo.times - processed.start_times[d]
        q = np.tile(prims.reproduce(d, times=np.array([0.0])).positions[0], (len(t), 1))
        q[t >= 0] = prims.reproduce(d, times=t[t >= 0]).positions
        span = np.ptp(demo.positions, axis=0)
        errors.append(np.mean(((q - demo.positions) / span) ** 2))
    return float(np.sqrt(np.mean(errors)))


@dataclass
class NoiseStudy:
    """Scores per (shape, noise level): ``rms[shape][i]`` at ``levels[i]`` (fractions)."""

    shapes: list[str]
    levels: list[float]
    n_basis: int
    rms: dict[str, list[float]]

    def excess(self, shape: str) -> list[float]:
        """Score minus the clean score (level 0 must be among the levels)."""
        clean = self.rms[shape][self.levels.index(0.0)]
        return [x - clean for x in self.rms[shape]]


def run_noise_study(
    shapes: Sequence[str] | None, levels: Sequence[float], *, n_basis: int = 5, seed: int = 0
) -> NoiseStudy:
    """Score every shape at every noise level (level 0 is added if missing)."""
    levels = sorted({0.0, *(float(x) for x in levels)})
    shapes = list(shapes) if shapes else lasa_names()
    rms = {}
    for shape in shapes:
        clean = load_lasa(shape)
        rms[shape] = [
            reproduction_rms(clean, with_white_noise(clean, x, seed=seed) if x else clean,
                             n_basis=n_basis)
            for x in levels
        ]  # fmt: skip
    return NoiseStudy(shapes=shapes, levels=levels, n_basis=n_basis, rms=rms)


def format_noise_table(study: NoiseStudy) -> str:
    """One row per shape, a column per noise level: score (excess over clean), in %."""
    head = f"{'shape':16s}" + "".join(f"{f'noise {100 * x:g} %':>20s}" for x in study.levels)
    lines = [
        f"reproduction RMS vs the noise-free recording, % of the range (excess over clean); "
        f"N = {study.n_basis}",
        head,
    ]
    worst = np.zeros(len(study.levels))
    for shape in study.shapes:
        excess = study.excess(shape)
        worst = np.maximum(worst, excess)
        cells = "".join(
            f"{f'{100 * r:.2f} ({100 * e:+.2f})':>20s}"
            for r, e in zip(study.rms[shape], excess, strict=True)
        )
        lines.append(f"{shape:16s}{cells}")
    lines.append(f"{'max excess':16s}" + "".join(f"{f'{100 * e:+.2f}':>20s}" for e in worst))
    ok = bool(np.all(worst[np.array(study.levels) <= 0.05] <= EXCESS_TARGET))
    lines.append(
        f"target: excess <= {100 * EXCESS_TARGET:g} % of the range up to 5 % noise: "
        f"{'met' if ok else 'NOT met'}"
    )
    return "\n".join(lines)


def noise_json(study: NoiseStudy) -> dict:
    """JSON-ready scores."""
    return {
        "levels": study.levels,
        "n_basis": study.n_basis,
        "rms": study.rms,
        "excess": {s: study.excess(s) for s in study.shapes},
        "excess_target": EXCESS_TARGET,
    }
