"""``drake-dmp bench mpc``: per-step latency of the MPC (14)/(15) and the projector (10).

Cases (each measured for the fast path and for the reference path in the same process,
taking turns run by run so that the machine's load hits both alike):

- ``fig10``: the Fig. 10 problem, F = 2 DoF, D = 6 demonstrations, P = 10, with its
  half-plane ``q_y ≥ 0.4`` active (only steps with t < 0.7 s, from both Fig. 10 starts,
  closed loop). Fast: ``DmpMpc(formulation="condensed")``; reference (the ratio's
  baseline): ``formulation="sparse", backend="clarabel"`` (Drake ``MathematicalProgram`` +
  ``ClarabelSolver``, which solves every step of both MPC cases); also timed, with its
  solve rate: ``backend="mathprog"`` (``MathematicalProgram`` + ``OsqpSolver``, which does
  not: OSQP stops at its iteration limit or reports the problem infeasible).
- ``hand``: a Shadow-hand-sized problem, F = 20, D = 4, P = 10, joint position limits
  that bind (seeded synthetic minimum-jerk demonstrations), closed loop.
- ``projector``: the projector QP (10) for F = 20, D = 4 along the hand references. Fast:
  :func:`drake_dmp.online.projector.project` (exact support enumeration); reference: the
  block-diagonal QP on a kept ``MathematicalProgram`` + ``OsqpSolver``; the two take
  turns in runs of 120 calls (one pass along the references).

A "step" is one ``DmpMpc.step`` (window, QP assembly, solve(s), fallbacks, bookkeeping)
or one projection. The process limits OpenBLAS to one thread (environment variable set
before numpy loads, and the loaded libraries are told again at run time): on a loaded
2-core machine a multi-threaded BLAS thrashes on these small problems.

Each case also reports the medians of the
step's sections (``breakdown``): ``setup`` (checks, window, constraint slots, QP data),
``solve`` (the QP solver calls) and ``unpack`` (plan, predicted states, next state,
result), from ``perf_counter`` marks in the step itself (``MpcStep.setup_ms``,
``solve_ms``, ``unpack_ms``); for the projector: argument checks and allocation, the
kernel (or the QP solve), the result.

Each row reports its ``solve_rate`` (steps whose QP was solved, with no fallback) and the
number of log messages its steps emitted (counted, not printed; for Clarabel these are
Drake's notes on first attempts that a normalised retry then solved,
:class:`~drake_dmp.mathprog.qp.ClarabelBackend`).
"""

from __future__ import annotations

import os

os.environ["OPENBLAS_NUM_THREADS"] = "1"  # before numpy loads (no effect if it already has)

import argparse
import json
import logging
import time
from typing import Any

import numpy as np

from drake_dmp.argtypes import int_range, output_file
from drake_dmp.bench.machine import machine_info
from drake_dmp.blas import one_blas_thread

logger = logging.getLogger(__name__)

