"""``learn``: from demonstrations to a :class:`~drake_dmp.model.primitives.PrimitiveSet`."""

from __future__ import annotations

import logging
import sys

import numpy as np
from tqdm import tqdm

from drake_dmp.blas import one_blas_thread
from drake_dmp.demonstrations.recordings import DemonstrationSet, ProcessedDemonstrations
from drake_dmp.learning.fit import fit_dof
from drake_dmp.model import checks
from drake_dmp.model.basis import fixed_basis
from drake_dmp.model.config import DmpConfig
from drake_dmp.model.primitives import PrimitiveSet

logger = logging.getLogger(__name__)


#: Largest ``max_iter``: SciPy's SLSQP keeps its iteration count in a C int.
MAX_ITER = 2**31 - 1


def learn(
    demos: DemonstrationSet | ProcessedDemonstrations,
    n_basis: int = 5,
    *,
    optimize_basis: bool = True,
    refine: bool = False,
    config: DmpConfig | None = None,
    n_samples: int = 100,
    max_iter: int = 200,
    progress: bool | None = None,
) -> PrimitiveSet:
    """Learn one generalized DMP per DoF, sharing its basis across the demonstrations.

    Args:
        demos: Raw demonstrations (preprocessed here with ``n_samples`` samples) or
            already preprocessed ones.
        n_basis: Number N of Gaussian basis functions per DoF.
        optimize_basis: Learn the centres and widths by the NLP (6)/(5) (the paper);
            ``False`` keeps the fixed equidistant basis (linear least squares).
        refine: Additionally minimise the reproduced position error under the same
            constraints, warm-started from the acceleration fit (beyond the paper).
        config: Fixed parameters; the paper's Table 1 by default.
        n_samples: Samples per demonstration (M) when ``demos`` is raw.
        max_iter: Iteration limit of each optimisation stage.
        progress: Show a progress bar; ``None`` shows one on a terminal when the fit
            takes more than a second.

    Returns:
        The learned primitives; ``fit_info`` holds per-DoF objectives and timings.

    Raises:
        TypeError: For arguments of the wrong type (``n_basis=None``, a dict as ``config``).
        ValueError: For invalid values (``n_basis`` not a positive integer, NaN) or too
            few samples.
    """
    config = DmpConfig() if config is None else checks.instance("config", config, DmpConfig)
    n_basis = checks.integer("n_basis", n_basis, minimum=1)
    max_iter = checks.integer("max_iter", max_iter, minimum=1, maximum=MAX_ITER)
    for name, flag in (("optimize_basis", optimize_basis), ("refine", refine)):
        checks.instance(name, flag, bool | np.bool_)
    if progress is not None:
        checks.instance("progress", progress, bool | np.bool_)
    if isinstance(demos, DemonstrationSet):
        demos = demos.preprocess(n_samples=n_samples)
    elif not isinstance(demos, ProcessedDemonstrations):
        raise TypeError(
            "demos must be a DemonstrationSet or ProcessedDemonstrations; "
            f"got {type(demos).__name__}"
        )
    M = demos.n_samples
    if n_basis > M:
        raise ValueError(f"each demonstration has {M} samples; expected at least n_basis={n_basis}")
    fixed_basis(n_basis, config, M)  # validates that n_basis fits the constraints
    refine = bool(refine and optimize_basis)
    show = progress if progress is not None else sys.stderr.isatty()
    # The problems are tiny: a multi-threaded BLAS only adds overhead, and on a loaded
    # machine it slowed the fits down 10-50x (measured by the learning benchmark).
    fits = []
    with one_blas_thread():
        for f in tqdm(
            range(demos.n_dofs), desc="learning DMPs", unit="DoF", disable=not show, delay=1.0
        ):
            fits.append(
                fit_dof(
                    demos.positions[f],
                    demos.velocities[f],
                    demos.accelerations[f],
                    demos.phase,
                    n_basis=n_basis,
                    config=config,
                    optimize_basis=optimize_basis,
                    refine=refine,
                    max_iter=max_iter,
                    name=demos.dof_names[f],
                )
            )
    info = tuple(
        {
            "dof": name,
            "method": fit.method,
            "objective": fit.objective,
            "fixed_objective": fit.fixed_objective,
            "trajectory_objective": fit.trajectory_objective,
            "fixed_trajectory_objective": fit.fixed_trajectory_objective,
            "status": fit.status,
            "success": fit.success,
            "iterations": fit.iterations,
            "seconds": fit.seconds,
            "condition_number": fit.condition_number,
        }
        for name, fit in zip(demos.dof_names, fits, strict=True)
    )
    logger.info("learned %d DoF x %d demonstrations, N=%d", demos.n_dofs, demos.n_demos, n_basis)
    return PrimitiveSet(
        centers=np.stack([f.centers for f in fits]),
        widths=np.stack([f.widths for f in fits]),
        weights=np.stack([f.weights for f in fits]),
        initial_states=demos.initial_states,
        durations=demos.durations,
        goals=demos.goals,
        dof_names=tuple(demos.dof_names),
        config=config,
        fit_info=info,
    )
