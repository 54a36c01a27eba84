"""``drake-dmp grasp``: run one learned grasp primitive on the simulated Shadow hand.

Examples::

    drake-dmp grasp --list
    drake-dmp grasp --type tripod --object large --start closed --no-meshcat --json out.json
    drake-dmp grasp --type "Palmar Pinch" --start pronated --html pinch.html

Primitives are learned on first use (all nine grasps, a few seconds) and cached (see
:mod:`drake_dmp.hand.primitives`).
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

from drake_dmp.hand.grasps import GRASP_TYPES, OBJECTS, START_NAMES

_log = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``grasp`` options."""
    parser.add_argument("--list", action="store_true", help="list the grasp types and exit")
    parser.add_argument("--type", help=f"grasp type: {', '.join(GRASP_TYPES)}")
    parser.add_argument("--object", choices=OBJECTS, default="large", help="cylinder (65/33 mm)")
    parser.add_argument("--start", choices=START_NAMES, default="open", help="start configuration")
    parser.add_argument("--mode", choices=("open-loop", "closed-loop"), default="open-loop")
    parser.add_argument(
        "--generator",
        choices=("mpc", "generalized-dmp"),
        default="mpc",
        help="motion generator: the implicit DS (8) or the MPC (14)/(15) with joint limits",
    )
    parser.add_argument("--duration", type=float, help="motion duration τ in s")
    parser.add_argument("--json", type=Path, help="write the result as JSON here")
    parser.add_argument("--html", type=Path, help="write a self-contained HTML replay here")
    parser.add_argument("--no-meshcat", action="store_true", help="do not start Meshcat")
    parser.add_argument(
        "--realtime", action="store_true", help="play at real time (default: as fast as possible)"
    )


def _print_list() -> None:
    from drake_dmp.hand.grasps import load_grasps

    library = load_grasps()
    print(f"{'type':20s} {'name':20s} contact fingers")
    for key, grasp in library.grasps.items():
        palm = " + palm" if grasp.palm_gap_max is not None else ""
        print(f"{key:20s} {grasp.name:20s} {', '.join(grasp.contact_fingers)}{palm}")


def summary_line(result) -> str:
    """One line describing a :class:`~drake_dmp.diagrams.grasp_runs.GraspResult`."""
    ok = (
        "all"
        if result.all_contacts
        else "missing "
        + ",".join(sorted(set(result.contact_fingers) - set(result.fingers_in_contact)))
    )
    return (
        f"{result.grasp} on {result.object} from {result.start} ({result.mode}): "
        f"final error {result.final_joint_error_rad:.4f} rad, "
        f"limit violation {result.max_joint_limit_violation_rad:.1e} rad, "
        f"contacts {','.join(result.fingers_in_contact) or '-'} ({ok}), "
        f"object moved {100 * result.object_displacement_m:.2f} cm, "
        f"{result.sim_seconds:.2f} s simulated in {result.wall_seconds:.2f} s "
        f"(x{result.realtime_factor:.2f} real time)"
    )


def run(args: argparse.Namespace) -> int:
    """Run the ``grasp`` command."""
    if args.list:
        _print_list()
        return 0
    if not args.type:
        raise SystemExit("drake-dmp grasp: --type is required (see --list)")
    if args.html is not None and args.no_meshcat:
        raise SystemExit("drake-dmp grasp: --html records through Meshcat; drop --no-meshcat")
    from drake_dmp.diagrams.grasp_runs import run_grasp
    from drake_dmp.diagrams.grasping import GraspSettings
    from drake_dmp.hand.grasps import load_grasps

    library = load_grasps()
    try:
        grasp = library.grasp(args.type)
    except ValueError as err:
        raise SystemExit(f"drake-dmp grasp: {err}") from err
    meshcat = None
    if not args.no_meshcat:
        from pydrake.geometry import StartMeshcat

        meshcat = StartMeshcat()
        print(f"Meshcat: {meshcat.web_url()}", flush=True)
    settings = GraspSettings(duration=args.duration, generator=args.generator)
    result = run_grasp(
        grasp.key,
        args.object,
        args.start,
        mode=args.mode,
        meshcat=meshcat,
        html=args.html,
        settings=settings,
        library=library,
        realtime_rate=1.0 if args.realtime else 0.0,
    )
    print(summary_line(result))
    if args.json is not None:
        args.json.write_text(json.dumps(result.to_json_dict(), indent=2) + "\n")
        print(f"wrote {args.json}")
    if args.html is not None:
        print(f"wrote {args.html}")
    return 0
