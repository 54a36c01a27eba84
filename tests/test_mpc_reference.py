"""The bench's reference path (the sparse QP on MathematicalProgram + Clarabel) solves every
step of the bench's problems and agrees with the condensed fast path.

Agreement is by the objective J (14) of each plan at the same state, evaluated by
:func:`drake_dmp.mathprog.mpc_check.objective` (written from the paper, not from either
formulation), within 1e-6 relative with a floor of 1 (the tolerance the condensed path is
verified to against the independent Clarabel check, tests/test_mpc_stress.py), and by the
auxiliary input λ̃ (unique: ν > 0) within 1e-6 relative. The weights λ themselves are not
compared: inside the hull they are not unique (κ = 1e-6 separates them), and the two
solvers pick different ones at equal J.
"""

import logging

import numpy as np
import pytest

from drake_dmp.bench import mpc as bench_mpc
from drake_dmp.mathprog.mpc_check import objective
from drake_dmp.online.mpc import DmpMpc, MpcStatus
from drake_dmp.online.mpc.stress import problem_from_step

TOL = 1e-6


def _case(name):
    if name == "fig10":
        prims, con, starts = bench_mpc.fig10_problem()
        return prims, {"constraints": [con]}, starts
    prims, limits, starts = bench_mpc.hand_problem()
    return prims, {"position_limits": limits}, starts


def _mpc(prims, kw, **options):
    return DmpMpc(prims, dt=bench_mpc.DT, horizon=bench_mpc.HORIZON, **kw, **options)


def _compare(name, start, steps):
    """Reference and fast path at the fast path's closed-loop states (fresh memories)."""
    prims, kw, starts = _case(name)
    fast = _mpc(prims, kw)
    ref = _mpc(prims, kw, formulation="sparse", backend=bench_mpc.REFERENCE)
    x = starts[start].copy()
    rows = []
    for k in range(max(steps) + 1):
        a = fast.step(k, x)
        if k in steps:
            b, _ = ref.step_from_memory(ref.initial_memory(), k, x)
            prob = problem_from_step(fast, k, x, a)
            Ja = objective(prob, a.plan.transpose(1, 0, 2), fast)
            Jb = objective(prob, b.plan.transpose(1, 0, 2), fast)
            aux = np.max(np.abs(b.aux - a.aux) / np.maximum(1.0, np.abs(a.aux)))
            rows.append((k, b.status, (Jb - Ja) / max(1.0, abs(Ja)), aux, np.abs(a.aux).max()))
        x = a.next_state
    return rows


@pytest.mark.parametrize(
    ("name", "start", "steps"),
    [
        # fig10: the steps of both starts where the old baseline failed (k 49-66, λ̃ 24-47,
        # J ~1e8) and a few free ones; hand: the pushed start (λ̃ ~300, J ~1e9) and after
        ("fig10", 0, (0, 20, *range(45, 70))),
        ("fig10", 1, (0, *range(48, 70, 2))),
        ("hand", 0, (0, 1, 2, 5, 10, 40)),
    ],
)
def test_reference_solves_every_step_and_agrees_with_condensed(name, start, steps, caplog):
    with caplog.at_level(logging.WARNING, logger="drake_dmp"):
        rows = _compare(name, start, steps)
    assert [r[1] for r in rows] == [MpcStatus.SOLVED] * len(rows)
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING]
    assert max(abs(r[2]) for r in rows) <= TOL
    assert max(r[3] for r in rows) <= TOL
    assert max(r[4] for r in rows) > 20.0  # the auxiliary input acts: the hard steps are in


def test_without_the_normalised_retry_the_pushed_hand_step_is_not_solved():
    """The retry is what solves the λ̃ ~ 300 step (Clarabel stalls at J ~ 1e9).

    (The robust re-solve, which now also runs after a failed sparse solve, is off here: it
    would solve the step by its own second attempt and hide what the retry does.)
    """
    prims, kw, starts = _case("hand")
    ref = _mpc(
        prims, kw, formulation="sparse", backend="clarabel", backend_options={"retries": 0},
        robust_backend=None,
    )  # fmt: skip
    step = ref.step(0, starts[0])
    assert step.status is not MpcStatus.SOLVED
