import json
import math

import pytest

from drake_dmp.bench import learning as bench_learning
from drake_dmp.commands.cli import main
from drake_dmp.demonstrations.stages import STAGES

SHAPES = ["Angle", "Sshape"]


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    path = tmp_path_factory.mktemp("bench") / "learning.json"
    assert (
        main(["bench", "learning", "--shapes", *SHAPES, "--n-basis", "5", "--json", str(path)]) == 0
    )
    return json.loads(path.read_text())


def test_peers_are_installed():
    available, missing = bench_learning.load_peers()
    assert missing == {}
    assert set(available) == set(bench_learning.PEERS)


def test_json_schema(report):
    assert report["benchmark"] == "learning"
    assert report["schema_version"] == bench_learning.SCHEMA_VERSION
    assert report["settings"]["shapes"] == SHAPES
    assert report["settings"]["n_basis"] == [5]
    assert report["settings"]["methods"] == list(bench_learning.METHODS)
    assert report["missing_peers"] == {}
    assert set(report["checks"]) >= {
        "position_mse_optimized_below_fixed_for_n_le_7",
        "objective_optimized_le_fixed_every_case",
        "n5_fraction_optimized_beats_movement_primitives",
        "total_wall_seconds",
    }
    cases = report["cases"]
    assert len(cases) == len(SHAPES) * len(bench_learning.METHODS)
    assert {(c["shape"], c["method"]) for c in cases} == {
        (s, m) for s in SHAPES for m in bench_learning.METHODS
    }
    for method in bench_learning.METHODS:
        assert set(report["summary"][method]) == {"5"}
    assert set(report["preprocessing_seconds"]) == set(SHAPES)
    assert all(math.isfinite(t) and t > 0 for t in report["preprocessing_seconds"].values())
    times = report["times_ms"]
    assert times["preprocessing_ms"] > 0
    assert times["fit_ms_per_dof"] is None  # N = 7 was not run
    stages = times["preprocessing_stages_ms"]
    assert set(stages) == {*STAGES, "other"}
    assert all(v > 0 for k, v in stages.items() if k != "other")
    assert stages["other"] >= 0  # the stages are parts of the timed call


def test_numbers_are_finite_and_consistent(report):
    F, D, N = 2, 7, 5
    for case in report["cases"]:
        assert math.isfinite(case["position_mse"])
        assert case["position_mse"] >= 0
        assert math.isfinite(case["velocity_mse"])
        assert case["velocity_mse"] >= 0
        assert len(case["fit_seconds"]) == F
        assert all(math.isfinite(s) and s >= 0 for s in case["fit_seconds"])
        extra = 0 if case["method"] in ("fixed", *bench_learning.PEERS) else 2 * F * N
        assert case["n_parameters"] == F * D * N + extra
        if case["method"] in bench_learning.OURS:
            assert len(case["objective"]) == F
            assert all(math.isfinite(x) for x in case["objective"])
        else:
            assert case["objective"] is None


def test_optimized_objective_not_worse_than_fixed(report):
    by_key = {(c["shape"], c["method"]): c for c in report["cases"]}
    for shape in SHAPES:
        fixed, opt = by_key[shape, "fixed"], by_key[shape, "optimized"]
        assert opt["fixed_objective"] == pytest.approx(fixed["objective"], rel=1e-9)
        for o, f in zip(opt["objective"], fixed["objective"], strict=True):
            assert o <= f


def test_unknown_shape():
    with pytest.raises(ValueError, match=r"shapes: unknown LASA shapes \['Nope'\]"):
        bench_learning.run_benchmark(["Nope"], [5], peers=False)


def test_invalid_n_basis():
    with pytest.raises(ValueError, match="n_basis must hold positive integers; got 0"):
        bench_learning.run_benchmark(["Angle"], [0], peers=False)


def test_noise_columns(tmp_path, capsys):
    path = tmp_path / "noise.json"
    argv = ["bench", "learning", "--noise", "0.05", "--shapes", "Angle", "--n-basis", "5"]
    assert main([*argv, "--json", str(path)]) == 0
    out = capsys.readouterr().out
    assert "noise 0 %" in out  # the clean column is always added
    assert "noise 5 %" in out
    data = json.loads(path.read_text())["noise"]
    assert data["levels"] == [0.0, 0.05]
    rms = data["rms"]["Angle"]
    assert data["excess"]["Angle"] == pytest.approx([0.0, rms[1] - rms[0]])
    assert 0 < rms[0] < 0.05  # a few % of the range on clean data
    assert rms[1] - rms[0] <= 0.03  # the issue-9 target, as measured by the command


@pytest.mark.parametrize("levels", ["a,b", "0,1.5", ""])
def test_noise_levels_are_validated(levels, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["bench", "learning", "--noise", levels])
    assert exc.value.code == 2
    assert "noise" in capsys.readouterr().err
