"""Golden results recorded before the layout change (issue 7); ``test_golden`` compares.

Run ``python tests/golden_cases.py --record`` to (re)write ``tests/data/golden.npz``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

GOLDEN = Path(__file__).parent / "data" / "golden.npz"
LASA_SHAPES = ("Sshape", "Angle", "WShape")


def _mpc_cases(out: dict) -> None:
    from drake_dmp.bench.mpc import fig10_problem, hand_problem
    from drake_dmp.diagrams import obstacle_2d as o2
    from drake_dmp.online.mpc import DmpMpc
    from drake_dmp.online.obstacles import Polytope

    ps, constraint, starts = fig10_problem()
    mpc = DmpMpc(ps, dt=0.01, horizon=10, constraints=(constraint,))
    r = mpc.run(starts[0], 150)
    out["fig10_positions"] = r.trajectory.positions
    out["fig10_aux"] = r.aux
    out["fig10_weights"] = r.weights
    obstacle = Polytope.from_vertices_2d(o2.FIG11_OBSTACLE_VERTICES)
    mpc = DmpMpc(ps, dt=0.01, horizon=5, obstacles=(obstacle,), duration=1.0)
    q0 = o2.fig11_starts()[2]
    r = mpc.run(np.column_stack([q0, np.zeros(2)]), 150)
    out["fig11_positions"] = r.trajectory.positions
    out["fig11_aux"] = r.aux
    prims, limits, hstarts = hand_problem()
    mpc = DmpMpc(prims, dt=0.01, horizon=10, position_limits=limits)
    r = mpc.run(hstarts[0], 120)
    out["hand_positions"] = r.trajectory.positions
    out["hand_aux"] = r.aux


def _learning_cases(out: dict) -> None:
    import drake_dmp
    from drake_dmp.demonstrations.lasa import load_lasa

    for shape in LASA_SHAPES:
        demos = load_lasa(shape)
        prims = drake_dmp.learn(demos, n_basis=5, progress=False)
        out[f"{shape}_centers"] = prims.centers
        out[f"{shape}_widths"] = prims.widths
        out[f"{shape}_weights"] = prims.weights
        out[f"{shape}_reproduce0"] = prims.reproduce(0).positions
        res = drake_dmp.generalize(prims, [-30.0, 10.0])
        out[f"{shape}_gen_positions"] = res.trajectory.positions
        out[f"{shape}_gen_weights"] = res.weights


def _grasp_case(out: dict) -> None:
    from drake_dmp.diagrams.grasp_runs import run_grasp

    r = run_grasp("tripod", "large", "open")
    out["grasp_positions_final"] = r.positions[-1]
    out["grasp_desired"] = r.desired
    out["grasp_figures"] = np.array(
        [r.final_joint_error_rad, r.max_joint_limit_violation_rad, r.object_displacement_m]
    )


def compute() -> dict[str, np.ndarray]:
    """Every golden array, freshly computed."""
    out: dict[str, np.ndarray] = {}
    _mpc_cases(out)
    _learning_cases(out)
    _grasp_case(out)
    return {k: np.asarray(v) for k, v in out.items()}


if __name__ == "__main__":
    values = compute()
    if "--record" in sys.argv:
        np.savez_compressed(GOLDEN, **values)
        print(f"wrote {len(values)} arrays to {GOLDEN}")
    else:
        ref = np.load(GOLDEN)
        bad = [k for k in ref.files if not np.array_equal(ref[k], values[k])]
        print("bit-identical" if not bad else f"differ: {bad}")
        for k in bad:
            print(k, np.max(np.abs(ref[k] - values[k])))
