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
        *((case, b) for case in ("fig10", "hand") for b in (bench_mpc.FAST, *bench_mpc.REFERENCES)),
        ("projector", bench_mpc.PROJECTOR_FAST),
        ("projector", bench_mpc.PROJECTOR_REFERENCE),
    }
    assert "clarabel" in bench_mpc.REFERENCES
    for c in cases:
        assert isinstance(c["backend"], str)
        assert c["steps"] == 3
    assert set(report["ratios"]) == {"fig10", "hand", "projector"}
    assert set(report["checks"]) == {
        "fig10_median_le_0.1ms",
        "hand_median_le_0.5ms",
        "projector_median_le_0.02ms",
        "hand_ratio_ge_5",
    }


def test_numbers_are_finite(report):
    for c in report["cases"]:
        for key in ("median_ms", "p95_ms"):
            assert math.isfinite(c[key])
            assert c[key] > 0
        assert c["p95_ms"] >= c["median_ms"]
        parts = c["breakdown"]
        assert set(parts) == {"setup_ms", "solve_ms", "unpack_ms"}
        assert all(math.isfinite(v) and v >= 0 for v in parts.values())
        assert parts["solve_ms"] > 0
    for r in report["ratios"].values():
        assert math.isfinite(r)
        assert r > 0
    fast = [c for c in report["cases"] if c["backend"] == bench_mpc.FAST]
    assert all(set(c["statuses"]) == {"solved"} for c in fast)
    for c in report["cases"]:
        assert 0.0 <= c["solve_rate"] <= 1.0
        if c["name"] != "projector":
            assert sum(c["statuses"].values()) >= c["steps"]
            total = sum(c["statuses"].values())
            assert c["solve_rate"] == pytest.approx(c["statuses"].get("solved", 0) / total)
            assert c["log_messages"] >= 0
    assert all(c["solve_rate"] == 1.0 for c in fast)


def test_table_shows_solve_rates_and_no_log_lines(capsys):
    """Solver and fallback messages are counted into the JSON, never printed in the table."""
    assert main(["bench", "mpc", "--steps", "40"]) == 0
    captured = capsys.readouterr()
    assert "WARNING" not in captured.out + captured.err
    assert "Clarabel returns" not in captured.out + captured.err
    rows = [line.split() for line in captured.out.splitlines()]
    header = next(r for r in rows if r[:1] == ["case"])
    assert "solved" in header
    body = [r for r in rows if r[:1] in (["fig10"], ["hand"])]
    assert len(body) == 2 * (1 + len(bench_mpc.REFERENCES))
    for r in body:  # the solve rate beside the times (then the log count and the sections)
        assert r[-5].endswith("%")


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
