"""The ``drake-dmp`` command line: user mistakes are one line and exit 2, failures exit 1.

Most cases run in-process through ``drake_dmp.commands.cli.main(argv)``; a few through a
subprocess (the console script's own exit code and stderr).
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from drake_dmp.commands.cli import main
from drake_dmp.commands.obstacle import format_table
from drake_dmp.hand.grasps import GRASP_TYPES

# (argv, text the one-line message must contain: the option and what was wrong)
BAD = [
    (["demo", "--type", "pinch"], "--type: unknown grasp type 'pinch'"),
    (["demo", "--mode", "closed"], "--mode: invalid choice"),
    (["demo", "--object", "huge"], "--object: invalid choice"),
    (["demo", "--html", "/no/such/dir/x.html"], "--html: folder '/no/such/dir'"),
    (["demo", "--html", "replay.png"], "--html: expected a file name ending in .html"),
    (["grasp", "--type", "tripod", "--duration", "-1"], "--duration: expected a number in (0, 30]"),
    (["grasp", "--type", "tripod", "--duration", "0"], "--duration: expected a number in (0, 30]"),
    (["grasp", "--type", "tripod", "--duration", "nan"], "--duration: expected a number"),
    (["grasp", "--type", "tripod", "--duration", "inf"], "--duration: expected a number"),
    (["grasp", "--type", "tripod", "--duration", "1e9"], "--duration: expected a number"),
    (["grasp", "--type", "tripod", "--duration", "fast"], "--duration: expected a number"),
    (["grasp", "--type", "grip"], "--type: unknown grasp type 'grip'"),
    (["grasp", "--type", "tripod", "--start", "half"], "--start: invalid choice"),
    (["grasp", "--type", "tripod", "--generator", "pid"], "--generator: invalid choice"),
    (["grasp", "--type", "tripod", "--json", "/no/such/r.json"], "--json: folder '/no/such'"),
    (["grasp"], "--type is required"),
    (["grasp", "--type", "tripod", "--no-meshcat", "--html", "x.html"], "--html records"),
    (["lasa", "--n-basis", "0"], "--n-basis: n_basis must be a positive integer; got 0"),
    (["lasa", "--n-basis", "50"], "--n-basis: n_basis=50 basis functions cannot be"),
    (["lasa", "--n-basis", "five"], "--n-basis: expected a positive integer; got 'five'"),
    (["lasa", "--png", "/no/such/dir/x.png"], "--png: folder '/no/such/dir'"),
    (["lasa", "--png", "plot.jpg"], "--png: expected a file name ending in .png"),
    (["lasa", "--shape", "sshape"], "--shape: unknown LASA shape 'sshape'; did you mean 'Sshape'"),
    (["lasa", "--shape", "Qwerty"], "--shape: unknown LASA shape 'Qwerty'; expected one of: "),
    (["obstacle", "--scenario", "fig9"], "--scenario: invalid choice: 'fig9'"),
    (["obstacle"], "--scenario"),
    (["obstacle", "--scenario", "fig8", "--png", "/no/x.png"], "--png: folder '/no'"),
    (["obstacle", "--scenario", "fig8", "--json", "out.txt"], "--json: expected a file name"),
    (["bench", "mpc", "--steps", "0"], "--steps: expected an integer in [1, 100000]; got '0'"),
    (["bench", "mpc", "--steps", "-3"], "--steps: expected an integer in [1, 100000]"),
    (["bench", "mpc", "--json", "/no/such/b.json"], "--json: folder '/no/such'"),
    (["bench", "learning", "--n-basis", "5", "30"], "--n-basis: n_basis=30 basis functions"),
    (["bench", "learning", "--shapes", "angle"], "--shapes: unknown LASA shape 'angle'; did"),
    (["bench", "fast"], "invalid choice: 'fast'"),
    (["tutorial", "99"], "unknown tutorial '99'; expected one of: 01_learning"),
    (["tutorial"], "a tutorial NAME is required"),
    (["tutorial", "01", "--output", "out.html"], "--output: expected a file name ending in .ipynb"),
    (["obstacle", "--scenario", "fig8", "--dpi", "0"], "--dpi: expected an integer in [30, 600]"),
    (["teleport"], "invalid choice: 'teleport'"),
    (["arm", "--shape", "sshape"], "--shape: unknown LASA shape 'sshape'; did you mean 'Sshape'"),
    (["arm", "--t-end", "-1"], "--t-end: expected a number in (0, 120] s; got '-1'"),
    (["arm", "--t-end", "nan"], "--t-end: expected a number in (0, 120] s; got 'nan'"),
    (["arm", "--html", "/no/such/a.html"], "--html: folder '/no/such'"),
    (["arm", "--json", "arm.txt"], "--json: expected a file name ending in .json"),
    (["arm", "--start", "up+1m"], "unknown --start ['up+1m']; expected some of ['demo0'"),
    (["sweep", "no_such_example"], "example config must be one of"),
    (["sweep", "smoke", "--workers", "0"], "--workers: expected an integer >= 1; got '0'"),
]


def _usage_error(argv, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    err = capsys.readouterr().err
    return exit_info.value.code, err


@pytest.mark.parametrize(("argv", "expected"), BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_option_is_one_line_and_exit_2(argv, expected, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # nothing may be written, but never into the repository
    monkeypatch.setenv(
        "DRAKE_DMP_TUTORIALS", str(Path(__file__).resolve().parents[1] / "tutorials")
    )
    code, err = _usage_error(argv, capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("drake-dmp: error: ")
    assert expected in lines[0]
    assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []  # rejected before any work


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["demo", "--type", "pinch"], "unknown grasp type 'pinch'"),
        (["grasp", "--type", "tripod", "--duration", "-1"], "--duration"),
        (["lasa", "--shape", "sshape"], "did you mean 'Sshape'"),
    ],
)
def test_console_script_exit_code_and_stderr(argv, expected, tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "drake_dmp.commands.cli", *argv],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert proc.returncode == 2
    assert proc.stdout == ""  # nothing started (no Meshcat URL)
    assert proc.stderr.count("\n") == 1
    assert proc.stderr.startswith("drake-dmp: error: ")
    assert expected in proc.stderr
    assert "Traceback" not in proc.stderr


def test_grasp_that_misses_its_criteria_fails(tmp_path, capsys):
    """Too short a motion (0.2 s): the command says FAIL, why, and exits 1."""
    path = tmp_path / "short.json"
    argv = ["grasp", "--type", "tripod", "--duration", "0.2", "--no-meshcat", "--json", str(path)]
    assert main(argv) == 1
    out = capsys.readouterr().out
    fail = [line for line in out.splitlines() if line.startswith("FAIL: ")]
    assert len(fail) == 1, out
    assert "final joint error" in fail[0]
    data = json.loads(path.read_text())
    assert data["success"] is False
    assert any(r.startswith("final joint error") for r in data["failures"])
    assert data["final_joint_error_rad"] >= 0.05


def test_demo_help_documents_every_option(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["demo", "--help"])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    for option in ("--html", "--wait", "--fast", "--mode", "--type", "--object"):
        (line,) = [ln for ln in out.splitlines() if ln.strip().startswith(option)]
        # the help text follows the option (on its line or the next one)
        index = out.splitlines().index(line)
        text = line.split(option, 1)[1] + out.splitlines()[index + 1]
        assert len(text.split()) >= 3, f"{option} has no help: {line!r}"
    flat = " ".join(out.split())
    for key in GRASP_TYPES:
        assert key in flat


def test_obstacle_table_names_units_and_never_prints_minus_zero():
    data = {
        "scenario": "fig10",
        "extent": 2.0,
        "runs": [
            {
                "label": "start (-1.0, 0.2)",
                "min_signed_distance": -0.0,
                "final_goal_distance": 1.5e-4,
                "max_constraint_violation": -1e-17,
                "solve_ms": {"median": 0.4, "p95": 0.6},
                "fallback_steps": 0,
                "blocked_steps": 0,
            },
            {
                "label": "no obstacle",
                "min_signed_distance": None,
                "final_goal_distance": 0.25,
                "max_constraint_violation": 0.0,
                "solve_ms": {"median": 0.4, "p95": 0.6},
                "fallback_steps": 3,
                "blocked_steps": 41,
            },
        ],
    }
    text = format_table(data)
    assert "-0.00" not in text
    header = text.splitlines()[1]
    assert "u" in header.split()  # lengths in task units
    assert "ms" in header.split()
    assert "1.50e-04" in text
    assert "2.50e-01" in text
    assert text.splitlines()[3].split()[-2:] == ["3", "41"]  # fallbacks, blocked


def test_tutorial_command_executes_a_notebook(tmp_path):
    out = tmp_path / "01.ipynb"
    assert main(["tutorial", "learning", "--fast", "--output", str(out)]) == 0
    import nbformat

    notebook = nbformat.read(out, as_version=4)
    code = [c for c in notebook.cells if c.cell_type == "code"]
    assert code
    assert all(c.get("execution_count") for c in code)  # every cell ran
    assert not any(o.get("output_type") == "error" for c in code for o in c.get("outputs", []))
