"""Tests for drake_dmp.bench.mpc: a short run, JSON schema and finiteness (never times)."""

import json
import math

import numpy as np
import pytest

from drake_dmp.bench import mpc as bench_mpc
from drake_dmp.commands.cli import main


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    path = tmp_path_factory.mktemp("bench") / "mpc.json"
    assert main(["bench", "mpc", "--steps", "3", "--json", str(path)]) == 0
    return json.loads(path.read_text())


def test_json_schema(report):
    assert report["benchmark"] == "mpc"
    assert report["steps"] == 3
    assert {"cores", "OPENBLAS_NUM_THREADS"} <= set(report["machine"])
    cases = report["cases"]
    pairs = {(c["name"], c["backend"]) for c in cases}
    assert pairs == {
        ("fig10", bench_mpc.FAST),
        ("fig10", bench_mpc.REFERENCE),
        ("hand", bench_mpc.FAST),
        ("hand", bench_mpc.REFERENCE),
        ("projector", bench_mpc.PROJECTOR_FAST),
        ("projector", bench_mpc.REFERENCE),
    }
    for c in cases:
        assert isinstance(c["backend"], str)
        assert c["steps"] == 3
    assert set(report["ratios"]) == {"fig10", "hand", "projector"}
    assert set(report["checks"]) == {
        "fig10_median_le_0.5ms",
        "hand_median_le_2ms",
        "hand_ratio_ge_5",
    }


def test_numbers_are_finite(report):
    for c in report["cases"]:
        for key in ("median_ms", "p95_ms"):
            assert math.isfinite(c[key])
            assert c[key] > 0
        assert c["p95_ms"] >= c["median_ms"]
    for r in report["ratios"].values():
        assert math.isfinite(r)
        assert r > 0
    fast = [c for c in report["cases"] if c["backend"] == bench_mpc.FAST]
    assert all(set(c["statuses"]) == {"solved"} for c in fast)
    for c in report["cases"]:
        if c["name"] != "projector":
            assert sum(c["statuses"].values()) >= c["steps"]


def test_projector_paths_agree(report):
    proj = [c for c in report["cases"] if c["name"] == "projector"]
    assert all(c["max_projection_difference"] < 1e-5 for c in proj)


def test_hand_problem_limits_bind():
    """The hand case must exercise its limits: the free motion leaves them."""
    from drake_dmp.online.mpc import DmpMpc

    prims, limits, starts = bench_mpc.hand_problem()
    free = DmpMpc(prims, dt=bench_mpc.DT, horizon=bench_mpc.HORIZON, goal=None)
    roll = free.run(starts[0], 100)
    q = roll.trajectory.positions
    outside = (q < limits[:, 0] - 1e-3) | (q > limits[:, 1] + 1e-3)
    assert outside.any(axis=0).sum() >= 3
    limited = DmpMpc(prims, dt=bench_mpc.DT, horizon=bench_mpc.HORIZON, position_limits=limits)
    q = limited.run(starts[0], 100).trajectory.positions
    assert np.all(q >= limits[:, 0] - 1e-6)
    assert np.all(q <= limits[:, 1] + 1e-6)


def test_steps_must_be_positive(capsys):
    with pytest.raises(SystemExit, match="2"):
        main(["bench", "mpc", "--steps", "0"])
    assert "argument --steps: expected an integer in [1, 100000]" in capsys.readouterr().err
