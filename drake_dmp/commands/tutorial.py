"""``drake-dmp tutorial NAME``: execute one tutorial notebook and write it with its outputs.

Examples::

    drake-dmp tutorial --list
    drake-dmp tutorial 01                # tutorials/01_learning.ipynb -> 01_learning.ipynb here
    drake-dmp tutorial generalization --fast --output /tmp/02.ipynb

The notebooks (jupytext pairs in ``tutorials/`` of a source checkout) run in a fresh
Jupyter kernel through ``nbclient`` (``pip install -e .[test]`` or ``.[tutorials]``);
``--fast`` sets ``DRAKE_DMP_TUTORIAL_FAST=1``, the short horizons the tests use.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from drake_dmp.argtypes import UsageError, output_file

#: The tutorials of a source checkout next to the package (an editable install).
PACKAGE_CHECKOUT = Path(__file__).resolve().parents[2] / "tutorials"


def tutorials_directory() -> Path:
    """``$DRAKE_DMP_TUTORIALS``, else ``tutorials/`` next to the package, else in the cwd.

    A plain ``pip install .`` installs the package without the notebooks; run the command
    from the source checkout then, or point ``DRAKE_DMP_TUTORIALS`` at the folder.
    """
    env = os.environ.get("DRAKE_DMP_TUTORIALS")
    if env:
        return Path(env)
    for folder in (PACKAGE_CHECKOUT, Path.cwd() / "tutorials"):
        if any(folder.glob("*.ipynb")):
            return folder
    return PACKAGE_CHECKOUT


def notebooks() -> dict[str, Path]:
    """Tutorial stem -> notebook path (empty outside a source checkout)."""
    return {p.stem: p for p in sorted(tutorials_directory().glob("*.ipynb"))}


def find(name: str) -> Path:
    """The notebook called ``name``: its stem, number (``01``) or topic (``learning``).

    Raises:
        UsageError: If none or several match; the message lists the tutorials.
    """
    found = notebooks()
    if not found:
        raise UsageError(
            f"no tutorials in {PACKAGE_CHECKOUT} or ./tutorials (run it from the source checkout)"
        )
    hits = [p for stem, p in found.items() if name in (stem, *stem.split("_", 1))]
    if len(hits) != 1:
        raise UsageError(f"unknown tutorial {name!r}; expected one of: {', '.join(found)}")
    return hits[0]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``tutorial`` options."""
    parser.add_argument("name", nargs="?", help="tutorial: 01, learning or 01_learning, ...")
    parser.add_argument("--list", action="store_true", help="list the tutorials and exit")
    parser.add_argument(
        "--fast", action="store_true", help="short horizons (DRAKE_DMP_TUTORIAL_FAST=1)"
    )
    parser.add_argument(
        "--output",
        type=output_file(".ipynb"),
        metavar="FILE",
        help="executed notebook (default: NAME.ipynb in the current folder)",
    )
    parser.add_argument("--timeout", type=int, default=1200, help="seconds per cell (default 1200)")


def validate(args: argparse.Namespace) -> None:
    """Resolve the tutorial and check that it would not overwrite its source."""
    if args.list:
        return
    if not args.name:
        raise UsageError("a tutorial NAME is required (see drake-dmp tutorial --list)")
    args.path = find(args.name)
    args.output = args.output or Path(args.path.name)
    if args.output.resolve() == args.path.resolve():
        raise UsageError("--output would overwrite the tutorial itself; choose another file")
    try:
        import nbclient  # noqa: F401
        import nbformat  # noqa: F401
    except ModuleNotFoundError as err:
        raise UsageError(f"{err.name} is missing: pip install -e '.[tutorials]'") from None


def run(args: argparse.Namespace) -> int:
    """Execute the notebook in its own folder; write it with outputs to ``--output``."""
    if args.list:
        for stem in notebooks():
            print(stem)
        return 0
    import nbformat
    from nbclient import NotebookClient

    if args.fast:
        os.environ["DRAKE_DMP_TUTORIAL_FAST"] = "1"
    os.environ.setdefault("MPLBACKEND", "Agg")
    notebook = nbformat.read(args.path, as_version=4)
    print(f"running {args.path} ...", flush=True)
    client = NotebookClient(
        notebook,
        timeout=args.timeout,
        kernel_name="python3",
        resources={"metadata": {"path": str(args.path.parent)}},
    )
    client.execute()
    nbformat.write(notebook, args.output)
    print(f"wrote {args.output}")
    return 0
