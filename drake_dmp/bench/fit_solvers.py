"""Variable projection (SLSQP) vs Drake ``MathematicalProgram`` (SNOPT, IPOPT) for fit (6).

All 30 LASA shapes, each of its 2 DoF with its 7 demonstrations, M = 100, N in {5, 7},
the paper's parameters. Per method: median and p95 fit time of one DoF problem, how often
the objective is worse than variable projection's by more than 1e-6 (relative), the
median relative difference, solver failures (not converged) and FitWarnings, and the
largest violation of (5). Run with ``python -m drake_dmp.bench.fit_solvers``; it sets
``OPENBLAS_NUM_THREADS=1`` before numpy loads (a shared machine thrashes with threaded BLAS).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import logging
import platform
import warnings
from collections import defaultdict

import numpy as np

from drake_dmp.demonstrations.lasa import lasa_names, load_lasa
from drake_dmp.learning.fit import FitWarning, fit_dof
from drake_dmp.mathprog.fit import fit_dof_mathprog
from drake_dmp.model.basis import constraint_violation
from drake_dmp.model.config import DmpConfig

N_BASIS = (5, 7)
METHODS = ("varpro", "snopt", "ipopt")
WORSE_TOL = 1e-6

logger = logging.getLogger(__name__)


def _fit(method: str, args: tuple, n: int, config: DmpConfig, name: str):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", FitWarning)
        if method == "varpro":
            fit = fit_dof(*args, n_basis=n, config=config, name=name)
        else:
            fit = fit_dof_mathprog(*args, n_basis=n, config=config, solver=method, name=name)
    n_warn = sum(issubclass(w.category, FitWarning) for w in caught)
    return fit, n_warn


def run(shapes: tuple[str, ...] | None = None) -> dict[int, dict[str, dict[str, list]]]:
    """Fit every DoF problem with every method; return per N and method the raw records."""
    config = DmpConfig()
    records: dict[int, dict[str, dict[str, list]]] = {
        n: {m: defaultdict(list) for m in METHODS} for n in N_BASIS
    }
    for shape in shapes or lasa_names():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # preprocessing notes on demos not at rest
            demos = load_lasa(shape).preprocess(n_samples=100)
        for f in range(demos.n_dofs):
            args = (demos.positions[f], demos.velocities[f], demos.accelerations[f], demos.phase)
            for n in N_BASIS:
                ref = None
                for method in METHODS:
                    fit, n_warn = _fit(method, args, n, config, f"{shape}/{f}")
                    ref = fit.objective if method == "varpro" else ref
                    rec = records[n][method]
                    rec["seconds"].append(fit.seconds)
                    rec["rel"].append((fit.objective - ref) / ref if ref > 0 else 0.0)
                    rec["failed"].append(not fit.success)
                    rec["warned"].append(n_warn)
                    rec["violation"].append(
                        constraint_violation(fit.centers, fit.widths, config, 100)
                    )
                    rec["improved"].append(fit.objective < fit.fixed_objective)
        logger.info("done %s", shape)
    return records


def format_table(records: dict[int, dict[str, dict[str, list]]]) -> str:
    """One row per N and method."""
    head = (
        f"{'N':>2} {'method':7} {'med ms':>8} {'p95 ms':>8} {'worse>1e-6':>10} "
        f"{'med rel':>9} {'max rel':>9} {'not conv':>8} {'warn':>5} {'max viol':>9}"
    )
    lines = [head, "-" * len(head)]
    for n, by_method in records.items():
        for method, rec in by_method.items():
            ms = 1e3 * np.asarray(rec["seconds"])
            rel = np.asarray(rec["rel"])
            count = len(ms)
            lines.append(
                f"{n:>2} {method:7} {np.median(ms):8.1f} {np.percentile(ms, 95):8.1f} "
                f"{int(np.sum(rel > WORSE_TOL)):>4}/{count:<5} {np.median(rel):9.2e} "
                f"{np.max(rel):9.2e} {int(np.sum(rec['failed'])):>8} "
                f"{int(np.sum(rec['warned'])):>5} {np.max(rec['violation']):9.1e}"
            )
    return "\n".join(lines)


def main() -> None:
    """Run the comparison on all LASA shapes and print the table."""
    records = run()
    print(
        f"fit (6) per DoF problem, LASA 30 shapes x 2 DoF, D=7, M=100; "
        f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}; "
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores"
    )
    print("rel = (objective - varpro objective) / varpro objective")
    print(format_table(records))


if __name__ == "__main__":
    main()
