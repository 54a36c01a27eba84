"""The times of ``drake-dmp bench learning``: warm-up, medians and their text line.

The compiled kernels of the preprocessing and the fit (numba) are loaded from numba's
on-disk cache on their first call in a process (about 0.4 s together, once): :func:`warm_up`
preprocesses and fits one shape untimed before the timed cases, so that the reported
medians are those of the work itself (the benchmark's first shape was 400 ms otherwise,
which moved the median of a three-shape run).
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from drake_dmp.demonstrations.lasa import load_lasa
from drake_dmp.learning.learn import learn
from drake_dmp.model.config import DmpConfig

#: Samples per demonstration (M) of the benchmark.
N_SAMPLES = 100


def warm_up(shape: str, n_basis: int, config: DmpConfig) -> None:
    """Preprocess and learn ``shape`` once, untimed (loads the compiled kernels)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the timed run reports them
        demos = load_lasa(shape).preprocess(n_samples=N_SAMPLES)
        learn(demos, n_basis, config=config, progress=False)


def times_summary(result) -> dict[str, Any]:
    """Medians in ms: preprocessing per shape, its stages, and the fit per DoF problem.

    ``preprocessing_ms``: :meth:`~drake_dmp.demonstrations.io.DemonstrationSet.preprocess`
    of one LASA shape (7 demonstrations x 1000 samples to M = 100), without reading the
    file; ``preprocessing_stages_ms``: the median of each stage of
    :data:`~drake_dmp.demonstrations.stages.STAGES` (``other``: the rest of the call);
    ``fit_ms_per_dof``: one DoF problem of ``optimized`` at N = 7 (D = 7, M = 100), None
    when that case was not run.
    """
    prep = list(result.preprocessing_seconds.values())
    fits = [t for c in result.cases if c.n_basis == 7 and c.method == "optimized"
            for t in c.fit_seconds]  # fmt: skip
    med = {"preprocessing_ms": prep, "fit_ms_per_dof": fits}
    out: dict[str, Any] = {k: 1e3 * float(np.median(v)) if v else None for k, v in med.items()}
    per_shape = result.preprocessing_stage_seconds
    rows = [{**st, "other": result.preprocessing_seconds[k] - sum(st.values())}
            for k, st in per_shape.items()]  # fmt: skip
    out["preprocessing_stages_ms"] = {
        stage: 1e3 * float(np.median([r[stage] for r in rows])) for stage in rows[0]
    } if rows else {}  # fmt: skip
    return out


def format_times(times: dict[str, Any]) -> str:
    """Two lines: the medians of :func:`times_summary`."""
    prep, fit = times["preprocessing_ms"], times["fit_ms_per_dof"]
    fit_text, prep_text = (f"{t:.2f} ms" if t is not None else "-" for t in (fit, prep))
    stages = ", ".join(f"{k} {v:.2f}" for k, v in times.get("preprocessing_stages_ms", {}).items())
    return (
        f"median preprocessing per LASA shape (7 x 1000 samples -> M={N_SAMPLES}): {prep_text}; "
        f"median optimized fit per DoF (D=7, M={N_SAMPLES}, N=7): {fit_text}\n"
        f"preprocessing stages, median ms per shape: {stages or '-'}"
    )
