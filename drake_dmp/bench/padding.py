"""``drake-dmp bench learning --padding``: how much the segmentation depends on rest padding.

For each LASA shape (and a synthetic set of rest-to-rest minimum-jerk motions), rest of
1/1, 1.5/1.5 and 1/1.5 s is added before/after every demonstration
(:func:`~drake_dmp.demonstrations.synthetic.with_rest`, held end positions) and the
detected durations of ``preprocess()`` (defaults) are compared, per demonstration, as the
largest relative change over the three paddings:

- ``clean``: the padded recording against the recording itself (the issue-9 target: 1 %);
- ``noisy σ vs unpadded``: the padded recording with white noise of σ of the range
  (:func:`~drake_dmp.demonstrations.synthetic.with_white_noise`, seed 0) against the same
  noisy samples with the padding cut off again, so the motion carries identical noise and
  only the rest differs;
- ``noisy σ vs clean``: the same padded noisy recording against the clean, unpadded one.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from drake_dmp.demonstrations.lasa import lasa_names, load_lasa
from drake_dmp.demonstrations.recordings import (
    Demonstration,
    DemonstrationSet,
    DemonstrationWarning,
)
from drake_dmp.demonstrations.synthetic import (
    minimum_jerk_set,
    rest_samples,
    with_rest,
    with_white_noise,
)

#: (before, after) seconds of rest.
PADDINGS = ((1.0, 1.0), (1.5, 1.5), (1.0, 1.5))
#: The issue-9 target: padding changes a detected duration by at most this fraction.
PADDING_TARGET = 0.01
#: Name of the synthetic rest-to-rest set in the study.
SYNTHETIC = "synthetic"


def synthetic_set() -> DemonstrationSet:
    """Three rest-to-rest minimum-jerk motions (1, 1.5, 2 s; 500 samples) through a via point."""
    return minimum_jerk_set(
        [[0.0, 1.0], [0.3, 0.8], [-0.2, 1.2]],
        [1.0, 0.0],
        duration=[1.0, 1.5, 2.0],
        n_samples=500,
        via_points=[[0.8, 0.9]],
    )


def _durations(demos: DemonstrationSet) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DemonstrationWarning)
        return demos.preprocess().durations


def _unpadded(padded: DemonstrationSet, clean: DemonstrationSet, before: float) -> DemonstrationSet:
    """``padded`` (a :func:`with_rest` of ``clean``, perhaps with noise) without its rest."""
    cut = []
    for demo, reference in zip(padded, clean, strict=True):
        k = rest_samples(reference, before, 0.0)[0]
        times = demo.times[k : k + reference.n_samples]
        cut.append(Demonstration(times - times[0], demo.positions[k : k + reference.n_samples]))
    return DemonstrationSet(cut, dof_names=clean.dof_names, ends_at_rest=clean.ends_at_rest)


def duration_changes(
    clean: DemonstrationSet, levels: Sequence[float], *, seed: int = 0
) -> dict[str, float]:
    """Largest relative duration changes of one set over :data:`PADDINGS` (see module).

    Returns:
        ``{"clean": x, "noisy σ vs unpadded": y, "noisy σ vs clean": z, ...}`` (fractions).
    """
    reference = _durations(clean)
    out = {"clean": 0.0}
    for level in levels:
        out[f"noisy {level:g} vs unpadded"] = 0.0
        out[f"noisy {level:g} vs clean"] = 0.0
    for before, after in PADDINGS:
        padded = with_rest(clean, before, after)
        out["clean"] = max(out["clean"], float(np.max(np.abs(_durations(padded) / reference - 1))))
        for level in levels:
            noisy = with_white_noise(padded, level, seed=seed)
            d = _durations(noisy)
            same_noise = _durations(_unpadded(noisy, clean, before))
            key = f"noisy {level:g} vs unpadded"
            out[key] = max(out[key], float(np.max(np.abs(d / same_noise - 1))))
            key = f"noisy {level:g} vs clean"
            out[key] = max(out[key], float(np.max(np.abs(d / reference - 1))))
    return out


@dataclass
class PaddingStudy:
    """``changes[shape][column]``: largest relative duration change (fractions)."""

    shapes: list[str]
    levels: list[float]
    changes: dict[str, dict[str, float]]


def run_padding_study(
    shapes: Sequence[str] | None, levels: Sequence[float], *, seed: int = 0
) -> PaddingStudy:
    """Every LASA shape (default all 30) and the synthetic set, at every noise level."""
    names = [*(shapes or lasa_names()), SYNTHETIC]
    levels = [float(x) for x in levels if x > 0]
    changes = {
        name: duration_changes(synthetic_set() if name == SYNTHETIC else load_lasa(name), levels,
                               seed=seed)
        for name in names
    }  # fmt: skip
    return PaddingStudy(shapes=names, levels=levels, changes=changes)


def format_padding_table(study: PaddingStudy) -> str:
    """One row per shape, a column per comparison (%), then worst and median."""
    columns = list(next(iter(study.changes.values())))
    width = 2 + max(map(len, columns))
    lines = [
        "detected duration change with 1/1, 1.5/1.5, 1/1.5 s of rest before/after, "
        "largest over paddings and demonstrations, %",
        f"{'shape':16s}" + "".join(f"{c:>{width}s}" for c in columns),
    ]
    for shape in study.shapes:
        cells = "".join(f"{100 * study.changes[shape][c]:{width}.2f}" for c in columns)
        lines.append(f"{shape:16s}{cells}")
    table = np.array([[study.changes[s][c] for c in columns] for s in study.shapes])
    for label, row in (("worst", table.max(axis=0)), ("median", np.median(table, axis=0))):
        lines.append(f"{label:16s}" + "".join(f"{100 * x:{width}.2f}" for x in row))
    clean_ok = bool(np.all(table[:, 0] <= PADDING_TARGET))
    lines.append(
        f"target: clean padding changes durations by <= {100 * PADDING_TARGET:g} %: "
        f"{'met' if clean_ok else 'NOT met'}"
    )
    return "\n".join(lines)


def padding_json(study: PaddingStudy) -> dict:
    """JSON-ready changes."""
    return {
        "paddings": [list(p) for p in PADDINGS],
        "levels": study.levels,
        "changes": study.changes,
        "target": PADDING_TARGET,
    }
