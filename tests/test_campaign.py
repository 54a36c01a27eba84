import json
import re
import shutil

import numpy as np
import pyarrow.parquet as pq
import pytest

from drake_dmp.campaign import config_from_dict, example_config, load_config, trial_seed
from drake_dmp.campaign.engine import TABLE, comparable, done_ids, run_campaign, run_trial
from drake_dmp.campaign.feasibility import hard_step_feasibility
from drake_dmp.campaign.geometry import (
    free_path,
    polygon_signed_distance,
    sample_depths,
    segment_depths,
)
from drake_dmp.campaign.summary import format_summary, plot_summary, summarise
from drake_dmp.commands.cli import main
from drake_dmp.online.obstacles import Polytope

# Short runs (0.4 s of motion) keep each trial near 0.1 s; trial 3 raises on purpose.
SMALL = {
    "name": "test_small",
    "kind": "obstacle_2d",
    "trials": 8,
    "seed": 11,
    "fail_trials": [3],
    "obstacle_2d": {"t_end": 0.4, "horizon": [5, 6]},
}


@pytest.fixture(scope="module")
def small_config():
    return config_from_dict(SMALL)


@pytest.fixture(scope="module")
def pool_run(tmp_path_factory, small_config):
    out = tmp_path_factory.mktemp("pool")
    return out, run_campaign(small_config, out, workers=2, progress=False)


# -- config --------------------------------------------------------------------------------
def test_example_configs_load():
    for name in ("smoke", "obstacle_2d_10k", "grasp_push_1k"):
        config = load_config(example_config(name))
        assert config.name == name
    assert load_config(example_config("grasp_push_1k")).params.push_size == (0.1, 0.4)
    with pytest.raises(ValueError, match="example config must be one of"):
        example_config("nope")


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"colour": "red"}, r"unknown key\(s\) \['colour'\] at the top level"),
        ({"obstacle_2d": {"horizn": [5, 6]}}, r"unknown key\(s\) \['horizn'\] in 'obstacle_2d'"),
        ({"trials": "ten"}, "trials must be an integer; got 'ten'"),
        ({"obstacle_2d": {"horizon": [6, 5]}}, r"obstacle_2d.horizon must satisfy low <= high"),
        ({"obstacle_2d": {"horizon": [5]}}, r"obstacle_2d.horizon must be a list of 2 values"),
        ({"obstacle_2d": {"resolve_fallbacks": 1}}, "resolve_fallbacks must be true or false"),
        ({"obstacle_2d": {"moving_probability": 2.0}}, r"moving_probability must be in \[0, 1\]"),
        ({"kind": "arm"}, r"kind must be one of \['obstacle_2d', 'grasp'\]; got 'arm'"),
        ({"grasp": {}}, "section 'grasp' given for kind 'obstacle_2d'"),
        ({"trials": 0}, "trials must be >= 1; got 0"),
    ],
)
def test_config_errors_are_clear(change, message):
    data = {**SMALL, **change}
    with pytest.raises(ValueError, match=message):
        config_from_dict(data)


