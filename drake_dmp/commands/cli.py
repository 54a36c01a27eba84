"""The ``drake-dmp`` command line.

Each subcommand lives in its own module exposing ``add_arguments(parser)`` and
``run(args) -> int``; modules are imported only when their command runs, so
``drake-dmp --help`` stays fast.
"""

from __future__ import annotations

import argparse
import logging
import sys
from importlib import import_module

from drake_dmp.argtypes import UsageError
from drake_dmp.blas import one_blas_thread

# command -> (module, help). "bench" has its own sub-commands below.
_COMMANDS = {
    "demo": (
        "drake_dmp.commands.demo",
        "the main job: Shadow hand grasps from learned primitives",
    ),
    "grasp": ("drake_dmp.commands.grasp", "run one grasp primitive on the Shadow hand"),
    "obstacle": (
        "drake_dmp.commands.obstacle",
        "2-D MPC scenarios of the paper (Fig. 8, 10, 11)",
    ),
    "lasa": ("drake_dmp.commands.lasa", "learn LASA handwriting shapes and plot the reproductions"),
    "sweep": (
        "drake_dmp.campaign.command",
        "campaigns of seeded randomised trials (process pool or Dask), Parquet + summary",
    ),
    "tutorial": ("drake_dmp.commands.tutorial", "execute a tutorial notebook (tutorials/)"),
    "arm": (
        "drake_dmp.commands.arm",
        "the Panda draws a learned LASA shape in task space around a box",
    ),
}
_BENCH = {
    "learning": ("drake_dmp.bench.learning", "fit quality and time on LASA vs peers (Table 2)"),
    "mpc": ("drake_dmp.bench.mpc", "per-step latency of the MPC and projector QPs"),
}


class _Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line: ``drake-dmp: error: ...`` (exit 2)."""

    def error(self, message: str):
        """Print one line naming the option and how to get help; exit with status 2."""
        self.exit(2, f"drake-dmp: error: {message} (see '{self.prog} --help')\n")


def _add(subparsers, name: str, module: str, help_text: str) -> None:
    parser = subparsers.add_parser(name, help=help_text, description=help_text)
    parser.set_defaults(_module=module, _prog=parser.prog)
    try:
        import_module(module).add_arguments(parser)
    except ModuleNotFoundError as exc:  # a command whose module is not installed
        parser.set_defaults(_missing=str(exc))


def _add_commands(subparsers, commands: dict[str, tuple[str, str]], chosen: str | None) -> None:
    """Add every command; only the ``chosen`` one gets its module's arguments (and import)."""
    for name, (module, help_text) in commands.items():
        if name == chosen:
            _add(subparsers, name, module, help_text)
        else:
            subparsers.add_parser(name, help=help_text)


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """Build the argument parser; only the module of the chosen command is imported."""
    argv = sys.argv[1:] if argv is None else argv
    parser = _Parser(
        prog="drake-dmp",
        description="Generalized DMPs and DMP-based MPC on Drake (Krug & Dimitrov 2015).",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    chosen = next((a for a in argv if not a.startswith("-")), None)
    _add_commands(sub, _COMMANDS, chosen)
    bench = sub.add_parser("bench", help="benchmarks (print a table, write JSON)")
    bench_sub = bench.add_subparsers(dest="bench", metavar="BENCHMARK", required=True)
    rest = argv[argv.index("bench") + 1 :] if chosen == "bench" else []
    bench_chosen = next((a for a in rest if not a.startswith("-")), None)
    _add_commands(bench_sub, _BENCH, bench_chosen)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``drake-dmp`` console script.

    Every option is checked before any work: a user mistake prints one line
    ``drake-dmp: error: ...`` and exits with status 2 (``SystemExit``); a run that misses its
    success criteria returns 1.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    if args.command is None:
        parser.print_help()
        return 2
    if getattr(args, "_missing", None):
        parser.error(f"command unavailable: {args._missing}")
    module = import_module(args._module)
    try:
        if hasattr(module, "validate"):
            module.validate(args)
        # Every problem here is small: one BLAS thread keeps the latency tails short
        # (measured: the MPC's p95 per step was 2-3x worse with two threads on 2 cores).
        with one_blas_thread():
            return int(module.run(args) or 0)
    except UsageError as err:
        parser.exit(2, f"drake-dmp: error: {err} (see '{args._prog} --help')\n")


if __name__ == "__main__":
    sys.exit(main())
