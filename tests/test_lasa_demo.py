import re

import pytest

from drake_dmp.commands.cli import main


def test_lasa_command_prints_errors_and_writes_plot(tmp_path, capsys):
    png = tmp_path / "angle.png"
    assert main(["lasa", "--shape", "Angle", "--n-basis", "5", "--png", str(png)]) == 0
    out = capsys.readouterr().out
    assert png.stat().st_size > 10_000
    mse = {}
    for label in ("fixed basis", "optimised basis", "refined"):
        match = re.search(rf"^{label}\s+([0-9.e+-]+)\s+([0-9.e+-]+)$", out, re.MULTILINE)
        assert match, out
        mse[label] = float(match.group(1))
    # On Angle with N = 5 each stage reproduces the demonstrations better (see bench learning).
    assert mse["refined"] < mse["optimised basis"] < mse["fixed basis"]


def test_lasa_command_rejects_unknown_shape(capsys):
    with pytest.raises(SystemExit, match="2"):
        main(["lasa", "--shape", "Nope"])
    assert "unknown LASA shape 'Nope'" in capsys.readouterr().err