SCHEMA_VERSION = 2
FAST = "condensed"
#: The MPC cases' baseline of the ratio: the sparse formulation through MathematicalProgram
#: on Clarabel, which solves every step (measured, 200 steps: fig10 and hand 100 %).
REFERENCE = "clarabel"
#: Every sparse backend through Drake's MathematicalProgram that the table compares: OSQP
#: (measured, 200 steps: fig10 67 %, hand 92 % solved; the rest take the fallbacks) and
#: Clarabel (the reference). The table prints each one's solve rate beside its time.
REFERENCES = ("mathprog", REFERENCE)
#: The projector's baseline: the QP (10) on MathematicalProgram + OSQP (solves every step).
PROJECTOR_REFERENCE = "mathprog"
PROJECTOR_FAST = "project"
#: Targets of issue 11 (median per step, ms) and the required speed-up on "hand".
TARGETS_MS = {"fig10": 0.1, "hand": 0.5, "projector": 0.02}
HAND_MIN_RATIO = 5.0
HAND_F, HAND_D, HORIZON, DT = 20, 4, 10, 0.01


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``drake-dmp bench mpc``."""
    parser.add_argument(
        "--json", type=output_file(".json"), default=None, help="write the results here"
    )
    parser.add_argument(
        "--steps",
        type=int_range(1, 100_000),
        default=200,
        help="timed steps per case and backend (default 200)",
    )


# -- problems -------------------------------------------------------------------------------
def fig10_problem():
    """``(primitives, constraint, starts (2, F, 2))`` of the Fig. 10 scenario."""
    from drake_dmp.diagrams import obstacle_2d as o2

    starts = np.array([[[q[0], 0.0], [q[1], 0.0]] for q in o2.FIG10_STARTS])
    return o2.planar_primitives(), o2.FIG10_CONSTRAINT, starts


def hand_problem(seed: int = 0):
    """``(primitives, position_limits (F, 2), starts (S, F, 2))``: F = 20, D = 4, seeded.

    Demonstrations of 1 s from four random starts to a random goal. The starts move at
    3 rad/s away from the goal in every other DoF (as after a push), with that DoF's
    limit 0.01 behind the start, so the free motion would overshoot the limit.
    """
    from drake_dmp.demonstrations.synthetic import minimum_jerk_set
    from drake_dmp.learning.learn import learn

    rng = np.random.default_rng(seed)
    goal = rng.uniform(-0.5, 1.5, HAND_F)
    demo_starts = goal + rng.uniform(-1.0, 1.0, (HAND_D, HAND_F))
    prims = learn(
        minimum_jerk_set(demo_starts, goal, duration=1.0),
        5,
        optimize_basis=False,
        progress=False,
    )
    lo = np.minimum(demo_starts.min(0), goal) - 0.5
    hi = np.maximum(demo_starts.max(0), goal) + 0.5
    pushed = np.arange(HAND_F) % 2 == 0
    starts = []
    for q0 in (demo_starts.mean(0), demo_starts[0], demo_starts[-1]):
        away = np.sign(q0 - goal)
        starts.append(np.column_stack([q0, np.where(pushed, 3.0 * away, 0.0)]))
    q0 = starts[0][:, 0]
    away = np.sign(q0 - goal)
    hi = np.where(pushed & (away > 0), q0 + 0.01, hi)
    lo = np.where(pushed & (away < 0), q0 - 0.01, lo)
    limits = np.column_stack([lo, hi])
    starts = np.array(starts)
    starts[..., 0] = np.clip(starts[..., 0], lo, hi)
    return prims, limits, starts


# -- timing ---------------------------------------------------------------------------------
def _stats(ms: list[float], sections: dict[str, list[float]] | None = None) -> dict[str, Any]:
    a = np.asarray(ms, dtype=float)
    out: dict[str, Any] = {"median_ms": float(np.median(a)), "p95_ms": float(np.percentile(a, 95))}
    if sections is not None:
        out["breakdown"] = {f"{k}_ms": float(np.median(v)) for k, v in sections.items()}
    return out


SECTIONS = ("setup", "solve", "unpack")


class _CountingHandler(logging.Handler):
    """Counts the log records of a backend's steps instead of printing them."""

    def __init__(self) -> None:
        super().__init__(level=logging.INFO)
        self.counts: dict[str, int] = {}
        self.current = ""

    def emit(self, record: logging.LogRecord) -> None:
        if record.levelno >= logging.WARNING or record.name == "drake":
            self.counts[self.current] = self.counts.get(self.current, 0) + 1


class _CapturedLogs:
    """Route the MPC's fallback warnings and Drake's solver messages into a counter.

    The table stays readable; the counts go into the JSON (``log_messages``).
    """

    _NAMES = ("drake_dmp", "drake")

    def __enter__(self) -> _CountingHandler:
        self.handler = _CountingHandler()
        self.saved = []
        for name in self._NAMES:
            log = logging.getLogger(name)
            self.saved.append((log, log.propagate, log.level, list(log.handlers)))
            log.handlers = [self.handler]
            log.propagate = False
            log.setLevel(logging.INFO)
        return self.handler

    def __exit__(self, *exc) -> None:
        for log, propagate, level, handlers in self.saved:
            log.handlers, log.propagate = handlers, propagate
            log.setLevel(level)


def _time_mpcs(mpcs: dict[str, Any], starts: np.ndarray, k_max: int, n_steps: int):
    """Closed loops of every controller; ``(times, status counts, log message counts)``.

    The controllers take turns run by run (same start, k = 0 .. k_max-1 each), so all
    see the same machine load while none evicts the others' caches every step.
    """
    times = {name: [] for name in mpcs}
    sections = {name: {s: [] for s in SECTIONS} for name in mpcs}
    statuses = {name: {} for name in mpcs}
    run = 0
    with _CapturedLogs() as logs:
        while min(len(t) for t in times.values()) < n_steps:
            for name, mpc in mpcs.items():
                logs.current = name
                x = starts[run % len(starts)].copy()
                mpc.reset()
                for k in range(k_max):
                    if len(times[name]) >= n_steps:
                        break
                    t0 = time.perf_counter()
                    step = mpc.step(k, x)
                    ms = (time.perf_counter() - t0) * 1e3
                    if run > 0 or k > 0:  # the very first step sets the solvers up
                        times[name].append(ms)
                        for sec in SECTIONS:
                            sections[name][sec].append(getattr(step, f"{sec}_ms"))
                    count = statuses[name]
                    count[step.status.value] = count.get(step.status.value, 0) + 1
                    x = step.next_state
            run += 1
    messages = {name: logs.counts.get(name, 0) for name in mpcs}
    return times, sections, {n: dict(sorted(s.items())) for n, s in statuses.items()}, messages


