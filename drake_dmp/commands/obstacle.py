"""``drake-dmp obstacle --scenario fig8|fig10|fig11 [--png FILE] [--json FILE]``."""

from __future__ import annotations

import argparse
import json
import logging

logger = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the ``obstacle`` command."""
    from drake_dmp.diagrams.obstacle_2d import SCENARIOS

    parser.add_argument(
        "--scenario", required=True, choices=SCENARIOS, help="which of the paper's figures"
    )
    parser.add_argument("--png", metavar="FILE", help="write the figure (PNG)")
    parser.add_argument("--json", metavar="FILE", help="write the per-run summary (JSON)")


def run(args: argparse.Namespace) -> int:
    """Simulate the scenario, print a table, write the PNG/JSON; 0 on success."""
    from drake_dmp.diagrams.obstacle_2d import run_scenario, summary
    from drake_dmp.diagrams.obstacle_plots import plot_scenario

    result = run_scenario(args.scenario)
    data = summary(result)
    print(f"scenario {data['scenario']}: {len(data['runs'])} runs, extent {data['extent']:.3f}")
    print(
        f"{'run':<26} {'min sd':>10} {'goal dist':>10} {'violation':>10} "
        f"{'median ms':>9} {'p95 ms':>8} {'fallback':>8}"
    )
    for r in data["runs"]:
        sd = "-" if r["min_signed_distance"] is None else f"{r['min_signed_distance']:.2e}"
        print(
            f"{r['label']:<26} {sd:>10} {r['final_goal_distance']:>10.2e} "
            f"{r['max_constraint_violation']:>10.1e} {r['solve_ms']['median']:>9.3f} "
            f"{r['solve_ms']['p95']:>8.3f} {r['fallback_steps']:>8d}"
        )
    if args.png:
        plot_scenario(result, args.png)
        print(f"wrote {args.png}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(data, f, indent=2)
        print(f"wrote {args.json}")
    return 0
