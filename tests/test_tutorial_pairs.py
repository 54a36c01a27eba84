"""Each tutorial's ``.py`` (jupytext percent) and ``.ipynb`` hold the same cells."""

from pathlib import Path

import jupytext
import nbformat
import pytest

TUTORIALS = Path(__file__).resolve().parent.parent / "tutorials"
STEMS = sorted(
    {p.stem for p in TUTORIALS.glob("*.py")} | {p.stem for p in TUTORIALS.glob("*.ipynb")}
)


def _cells(notebook):
    return [(c.cell_type, c.source.strip()) for c in notebook.cells]


def test_there_are_tutorials():
    assert len(STEMS) >= 4


@pytest.mark.parametrize("stem", STEMS)
def test_pair_in_sync(stem):
    py, ipynb = TUTORIALS / f"{stem}.py", TUTORIALS / f"{stem}.ipynb"
    assert py.exists(), f"{stem}.ipynb has no paired .py"
    assert ipynb.exists(), f"{stem}.py has no paired .ipynb"
    from_py = jupytext.read(py)
    from_ipynb = nbformat.read(ipynb, as_version=4)
    a, b = _cells(from_py), _cells(from_ipynb)
    for i, (x, y) in enumerate(zip(a, b, strict=False)):
        assert x == y, f"{stem}: cell {i} differs between .py and .ipynb"
    assert len(a) == len(b), f"{stem}: {len(a)} cells in .py, {len(b)} in .ipynb"
    formats = from_ipynb.metadata.get("jupytext", {}).get("formats", "")
    assert "py:percent" in formats, f"{stem}.ipynb is not paired with py:percent ({formats!r})"
