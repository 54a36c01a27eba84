"""Validating ``argparse`` types for the ``drake-dmp`` commands (no Drake).

Each factory returns a callable for ``add_argument(type=...)``: it converts the text or
raises :class:`argparse.ArgumentTypeError`, which argparse reports as ``argument --name:
message`` before any work starts. :class:`UsageError` is for the checks that need several
options at once (raised by a command's ``validate(args)``; the CLI reports it the same way).
"""

from __future__ import annotations

import argparse
import difflib
import math
from collections.abc import Callable, Iterable
from pathlib import Path

from drake_dmp.model.basis import fixed_basis
from drake_dmp.model.config import DmpConfig

__all__ = [
    "UsageError",
    "add_png_options",
    "bounded_float",
    "int_range",
    "n_basis_argument",
    "name_of",
    "output_file",
]


class UsageError(Exception):
    """A wrong combination of command-line options (exit status 2, one line, no traceback)."""


def bounded_float(
    low: float, high: float, *, unit: str = "", low_open: bool = True
) -> Callable[[str], float]:
    """A finite float in ``(low, high]`` (``[low, high]`` with ``low_open=False``)."""
    left = "(" if low_open else "["
    units = f" {unit}" if unit else ""

    def convert(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        inside = (value > low if low_open else value >= low) and value <= high
        if not (math.isfinite(value) and inside):
            raise argparse.ArgumentTypeError(
                f"expected a number in {left}{low:g}, {high:g}]{units}; got {text!r}"
            )
        return value

    return convert


def int_range(low: int, high: int | None = None) -> Callable[[str], int]:
    """An integer ``>= low`` (and ``<= high`` if given)."""
    expected = f"an integer >= {low}" if high is None else f"an integer in [{low}, {high}]"

    def convert(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {expected}; got {text!r}") from None
        if value < low or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"expected {expected}; got {text!r}")
        return value

    return convert


def n_basis_argument(n_samples: int) -> Callable[[str], int]:
    """A number of basis functions that fits the default :class:`DmpConfig` and ``n_samples``."""

    def convert(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a positive integer; got {text!r}") from None
        try:
            fixed_basis(n, DmpConfig(), n_samples)  # the library's check, naming the limit
        except ValueError as err:
            raise argparse.ArgumentTypeError(str(err)) from None
        return n

    return convert


def output_file(suffix: str | None = None) -> Callable[[str], Path]:
    """A file to write: its folder must exist, it must not be a folder, optional suffix."""

    def convert(text: str) -> Path:
        path = Path(text)
        if suffix is not None and path.suffix.lower() != suffix:
            raise argparse.ArgumentTypeError(
                f"expected a file name ending in {suffix}; got {text!r}"
            )
        if path.is_dir():
            raise argparse.ArgumentTypeError(f"expected a file, {text!r} is a folder")
        folder = path.parent if str(path.parent) else Path(".")
        if not folder.is_dir():
            raise argparse.ArgumentTypeError(f"folder {str(folder)!r} of {text!r} does not exist")
        return path

    return convert


def name_of(
    names: Iterable[str], what: str, *, normalise: Callable[[str], str] | None = None
) -> Callable[[str], str]:
    """One of ``names`` (after ``normalise``), with a "did you mean" for near misses."""
    names = list(names)

    def convert(text: str) -> str:
        key = normalise(text) if normalise is not None else text
        if key in names:
            return key
        folded = [n for n in names if n.lower() == key.lower()]
        close = folded or difflib.get_close_matches(key, names, n=3, cutoff=0.6)
        if close:
            hint = f"did you mean {' or '.join(repr(c) for c in close)}?"
        else:
            hint = f"expected one of: {', '.join(names)}"
        raise argparse.ArgumentTypeError(f"unknown {what} {text!r}; {hint}")

    return convert


def add_png_options(parser: argparse.ArgumentParser, help_text: str) -> None:
    """``--png FILE`` (its folder must exist) and ``--dpi`` (30-600, default 120)."""
    parser.add_argument("--png", type=output_file(".png"), metavar="FILE", help=help_text)
    parser.add_argument(
        "--dpi",
        type=int_range(30, 600),
        default=120,
        help="resolution of the PNG, dots per inch (default 120)",
    )
