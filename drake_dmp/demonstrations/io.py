"""Reading and writing demonstration sets: CSV (one file per demonstration) and NPZ.

CSV layout: a header row, then one row per sample; one time column (seconds, default name
``t``) and one column per DoF; the DoF names come from the header and must be the same, in
the same order, in every file.

NPZ layout (written by :func:`save_npz`, read with ``allow_pickle=False``):

- ``format``: the string ``"drake-dmp-demonstrations"``; ``version``: integer 2;
- ``dof_names``: unicode array (F,); ``n_demos``: integer D; ``ends_at_rest``: bool
  (the set's :attr:`~DemonstrationSet.ends_at_rest`; new in version 2: a version-1 file,
  which has none, loads as True);
- ``times_<d>`` (T_d,), ``positions_<d>`` (T_d, F) for d = 0 .. D-1, and optionally
  ``velocities_<d>``, ``accelerations_<d>`` (T_d, F) when the demonstration has them.
"""

from __future__ import annotations

import csv
import os
import zipfile
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from drake_dmp.demonstrations.recordings import Demonstration, DemonstrationSet
from drake_dmp.model.primitives import write_npz

NPZ_FORMAT = "drake-dmp-demonstrations"
NPZ_VERSION = 2
NPZ_VERSIONS = (1, 2)  # what load_npz reads

PathLike = str | os.PathLike


def read_csv_table(
    path: Path, time_column: str, delimiter: str = ","
) -> tuple[list[str], np.ndarray]:
    """The header (stripped names) and the data rows (N, columns) of one CSV file.

    Blank rows are skipped; a UTF-8 byte-order mark (spreadsheet exports) is ignored.

    Raises:
        ValueError: Naming the file (and line): unreadable or non-text file, no header, no
            ``time_column``, a row with another number of values than the header, a
            non-numeric value, duplicate column names.
    """
    try:
        return _parse_csv(path, time_column, delimiter)
    except UnicodeDecodeError as err:
        raise ValueError(f"{path}: not a text CSV file ({err})") from None
    except OSError as err:
        raise ValueError(f"{path}: cannot read ({err})") from None


def _parse_csv(path: Path, time_column: str, delimiter: str) -> tuple[list[str], np.ndarray]:
    with path.open(newline="", encoding="utf-8-sig") as handle:
        reader = csv.reader(handle, delimiter=delimiter)
        try:
            header = [name.strip() for name in next(reader)]
        except StopIteration:
            raise ValueError(f"{path}: file is empty; expected a header row") from None
        if time_column not in header:
            raise ValueError(f"{path}: no time column {time_column!r}; header is {header}")
        rows = []
        for line, row in enumerate(reader, start=2):
            if not row or all(not cell.strip() for cell in row):
                continue
            if len(row) != len(header):
                raise ValueError(
                    f"{path}, line {line}: {len(row)} values; expected {len(header)} (the header)"
                )
            try:
                rows.append([float(cell) for cell in row])
            except ValueError:
                raise ValueError(
                    f"{path}, line {line}: non-numeric value in {row}; expected numbers"
                ) from None
    if len(header) < 2:
        raise ValueError(f"{path}: header {header} has no DoF column besides {time_column!r}")
    duplicates = sorted({h for h in header if header.count(h) > 1})
    if duplicates:
        raise ValueError(f"{path}: duplicate column names {duplicates}")
    return header, np.array(rows, dtype=float).reshape(-1, len(header))


