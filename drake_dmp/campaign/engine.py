"""Run a campaign's trials on a local process pool or a Dask cluster; one Parquet table.

- :func:`run_trial` runs one trial in the calling process: BLAS limited to one thread, the
  trial's seed from :func:`~drake_dmp.campaign.config.trial_seed`, every exception caught
  into the row (``outcome = "exception"``, its type and message), the library's log
  records counted (``log_warnings``) instead of printed.
- :func:`run_campaign` runs the trials not yet in the output directory on an engine:
  ``"processes"`` (``concurrent.futures.ProcessPoolExecutor``, spawned workers; the default,
  no extra dependency) or ``"dask"`` (``distributed.Client`` on a scheduler address).
  Rows are flushed to ``parts/`` as they come (so an interrupted campaign resumes from its
  parts), then merged into ``trials.parquet`` sorted by trial id.

A row depends only on the config and the trial id, so the table is the same whatever the
engine, the number of workers or the order of completion, except the ``wall_*`` columns
(wall times), which :func:`comparable` drops.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import yaml

from drake_dmp.blas import one_blas_thread
from drake_dmp.campaign.config import CampaignConfig, config_from_dict, trial_seed

ENGINES: tuple[str, ...] = ("processes", "dask")
TABLE = "trials.parquet"
CONFIG = "config.yaml"
PARTS = "parts"

_log = logging.getLogger(__name__)


class _CountingHandler(logging.Handler):
    def __init__(self) -> None:
        super().__init__(level=logging.WARNING)
        self.count = 0

    def emit(self, record: logging.LogRecord) -> None:
        self.count += 1


def _trials_module(kind: str):
    """The module of a trial kind: ``run(params, seed) -> row`` and ``COLUMNS``."""
    if kind == "obstacle_2d":
        from drake_dmp.campaign import obstacle_trials

        return obstacle_trials
    from drake_dmp.campaign import grasp_trials

    return grasp_trials


def run_trial(config: CampaignConfig, trial_id: int) -> dict:
    """Run trial ``trial_id`` of ``config`` here and return its row (never raises for a trial).

    Returns:
        The row: ``trial_id``, ``seed``, ``kind``, ``outcome`` (``"ok"`` or
        ``"exception"``), ``error_type``, ``error_message``, ``log_warnings``,
        ``wall_seconds`` and the kind's columns (null after an exception).
    """
    seed = trial_seed(config.seed, trial_id)
    row: dict = {
        "trial_id": int(trial_id),
        "seed": seed,
        "kind": config.kind,
        "outcome": "ok",
        "error_type": None,
        "error_message": None,
    }
    library = logging.getLogger("drake_dmp")
    handler = _CountingHandler()
    library.addHandler(handler)
    propagate, library.propagate = library.propagate, False
    t0 = time.perf_counter()
    try:
        with one_blas_thread():
            if trial_id in config.fail_trials:
                raise RuntimeError(f"trial {trial_id} fails on purpose (config fail_trials)")
            row.update(_trials_module(config.kind).run(config.params, seed))
    except Exception as exc:  # a trial's failure is a row, not a crash
        row.update(outcome="exception", error_type=type(exc).__name__, error_message=str(exc))
    finally:
        library.removeHandler(handler)
        library.propagate = propagate
    row["log_warnings"] = handler.count
    row["wall_seconds"] = time.perf_counter() - t0
    return {k: _plain(v) for k, v in row.items()}


def _plain(value):
    if isinstance(value, np.generic):
        return value.item()
    return value


def _run_one(config_data: dict, trial_id: int) -> dict:
    """Process-pool and Dask task: the config travels as plain data."""
    return run_trial(config_from_dict(config_data), trial_id)


def _worker_init() -> None:
    for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[name] = "1"


def _processes(config_data: dict, ids: list[int], workers: int) -> Iterator[dict]:
    context = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(workers, mp_context=context, initializer=_worker_init)
    try:
        futures = {pool.submit(_run_one, config_data, i): i for i in ids}
        for future in as_completed(futures):
            yield _result(future, futures[future], config_data)
    finally:  # interrupted: drop the queued trials (the running ones finish)
        pool.shutdown(wait=False, cancel_futures=True)


def _dask(config_data: dict, ids: list[int], address: str) -> Iterator[dict]:
    from distributed import Client
    from distributed import as_completed as dask_completed

    try:
        client = Client(address, set_as_default=False)
    except OSError as err:  # distributed raises OSError (a timeout) for no scheduler there
        raise ConnectionError(f"no Dask scheduler reachable at {address}: {err}") from err
    with client:
        name = config_data["name"]
        futures = {
            client.submit(_run_one, config_data, i, key=f"trial-{name}-{i}", pure=False): i
            for i in ids
        }
        try:
            for future in dask_completed(futures, loop=client.loop):
                yield _result(future, futures[future], config_data)
        finally:  # interrupted: cancel what is left
            client.cancel(list(futures))


def _result(future, trial_id: int, config_data: dict) -> dict:
    """The future's row, or an exception row when the task itself failed (a dead worker)."""
    try:
        return future.result()
    except Exception as exc:
        return {
            "trial_id": trial_id,
            "seed": trial_seed(config_data["seed"], trial_id),
            "kind": config_data["kind"],
            "outcome": "exception",
            "error_type": type(exc).__name__,
            "error_message": f"task failed outside the trial: {exc}",
        }


