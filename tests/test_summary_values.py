"""campaign.summary: the reported figures of hand-built tables, counted by hand.

The numbers the README reports (success rate, penetrations at samples, clipping between
samples, false infeasible steps, missed goals with a free path, ...) come from
:func:`~drake_dmp.campaign.summary.summarise`. Each table here has a few rows whose figures
are worked out in the comments: an exception row (figures missing), rows with
missing (None) and NaN cells, a start inside an obstacle (its sample penetration is not the
controller's), depths at the penetration tolerance, and both kinds of campaign.
"""

import json

import numpy as np
import pyarrow as pa
import pytest

from drake_dmp.campaign.geometry import PENETRATION_TOL
from drake_dmp.campaign.summary import format_summary, summarise

NAN = float("nan")


def _obstacle_table(arriving=True):
    rows = {
        "trial_id": [0, 1, 2, 3, 4, 5],
        "seed": [100, 101, 102, 103, 104, 105],
        "outcome": ["ok", "ok", "ok", "ok", "exception", "ok"],
        "error_type": [None, None, None, None, "RuntimeError", None],
        "error_message": [None, None, None, None, "boom " * 40, None],
        # an exception row: its figures are missing (None), as the engine writes them
        "log_warnings": [0, 2, None, 1, 5, 0],
        "wall_seconds": [1.0, 2.0, 0.5, 1.5, 0.25, 1.0],
        "success": [True, False, True, False, None, True],
        "has_nan": [False, False, True, False, None, False],
        "reached": [True, False, True, False, None, True],
        "start_outside": [True, True, False, True, None, True],
        "n_penetrating_samples": [0, 3, 2, 1, None, 0],
        "max_depth_samples": [0.0, 0.02, 0.5, PENETRATION_TOL, None, NAN],
        "n_clipping_segments": [1, 0, 4, None, None, 0],
        "max_depth_between": [0.003, 0.0, 0.01, NAN, None, 2 * PENETRATION_TOL],
        "steps_solved": [100, 90, 80, 70, None, 60],
        "steps_fallback_soft": [0, 3, None, 1, None, 2],
        "steps_fallback_projector": [0, 1, 0, 0, None, 0],
        "steps_blocked": [0, 6, 0, 0, None, 2],
        "resolved_steps": [1, 2, 0, None, None, 0],
        "false_infeasible_steps": [0, 2, None, 1, None, 0],
        "confirmed_infeasible_steps": [0, 1, 0, 0, None, 0],
        "unverified_steps": [0, 0, 1, 0, None, 0],
        "failed_resolves": [0, 1, 0, 0, None, 0],
        "free_path": [True, True, False, True, None, True],
        "missed_free_path": [False, True, False, True, None, False],
        "blocked_reported": [False, True, False, False, None, True],
        "unreported_block": [False, False, False, True, None, False],
        "final_goal_distance": [0.001, 0.4, 0.002, 0.3, NAN, 0.0],
    }
    if arriving:
        rows["arriving"] = [False, False, False, True, None, False]
    return pa.table(rows)


