"""Hard MPC steps that the condensed DAQP path called infeasible although they are feasible.

Recorded from the 10k 2-D campaign (``drake-dmp sweep obstacle_2d_10k``, issue 8): the
first false-infeasible step of each trial that had one (trial id, step k), as the
controller saw it: the state x (absolute) and the step's constraint rows (normals,
absolute offsets, active mask; ``MpcStep.constraint_*``), in tests/data/false_infeasible.npz
(written by replaying each trial to that step with ``robust_backend=None``; (2184, 42)
with the default controller). The MPC of a
trial is rebuilt from its seed (the scenario only, no simulation); the reference window is
the controller's table's.

Each step but one needs a large auxiliary input (|λ̃*| 23-615; 5.8 on (2184, 42)): DAQP
(dual active set) reports it infeasible or fails. The controller re-solves it
(:class:`fallbacks.RobustSolve`, Clarabel on the sparse formulation, without equilibration
when that fails) and must report it SOLVED, with a plan that meets every row by
an independent roll-out, and (where the test's reference formulation, Clarabel + DAQP
polish on the paper's equations, solves it) the same plan.
"""

from pathlib import Path

import numpy as np
import pytest
from campaign_steps import recorded_step
from mpc_reference import plan_cost, reference_step

from drake_dmp.campaign.feasibility import hard_step_feasibility
from drake_dmp.online.mpc.fallbacks import RobustSolve

DATA = np.load(Path(__file__).parent / "data" / "false_infeasible.npz")
# (trial, k): whether tests/mpc_reference.py's reference solves it (its DAQP polish exits -2
# on the two with |λ̃*| > 60; on (2184, 42) its DAQP and Clarabel plans differ by
# 2.1e-4). The last two need RobustSolve's second attempt (Clarabel
# without equilibration): with it, Clarabel stops InsufficientProgress on (9631, 42)
# (|λ̃*| = 64, a strict xfail until session 5) and AlmostSolved with the plan 1.1e-4 off a
# row on (2184, 42) (|λ̃*| = 5.8: the first state between two nearly opposite faces of
# one obstacle, the face of t and the swept face of t+1; recorded from the final 10k
# campaign of session 4 with the default controller, main f5133b0).
CASES = {
    (2046, 20): True,
    (5027, 41): True,
    (5989, 48): True,
    (9116, 27): False,
    (9631, 42): False,
    (2184, 42): False,
}
# Known failures (strict xfail): none.
RESIDUAL: dict[tuple[int, int], str] = {}


def _step(trial, k):
    return recorded_step(DATA, trial, k)


def _params():
    for case, has_ref in CASES.items():
        yield pytest.param(*case, has_ref, id=f"trial{case[0]}-k{case[1]}")
    for case, reason in RESIDUAL.items():
        mark = pytest.mark.xfail(strict=True, raises=AssertionError, reason=reason)
        yield pytest.param(*case, False, marks=mark, id=f"trial{case[0]}-k{case[1]}")


@pytest.mark.parametrize(("trial", "k", "has_ref"), list(_params()))
def test_false_infeasible_step_is_solved(trial, k, has_ref):
    mpc, x, Hc, Ec, act = _step(trial, k)
    R, u = mpc.references.window(k, mpc.P)
    ref = mpc.references
    # precondition: feasible (independent Clarabel formulation). DAQP failed on each when
    # recorded; since the shifted working sets of issue 11 the kernel itself solves some
    # ((2046, 20)), so RobustSolve is tested on its own here
    feas = hard_step_feasibility(ref.A_d, ref.B_d, x, R, u, mpc.goal, Hc, Ec, act)
    assert feas.verdict == "feasible"
    xs = x.copy()
    xs[:, 0] -= mpc.goal
    Es = np.where(act, Ec + Hc @ mpc.goal, 0.0)  # shifted offsets
    ok, status, raw, G, X, _ms = RobustSolve(mpc.spec, "clarabel").solve(k, xs, R, u, Hc, Es, act)
    assert ok, (status, raw)
    # the plan rolled out independently meets every row within 1e-6 and the simplex
    lam, aux = G[..., : mpc.D], G[..., mpc.D]
    assert lam.min() >= -1e-9
    assert np.abs(lam.sum(-1) - 1).max() <= 1e-9
    q = x.copy()
    for p in range(mpc.P):
        drive = np.sum(u[p] * lam[:, p], axis=1) + aux[:, p]
        q = q @ ref.A_d.T + drive[:, None] * ref.B_d
        rows = act[p]
        worst = Hc[p, rows] @ q[:, 0] + Ec[p, rows]
        norm = np.linalg.norm(Hc[p, rows], axis=-1)
        assert np.all(worst <= 1e-6 * norm), p
    if has_ref:  # the optimum. States within 1e-4: both plans are interior-point solutions
        # (RobustSolve: Clarabel; the reference accepts a DAQP-vs-Clarabel spread up to 5e-5
        # of its own), so twice the reference's spread; measured 5.1e-5 on (2046, 20) on
        # the primitives of main f4e4d97 (5e-5 before: the margin was the spread itself)
        rows = [(p + 1, Hc[p, c], Ec[p, c]) for p, c in zip(*np.nonzero(act), strict=True)]
        want = reference_step(mpc, k, x, constraints=[], obstacle_rows=rows)
        got = X.transpose(1, 0, 2)[..., 0] + mpc.goal
        np.testing.assert_allclose(got, want.predicted_states[..., 0], rtol=0, atol=1e-4)
        # the objective within 1e-8 relative (measured 3.5e-10 on (2046, 20)); J is
        # ν-strongly convex in λ̃, so λ̃ within what that allows, sqrt(2 1e-8 |J| / ν).
        # (atol 1e-5 before: on (2046, 20), J = 2.5e7, the planar primitives of s5fit's
        # fit, 1.4e-7 from main's, moved the robust λ̃ of DoF 1 to -4.2e-5 against the
        # reference's -2.7e-6 at objectives 3.5e-10 apart: both are optimal)
        J = plan_cost(mpc, k, x, G, constraints=[], obstacle_rows=rows)
        assert abs(J - want.cost) <= 1e-8 * abs(want.cost), (J, want.cost)
        lam_tol = np.sqrt(2e-8 * abs(want.cost) / mpc.nu)
        np.testing.assert_allclose(aux[:, 0], want.aux, rtol=0, atol=max(1e-5, lam_tol))


def test_robust_resolve_keeps_drake_info_lines_out(caplog):
    """Clarabel's InsufficientProgress on (9631, 42) (its first attempt) is reported by the
    step's raw status, not by Drake's INFO line per attempt (printed by every campaign
    worker before: 211 lines in the first 11 minutes of a 10k campaign)."""
    import logging

    mpc, x, Hc, Ec, act = _step(9631, 42)
    R, u = mpc.references.window(42, mpc.P)
    xs = x.copy()
    xs[:, 0] -= mpc.goal
    Es = np.where(act, Ec + Hc @ mpc.goal, 0.0)
    drake_log = logging.getLogger("drake")
    with caplog.at_level(logging.INFO, logger="drake"):
        level = drake_log.level
        ok, _status, raw, *_ = RobustSolve(mpc.spec, "clarabel").solve(42, xs, R, u, Hc, Es, act)
        assert drake_log.level == level  # restored
    assert ok  # by the second attempt (FURTHER_ATTEMPTS)
    assert "InsufficientProgress" in raw  # the solver's word, in the step's raw status
    assert not [r for r in caplog.records if r.name == "drake" and r.levelno < logging.WARNING]