def test_config_file_errors(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nkind: obstacle_2d\n")
    with pytest.raises(
        ValueError, match=r"bad.yaml: campaign config: missing key\(s\) \['trials'\]"
    ):
        load_config(bad)
    bad.write_text("- 1\n- 2\n")
    with pytest.raises(ValueError, match="expected a mapping; got list"):
        load_config(bad)
    grasp = {"name": "g", "kind": "grasp", "trials": 1, "grasp": {"modes": ["sideways"]}}
    with pytest.raises(ValueError, match=r"grasp.modes has \['sideways'\]"):
        run_campaign(config_from_dict(grasp), tmp_path / "g", progress=False)


def test_config_round_trip(small_config):
    assert config_from_dict(small_config.to_dict()) == small_config


def test_trial_seeds_are_distinct_and_stable():
    seeds = [trial_seed(11, i) for i in range(1000)]
    assert len(set(seeds)) == 1000
    assert seeds[:3] == [trial_seed(11, i) for i in range(3)]
    assert trial_seed(12, 0) != trial_seed(11, 0)
    assert all(0 <= s < 2**63 for s in seeds)


# -- engines -------------------------------------------------------------------------------
def test_pool_table_rows_and_exception_row(pool_run, small_config):
    out, result = pool_run
    table = result.table
    assert table.column("trial_id").to_pylist() == list(range(8))
    assert result.ran == 8
    rows = table.to_pylist()
    failed = rows[3]
    assert failed["outcome"] == "exception"
    assert failed["error_type"] == "RuntimeError"
    assert "trial 3 fails on purpose" in failed["error_message"]
    assert failed["final_goal_distance"] is None
    ok = [r for i, r in enumerate(rows) if i != 3]
    assert all(r["outcome"] == "ok" for r in ok)
    assert all(r["steps_solved"] + r["fallback_steps"] == 41 for r in ok)
    assert all(r["start_outside"] and r["seed"] == trial_seed(11, r["trial_id"]) for r in ok)
    assert all(1 <= len(json.loads(r["obstacles"])) <= 3 for r in ok)
    assert pq.read_table(out / TABLE).equals(table)


def test_dask_local_cluster_gives_the_same_table(tmp_path, pool_run, small_config):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        result = run_campaign(
            small_config, tmp_path, scheduler=cluster.scheduler_address, progress=False
        )
    assert result.engine == "dask"
    assert comparable(result.table).equals(comparable(pool_run[1].table))
    assert not comparable(result.table).equals(result.table)  # wall times were dropped


def test_resume_skips_done_trials(tmp_path, pool_run, small_config):
    full = pool_run[1].table
    out = tmp_path / "resume"
    shutil.copytree(pool_run[0], out)
    # keep three rows, as if the campaign had been interrupted
    pq.write_table(full.slice(0, 3), out / TABLE)
    assert done_ids(out) == {0, 1, 2}
    with pytest.raises(ValueError, match="already holds 3 trials of this campaign; pass --resume"):
        run_campaign(small_config, out, workers=1, progress=False)
    again = run_campaign(small_config, out, workers=2, resume=True, progress=False)
    assert (again.ran, again.skipped) == (5, 3)
    assert comparable(again.table).equals(comparable(full))
    other = config_from_dict({**SMALL, "seed": 12})
    with pytest.raises(ValueError, match="holds another campaign"):
        run_campaign(other, out, resume=True, progress=False)


def test_replay_reproduces_a_row(pool_run, small_config, capsys):
    out, result = pool_run
    stored = comparable(result.table).to_pylist()[5]
    row = run_trial(small_config, 5)
    assert {k: row[k] for k in stored} == stored
    config_path = out / "config.yaml"
    assert main(["sweep", str(config_path), "--out", str(out), "--replay", "5"]) == 0
    assert "trial 5 reproduces its row" in capsys.readouterr().out
    assert (out / "replay-5.png").stat().st_size > 10_000
    assert main(["sweep", str(config_path), "--out", str(out), "--replay", "11/3"]) == 1


def test_summary_and_plot(pool_run, small_config, tmp_path):
    table = pool_run[1].table
    s = summarise(table, name="test_small", kind="obstacle_2d", trials=8)
    assert (s["done"], s["ok"], s["exceptions"]) == (8, 7, 1)
    assert "RuntimeError: trial 3 fails on purpose" in next(iter(s["exception_messages"]))
    success = [r["success"] for r in table.to_pylist() if r["outcome"] == "ok"]
    assert s["success_rate"] == pytest.approx(np.mean(success))
    assert s["step_statuses"]["solved"] == sum(
        r["steps_solved"] for r in table.to_pylist() if r["outcome"] == "ok"
    )
    assert "success_rate:" in format_summary(s)
    rows = [r for r in table.to_pylist() if r["outcome"] == "ok"]
    assert all(r["final_speed"] >= 0 and not (r["arriving"] and r["reached"]) for r in rows)
    arriving = sum(r["unreported_block"] and r["arriving"] for r in rows)
    assert s["missed_without_blocked_arriving"] == arriving <= s["missed_without_blocked"]
    plot_summary(table, s, str(tmp_path / "s.png"))
    assert (tmp_path / "s.png").stat().st_size > 10_000


@pytest.mark.parametrize(
    ("config", "options", "message"),
    [
        ("name: x\nkind: obstacle_2d\ntrials: 2\nspeed: 3\n", [], r"unknown key\(s\) \['speed'\]"),
        ("name: x\nkind: [\n", [], r"not valid YAML at line 3, column 1: expected the node"),
        ("name: x\nkind: obstacle_2d\ntrials: 0\n", [], "trials must be >= 1; got 0"),
        ("name: x\nkind: obstacle_2d\ntrials: 4\n", ["--workers", "0"], "--workers: expected"),
        ("name: x\nkind: obstacle_2d\ntrials: 4\n", ["--replay", "a/b"], "ID or SEED/ID"),
        ("name: x\nkind: obstacle_2d\ntrials: 4\n", ["--replay", "4"], r"are 0\.\.3; got 4"),
        (None, [], "config: no such file"),
    ],
)
def test_cli_mistakes_are_one_line_errors(tmp_path, capsys, config, options, message):
    """A bad config or option: ``drake-dmp: error: ...`` on one line, exit 2, no run."""
    path = tmp_path / "c.yaml"
    if config is not None:
        path.write_text(config)
    out = tmp_path / "o"
    with pytest.raises(SystemExit) as exc:
        main(["sweep", str(path), "--out", str(out), *options])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("drake-dmp: error: ")
    assert err.count("\n") == 1
    assert re.search(message, err), err
    assert not out.exists()


def test_cli_unreachable_scheduler_is_a_usage_error(tmp_path, capsys, monkeypatch):
    """No Dask scheduler at the address: one line naming --scheduler, not a traceback."""
    import dask

    path = tmp_path / "c.yaml"
    path.write_text("name: x\nkind: obstacle_2d\ntrials: 2\n")
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}), pytest.raises(SystemExit):
        main(["sweep", str(path), "--out", str(tmp_path / "o"), "--no-progress",
              "--scheduler", "tcp://127.0.0.1:9"])  # fmt: skip
    err = capsys.readouterr().err
    assert err.startswith("drake-dmp: error: --scheduler: no Dask scheduler reachable at")


