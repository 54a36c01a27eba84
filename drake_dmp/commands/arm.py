"""``drake-dmp arm``: the Panda draws a learned LASA shape in task space, around a box.

Examples::

    drake-dmp arm --list
    drake-dmp arm --shape Sshape --obstacle box --json arm.json
    drake-dmp arm --shape Sshape --obstacle none --start demo0 --start up+6cm --html arm.html
"""

from __future__ import annotations

import argparse
import json

from drake_dmp.argtypes import UsageError, bounded_float, name_of, output_file
from drake_dmp.demonstrations.lasa import lasa_names

#: Longest simulated time per run (s) the command accepts.
MAX_T_END = 120.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the ``arm`` command."""
    parser.add_argument(
        "--shape",
        default="Sshape",
        type=name_of(lasa_names(), "LASA shape"),
        help="LASA shape (default Sshape)",
    )
    parser.add_argument(
        "--obstacle",
        default="box",
        choices=("none", "box", "moving"),
        help="no obstacle, a box across the demonstrated path, or that box moving across it "
        "(default box)",
    )
    parser.add_argument(
        "--start",
        action="append",
        metavar="NAME",
        help="start pose by name (repeatable; default all, see --list)",
    )
    parser.add_argument("--list", action="store_true", help="list shapes, obstacles and starts")
    parser.add_argument(
        "--json", type=output_file(".json"), metavar="FILE", help="write the run summaries"
    )
    parser.add_argument(
        "--html",
        type=output_file(".html"),
        metavar="FILE",
        help="write a Meshcat replay of the first run",
    )
    parser.add_argument("--meshcat", action="store_true", help="show the runs in Meshcat")
    parser.add_argument(
        "--t-end",
        type=bounded_float(0.0, MAX_T_END, unit="s"),
        metavar="SECONDS",
        help="simulated seconds per run (default τ + 1.5)",
    )


def run(args: argparse.Namespace) -> int:
    """Run the selected starts, print a table, write JSON/HTML; 0 when every run converged."""
    from drake_dmp.diagrams.arm_reach import (
        OBSTACLES,
        arm_primitives,
        build_arm_diagram,
        scenario_obstacles,
    )
    from drake_dmp.diagrams.arm_runs import LinkClearance, run_arm, start_poses, write_html

    primitives = arm_primitives(args.shape)
    starts = start_poses(primitives)
    if args.list:
        print("shapes:", " ".join(lasa_names()))
        print("obstacles:", " ".join(OBSTACLES))
        print("starts:")
        for s in starts:
            where = "a demonstration's start" if s.inside else "outside the demonstrations"
            print(f"  {s.name:<10} position {s.position.round(3).tolist()}  ({where})")
        return 0
    if args.start:
        by_name = {s.name: s for s in starts}
        unknown = [n for n in args.start if n not in by_name]
        if unknown:
            raise UsageError(f"unknown --start {unknown}; expected some of {list(by_name)}")
        starts = [by_name[n] for n in args.start]
    meshcat = None
    if args.meshcat or args.html is not None:
        from pydrake.geometry import StartMeshcat

        meshcat = StartMeshcat()
        print(f"Meshcat: {meshcat.web_url()}", flush=True)
    obstacles = scenario_obstacles(primitives, args.obstacle)
    ad = build_arm_diagram(primitives, obstacles=obstacles, meshcat=meshcat)
    clearance = LinkClearance(obstacles) if args.obstacle == "box" else None
    results = []
    print(
        f"{'start':<10} {'pos mm':>7} {'ori deg':>7} {'min sd mm':>9} {'joint viol':>10} "
        f"{'IK not following':>16} {'MPC fallbacks':>13} {'blocked':>7} {'realtime':>8}"
    )
    for i, start in enumerate(starts):
        r = run_arm(ad, start, t_end=args.t_end, clearance=clearance, record=i == 0)
        results.append(r)
        sd = "-" if r.min_obstacle_distance is None else f"{1e3 * r.min_obstacle_distance:.1f}"
        ik_bad = sum(v for k, v in r.ik_status_counts.items() if k != "following")
        counts = r.mpc_status_counts  # BLOCKED steps are solved (the goal is behind a face)
        mpc_bad = sum(v for k, v in counts.items() if k not in ("solved", "blocked"))
        print(
            f"{start.name:<10} {1e3 * r.final_position_error:>7.2f} "
            f"{r.final_orientation_error_deg:>7.3f} {sd:>9} {r.max_joint_limit_violation:>10.3f} "
            f"{ik_bad:>16d} {mpc_bad:>13d} {counts.get('blocked', 0):>7d} {r.realtime_factor:>8.2f}"
        )
    if args.html is not None:
        write_html(ad, args.html)
        print(f"wrote {args.html}")
    if args.json is not None:
        data = {
            "shape": args.shape,
            "obstacle": args.obstacle,
            "goal_position": ad.goal_position.tolist(),
            "goal_orientation": ad.goal_orientation.tolist(),
            "runs": [r.summary() for r in results],
        }
        args.json.write_text(json.dumps(data, indent=2))
        print(f"wrote {args.json}")
    ok = all(r.final_position_error <= 0.01 and not r.has_nan for r in results)
    return 0 if ok else 1