def csv_paths(path_or_paths: PathLike | Sequence[PathLike]) -> list[Path]:
    """The CSV files meant by a file, a sequence of files, or a directory (its ``*.csv``, sorted).

    Raises:
        TypeError: For something that is not a path or a sequence of paths.
        ValueError: For an empty directory or sequence.
    """
    if isinstance(path_or_paths, str | os.PathLike):
        root = Path(path_or_paths)
        paths = sorted(root.glob("*.csv")) if root.is_dir() else [root]
        if not paths:
            raise ValueError(f"{root}: directory holds no *.csv files")
        return paths
    if not isinstance(path_or_paths, Iterable) or isinstance(path_or_paths, bytes):
        raise TypeError(
            "path_or_paths must be a path (str or os.PathLike) or a sequence of paths; got "
            f"{type(path_or_paths).__name__}"
        )
    items = list(path_or_paths)
    for i, p in enumerate(items):
        if not isinstance(p, str | os.PathLike):
            raise TypeError(
                f"path_or_paths[{i}] must be a path (str or os.PathLike); got {type(p).__name__}"
            )
    paths = [Path(p) for p in items]
    if not paths:
        raise ValueError("path_or_paths is empty; expected at least one CSV file")
    return paths


def load_csv(
    path_or_paths: PathLike | Sequence[PathLike],
    *,
    time_column: str = "t",
    delimiter: str = ",",
    ends_at_rest: bool = True,
) -> DemonstrationSet:
    """Load demonstrations from CSV files, one file per demonstration.

    Args:
        path_or_paths: A file, a sequence of files, or a directory (all ``*.csv`` in it,
            sorted by name).
        time_column: Name of the time column (seconds).
        delimiter: Field delimiter.
        ends_at_rest: As for :class:`DemonstrationSet`: False for recordings that end in
            motion by design (a CSV file has no place to keep it).

    Returns:
        The set, DoF names from the header (order of the columns, time column removed).

    Raises:
        ValueError: On a missing file/time column, unparsable rows, inconsistent headers
            (naming the file), or invalid samples (naming the file and demonstration).
    """
    if not isinstance(time_column, str) or not time_column:
        raise TypeError(f"time_column must be a non-empty string; got {time_column!r}")
    if not isinstance(delimiter, str) or len(delimiter) != 1:
        raise TypeError(f"delimiter must be a one-character string; got {delimiter!r}")
    paths = csv_paths(path_or_paths)
    demos, names, first = [], None, None
    for d, path in enumerate(paths):
        if not path.is_file():
            raise ValueError(f"{path}: no such file")
        header, data = read_csv_table(path, time_column, delimiter)
        k = header.index(time_column)
        dofs = header[:k] + header[k + 1 :]
        if names is None:
            names, first = dofs, path
        elif dofs != names:
            raise ValueError(
                f"{path}: DoF columns {dofs} differ from {names} in {first}; expected the same "
                "columns in the same order in every file"
            )
        try:
            demos.append(Demonstration(data[:, k], np.delete(data, k, axis=1)))
        except ValueError as err:
            raise ValueError(f"{path} (demonstration {d}): {err}") from err
    return DemonstrationSet(demos, dof_names=names, ends_at_rest=ends_at_rest)


def save_csv(
    demos: DemonstrationSet,
    directory: PathLike,
    *,
    prefix: str = "demo",
    time_column: str = "t",
) -> list[Path]:
    """Write each demonstration's times and positions to ``<directory>/<prefix>_<d>.csv``.

    Values are written with 17 significant digits, so :func:`load_csv` restores them
    exactly. Velocities/accelerations are not written (use :func:`save_npz`).

    Args:
        demos: The set.
        directory: Output directory (created if missing).
        prefix: File name prefix.
        time_column: Name of the time column.

    Returns:
        The written paths, in demonstration order.
    """
    if time_column in demos.dof_names:
        raise ValueError(f"time_column {time_column!r} clashes with a DoF name {demos.dof_names}")
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    width = len(str(demos.n_demos - 1))
    paths = []
    for d, demo in enumerate(demos):
        path = out / f"{prefix}_{d:0{width}d}.csv"
        data = np.column_stack([demo.times, demo.positions])
        header = ",".join([time_column, *demos.dof_names])
        np.savetxt(path, data, delimiter=",", header=header, comments="", fmt="%.17g")
        paths.append(path)
    return paths