# -- geometry (checked against brute force and the NNLS signed distance) --------------------
def test_segment_depth_matches_dense_sampling():
    rng = np.random.default_rng(0)
    ob = Polytope.regular_polygon([0.1, -0.2], 0.3, 5, rotation=0.3, velocity=[0.2, -0.1])
    positions = rng.uniform(-0.6, 0.6, (40, 2))
    times = np.linspace(0.0, 0.39, 40)
    depths = segment_depths(ob, positions, times)
    s = np.linspace(0.0, 1.0, 2001)
    for k in range(39):
        p = (1 - s)[:, None] * positions[k] + s[:, None] * positions[k + 1]
        t = (1 - s) * times[k] + s * times[k + 1]
        brute = np.max(sample_depths(ob, p, t))
        assert depths[k] == pytest.approx(brute, abs=2e-3 * 0.6)
        assert depths[k] >= brute - 1e-12  # exact maximum >= any sample


def test_polygon_signed_distance_matches_least_distance():
    rng = np.random.default_rng(1)
    vertices = np.array([[-0.62, 0.22], [-0.42, 0.16], [-0.3, 0.32], [-0.42, 0.5], [-0.62, 0.44]])
    ob = Polytope.from_vertices_2d(vertices)
    points = rng.uniform(-0.9, 0.0, (50, 2))
    np.testing.assert_allclose(
        polygon_signed_distance(vertices, points), ob.signed_distance(points), atol=1e-9
    )


def test_free_path():
    ring = [  # four boxes around the goal (0, 0)
        (np.array([[-0.3, 0.2], [0.3, 0.2], [0.3, 0.3], [-0.3, 0.3]]), np.zeros(2)),
        (np.array([[-0.3, -0.3], [0.3, -0.3], [0.3, -0.2], [-0.3, -0.2]]), np.zeros(2)),
        (np.array([[-0.3, -0.3], [-0.2, -0.3], [-0.2, 0.3], [-0.3, 0.3]]), np.zeros(2)),
        (np.array([[0.2, -0.3], [0.3, -0.3], [0.3, 0.3], [0.2, 0.3]]), np.zeros(2)),
    ]
    start, goal = np.array([-0.8, 0.5]), np.zeros(2)
    assert not free_path(start, goal, ring, 0.0, cell=0.01)
    assert free_path(start, goal, ring[:3], 0.0, cell=0.01)
    moving = [(ring[3][0] + [0.0, -1.0], np.array([0.0, 1.0]))]  # arrives at t = 1
    assert free_path(start, goal, ring[:3] + moving, 0.0, cell=0.01)
    assert not free_path(start, goal, ring[:3] + moving, 1.0, cell=0.01)


# -- the independent feasibility check ------------------------------------------------------
def _window(P=5, F=2, D=3, seed=0):
    from drake_dmp.diagrams.obstacle_2d import planar_primitives
    from drake_dmp.online.references import ReferenceTable

    ps = planar_primitives()
    ref = ReferenceTable(ps, dt=0.01)
    R, u = ref.window(20, P)
    return ps, ref, np.array(R), np.array(u)


