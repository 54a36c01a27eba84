"""Measure the MPC under seeded stress (the numbers in the README's "MPC promises").

    python tests/stress_report.py one-step 0 1000     # vs the independent Clarabel check
    python tests/stress_report.py closed-loop 0 300   # 2-D scenarios, default options

One-step: per seed, :func:`random_one_step`, the fast path from a fresh memory, and
:func:`check_step` (objective floor 1, λ̃ relative to ``max(1, |λ̃|)``). Closed loop: per
seed, :func:`run_scenario` of :func:`random_scenario`; a run "misses" when it ends more
than 1 % of the demonstrations' extent from the goal. ``aux_off_step_not_worse`` counts
the one-step problems whose λ̃ differs by more than 1e-6 while the step's objective is not
above the reference's: there the reference is the less accurate one. The reference is
polished and certified (:mod:`drake_dmp.mathprog.certify`): ``reference_certified``
counts those, ``aux_certified_within_1e-6`` the steps whose λ̃ is within 1e-6 of the
optimum λ̃* by the certificate (``aux_error + aux_bound``), ``off`` lists the problems
off by more than 1e-6 in λ̃ or J as ``(seed, aux_error, aux_bound, relative_excess)``,
``loose`` those not decided by the certificate (``aux_error + aux_bound > 1e-6``).
Run with ``OPENBLAS_NUM_THREADS=1`` on a loaded machine (the polish's small dense
factorisations are 40x slower with two contended BLAS threads).
"""

import argparse
import json
import logging
import time
from collections import Counter

from drake_dmp.mathprog.mpc_check import check_step
from drake_dmp.online.mpc.stress import (
    random_one_step,
    random_scenario,
    run_scenario,
    solve_one_step,
)


def one_step(a: int, b: int) -> dict:
    c: Counter = Counter()
    worst = {"objective_excess": 0.0, "objective_deficit": 0.0, "aux": 0.0, "violation": 0.0}
    off = []  # (seed, aux_error, aux_bound, relative_excess) of the problems off by > 1e-6
    loose = []  # (seed, aux_error, aux_bound) where aux_error + aux_bound > 1e-6
    for seed in range(a, b):
        prob = random_one_step(seed)
        ch = check_step(prob, solve_one_step(prob))
        c["problems"] += 1
        c["solved"] += ch.solved
        c["reference_solved"] += ch.reference_solved
        c["on_rows_1e-6"] += ch.violation <= 1e-6
        if ch.reference_solved:
            c["objective_not_worse_1e-6"] += ch.relative_excess <= 1e-6
            c["objective_within_1e-6"] += abs(ch.relative_excess) <= 1e-6
            c["aux_within_1e-6"] += ch.aux_error <= 1e-6
            # λ̃ off while the step's objective is not higher: J is strongly convex in λ̃
            # (ν λ̃²), so the reference is then sub-optimal by at least ν (Δλ̃ / 2)²
            c["aux_off_step_not_worse"] += ch.aux_error > 1e-6 and ch.relative_excess <= 0
            worst["objective_excess"] = max(worst["objective_excess"], ch.relative_excess)
            worst["objective_deficit"] = max(worst["objective_deficit"], -ch.relative_excess)
            worst["aux"] = max(worst["aux"], ch.aux_error)
            # certified reference (polished, KKT): λ̃* within aux_bound of λ̃_ref
            c["reference_certified"] += ch.reference_certified
            c["aux_certified_within_1e-6"] += ch.aux_error + ch.aux_bound <= 1e-6
            if ch.reference_certified:
                for key in ("aux_bound", "objective_bound"):
                    worst[key] = max(worst.get(key, 0.0), getattr(ch, key))
            if ch.aux_error > 1e-6 or abs(ch.relative_excess) > 1e-6:
                off.append((seed, ch.aux_error, ch.aux_bound, ch.relative_excess))
            if ch.aux_error + ch.aux_bound > 1e-6:  # not decided by the certificate
                loose.append((seed, ch.aux_error, ch.aux_bound))
        worst["violation"] = max(worst["violation"], ch.violation)
    return {**c, "worst": worst, "off": off, "loose": loose}


def closed_loop(a: int, b: int) -> dict:
    c: Counter = Counter()
    statuses: Counter = Counter()
    worst = {"penetration_at_samples": 0.0, "penetration_between_samples": 0.0}
    for seed in range(a, b):
        fig = run_scenario(random_scenario(seed))
        statuses.update(fig.status_counts)
        miss = fig.final_goal_distance > 0.01 * fig.extent
        c["runs"] += 1
        c["penetrating_at_samples"] += fig.penetration_at_samples > 1e-6
        c["penetrating_between_samples"] += fig.penetration_between_samples > 1e-6
        c["runs_with_fallback"] += bool(fig.fallback_steps)
        c["fallback_steps"] += len(fig.fallback_steps)
        c["non_finite"] += not fig.finite
        c["missing_goal"] += miss
        c["blocked_runs"] += fig.blocked_steps > 0
        c["missing_goal_not_blocked"] += miss and fig.blocked_steps == 0
        for key in worst:
            worst[key] = max(worst[key], getattr(fig, key))
    return {**c, "statuses": dict(statuses), "worst": worst}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("what", choices=["one-step", "closed-loop"])
    parser.add_argument("first", type=int)
    parser.add_argument("end", type=int)
    args = parser.parse_args()
    logging.disable(logging.WARNING)
    t0 = time.perf_counter()
    run = one_step if args.what == "one-step" else closed_loop
    out = run(args.first, args.end)
    out["seconds"] = round(time.perf_counter() - t0, 1)
    print(json.dumps(out, indent=2, default=lambda v: v.item()))  # numpy scalars


if __name__ == "__main__":
    main()
