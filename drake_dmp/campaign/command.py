"""``drake-dmp sweep CONFIG.yaml``: run a campaign of seeded randomised trials.

Examples::

    drake-dmp sweep smoke                                # a packaged example config
    drake-dmp sweep my.yaml --out runs/my --workers 2
    drake-dmp sweep my.yaml --out runs/my --resume       # continue an interrupted campaign
    drake-dmp sweep my.yaml --scheduler tcp://10.0.0.5:8786   # on a Dask cluster
    drake-dmp sweep my.yaml --out runs/my --replay 417   # rerun trial 417, compare its row
    drake-dmp sweep my.yaml --replay 2026/417            # the same with the campaign seed

Writes ``OUT/trials.parquet`` (one row per trial), ``OUT/summary.json``,
``OUT/summary.txt`` and ``OUT/summary.png``; OUT defaults to ``campaign-<name>``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import signal
from pathlib import Path

from drake_dmp.argtypes import UsageError, int_range

CONFIG_HELP = "campaign YAML file, or the name of a packaged example (smoke, obstacle_2d_10k, ...)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``sweep`` options."""
    parser.add_argument("config", help=CONFIG_HELP)
    parser.add_argument(
        "--workers", type=int_range(1), help="process-pool size (default: CPU count)"
    )
    parser.add_argument(
        "--scheduler", metavar="ADDRESS", help="run on the Dask cluster of this scheduler"
    )
    parser.add_argument("--out", type=Path, help="output directory (default campaign-<name>)")
    parser.add_argument(
        "--resume", action="store_true", help="skip the trials already in the output"
    )
    parser.add_argument(
        "--replay",
        metavar="[SEED/]ID",
        help="rerun one trial here, print its row and compare it with the stored one",
    )
    parser.add_argument(
        "--summarise", action="store_true", help="only merge OUT's rows and write the summary"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _config(text: str):
    from drake_dmp.campaign import example_config, load_config

    path = Path(text)
    if not path.exists() and path.suffix == "":
        path = example_config(text)
    if not path.is_file():
        raise UsageError(f"config: no such file {str(path)!r}")
    return load_config(path)


def _replay_spec(config, spec: str):
    """``ID`` or ``SEED/ID`` -> (config with that seed, trial id, seed given), checked."""
    seed, _, trial = spec.rpartition("/")
    try:
        trial_id = int(trial)
        if seed:
            config = dataclasses.replace(config, seed=int(seed))
    except ValueError:
        raise UsageError(f"--replay must be ID or SEED/ID; got {spec!r}") from None
    if not 0 <= trial_id < config.trials:
        raise UsageError(
            f"--replay: trial ids of {config.name!r} are 0..{config.trials - 1}; got {trial_id}"
        )
    return config, trial_id, bool(seed)


def validate(args: argparse.Namespace) -> None:
    """Check the config and the options before any work (``UsageError`` for a mistake)."""
    try:
        args.campaign = _config(args.config)
    except (ValueError, FileNotFoundError) as err:
        raise UsageError(str(err)) from err
    args.replay_trial = _replay_spec(args.campaign, args.replay) if args.replay else None
    if args.scheduler and args.workers:
        print("--workers is ignored with --scheduler (the cluster has its own workers)")


def _replay(config, trial_id: int, seed: bool, out: Path) -> int:
    from drake_dmp.campaign.engine import CONFIG, comparable, run_trial, stored_rows

    row = run_trial(config, trial_id)
    print(json.dumps(row, indent=2))
    if config.kind == "obstacle_2d" and row["outcome"] == "ok":
        from drake_dmp.campaign.obstacle_trials import plot_trial

        out.mkdir(parents=True, exist_ok=True)
        png = out / f"replay-{trial_id}.png"
        plot_trial(config.params, row["seed"], str(png))
        print(f"wrote {png}")
    if seed or not (out / CONFIG).exists():
        return 0 if row["outcome"] == "ok" else 1
    import pyarrow.compute as pc

    stored = stored_rows(out, config.kind)
    match = stored.filter(pc.equal(stored["trial_id"], trial_id))
    if match.num_rows == 0:
        print(f"trial {trial_id} is not in {out}")
        return 0 if row["outcome"] == "ok" else 1
    before = comparable(match).to_pylist()[0]
    diff = {k: (v, row.get(k)) for k, v in before.items() if not _same(v, row.get(k))}
    if diff:
        print(f"trial {trial_id} differs from its row in {out}: {diff}")
        return 1
    print(f"trial {trial_id} reproduces its row in {out}")
    return 0


def _same(a, b) -> bool:
    return a == b or (isinstance(a, float) and isinstance(b, float) and a != a and b != b)


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def _write_summary(config, out: Path, table, extra: dict) -> None:
    from drake_dmp.campaign.summary import format_summary, plot_summary, summarise

    summary = summarise(table, name=config.name, kind=config.kind, trials=config.trials)
    summary.update(extra)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    text = format_summary(summary)
    (out / "summary.txt").write_text(text + "\n")
    plot_summary(table, summary, str(out / "summary.png"))
    print(text)
    print(f"wrote {out / 'trials.parquet'}, summary.json, summary.txt, summary.png")


def run(args: argparse.Namespace) -> int:
    """Run the ``sweep`` command."""
    from drake_dmp.campaign.engine import check_output, merge, run_campaign

    config = args.campaign  # read by validate()
    out = args.out or Path(f"campaign-{config.name}")
    if args.replay:
        return _replay(*args.replay_trial, out)
    if args.summarise:
        try:
            check_output(out, config)
        except ValueError as err:
            raise UsageError(str(err)) from err
        _write_summary(config, out, merge(out, config.kind), {"this_run": "summary only"})
        return 0
    signal.signal(signal.SIGTERM, _interrupt)  # `kill PID` stops like Ctrl-C: rows kept
    try:
        result = run_campaign(
            config, out, workers=args.workers, scheduler=args.scheduler, resume=args.resume,
            progress=not args.no_progress,
        )  # fmt: skip
    except ValueError as err:
        raise UsageError(str(err)) from err
    except ConnectionError as err:  # no Dask scheduler at that address
        raise UsageError(f"--scheduler: {err}") from err
    except KeyboardInterrupt:
        table = merge(out, config.kind)
        print(f"interrupted: {table.num_rows} trials kept in {out}; continue with --resume")
        _write_summary(config, out, table, {"this_run": "interrupted"})
        return 130
    extra = {
        "engine": result.engine,
        "this_run": {
            "ran": result.ran,
            "skipped": result.skipped,
            "wall_seconds": round(result.wall_seconds, 3),
        },
    }
    _write_summary(config, out, result.table, extra)
    return 0