@dataclass(frozen=True)
class CampaignRun:
    """What :func:`run_campaign` did.

    Attributes:
        table: The whole table of the output directory, sorted by trial id.
        ran: Trials run by this call.
        skipped: Trials already in the output (resume).
        wall_seconds: Wall time of this call's trials.
        engine: ``"processes"`` or ``"dask"``.
    """

    table: pa.Table
    ran: int
    skipped: int
    wall_seconds: float
    engine: str


def run_campaign(
    config: CampaignConfig,
    out: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    progress: bool = True,
    flush_every: int = 200,
    flush_seconds: float = 30.0,
) -> CampaignRun:
    """Run every trial of ``config`` not yet in ``out``; write ``out/trials.parquet``.

    Args:
        config: The campaign.
        out: Output directory (created). It keeps ``config.yaml``, the table and, while
            running, ``parts/``.
        workers: Process-pool size (default: the CPU count); ignored with ``scheduler``.
        scheduler: Dask scheduler address (``tcp://host:port``): run on that cluster.
        resume: Continue the campaign in ``out`` (its config must be the same).
        progress: Show a tqdm progress bar.
        flush_every: Write a part file every this many rows ...
        flush_seconds: ... or when this many seconds have passed since the last one.

    Raises:
        ValueError: For an ``out`` holding another campaign, or results without
            ``resume``; for ``workers < 1``.
        ConnectionError: If no Dask scheduler answers at ``scheduler``.
    """
    from tqdm import tqdm

    if workers is not None and workers < 1:
        raise ValueError(f"workers must be >= 1; got {workers}")
    out = Path(out)
    check = getattr(_trials_module(config.kind), "check_params", None)
    if check is not None:
        check(config.params)
    data = config.to_dict()
    done = _prepare(out, config, resume)
    ids = [i for i in range(config.trials) if i not in done]
    engine = "dask" if scheduler else "processes"
    t0 = time.perf_counter()
    if ids:
        if scheduler:
            rows = _dask(data, ids, scheduler)
        else:
            rows = _processes(data, ids, workers or os.cpu_count() or 1)
        bar = tqdm(total=len(ids), desc=config.name, unit="trial", disable=not progress)
        _collect(rows, out, config.kind, (flush_every, flush_seconds), bar.update)
        bar.close()
    wall = time.perf_counter() - t0
    table = merge(out, config.kind)
    return CampaignRun(table, len(ids), len(done), wall, engine)


def check_output(out: str | Path, config: CampaignConfig) -> None:
    """Raise ``ValueError`` unless ``out`` holds the campaign ``config``."""
    path = Path(out) / CONFIG
    if not path.exists():
        raise ValueError(f"out {out} holds no campaign (no {CONFIG})")
    stored = yaml.safe_load(path.read_text())
    if stored != config.to_dict():
        raise ValueError(
            f"out {out} holds another campaign ({stored.get('name')!r}, a different "
            "config); use another --out"
        )


def _prepare(out: Path, config: CampaignConfig, resume: bool) -> set[int]:
    """Check ``out`` against the config; the trial ids already done there."""
    path = out / CONFIG
    if path.exists():
        check_output(out, config)
        done = done_ids(out)
        if done and not resume:
            raise ValueError(
                f"out {out} already holds {len(done)} trials of this campaign; "
                "pass --resume to continue it or use another --out"
            )
        return done
    out.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(config.to_dict(), sort_keys=False))
    return set()


