"""The README's Python examples run as written (in a temporary directory), silently."""

import re
import warnings
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_examples_run_without_drake_dmp_warnings(tmp_path, monkeypatch):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.DOTALL)
    assert len(blocks) >= 2
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for block in blocks:
            exec(compile(block, str(README), "exec"), namespace)
    assert (tmp_path / "sshape.npz").exists()
    ours = [w for w in caught if type(w.message).__module__.startswith("drake_dmp")]
    assert not ours, [str(w.message) for w in ours]


def test_readme_figures_exist_and_are_small():
    images = re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", README.read_text())
    assert {Path(p).name for p in images} >= {
        "lasa_angle.png", "fig8.png", "fig10.png", "fig11.png", "grasp_tripod.png",
    }  # fmt: skip
    for p in images:
        path = README.parent / p
        assert path.is_file(), p
        assert path.stat().st_size < 150_000, f"{p}: {path.stat().st_size} bytes"