def _mpc_row(
    name: str, backend: str, times, sections, statuses, messages, **extra
) -> dict[str, Any]:
    """One row of a case: timing, statuses, the solve rate and the captured log messages."""
    st = statuses[backend]
    return {
        "name": name,
        "backend": backend,
        **_stats(times[backend], sections[backend]),
        "steps": len(times[backend]),
        "statuses": st,
        "solve_rate": st.get("solved", 0) / max(1, sum(st.values())),
        "log_messages": messages[backend],
        **extra,
    }


def _mpc(label: str, prims, **options):
    """The controller of a case's column: the condensed formulation or a sparse backend."""
    from drake_dmp.online.mpc import DmpMpc

    if label == FAST:
        return DmpMpc(prims, dt=DT, horizon=HORIZON, **options)
    return DmpMpc(prims, dt=DT, horizon=HORIZON, formulation="sparse", backend=label, **options)


def bench_fig10(n_steps: int) -> list[dict[str, Any]]:
    """Case (a): the Fig. 10 problem with its constraint active."""
    prims, con, starts = fig10_problem()
    k_active = round(con.t_end / DT)  # steps k < 70 impose it on x[k+1 .. k+P]
    mpcs = {b: _mpc(b, prims, constraints=[con]) for b in (FAST, *REFERENCES)}
    timed = _time_mpcs(mpcs, starts, k_active, n_steps)
    return [_mpc_row("fig10", b, *timed, F=2, D=prims.n_demos, P=HORIZON) for b in mpcs]


def bench_hand(n_steps: int) -> list[dict[str, Any]]:
    """Case (b): F = 20, D = 4, P = 10 with joint position limits."""
    prims, limits, starts = hand_problem()
    mpcs = {b: _mpc(b, prims, position_limits=limits) for b in (FAST, *REFERENCES)}
    timed = _time_mpcs(mpcs, starts, 120, n_steps)
    return [_mpc_row("hand", b, *timed, F=HAND_F, D=HAND_D, P=HORIZON) for b in mpcs]


def bench_projector(n_steps: int) -> list[dict[str, Any]]:
    """Case (c): the projector (10), F = 20, D = 4, exact enumeration vs MathematicalProgram."""
    from drake_dmp.online.projector import DEFAULT_KAPPA, project_timed, projection_qp
    from drake_dmp.online.qp import make_qp_solver
    from drake_dmp.online.references import ReferenceTable

    prims, _limits, _starts = hand_problem()
    table = ReferenceTable(prims, dt=DT)
    rng = np.random.default_rng(1)
    problems = []
    for i in range(n_steps + 1):
        R = table.window(i % 120, 0)[0][0]  # (F, D, 2)
        x = R.mean(axis=1) + rng.normal(0.0, 0.05, (HAND_F, 2))  # around the hull
        problems.append((x, R))
    times = {PROJECTOR_FAST: [], PROJECTOR_REFERENCE: []}
    sections = {b: {s: [] for s in SECTIONS} for b in times}
    solver = make_qp_solver(PROJECTOR_REFERENCE)
    ready = False
    max_err = 0.0
    solved = 0
    # the two paths take turns in runs of 120 calls (as the MPC cases take turns run by
    # run): calls interleaved one by one would time each path on caches the other evicted
    for i0 in range(0, n_steps + 1, 120):
        block = range(i0, min(i0 + 120, n_steps + 1))
        fast_w = {}
        for i in block:
            x, R = problems[i]
            t0 = time.perf_counter()
            fast, fast_sections = project_timed(x, R, kappa=DEFAULT_KAPPA)
            t1 = time.perf_counter()
            fast_w[i] = fast.weights
            if i > 0:
                times[PROJECTOR_FAST].append((t1 - t0) * 1e3)
                for sec, a in zip(SECTIONS, fast_sections, strict=True):
                    sections[PROJECTOR_FAST][sec].append(a)
        for i in block:
            x, R = problems[i]
            t1 = time.perf_counter()
            data = projection_qp(x, R, kappa=DEFAULT_KAPPA)
            try:
                if not ready:
                    raise ValueError("first solve")
                solver.update(P=data[0], q=data[1])
            except ValueError:  # first call, or the sparsity pattern of P changed
                solver.setup(*data)
                ready = True
            t_solve = time.perf_counter()
            res = solver.solve()
            t_unpack = time.perf_counter()
            lam = res.x.reshape(HAND_F, HAND_D) if res.ok else None
            t2 = time.perf_counter()
            if i > 0:
                times[PROJECTOR_REFERENCE].append((t2 - t1) * 1e3)
                ref_sections = (t_solve - t1, t_unpack - t_solve, t2 - t_unpack)
                for sec, b in zip(SECTIONS, ref_sections, strict=True):
                    sections[PROJECTOR_REFERENCE][sec].append(b * 1e3)
            solved += int(res.ok and i > 0)
            if lam is not None:  # λ may be non-unique inside the hull; R λ is unique
                diff = np.einsum("fd,fdi->fi", lam - fast_w[i], R)
                max_err = max(max_err, float(np.abs(diff).max()))
    rates = {PROJECTOR_FAST: 1.0, PROJECTOR_REFERENCE: solved / n_steps}  # enumeration is exact
    return [
        {"name": "projector", "backend": b, **_stats(times[b], sections[b]), "steps": len(times[b]),
         "solve_rate": rates[b], "F": HAND_F, "D": HAND_D, "max_projection_difference": max_err}
        for b in times
    ]  # fmt: skip