def test_obstacle_summary_counts_by_hand():
    s = summarise(_obstacle_table(), name="c", kind="obstacle_2d", trials=8)
    # the rows: 0-3 and 5 ok, 4 an exception (none of its figures count)
    assert (s["name"], s["kind"], s["trials"], s["done"]) == ("c", "obstacle_2d", 8, 6)
    assert (s["ok"], s["exceptions"]) == (5, 1)
    assert s["exception_messages"] == {"RuntimeError: " + ("boom " * 40)[:120]: 1}
    assert s["log_warnings"] == 8  # every row's, the exception's too (None as 0)
    assert s["wall_seconds_total"] == pytest.approx(6.25)
    assert s["success_rate"] == pytest.approx(3 / 5)  # rows 0, 2, 5
    assert s["nan_trials"] == 1  # row 2
    assert s["reached_goal"] == 3
    # penetrating samples with the start outside: rows 1 and 3 (row 2 starts inside)
    assert s["penetration_at_samples_trials"] == 2
    assert s["penetration_at_samples_max"] == pytest.approx(0.5)  # row 2's (NaN skipped)
    assert s["clipping_between_samples_trials"] == 2  # rows 0 and 2 (None: none)
    assert s["clipping_between_samples_segments"] == 5
    assert s["depth_between_samples_max"] == pytest.approx(0.01)
    assert s["step_statuses"] == {"solved": 400, "fallback_soft": 6, "fallback_projector": 1,
                                  "blocked": 8}  # fmt: skip
    assert s["fallback_trials"] == 3  # rows 1, 3 and 5 (BLOCKED is solved)
    assert s["fallback_steps_resolved"] == 3
    assert s["false_infeasible_steps"] == 3
    assert s["false_infeasible_trials"] == 2  # rows 1 and 3
    assert s["confirmed_infeasible_steps"] == 1
    assert s["unverified_resolves"] == 1
    assert s["failed_resolves"] == 1
    assert s["free_path_trials"] == 4  # rows 0, 1, 3, 5
    assert s["missed_goal_with_free_path"] == 2  # rows 1 and 3
    assert s["missed_goal_with_free_path_rate"] == pytest.approx(2 / 5)
    assert s["blocked_reported_trials"] == 2  # rows 1 and 5
    assert s["missed_without_blocked"] == 1  # row 3
    assert s["missed_without_blocked_arriving"] == 1  # row 3 was arriving
    worst = s["worst"]
    # deeper than the tolerance and ok: row 2 (0.5), row 1 (0.02); row 3 is at the tolerance
    assert worst["penetration_at_samples"] == [
        {"trial_id": 2, "seed": 102, "depth": 0.5},
        {"trial_id": 1, "seed": 101, "depth": 0.02},
    ]
    assert worst["depth_between_samples"] == [
        {"trial_id": 2, "seed": 102, "depth": 0.01},
        {"trial_id": 0, "seed": 100, "depth": 0.003},
        {"trial_id": 5, "seed": 105, "depth": 2 * PENETRATION_TOL},
    ]
    assert [w["trial_id"] for w in worst["final_goal_distance"]] == [1, 3, 2, 0]  # > 0 only
    assert worst["false_infeasible_steps"] == [
        {"trial_id": 1, "seed": 101, "steps": 2.0},
        {"trial_id": 3, "seed": 103, "steps": 1.0},
    ]
    text = format_summary(s)
    assert "success_rate: 0.6\n" in text
    assert f"worst: {json.dumps(worst)}" in text


def test_an_older_table_without_arriving_reports_it_unknown():
    s = summarise(_obstacle_table(arriving=False), name="c", kind="obstacle_2d", trials=6)
    assert s["missed_without_blocked_arriving"] is None
    assert s["missed_without_blocked"] == 1


def test_worst_lists_at_most_five():
    n = 8
    table = _obstacle_table()
    rows = {name: table.column(name).to_pylist()[:1] * n for name in table.column_names}
    rows["trial_id"] = list(range(n))
    rows["seed"] = list(range(10, 10 + n))
    rows["final_goal_distance"] = [0.1 * (i + 1) for i in range(n)]
    s = summarise(pa.table(rows), name="c", kind="obstacle_2d", trials=n)
    assert [w["trial_id"] for w in s["worst"]["final_goal_distance"]] == [7, 6, 5, 4, 3]


