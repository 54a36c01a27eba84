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

from drake_dmp.argtypes import UsageError, bounded_float, name_of, output_file
from drake_dmp.hand.grasps import GRASP_TYPES, OBJECTS, START_NAMES, grasp_key

_log = logging.getLogger(__name__)

#: Longest motion duration τ the commands accept, s (the demonstrations last about 1 s).
MAX_DURATION = 30.0
#: ``--type`` values: a grasp key or display name (any case, spaces or dashes).
grasp_type = name_of(GRASP_TYPES, "grasp type", normalise=grasp_key)


def add_type_argument(parser: argparse.ArgumentParser, **kwargs) -> None:
    """The ``--type`` option shared by ``grasp`` and ``demo`` (its help lists the types)."""
    names = ", ".join(f"{k} ({v!r})" for k, v in GRASP_TYPES.items())
    default = kwargs.get("default")
    parser.add_argument(
        "--type",
        type=grasp_type,
        metavar="TYPE",
        help=f"grasp type{f' (default {default})' if default else ''}, key or name: {names}",
        **kwargs,
    )


def add_mode_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--mode`` (open or closed loop), shared with ``demo``."""
    parser.add_argument(
        "--mode",
        choices=("open-loop", "closed-loop"),
        default="open-loop",
        help="open loop (the DS alone) or closed loop (the DS kept in a band around the "
        "measured joints); default open-loop",
    )


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``grasp`` options."""
    parser.add_argument("--list", action="store_true", help="list the grasp types and exit")
    add_type_argument(parser)
    parser.add_argument("--object", choices=OBJECTS, default="large", help="cylinder (65/33 mm)")
    parser.add_argument("--start", choices=START_NAMES, default="open", help="start configuration")
    add_mode_argument(parser)
    parser.add_argument(
        "--generator",
        choices=("mpc", "generalized-dmp"),
        default="mpc",
        help="motion generator: the implicit DS (8) or the MPC (14)/(15) with joint limits",
    )
    parser.add_argument(
        "--duration",
        type=bounded_float(0.0, MAX_DURATION, unit="s"),
        metavar="SECONDS",
        help="motion duration τ in s (default: the demonstrations' mean duration)",
    )
    parser.add_argument(
        "--json", type=output_file(".json"), metavar="FILE", help="write the result as JSON here"
    )
    parser.add_argument(
        "--html",
        type=output_file(".html"),
        metavar="FILE",
        help="write a self-contained HTML replay here",
    )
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


def verdict(result) -> str:
    """``PASS`` or ``FAIL: <each missed criterion>`` of a grasp result."""
    failures = result.failures()
    return "PASS" if not failures else "FAIL: " + "; ".join(failures)


def validate(args: argparse.Namespace) -> None:
    """Checks across options (before any work).

    Raises:
        UsageError: For a missing ``--type`` or ``--html`` with ``--no-meshcat``.
    """
    if args.list:
        return
    if not args.type:
        raise UsageError("the option --type is required; 'drake-dmp grasp --list' lists them")
    if args.html is not None and args.no_meshcat:
        raise UsageError("--html records through Meshcat; drop --no-meshcat")


def run(args: argparse.Namespace) -> int:
    """Run the ``grasp`` command: 0 if the grasp meets its success criteria, else 1."""
    if args.list:
        _print_list()
        return 0
    from drake_dmp.diagrams.grasp_runs import run_grasp
    from drake_dmp.diagrams.grasping import GraspSettings
    from drake_dmp.hand.grasps import load_grasps

    library = load_grasps()
    grasp = library.grasp(args.type)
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
    print(verdict(result))
    if args.json is not None:
        args.json.write_text(json.dumps(result.to_json_dict(), indent=2) + "\n")
        print(f"wrote {args.json}")
    if args.html is not None:
        print(f"wrote {args.html}")
    return 0 if result.success else 1