def test_feasibility_of_contradictory_and_free_rows():
    ps, ref, R, u = _window()
    P, F = u.shape[0] - 1, u.shape[1]
    x = np.array([[-0.5, 0.0], [0.5, 0.0]])
    normals = np.zeros((P, 2, F))
    offsets = np.zeros((P, 2))
    active = np.zeros((P, 2), dtype=bool)
    free = hard_step_feasibility(ref.A_d, ref.B_d, x, R, u, ps.goal, normals, offsets, active)
    assert free.verdict == "feasible"
    assert free.max_aux < 1e-6  # nothing to push against: the least-norm λ̃ is 0
    # q_x <= -1 and q_x >= 1 at the last step: infeasible
    normals[-1, 0] = [1.0, 0.0]
    offsets[-1, 0] = 1.0
    normals[-1, 1] = [-1.0, 0.0]
    offsets[-1, 1] = 1.0
    active[-1] = True
    none = hard_step_feasibility(ref.A_d, ref.B_d, x, R, u, ps.goal, normals, offsets, active)
    assert none.verdict == "infeasible"
    # only q_x >= -0.45 at p = 1 (x moves at 0 now): needs a large λ̃, still feasible
    active[:] = False
    normals[0, 0] = [-1.0, 0.0]
    offsets[0, 0] = -0.4999
    active[0, 0] = True
    push = hard_step_feasibility(ref.A_d, ref.B_d, x, R, u, ps.goal, normals, offsets, active)
    assert push.verdict == "feasible"
    assert push.max_violation <= 1e-6


def test_solved_mpc_steps_are_feasible_for_the_independent_check():
    # The MPC solved these Fig. 11 steps with obstacle rows: the check must find a point.
    from drake_dmp.diagrams.obstacle_2d import (
        FIG11_OBSTACLE_VERTICES,
        build_mpc_diagram,
        planar_primitives,
        simulate_mpc,
    )

    ps = planar_primitives()
    md = build_mpc_diagram(
        ps, horizon=5, obstacles=(Polytope.from_vertices_2d(FIG11_OBSTACLE_VERTICES),),
        margin=1e-4,
    )  # fmt: skip
    kept = []

    def keep(k, context, step):
        if step is not None and step.constraint_active.any():
            R = md.bank.GetOutputPort("reference_window").Eval(
                md.bank.GetMyContextFromRoot(context)
            )
            u = md.bank.GetOutputPort("forcing_window").Eval(md.bank.GetMyContextFromRoot(context))
            kept.append((k, step, R.reshape(6, 2, -1, 2), u.reshape(6, 2, -1)))

    run, _ = simulate_mpc(md, [-0.95, 0.3], t_end=0.5, on_step=keep)
    assert np.all(run.status == 0)
    assert len(kept) > 10
    for k, step, R, u in kept[::5]:
        x = np.column_stack([run.positions[k], run.velocities[k]])
        ref = md.mpc.references
        answer = hard_step_feasibility(
            ref.A_d, ref.B_d, x, R, u, md.mpc.goal, step.constraint_normals,
            step.constraint_offsets, step.constraint_active,
        )  # fmt: skip
        assert answer.verdict == "feasible", (k, answer)


# -- grasp trials --------------------------------------------------------------------------
def test_grasp_trial_row_with_a_push():
    from drake_dmp.campaign.grasp_trials import sample_grasp_trial
    from drake_dmp.diagrams.grasp_runs import JointPush

    data = {
        "name": "g",
        "kind": "grasp",
        "trials": 1,
        "seed": 3,
        "grasp": {"grasps": ["tripod"], "objects": ["large"], "modes": ["open-loop"],
                  "n_pushes": [1, 1], "push_joints": ["MFJ2"]},
    }  # fmt: skip
    config = config_from_dict(data)
    trial = sample_grasp_trial(config.params, trial_seed(3, 0))
    assert len(trial.pushes) == 1
    assert trial.pushes[0].joint == "MFJ2"
    row = run_trial(config, 0)
    assert row["outcome"] == "ok", row["error_message"]
    assert row["grasp"] == "tripod"
    assert row["n_pushes"] == 1
    assert json.loads(row["pushes"])[0][1] == "MFJ2"
    assert row["success"] == (
        row["final_joint_error_rad"] < 0.05
        and row["max_joint_limit_violation_rad"] < 1e-3
        and row["object_displacement_m"] < 0.02
        and row["missing_contacts"] == ""
    )
    with pytest.raises(ValueError, match=r"JointPush\.joint must be a controlled DoF"):
        JointPush(0.1, "XXJ9", 0.1)
    with pytest.raises(ValueError, match="finite time >= 0 s and size"):
        JointPush(-1.0, "MFJ2", 0.1)