def test_grasp_summary_counts_by_hand():
    table = pa.table(
        {
            "trial_id": [0, 1, 2, 3, 4],
            "seed": [7, 8, 9, 10, 11],
            "outcome": ["ok", "ok", "ok", "exception", "ok"],
            "error_type": [None, None, None, "ValueError", None],
            "error_message": [None, None, None, "bad", None],
            "log_warnings": [0, 0, 1, 0, 0],
            "wall_seconds": [3.0, 3.0, 3.0, 0.5, 3.0],
            "success": [True, False, True, True, True],
            "has_nan": [False, False, False, True, False],
            "n_pushes": [0, 2, 1, 3, 0],
            "grasp": ["power", "power", "pinch", "pinch", "pinch"],
            "object": ["ball", "box", "ball", "box", "box"],
            "mode": ["a", "a", "b", "b", "a"],
            "start": ["s0", "s1", "s0", "s1", "s0"],
            "final_joint_error_rad": [0.01, 0.2, NAN, 9.0, 0.05],
            "object_displacement_m": [0.0, 0.03, 0.01, 9.0, None],
        }
    )
    s = summarise(table, name="g", kind="grasp", trials=5)
    assert (s["ok"], s["exceptions"]) == (4, 1)
    assert s["success_rate"] == pytest.approx(3 / 4)
    assert s["nan_trials"] == 0  # the NaN row is the exception
    assert s["with_pushes"] == 2  # rows 1 and 2
    assert s["success_rate_with_pushes"] == pytest.approx(1 / 2)
    assert s["success_by_grasp"] == {"pinch": 1.0, "power": 0.5}
    assert s["success_by_object"] == {"ball": 1.0, "box": 0.5}
    assert s["success_by_mode"] == {"a": pytest.approx(2 / 3), "b": 1.0}
    assert s["success_by_start"] == {"s0": 1.0, "s1": 0.0}
    assert s["final_joint_error_max"] == pytest.approx(0.2)
    assert [w["trial_id"] for w in s["worst"]["final_joint_error_rad"]] == [1, 4, 0]
    assert s["worst"]["object_displacement_m"] == [
        {"trial_id": 1, "seed": 8, "displacement": 0.03},
        {"trial_id": 2, "seed": 9, "displacement": 0.01},
    ]


def test_an_empty_table_has_only_the_counts():
    table = _obstacle_table().slice(0, 0)
    s = summarise(table, name="c", kind="obstacle_2d", trials=3)
    assert s == {"name": "c", "kind": "obstacle_2d", "trials": 3, "done": 0, "ok": 0,
                 "exceptions": 0, "exception_messages": {}, "log_warnings": 0,
                 "wall_seconds_total": 0.0}  # fmt: skip
    assert np.isfinite(s["wall_seconds_total"])


def test_the_plot_shows_the_summary(tmp_path, monkeypatch):
    """The figure's titles and bars carry the summary's numbers (kept from plt.close)."""
    import matplotlib.pyplot as plt

    from drake_dmp.campaign.summary import plot_summary

    figures = []
    monkeypatch.setattr(plt, "close", figures.append)
    table = _obstacle_table()
    s = summarise(table, name="c", kind="obstacle_2d", trials=8)
    path = tmp_path / "summary.png"
    plot_summary(table, s, str(path))
    assert path.stat().st_size > 0
    (fig,) = figures
    assert fig._suptitle.get_text() == ("campaign c: 6 / 8 trials, success 60.00 %, 1 exceptions")
    left, middle, bars = fig.axes
    # final distances of the ok rows: 0.001, 0.4, 0.002, 0.3, 0.0 (one at 0)
    assert left.get_title() == "final distance to the goal (1 at 0)"
    assert left.get_ylabel() == "trials"
    assert middle.get_title().startswith("max depth between samples (")
    assert bars.get_title() == "steps by status"
    assert [t.get_text() for t in bars.get_xticklabels()] == list(s["step_statuses"])
    heights = [p.get_height() for p in bars.patches]
    assert heights == list(s["step_statuses"].values())
    s["success_rate"] = None  # no ok trial
    plot_summary(table, s, str(path))
    assert "success -, " in figures[-1]._suptitle.get_text()
    monkeypatch.undo()
    plt.close("all")
