"""The commands a user runs, in-process through ``drake_dmp.commands.cli.main``."""

import json

import pytest

from drake_dmp.commands.cli import main
from drake_dmp.hand.grasps import load_grasps


def test_no_command_prints_help_and_exits_2(capsys):
    assert main([]) == 2
    out = capsys.readouterr().out
    assert "usage: drake-dmp" in out
    for command in ("demo", "grasp", "obstacle", "lasa", "bench"):
        assert command in out


def test_grasp_list_names_every_grasp(capsys):
    assert main(["grasp", "--list"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    library = load_grasps()
    assert lines[0].split() == ["type", "name", "contact", "fingers"]
    assert len(lines) == 1 + len(library.grasps)
    for line, (key, grasp) in zip(lines[1:], library.grasps.items(), strict=True):
        assert line.startswith(key)
        assert ", ".join(grasp.contact_fingers) in line


def _usage_error(capsys, argv):
    """A usage error: exit status 2 and the message on stderr."""
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    return capsys.readouterr().err


def test_grasp_html_without_meshcat_is_an_error(tmp_path, capsys):
    argv = ["grasp", "--type", "tripod", "--no-meshcat", "--html", str(tmp_path / "x.html")]
    assert "--html records through Meshcat; drop --no-meshcat" in _usage_error(capsys, argv)


def test_grasp_needs_a_known_type(capsys):
    assert "--type is required" in _usage_error(capsys, ["grasp", "--no-meshcat"])
    assert "nope" in _usage_error(capsys, ["grasp", "--type", "nope", "--no-meshcat"])


def _grasp_json(tmp_path, name, *options):
    path = tmp_path / f"{name}.json"
    args = ["grasp", "--type", "tripod", "--object", "large", "--start", "open"]
    assert main([*args, "--no-meshcat", "--json", str(path), *options]) == 0
    return json.loads(path.read_text())


@pytest.fixture(scope="module")
def grasp_runs(tmp_path_factory):
    """The tripod grasp through the CLI with the MPC (default) and the implicit DS (8)."""
    tmp = tmp_path_factory.mktemp("grasp")
    return {
        "mpc": _grasp_json(tmp, "mpc"),
        "generalized-dmp": _grasp_json(tmp, "gdmp", "--generator", "generalized-dmp"),
    }


@pytest.mark.parametrize("generator", ["mpc", "generalized-dmp"])
def test_grasp_json_reports_a_successful_grasp(grasp_runs, generator):
    data = grasp_runs[generator]
    assert data["generator"] == generator
    assert (data["grasp"], data["object"], data["start"]) == ("tripod", "large", "open")
    assert data["mode"] == "open-loop"
    assert data["final_joint_error_rad"] < 0.037  # the README's bound over all 54 runs
    assert data["max_joint_limit_violation_rad"] < 1e-6
    assert set(load_grasps().grasp("tripod").contact_fingers) <= set(data["fingers_in_contact"])
    assert data["object_displacement_m"] < 1.24e-3  # the README's bound
    assert data["sim_seconds"] > data["duration"]


def test_generalized_dmp_is_its_own_motion(grasp_runs):
    """``--generator generalized-dmp`` simulates the DS (8), not the MPC again: the same
    grasp, a measurably different end (measured 0.014880 vs 0.014903 rad)."""
    a, b = (grasp_runs[g]["final_joint_error_rad"] for g in ("mpc", "generalized-dmp"))
    assert abs(a - b) > 1e-6


@pytest.mark.parametrize("scenario", ["fig10", "fig11"])
def test_obstacle_command_meets_the_readme(tmp_path, scenario, capsys):
    """README Results: constraint violation 0, no start enters the obstacle, every run ends
    within 2.2e-4 of the goal (measured 2.19e-4 for Fig. 11 start 6; asserted at 2.3e-4); a
    violation of 1e-12 is rounding (the MPC's own SOLVED tolerance is 1e-6)."""
    path = tmp_path / "o.json"
    assert main(["obstacle", "--scenario", scenario, "--json", str(path)]) == 0
    data = json.loads(path.read_text())
    assert data["scenario"] == scenario
    assert len(data["runs"]) == {"fig10": 2, "fig11": 8}[scenario]
    for run in data["runs"]:
        assert run["final_goal_distance"] < 2.3e-4, run["label"]
        assert run["max_constraint_violation"] < 1e-9, run["label"]
        if run["min_signed_distance"] is not None:
            assert run["min_signed_distance"] >= -1e-12, run["label"]
        assert run["fallback_steps"] == 0
    out = capsys.readouterr().out
    assert f"scenario {scenario}: {len(data['runs'])} runs" in out


@pytest.mark.slow
def test_demo_runs_without_waiting(tmp_path, capsys):
    """``drake-dmp demo`` (no --wait) returns after the two grasps, with the HTML replay."""
    html = tmp_path / "demo.html"
    assert main(["demo", "--fast", "--html", str(html)]) == 0
    out = capsys.readouterr().out
    assert "Meshcat: http" in out
    lines = [line for line in out.splitlines() if line.startswith("  tripod on large from")]
    assert [line.split()[4] for line in lines] == ["open", "closed"]
    assert all("(all)" in line for line in lines)
    text = html.read_text()
    assert len(text) > 100_000
    assert "meshcat" in text.lower()
