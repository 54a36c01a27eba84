"""The layout is the architecture: layer contract, pydrake-free core, module sizes.

``lint-imports`` (import-linter) checks the contracts in ``pyproject.toml``. It walks the
package on disk, and ``drake_dmp.diagrams`` / ``drake_dmp.models`` are installed from the
top-level ``diagrams/`` and ``models/`` folders, so the test stages the installed layout (a
copy) in a temporary directory first.
"""

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PURE = ("model", "demonstrations", "learning", "online")


def _lint_imports() -> str:
    name = "lint-imports.exe" if os.name == "nt" else "lint-imports"
    exe = Path(sysconfig.get_path("scripts")) / name
    found = exe if exe.exists() else shutil.which("lint-imports")
    if found is None:
        pytest.fail("lint-imports (import-linter, in the test extra) is not installed")
    return str(found)


@pytest.fixture(scope="module")
def staged(tmp_path_factory):
    root = tmp_path_factory.mktemp("staged")
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    shutil.copytree(ROOT / "drake_dmp", root / "drake_dmp", ignore=ignore)
    shutil.copytree(ROOT / "diagrams", root / "drake_dmp" / "diagrams", ignore=ignore)
    shutil.copytree(ROOT / "models", root / "drake_dmp" / "models", ignore=ignore)
    return root


def _run_lint(staged):
    env = {**os.environ, "PYTHONPATH": str(staged)}
    return subprocess.run(
        [_lint_imports(), str(ROOT / "pyproject.toml")],
        cwd=staged, env=env, capture_output=True, text=True, check=False,
    )  # fmt: skip


def test_import_contracts_kept(staged):
    out = _run_lint(staged)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "2 kept, 0 broken" in out.stdout


def test_import_contracts_kept_in_the_checkout():
    """Plain ``lint-imports`` in the source checkout (diagrams is an optional layer there)."""
    out = subprocess.run(
        [_lint_imports()], cwd=ROOT, capture_output=True, text=True, check=False
    )  # fmt: skip
    assert out.returncode == 0, out.stdout + out.stderr
    assert "2 kept, 0 broken" in out.stdout


@pytest.mark.parametrize(
    ("module", "planted", "reported"),
    [
        # the contracts can fail: a model module importing the online layer breaks them
        ("model/basis.py", "from drake_dmp.online import qp", "model.basis -> drake_dmp.online.qp"),
        # in the installed layout the diagrams layer is checked: importing a command breaks it
        (
            "diagrams/obstacle_2d.py",
            "from drake_dmp.commands import cli",
            "diagrams.obstacle_2d -> drake_dmp.commands.cli",
        ),
    ],
)
def test_import_contracts_catch_a_violation(staged, tmp_path, module, planted, reported):
    """A planted import against the layers breaks the contracts and is named."""
    bad = tmp_path / "bad"
    shutil.copytree(staged, bad)
    with open(bad / "drake_dmp" / module, "a") as f:
        f.write(f"\n{planted}  # planted\n")
    out = _run_lint(bad)
    assert out.returncode != 0
    assert f"drake_dmp.{reported}" in out.stdout


def _pure_modules() -> list[str]:
    names = []
    for pkg in PURE:
        for path in sorted((ROOT / "drake_dmp" / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts.pop()
            names.append(".".join(parts))
    return [
        *names,
        "drake_dmp.hand.names",
        "drake_dmp.hand.grasps",
        "drake_dmp.arm.demonstrations",
        "drake_dmp",
    ]


BLOCK_PYDRAKE = """
import importlib, sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name == "pydrake" or name.startswith("pydrake."):
            raise ImportError("pydrake is blocked in this test")
sys.meta_path.insert(0, Block())
for name in sys.argv[1:]:
    importlib.import_module(name)
assert not any(m == "pydrake" or m.startswith("pydrake.") for m in sys.modules)
"""


def test_core_imports_without_pydrake():
    # -P: the checkout (cwd) must not shadow the installed package, which holds diagrams/models
    modules = _pure_modules()
    assert len(modules) > 20
    out = subprocess.run(
        [sys.executable, "-P", "-c", BLOCK_PYDRAKE, *modules],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    # the loader itself works: the same check fails for a module that needs pydrake
    bad = subprocess.run(
        [sys.executable, "-P", "-c", BLOCK_PYDRAKE, "drake_dmp.systems"],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert bad.returncode != 0
    assert "pydrake is blocked" in bad.stderr


#: Modules allowed above the size limits, with the reason.
LARGE = {}


def test_module_sizes():
    too_long = {}
    for folder in ("drake_dmp", "diagrams"):
        for path in (ROOT / folder).rglob("*.py"):
            n = len(path.read_text().splitlines())
            text = path.read_text()
            limit = 250 if "(LeafSystem)" in text and folder == "drake_dmp" else 600
            if n > limit and path.name not in LARGE:
                too_long[str(path.relative_to(ROOT))] = (n, limit)
    assert not too_long, too_long