def _files(out: Path) -> list[Path]:
    """The table (first) and the part files of ``out``."""
    files = sorted((out / PARTS).glob("*.parquet")) if (out / PARTS).exists() else []
    if (out / TABLE).exists():
        files.insert(0, out / TABLE)
    return files


def _tables(out: Path) -> list[pa.Table]:
    return [pq.read_table(f) for f in _files(out)]


def done_ids(out: str | Path) -> set[int]:
    """Trial ids already in ``out`` (the table and the parts)."""
    ids: set[int] = set()
    for table in _tables(Path(out)):
        ids.update(table.column("trial_id").to_pylist())
    return ids


def _collect(
    rows: Iterable[dict],
    out: Path,
    kind: str,
    every: tuple[int, float],
    tick: Callable[[int], object],
) -> None:
    schema = schema_of(kind)
    parts = out / PARTS
    parts.mkdir(exist_ok=True)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    buffer: list[dict] = []
    n = 0
    last = time.monotonic()

    def flush() -> None:
        nonlocal n, last
        last = time.monotonic()
        if buffer:
            table = pa.Table.from_pylist(buffer, schema=schema)
            pq.write_table(table, parts / f"part-{stamp}-{os.getpid()}-{n:05d}.parquet")
            n += 1
            buffer.clear()

    try:
        for row in rows:
            unknown = set(row) - set(schema.names)
            if unknown:
                raise RuntimeError(f"trial row has columns outside the schema: {sorted(unknown)}")
            buffer.append(row)
            tick(1)
            if len(buffer) >= every[0] or time.monotonic() - last >= every[1]:
                flush()
    finally:
        flush()  # an interrupted campaign keeps what finished


def stored_rows(out: str | Path, kind: str) -> pa.Table:
    """Every row in ``out`` (table and parts, unmerged, unsorted; nothing is written)."""
    schema = schema_of(kind)
    tables = [_conform(t, schema) for t in _tables(Path(out))]
    return pa.concat_tables(tables) if tables else schema.empty_table()


def _conform(table: pa.Table, schema: pa.Schema) -> pa.Table:
    """``table`` in ``schema``; its missing columns null, its extra columns dropped.

    Rows written by an older version (e.g. before a new status column existed) still merge.
    """
    for name in schema.names:
        if name not in table.column_names:
            table = table.append_column(name, pa.nulls(table.num_rows, schema.field(name).type))
    return table.select(schema.names).cast(schema)


def merge(out: str | Path, kind: str) -> pa.Table:
    """Merge the rows of ``out`` into its ``trials.parquet`` and return that table.

    Sorted by trial id, the first row of an id kept; the part files read are removed (a
    part written meanwhile by a running campaign stays for its own merge).
    """
    out = Path(out)
    files = _files(out)
    tables = [pq.read_table(f) for f in files]
    schema = schema_of(kind)
    if not tables:
        return schema.empty_table()
    table = pa.concat_tables([_conform(t, schema) for t in tables])
    ids = table.column("trial_id").to_numpy()
    _, first = np.unique(ids, return_index=True)  # sorted ids, first occurrence
    table = table.take(pa.array(first))
    pq.write_table(table, out / TABLE)
    for f in files:
        if f.parent.name == PARTS:
            f.unlink()
    return table


COMMON_COLUMNS: dict[str, pa.DataType] = {
    "trial_id": pa.int64(),
    "seed": pa.int64(),
    "kind": pa.string(),
    "outcome": pa.string(),
    "error_type": pa.string(),
    "error_message": pa.string(),
    "log_warnings": pa.int64(),
    "wall_seconds": pa.float64(),
}


def schema_of(kind: str) -> pa.Schema:
    """The table's schema for trials of ``kind`` (common columns first)."""
    columns = _trials_module(kind).COLUMNS
    return pa.schema([*COMMON_COLUMNS.items(), *columns.items()])


def comparable(table: pa.Table) -> pa.Table:
    """The table without its wall-time columns (``wall_*``): equal across engines."""
    return table.drop_columns([n for n in table.column_names if n.startswith("wall_")])
