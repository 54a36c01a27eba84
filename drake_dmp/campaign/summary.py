"""A campaign's summary (JSON-ready dict and text) and plot, from its Parquet table.

Counts are over the trials in the table; ``worst`` lists the trial ids and seeds that a
``--replay`` reruns. For ``obstacle_2d``: success rate, NaN, exceptions, penetrations at
samples (starts are outside by construction) and between samples, fallback steps and how
many of them an independent Clarabel re-solve found feasible (false infeasible), runs that
missed the goal although a free path existed and whether they reported BLOCKED (and, of
those that did not, how many were still arriving at the end). For
``grasp``: success rate overall and per grasp, object and mode, worst final errors.
"""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa

from drake_dmp.campaign.geometry import PENETRATION_TOL

_WORST = 5


def _col(table: pa.Table, name: str) -> np.ndarray:
    return np.array(table.column(name).to_pylist(), dtype=object)


def _num(table: pa.Table, name: str) -> np.ndarray:
    values = table.column(name).to_pylist()
    return np.array([np.nan if v is None else v for v in values], dtype=float)


def _flag(table: pa.Table, name: str) -> np.ndarray:
    return np.array([bool(v) for v in table.column(name).to_pylist()])


def _worst(
    table: pa.Table, score: np.ndarray, label: str, *, floor: float = 0.0, n: int = _WORST
) -> list[dict]:
    """The ``n`` trials of largest ``score`` (finite and above ``floor`` only)."""
    ids, seeds = _col(table, "trial_id"), _col(table, "seed")
    order = [i for i in np.argsort(-np.nan_to_num(score, nan=-np.inf)) if score[i] > floor][:n]
    return [{"trial_id": int(ids[i]), "seed": int(seeds[i]), label: float(score[i])} for i in order]


def summarise(table: pa.Table, *, name: str, kind: str, trials: int) -> dict:
    """The summary of a campaign table (see the module docstring)."""
    ok = _col(table, "outcome") == "ok"
    exceptions = {}
    for t, m in zip(_col(table, "error_type")[~ok], _col(table, "error_message")[~ok], strict=True):
        key = f"{t}: {str(m)[:120]}"
        exceptions[key] = exceptions.get(key, 0) + 1
    out = {
        "name": name,
        "kind": kind,
        "trials": trials,
        "done": table.num_rows,
        "ok": int(ok.sum()),
        "exceptions": int((~ok).sum()),
        "exception_messages": dict(sorted(exceptions.items(), key=lambda kv: -kv[1])[:10]),
        "log_warnings": int(np.nansum(_num(table, "log_warnings"))),
        "wall_seconds_total": float(np.nansum(_num(table, "wall_seconds"))),
    }
    if table.num_rows:
        out.update(_obstacle(table, ok) if kind == "obstacle_2d" else _grasp(table, ok))
    return out


def _rate(flags: np.ndarray, among: np.ndarray) -> float | None:
    return float(flags[among].mean()) if among.any() else None


def _obstacle(table: pa.Table, ok: np.ndarray) -> dict:
    success = _flag(table, "success") & ok
    depth = _num(table, "max_depth_samples")
    between = _num(table, "max_depth_between")
    outside = _flag(table, "start_outside")
    pen = (_num(table, "n_penetrating_samples") > 0) & outside & ok
    clip = (_num(table, "n_clipping_segments") > 0) & ok
    missed = _flag(table, "missed_free_path") & ok
    unreported = _flag(table, "unreported_block") & ok
    false_inf = np.nan_to_num(_num(table, "false_infeasible_steps"))
    steps = {
        n[len("steps_") :]: int(np.nansum(_num(table, n)))
        for n in table.column_names
        if n.startswith("steps_")
    }
    return {
        "success_rate": _rate(success, ok),
        "nan_trials": int((_flag(table, "has_nan") & ok).sum()),
        "reached_goal": int((_flag(table, "reached") & ok).sum()),
        "penetration_at_samples_trials": int(pen.sum()),
        "penetration_at_samples_max": float(np.nanmax(np.where(ok, depth, np.nan), initial=0.0)),
        "clipping_between_samples_trials": int(clip.sum()),
        "clipping_between_samples_segments": int(
            np.nansum(np.where(ok, _num(table, "n_clipping_segments"), 0))
        ),
        "depth_between_samples_max": float(np.nanmax(np.where(ok, between, np.nan), initial=0.0)),
        "step_statuses": steps,
        "fallback_trials": int((_fallback_steps(table) > 0).sum()),
        "fallback_steps_resolved": int(np.nansum(_num(table, "resolved_steps"))),
        "false_infeasible_steps": int(false_inf.sum()),
        "false_infeasible_trials": int(((false_inf > 0) & ok).sum()),
        "confirmed_infeasible_steps": int(np.nansum(_num(table, "confirmed_infeasible_steps"))),
        "unverified_resolves": int(np.nansum(_num(table, "unverified_steps"))),
        "failed_resolves": int(np.nansum(_num(table, "failed_resolves"))),
        "free_path_trials": int((_flag(table, "free_path") & ok).sum()),
        "missed_goal_with_free_path": int(missed.sum()),
        "missed_goal_with_free_path_rate": _rate(missed, ok),
        "blocked_reported_trials": int((_flag(table, "blocked_reported") & ok).sum()),
        "missed_without_blocked": int(unreported.sum()),
        "missed_without_blocked_arriving": (
            int((unreported & _flag(table, "arriving")).sum())
            if "arriving" in table.column_names  # tables before the column: unknown
            else None
        ),
        "worst": {
            "penetration_at_samples": _worst(
                table, np.where(ok, depth, np.nan), "depth", floor=PENETRATION_TOL
            ),
            "depth_between_samples": _worst(
                table, np.where(ok, between, np.nan), "depth", floor=PENETRATION_TOL
            ),
            "final_goal_distance": _worst(
                table, np.where(ok, _num(table, "final_goal_distance"), np.nan), "distance"
            ),
            "false_infeasible_steps": _worst(table, false_inf, "steps"),
        },
    }