def save_npz(demos: DemonstrationSet, path: PathLike) -> None:
    """Save a set to an ``.npz`` file (layout in the module docstring; no pickled objects).

    Args:
        demos: The set.
        path: Output file (``.npz``).

    Raises:
        ValueError: If ``path`` does not end in ``.npz`` or its folder does not exist.
    """
    arrays: dict[str, np.ndarray] = {
        "format": np.array(NPZ_FORMAT),
        "version": np.array(NPZ_VERSION),
        "dof_names": np.array(demos.dof_names, dtype=str),
        "n_demos": np.array(demos.n_demos),
        "ends_at_rest": np.array(demos.ends_at_rest),
    }
    for d, demo in enumerate(demos):
        arrays[f"times_{d}"] = demo.times
        arrays[f"positions_{d}"] = demo.positions
        if demo.velocities is not None:
            arrays[f"velocities_{d}"] = demo.velocities
        if demo.accelerations is not None:
            arrays[f"accelerations_{d}"] = demo.accelerations
    write_npz(path, arrays)


def load_npz(path: PathLike) -> DemonstrationSet:
    """Load a set written by :func:`save_npz` (``allow_pickle=False``).

    Args:
        path: The ``.npz`` file.

    Returns:
        The set.

    Raises:
        ValueError: If the file is missing, empty, truncated or not an ``.npz`` file, is not
            a drake-dmp demonstration file of a known version, misses arrays, holds arrays
            the layout does not name (rejected, so that a typo in a writer is not silently
            ignored), or holds invalid samples.
    """
    try:
        with np.load(path, allow_pickle=False) as data:
            content = {key: data[key] for key in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as err:
        raise ValueError(
            f"{path}: not a readable .npz file ({type(err).__name__}: {err})"
        ) from None
    if not isinstance(content, dict) or "format" not in content:
        raise ValueError(f"{path}: no 'format' entry; not a drake-dmp demonstration file")
    fmt = str(content["format"])
    if fmt != NPZ_FORMAT:
        raise ValueError(f"{path}: format is {fmt!r}; expected {NPZ_FORMAT!r}")
    try:
        version = int(content.get("version", -1))
    except (TypeError, ValueError):
        version = -1
    if version not in NPZ_VERSIONS or isinstance(content["version"].item(), bool):
        raise ValueError(
            f"{path}: version {np.asarray(content.get('version')).tolist()!r} is not supported; "
            f"expected 1 or {NPZ_VERSION}"
        )
    try:
        n_demos = int(content["n_demos"])
        names = [str(n) for n in np.atleast_1d(content["dof_names"])]
    except KeyError as err:
        raise ValueError(f"{path}: missing array {err.args[0]!r}") from None
    except (TypeError, ValueError) as err:
        raise ValueError(f"{path}: corrupt n_demos or dof_names ({err})") from None
    known = {"format", "version", "dof_names", "n_demos"} | (
        {"ends_at_rest"} if version > 1 else set()
    )
    try:
        at_rest = version == 1 or content["ends_at_rest"].item()
    except KeyError:
        raise ValueError(f"{path}: missing array 'ends_at_rest'") from None
    if not isinstance(at_rest, bool):
        raise ValueError(f"{path}: ends_at_rest must be a bool; got {at_rest!r}")
    for d in range(n_demos):
        known |= {f"{k}_{d}" for k in ("times", "positions", "velocities", "accelerations")}
    unknown = sorted(set(content) - known)
    if unknown:
        raise ValueError(
            f"{path}: unknown arrays {unknown}; expected only the layout of drake-dmp "
            f"demonstration files version {version} (n_demos = {n_demos})"
        )
    demos = []
    for d in range(n_demos):
        try:
            demos.append(
                Demonstration(
                    content[f"times_{d}"],
                    content[f"positions_{d}"],
                    content.get(f"velocities_{d}"),
                    content.get(f"accelerations_{d}"),
                )
            )
        except KeyError as err:
            raise ValueError(f"{path}: missing array {err.args[0]!r}") from None
        except (TypeError, ValueError) as err:
            raise ValueError(f"{path} (demonstration {d}): {err}") from None
    try:
        return DemonstrationSet(demos, dof_names=names, ends_at_rest=at_rest)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{path}: {err}") from None
