"""``drake-dmp obstacle --scenario fig8|fig10|fig11 [--png FILE] [--json FILE]``."""

from __future__ import annotations

import argparse
import json
import logging

from drake_dmp.argtypes import add_png_options, output_file

logger = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the ``obstacle`` command."""
    from drake_dmp.diagrams.obstacle_2d import SCENARIOS

    parser.add_argument(
        "--scenario", required=True, choices=SCENARIOS, help="which of the paper's figures"
    )
    add_png_options(parser, "write the figure (PNG)")
    parser.add_argument(
        "--json",
        type=output_file(".json"),
        metavar="FILE",
        help="write the per-run summary (JSON)",
    )


def _sci(value: float | None) -> str:
    """``1.23e-04``; ``-`` for None and ``0`` for |value| < 1e-12 (never ``-0.00e+00``)."""
    if value is None:
        return "-"
    return "0" if abs(value) < 1e-12 else f"{value:.2e}"


def format_table(data: dict) -> str:
    """The printed table of :func:`drake_dmp.diagrams.obstacle_2d.summary` (units named)."""
    lines = [
        f"scenario {data['scenario']}: {len(data['runs'])} runs, demonstrations' extent "
        f"{data['extent']:.3f} (lengths in the task's units u, times in ms)",
        f"{'run':<26} {'min dist u':>10} {'goal dist u':>11} {'violation u':>11} "
        f"{'median ms':>9} {'p95 ms':>8} {'fallbacks':>9} {'blocked':>7}",
    ]
    for r in data["runs"]:
        lines.append(
            f"{r['label']:<26} {_sci(r['min_signed_distance']):>10} "
            f"{_sci(r['final_goal_distance']):>11} {_sci(r['max_constraint_violation']):>11} "
            f"{r['solve_ms']['median']:>9.3f} {r['solve_ms']['p95']:>8.3f} "
            f"{r['fallback_steps']:>9d} {r['blocked_steps']:>7d}"
        )
    lines.append(
        "min dist: smallest signed distance to the obstacle or constraint (< 0 inside); "
        "fallbacks: steps not solved by the main QP; blocked: solved steps reported BLOCKED "
        "(no progress toward the goal while a constraint binds)"
    )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Simulate the scenario, print a table, write the PNG/JSON; 0 on success."""
    from drake_dmp.diagrams.obstacle_2d import run_scenario, summary
    from drake_dmp.diagrams.obstacle_plots import plot_scenario

    result = run_scenario(args.scenario)
    data = summary(result)
    print(format_table(data))
    if args.png:
        plot_scenario(result, args.png, dpi=args.dpi)
        print(f"wrote {args.png}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(data, f, indent=2)
        print(f"wrote {args.json}")
    return 0