# -- report ---------------------------------------------------------------------------------
def _machine() -> dict[str, Any]:
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    return {
        **machine_info(),
        "load_average": list(load) if load else None,
        "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS"),
    }


def _reference(name: str) -> str:
    """The backend a case's ratio is taken against."""
    return PROJECTOR_REFERENCE if name == "projector" else REFERENCE


def ratios(cases: list[dict[str, Any]]) -> dict[str, float]:
    """Reference median / fast median per case name (see :func:`_reference`)."""
    by = {(c["name"], c["backend"]): c["median_ms"] for c in cases}
    out = {}
    for name in dict.fromkeys(c["name"] for c in cases):
        fast = by.get((name, PROJECTOR_FAST if name == "projector" else FAST))
        ref = by.get((name, _reference(name)))
        if fast and ref:
            out[name] = ref / fast
    return out


def table(cases: list[dict[str, Any]], ratio: dict[str, float]) -> str:
    """The printed table.

    ``solved``: share of the steps whose main QP was solved (no fallback); ``log``: solver
    and fallback messages captured during the timed steps (counted, not printed); the
    last three columns are the medians of the step's sections in ms (see the module).
    """
    head = (
        f"{'case':<10} {'backend':<15} {'median ms':>10} {'p95 ms':>9} {'ratio':>7} "
        f"{'solved':>7} {'log':>5}   {'setup':>7} {'solve':>7} {'unpack':>7}"
    )
    lines = [head]
    for c in cases:
        is_ref = c["backend"] == _reference(c["name"])
        r = f"{ratio[c['name']]:6.1f}x" if is_ref and c["name"] in ratio else ""
        solved = f"{c['solve_rate']:6.1%}" if "solve_rate" in c else ""
        log = str(c["log_messages"]) if "log_messages" in c else ""
        lines.append(
            f"{c['name']:<10} {c['backend']:<15} {c['median_ms']:10.3f} {c['p95_ms']:9.3f} "
            f"{r:>7} {solved:>7} {log:>5}   "
            + " ".join(f"{c['breakdown'][f'{sec}_ms']:7.3f}" for sec in SECTIONS)
        )
    lines.append(
        f"ratio: {REFERENCE} (projector: {PROJECTOR_REFERENCE}) median / fast median; "
        "solved: steps whose QP was solved without a fallback;\nlog: solver/fallback "
        "messages captured (see the JSON)"
    )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Run the three cases, print the table, write the JSON."""
    one_blas_thread()  # numpy may have been loaded before this module (tests)
    t0 = time.perf_counter()
    cases = [*bench_fig10(args.steps), *bench_hand(args.steps), *bench_projector(args.steps)]
    ratio = ratios(cases)
    print(table(cases, ratio))
    med = {(c["name"], c["backend"]): c["median_ms"] for c in cases}
    checks = {
        f"{name}_median_le_{limit:g}ms": med[
            (name, PROJECTOR_FAST if name == "projector" else FAST)
        ]
        <= limit
        for name, limit in TARGETS_MS.items()
    }
    checks["hand_ratio_ge_5"] = ratio.get("hand", 0.0) >= HAND_MIN_RATIO
    print("targets: " + ", ".join(f"{k} {'PASS' if v else 'FAIL'}" for k, v in checks.items()))
    report = {
        "benchmark": "mpc",
        "schema_version": SCHEMA_VERSION,
        "steps": args.steps,
        "machine": _machine(),
        "cases": cases,
        "ratios": ratio,
        "targets_ms": TARGETS_MS,
        "checks": checks,
        "wall_seconds": time.perf_counter() - t0,
    }
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=2))
        logger.info("wrote %s", args.json)
    return 0