def test_softened_steps_are_confirmed_infeasible():
    # A start inside the Fig. 11 obstacle with velocity limits 2/s: the hard QP cannot
    # leave in one step (mpc module docstring), the soft QP runs; the independent check
    # (which has the velocity limits too) must agree that those steps are infeasible.
    from drake_dmp.campaign.obstacle_trials import FallbackRecorder, resolve_fallbacks
    from drake_dmp.diagrams.obstacle_2d import (
        FIG11_OBSTACLE_VERTICES,
        build_mpc_diagram,
        planar_primitives,
        simulate_mpc,
    )

    md = build_mpc_diagram(
        planar_primitives(), horizon=5,
        obstacles=(Polytope.from_vertices_2d(FIG11_OBSTACLE_VERTICES),),
        margin=1e-4, velocity_limits=np.array([2.0, 2.0]),
    )  # fmt: skip
    recorder = FallbackRecorder(md)
    run, _ = simulate_mpc(md, [-0.5, 0.3], t_end=0.15, on_step=recorder)
    assert len(recorder.steps) >= 3
    counts = resolve_fallbacks(md, run, recorder.steps)
    assert counts["resolved_steps"] == len(recorder.steps)
    assert counts["confirmed_infeasible_steps"] == len(recorder.steps)
    assert counts["false_infeasible_steps"] == 0
    assert resolve_fallbacks(md, run, None)["resolved_steps"] is None


def test_joint_push_moves_the_measured_joint():
    from drake_dmp.diagrams.grasp_runs import JointPush, run_grasp
    from drake_dmp.diagrams.grasping import GraspSettings
    from drake_dmp.hand.names import CONTROLLED_DOF_NAMES

    push = JointPush(0.3, "MFJ2", 0.4)
    result = run_grasp("tripod", "large", "open", settings=GraspSettings(settle_time=0.1),
                       pushes=(push,))  # fmt: skip
    f = CONTROLLED_DOF_NAMES.index("MFJ2")
    lag = result.positions[:, f] - result.desired[:, f]
    k = int(np.searchsorted(result.times, 0.3 + 1e-9))  # first sample after the push
    assert np.abs(lag[:k]).max() < 0.1  # tracking before the push
    assert lag[k] > 0.3  # the plant's joint jumped ahead of its reference


def test_summarise_only(tmp_path, pool_run, capsys):
    out = tmp_path / "s"
    shutil.copytree(pool_run[0], out)
    table = pq.read_table(out / TABLE)
    (out / TABLE).unlink()
    (out / "parts").mkdir(exist_ok=True)
    pq.write_table(table.slice(4), out / "parts" / "b.parquet")  # two parts, out of order
    pq.write_table(table.slice(0, 4), out / "parts" / "a.parquet")
    assert main(["sweep", str(out / "config.yaml"), "--out", str(out), "--summarise"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["done"], summary["exceptions"]) == (8, 1)
    assert pq.read_table(out / TABLE).equals(table)
    assert not list((out / "parts").glob("*.parquet"))
    with pytest.raises(SystemExit) as exc:
        main(["sweep", str(out / "config.yaml"), "--out", str(tmp_path / "x"), "--summarise"])
    assert exc.value.code == 2
    assert "holds no campaign" in capsys.readouterr().err


def test_rows_of_an_older_schema_still_merge(tmp_path, pool_run):
    from drake_dmp.campaign.engine import merge

    out = tmp_path / "old"
    shutil.copytree(pool_run[0], out)
    table = pq.read_table(out / TABLE)
    pq.write_table(table.drop_columns(["steps_fallback_soft"]).slice(0, 2), out / TABLE)
    (out / "parts").mkdir(exist_ok=True)
    pq.write_table(table.slice(2), out / "parts" / "new.parquet")
    merged = merge(out, "obstacle_2d")
    assert merged.column_names == table.column_names
    assert merged.column("steps_fallback_soft").to_pylist()[:3] == [None, None, 0]