def _fallback_steps(table: pa.Table) -> np.ndarray:
    """Steps per trial whose status is a fallback (``steps_fallback_*``; BLOCKED is solved)."""
    names = [n for n in table.column_names if n.startswith("steps_fallback")]
    return np.nansum([_num(table, n) for n in names], axis=0)


def _grasp(table: pa.Table, ok: np.ndarray) -> dict:
    success = _flag(table, "success") & ok
    out = {
        "success_rate": _rate(success, ok),
        "nan_trials": int((_flag(table, "has_nan") & ok).sum()),
        "with_pushes": int(((_num(table, "n_pushes") > 0) & ok).sum()),
        "success_rate_with_pushes": _rate(success, (_num(table, "n_pushes") > 0) & ok),
    }
    for key in ("grasp", "object", "mode", "start"):
        values = _col(table, key)
        out[f"success_by_{key}"] = {
            str(v): _rate(success, ok & (values == v)) for v in sorted({str(v) for v in values[ok]})
        }
    error = np.where(ok, _num(table, "final_joint_error_rad"), np.nan)
    out["final_joint_error_max"] = float(np.nanmax(error, initial=0.0))
    out["worst"] = {
        "final_joint_error_rad": _worst(table, error, "error"),
        "object_displacement_m": _worst(
            table, np.where(ok, _num(table, "object_displacement_m"), np.nan), "displacement"
        ),
    }
    return out


def format_summary(summary: dict) -> str:
    """The summary as text lines (``key: value``; nested dicts as JSON)."""
    lines = []
    for key, value in summary.items():
        if isinstance(value, dict | list):
            value = json.dumps(value)
        elif isinstance(value, float):
            value = f"{value:.6g}"
        lines.append(f"{key}: {value}")
    return "\n".join(lines)


def plot_summary(table: pa.Table, summary: dict, path: str) -> None:
    """Histograms of the campaign's figures and its status counts (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    ok = _col(table, "outcome") == "ok"
    if summary["kind"] == "obstacle_2d":
        panels = [
            ("final_goal_distance", "final distance to the goal"),
            ("max_depth_between", "max depth between samples"),
        ]
        bars = summary.get("step_statuses", {})
        bar_title = "steps by status"
    else:
        panels = [
            ("final_joint_error_rad", "final joint error [rad]"),
            ("object_displacement_m", "object displacement [m]"),
        ]
        bars = summary.get("success_by_grasp", {})
        bar_title = "success rate by grasp"
    for ax, (column, title) in zip(axes[:2], panels, strict=True):
        v = _num(table, column)[ok]
        v = v[np.isfinite(v)]
        positive = v[v > 0]
        if positive.size:
            bins = np.logspace(np.log10(positive.min()), np.log10(positive.max()) + 1e-9, 40)
            ax.hist(positive, bins=bins, color="0.4")
            ax.set_xscale("log")
        ax.set(title=f"{title} ({int((v <= 0).sum())} at 0)", xlabel=column, ylabel="trials")
    ax = axes[2]
    names = list(bars)
    ax.bar(range(len(names)), [0 if bars[n] is None else bars[n] for n in names], color="0.4")
    ax.set_xticks(range(len(names)), names, rotation=45, ha="right", fontsize=8)
    if summary["kind"] == "obstacle_2d":
        ax.set_yscale("symlog")
    ax.set_title(bar_title)
    rate = summary.get("success_rate")
    fig.suptitle(
        f"campaign {summary['name']}: {summary['done']} / {summary['trials']} trials, "
        f"success {'-' if rate is None else f'{100 * rate:.2f} %'}, "
        f"{summary['exceptions']} exceptions",
        fontsize=11,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
