"""The peer libraries of the learning benchmark: movement-primitives (DFKI) and pydmps.

Both are fitted per demonstration with their own defaults except where they need help:
movement-primitives gets ``execution_time`` and ``dt`` (it does not infer them), pydmps a
phase decay that finishes (its default ``ax = 1`` leaves the phase at e^-1).
"""

from __future__ import annotations

import logging
import sys
import time
import types
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from drake_dmp.bench.cases import Case, reproduction_errors
from drake_dmp.demonstrations.recordings import ProcessedDemonstrations

logger = logging.getLogger(__name__)

PEERS = ("movement_primitives", "pydmps")
#: pydmps' canonical phase reaches this fraction at the end of the motion.
PYDMPS_PHASE_END = 0.01
PYDMPS_DT = 1e-3


def _import_movement_primitives_dmp() -> type:
    """Return ``movement_primitives.dmp.DMP``.

    ``movement_primitives.dmp/__init__`` imports ``pytransform3d`` (only in its ``all``
    extra) for the Cartesian DMPs. When that is missing, load the plain ``DMP`` module
    alone, which needs only numpy.
    """
    try:
        from movement_primitives.dmp import DMP
    except ModuleNotFoundError as exc:
        if exc.name != "pytransform3d":
            raise
        import movement_primitives

        package = types.ModuleType("movement_primitives.dmp")
        package.__path__ = [str(Path(movement_primitives.__file__).parent / "dmp")]
        sys.modules["movement_primitives.dmp"] = package
        from movement_primitives.dmp._dmp import DMP

        package.DMP = DMP
        logger.info("movement_primitives.dmp loaded without pytransform3d")
    return DMP


def load_peers() -> tuple[dict[str, Any], dict[str, str]]:
    """Import the peer libraries.

    Returns:
        ``(available, missing)``: peer name -> DMP class, and peer name -> message.
    """
    available, missing = {}, {}
    hint = "install the benchmark extra: pip install 'drake-dmp[bench]'"
    try:
        available["movement_primitives"] = _import_movement_primitives_dmp()
    except ImportError as exc:
        missing["movement_primitives"] = f"movement-primitives unavailable ({exc}); {hint}"
    try:
        from pydmps.dmp_discrete import DMPs_discrete

        available["pydmps"] = DMPs_discrete
    except ImportError as exc:
        missing["pydmps"] = f"pydmps unavailable ({exc}); {hint}"
    return available, missing


def _peer_case(
    shape: str,
    demos: ProcessedDemonstrations,
    n: int,
    method: str,
    seconds: float,
    reproduce: Callable[[int], tuple[np.ndarray, np.ndarray]],
) -> Case:
    """The case of a peer library: ``seconds`` of fitting shared evenly by the DoFs."""
    F = demos.n_dofs
    position_mse, velocity_mse = reproduction_errors(demos, reproduce)
    return Case(
        shape=shape,
        n_basis=n,
        method=method,
        position_mse=position_mse,
        velocity_mse=velocity_mse,
        fit_seconds=[seconds / F] * F,
        n_parameters=demos.n_demos * F * n,
    )


def run_movement_primitives(shape: str, demos: ProcessedDemonstrations, n: int, dmp_class) -> Case:
    """Fit movement-primitives' DMP (``n`` weights per dimension) to each demonstration."""
    F = demos.n_dofs
    seconds, results = 0.0, []
    for t, q in zip(demos.raw_times, demos.raw_positions, strict=True):
        dt = float(np.median(np.diff(t)))
        start = time.perf_counter()
        dmp = dmp_class(n_dims=F, execution_time=float(t[-1]), dt=dt, n_weights_per_dim=n)
        dmp.imitate(t, q)
        seconds += time.perf_counter() - start
        t_out, q_out = dmp.open_loop()
        results.append((t_out, q_out))

    def reproduce(d: int) -> tuple[np.ndarray, np.ndarray]:
        t_out, q_out = results[d]
        v_out = np.gradient(q_out, t_out, axis=0)
        t = demos.raw_times[d]
        q_hat = np.stack([np.interp(t, t_out, q_out[:, f]) for f in range(F)], axis=1)
        v_hat = np.stack([np.interp(t, t_out, v_out[:, f]) for f in range(F)], axis=1)
        return q_hat, v_hat

    return _peer_case(shape, demos, n, "movement_primitives", seconds, reproduce)


def run_pydmps(shape: str, demos: ProcessedDemonstrations, n: int, dmp_class) -> Case:
    """Fit pydmps' discrete DMP (``n`` basis functions) to each demonstration."""
    F = demos.n_dofs
    seconds, results = 0.0, []
    for q in demos.raw_positions:
        start = time.perf_counter()
        dmp = dmp_class(n_dmps=F, n_bfs=n, dt=PYDMPS_DT, ax=-np.log(PYDMPS_PHASE_END))
        dmp.imitate_path(np.ascontiguousarray(q.T))
        seconds += time.perf_counter() - start
        y, dy, _ = dmp.rollout()  # sample k is the state after k + 1 steps
        s = PYDMPS_DT * np.arange(len(y) + 1)
        results.append((s, np.vstack([q[0], y]), np.vstack([np.zeros(F), dy])))

    def reproduce(d: int) -> tuple[np.ndarray, np.ndarray]:
        s, y, dy = results[d]
        t = demos.raw_times[d]
        duration = float(t[-1])
        q_hat = np.stack([np.interp(t / duration, s, y[:, f]) for f in range(F)], axis=1)
        v_hat = np.stack([np.interp(t / duration, s, dy[:, f]) for f in range(F)], axis=1)
        return q_hat, v_hat / duration

    return _peer_case(shape, demos, n, "pydmps", seconds, reproduce)
