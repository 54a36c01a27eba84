"""The softened fallback (2) of the MPC against an independent lexicographic formulation.

When the hard QP (14)/(15) is infeasible and no position limit must be broken, the
controller promises (:mod:`drake_dmp.online.mpc.controller`, issue 8) to break the rows
by the least total violation and, among the plans that do, to take the best one for the
MPC objective: keeping a row is never traded against ν λ̃² or κ. The reference,
:func:`mpc_reference.reference_lexicographic_step`, states exactly that in two stages
solved by Clarabel (stage 1 an LP: ``V* = min Σ t``; stage 2 the objective (14) with
``Σ t ≤ V*``), sharing no code with the controller.
"""

import numpy as np
import pytest
from mpc_reference import reference_lexicographic_step
from planar import GOAL, make_mpc, start_state

from drake_dmp.online.mpc import DmpMpc, MpcStatus, StateConstraint

K = 14  # the compared step, from q = (0.219, 0.512), q̇ = (0.273, 0.171)
BACKENDS = ["condensed", "daqp", "osqp", "mathprog", "clarabel"]
CASES = {
    # q_y <= 0.5 from q_y = 0.512 at |q̇_y| <= 0.5: broken for three steps, by amounts
    # the LP fixes uniquely (each step's violation is least when braking hardest)
    "unique": {
        "constraints": [StateConstraint(np.array([0.0, 1.0]), -0.5)],
        "velocity_limits": [3.0, 0.5],
        "kappa": 1e-2,
        "H": np.array([[2.0, 0.3], [0.3, 0.5]]),
    },
    # 0.3 <= q_x <= 0.2: 0.1 at every step whatever q_x in [0.2, 0.3]; the split between
    # the two rows is not unique, the lexicographic optimum is the objective's best q_x
    "split": {
        "constraints": [
            StateConstraint(np.array([1.0, 0.0]), -0.2),
            StateConstraint(np.array([-1.0, 0.0]), 0.3),
        ]
    },
}
# Known failures (strict xfail): none. Until issue 8's fix, stage 2 relaxed each row by
# the LP's vertex slack instead of imposing Σ t ≤ V* ('split': q_x jumped between 0.2 and
# 0.3; the sparse backends' relaxed QP missed the 1e-6 check and the penalty QP split by
# the penalty; 'unique' on OSQP broke the row 9e-5 more than needed).
KNOWN: dict[tuple[str, str], str] = {}


@pytest.fixture(scope="module")
def state(primitives):
    """The state at step K of the unconstrained run from demonstration 1's start."""
    x0 = start_state(primitives, 1)
    traj = DmpMpc(primitives, dt=0.01, horizon=10, goal=GOAL).run(x0, K).trajectory
    return np.stack([traj.positions[K], traj.velocities[K]], axis=-1)


_REFERENCES = {}


def _reference(primitives, state, case):
    if case not in _REFERENCES:
        mpc = DmpMpc(primitives, dt=0.01, horizon=10, goal=GOAL, **CASES[case])
        _REFERENCES[case] = reference_lexicographic_step(mpc, K, state)
    return _REFERENCES[case]


def _params():
    for case in CASES:
        for backend in BACKENDS:
            reason = KNOWN.get((case, backend))
            marks = (
                [pytest.mark.xfail(strict=True, raises=AssertionError, reason=reason)]
                if reason
                else []
            )
            yield pytest.param(case, backend, marks=marks, id=f"{case}-{backend}")


def test_reference_cases_are_infeasible_as_described(primitives, state):
    """The cases exercise the fallback: V* > 0 as stated, no position limit involved."""
    v_unique, ref = _reference(primitives, state, "unique")
    assert 1e-3 < v_unique < 0.05
    q_y = ref.predicted_states[:, 1, 0]
    assert q_y[0] > 0.5 + 5e-3  # broken at first ...
    assert q_y[3:].max() <= 0.5 + 1e-7  # ... and kept from the fourth step
    v_split, ref = _reference(primitives, state, "split")
    np.testing.assert_allclose(v_split, 10 * 0.1, rtol=1e-7)  # 0.1 at each of P = 10 steps
    q_x = ref.predicted_states[:, 0, 0]
    assert np.all((q_x >= 0.2 - 1e-7) & (q_x <= 0.3 + 1e-7))


@pytest.mark.parametrize(("case", "backend"), list(_params()))
def test_softened_step_is_the_lexicographic_optimum(primitives, state, case, backend):
    """The least total violation first, then the best plan for (14) among those.

    Tolerances: the reference's DAQP and Clarabel solutions agree to 5e-5 in the states
    (checked in the reference); the backends that pass match it to 1.9e-5 (measured on
    ``unique``), asserted at 3e-5 as in ``test_mpc_options``; the relaxation the controller
    adds (1e-7 per row) is below both. The known failures are off by 2e-3 to 32.
    """
    v_star, ref = _reference(primitives, state, case)
    kwargs = {"dt": 0.01, "horizon": 10, "goal": GOAL} | CASES[case]
    mpc = make_mpc(backend, primitives, **kwargs)
    step, _ = mpc.step_from_memory(mpc.initial_memory(), K, state)
    assert step.status is MpcStatus.FALLBACK_SOFT
    assert all(b.kind == "row" for b in step.breaches)
    total = sum(b.amount for b in step.breaches)
    assert total <= v_star + 1e-6  # no row broken more than it must be
    np.testing.assert_allclose(step.predicted_states, ref.predicted_states, rtol=0, atol=3e-5)
