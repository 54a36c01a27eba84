"""``robust_backend`` with the sparse formulation (issue 8 review: it was silently ignored).

A hard QP the sparse formulation does not solve is re-solved by
:class:`~drake_dmp.online.mpc.fallbacks.RobustSolve` on ``robust_backend`` as with the
condensed formulation; on the formulation's own backend, only the further attempts
(Clarabel without equilibration; none, so off, for the other backends).
"""

import numpy as np
import pytest
from planar import GOAL, make_solves_fail, start_state

from drake_dmp.online.mpc import DmpMpc, MpcStatus
from drake_dmp.online.qp import QpStatus


def _second_step(primitives, monkeypatch, **options):
    mpc = DmpMpc(primitives, dt=0.01, horizon=5, goal=GOAL, formulation="sparse", **options)
    first = mpc.step(0, start_state(primitives, 0))
    want = mpc.step_from_memory(mpc.memory, 1, first.next_state)[0]
    make_solves_fail(mpc, monkeypatch, QpStatus.INFEASIBLE)
    return mpc.step(1, first.next_state), want


@pytest.mark.parametrize(
    ("backend", "robust"), [("osqp", "clarabel"), ("clarabel", "clarabel"), ("daqp", "osqp")]
)
def test_failed_sparse_solve_is_re_solved(primitives, monkeypatch, backend, robust):
    """SOLVED by the re-solve, the plan the formulation finds when it works.

    Tolerances as test_mpc's condensed case (1e-6 next state, 1e-5 predicted states):
    interior-point and OSQP plans against the backend's own.
    """
    got, want = _second_step(primitives, monkeypatch, backend=backend, robust_backend=robust)
    assert want.status is MpcStatus.SOLVED
    assert got.status is MpcStatus.SOLVED
    np.testing.assert_allclose(got.next_state, want.next_state, atol=1e-6)
    np.testing.assert_allclose(got.predicted_states, want.predicted_states, atol=1e-5)


@pytest.mark.parametrize(("backend", "robust"), [("osqp", None), ("osqp", "osqp")])
def test_no_re_solve_falls_back(primitives, monkeypatch, backend, robust):
    """Off (None), or the same non-Clarabel backend (no further attempt): a fallback."""
    got, _want = _second_step(primitives, monkeypatch, backend=backend, robust_backend=robust)
    assert got.status is MpcStatus.FALLBACK_SHIFTED


def test_robust_backend_is_checked_with_the_sparse_formulation(primitives):
    with pytest.raises(ValueError, match="robust_backend must be None or one of"):
        DmpMpc(primitives, dt=0.01, horizon=5, goal=GOAL, formulation="sparse",
               backend="osqp", robust_backend="cvxopt")  # fmt: skip


def test_velocity_limited_sparse_daqp_steps_are_solved_without_a_re_solve(primitives):
    """80 feasible velocity-limited steps (test_mpc_mutants' asymmetric limits), no re-solve.

    The sparse QP's Hessian is singular (λ along the null space of the references), so
    DAQP iterates proximally; from its kept working set it cycled (exitflag -2) on steps 10
    and 61, reported FAILED, and the softened fallback ran. The backend's cold one-shot
    retry solves them (in a bed of 36 such runs: 41 of 3636 solves failed, 0 after).
    """
    lim = np.array([[-0.05, 0.6], [-1.0, 1.0]])
    mpc = DmpMpc(primitives, dt=0.01, horizon=10, goal=GOAL, velocity_limits=lim,
                 formulation="sparse", backend="daqp", robust_backend=None)  # fmt: skip
    roll = mpc.run(start_state(primitives, 3), 80)
    assert set(roll.statuses) == {MpcStatus.SOLVED}
    assert roll.trajectory.velocities[:, 0].max() <= 0.6 + 1e-6
