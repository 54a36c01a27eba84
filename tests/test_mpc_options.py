"""The MPC's options against an independent statement of the QP (13)-(15).

Every formulation and backend (condensed DAQP; sparse on DAQP, OSQP, MathematicalProgram
and Clarabel) is compared with :func:`mpc_reference.reference_step`, the QP written from
the paper in the test and solved by Drake's Clarabel plus an exact active-set refinement,
over the options a user sets: a non-identity H, κ = 1e-2 (large enough for its sign to
matter), ν, the smoothing ρ, a duration other than the primitives', constraints active
for part of the window, joint limits, a coupling row, and the softened fallback
(against :func:`mpc_reference.reference_lexicographic_step`).
"""

import numpy as np
import pytest
from mpc_reference import reference_lexicographic_step, reference_step
from planar import GOAL, make_mpc

from drake_dmp.online.mpc import DmpMpc, MpcStatus, StateConstraint

K = 14  # the compared step: the window covers t = 0.15 .. 0.24 s
BACKENDS = ["condensed", "daqp", "osqp", "mathprog", "clarabel"]
H_SKEW = np.array([[2.0, 0.3], [0.3, 0.5]])
# q_y <= 0.52 for t < 0.195 s: binding on the first half of the window only
HALF_WINDOW = StateConstraint(np.array([0.0, 1.0]), -0.52, t_end=0.195)
OPTIONS = {
    "default": {},
    "H": {"H": H_SKEW},
    "kappa": {"kappa": 1e-2},
    "nu": {"nu": 1.0},
    "smoothing": {"smoothing": 1.0},
    "duration": {"duration": 1.4},
    "limits": {
        "position_limits": [[-np.inf, 0.232], [-np.inf, np.inf]],
        "velocity_limits": [0.35, 3.0],
    },
    "coupled": {"constraints": [StateConstraint(np.array([0.6, 0.8]), -0.56, t_end=0.195)]},
    "all": {"H": H_SKEW, "kappa": 2e-2, "nu": 1e3, "smoothing": 1e-3, "duration": 1.3},
    "free": {"constraints": []},
}


@pytest.fixture(scope="module")
def state(primitives):
    """The state at step K of the unconstrained run from demonstration 1's start."""
    x0 = primitives.initial_states[:, 1].copy()
    x0[:, 0] += GOAL
    return DmpMpc(primitives, dt=0.01, horizon=10, goal=GOAL).run(x0, K).trajectory


def _options(case):
    return {"dt": 0.01, "horizon": 10, "goal": GOAL, "constraints": [HALF_WINDOW]} | OPTIONS[case]


_REFERENCES = {}


@pytest.fixture
def references(primitives, state):
    """The reference solutions per case, solved once (a cache filled on demand)."""

    class Lazy:
        def __getitem__(self, case):
            if case not in _REFERENCES:
                x = np.stack([state.positions[K], state.velocities[K]], axis=-1)
                mpc = DmpMpc(primitives, **_options(case))
                _REFERENCES[case] = (x, reference_step(mpc, K, x))
            return _REFERENCES[case]

    return Lazy()


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("case", list(OPTIONS))
def test_step_matches_independent_qp(primitives, references, case, backend):
    """One step from the same state and an empty memory: the first input and the plan.

    Tolerances: the exact solutions (condensed and sparse DAQP) agree with the reference
    to ~1e-7 in the states, the iterative solvers (OSQP, Clarabel) to ~1e-6; with every
    option at once (ν = 1e3, ρ = 1e-3) the problem is flat enough in one direction that
    all of them land up to 1e-5 apart (measured 9.6e-6). The planted bugs of issue 12
    (H ignored, the sign of κ's term) move the states by 3e-3 to 0.3.
    """
    x, ref = references[case]
    mpc = make_mpc(backend, primitives, **_options(case))
    step, _ = mpc.step_from_memory(mpc.initial_memory(), K, x)
    assert step.status is MpcStatus.SOLVED
    np.testing.assert_allclose(step.next_state, ref.next_state, rtol=0, atol=2e-5)
    np.testing.assert_allclose(step.predicted_states, ref.predicted_states, rtol=0, atol=3e-5)
    # λ̃ is unique (ν λ̃² is strictly convex) but acts on the states through B̄ ~ 1e-4 only
    aux_tol = 1e-3 * np.abs(ref.aux).max() + 1e-9
    np.testing.assert_allclose(step.aux, ref.aux, rtol=0, atol=aux_tol)


def test_cases_exercise_their_option(primitives, references):
    """Each case's option changes the reference solution (else its case tests nothing)."""
    _, base = references["default"]
    for case in OPTIONS:
        if case != "default":
            _, ref = references[case]
            moved = np.abs(ref.predicted_states - base.predicted_states).max() > 1e-3
            aux_moved = np.abs(ref.aux - base.aux).max() > 10 * np.abs(base.aux).max()
            assert moved or aux_moved, case
    # the half-window constraint binds inside its interval and not after it
    _, free = references["free"]
    q_free = free.predicted_states[:, 1, 0]
    q = base.predicted_states[:, 1, 0]
    assert q_free[:5].max() > 0.52 + 1e-3
    np.testing.assert_allclose(q[:5].max(), 0.52, atol=1e-9)
    assert q[5:].max() > 0.52


SOFT = {  # q_y <= 0.5 from q_y = 0.512 at 0.5/s: a position limit must be broken for three
    # steps; the fallback is lexicographic for the limits as for the rows (issue 8: before, the
    # quadratic-penalty soft QP, which traded the limit against ν λ̃²)
    "position_limits": [[-np.inf, np.inf], [-np.inf, 0.5]],
    "velocity_limits": [3.0, 0.5],
}


@pytest.mark.parametrize("backend", BACKENDS)
def test_softened_fallback_matches_independent_qp(primitives, state, backend):
    x = np.stack([state.positions[K], state.velocities[K]], axis=-1)
    options = {"dt": 0.01, "horizon": 10, "goal": GOAL, "kappa": 1e-2} | SOFT
    mpc = make_mpc(backend, primitives, **options)
    step, _ = mpc.step_from_memory(mpc.initial_memory(), K, x)
    assert step.status is MpcStatus.FALLBACK_SOFT
    v_star, ref = reference_lexicographic_step(mpc, K, x)
    assert all(b.kind == "position_limit" for b in step.breaches)
    assert sum(b.amount for b in step.breaches) <= v_star + 1e-6
    q_y = step.predicted_states[:, 1, 0]
    assert q_y[0] > 0.5 + 1e-3  # the constraint cannot hold at once ...
    assert q_y[3:9].max() < 0.5 + 1e-4  # ... and holds (to its slack) once it can
    np.testing.assert_allclose(step.next_state, ref.next_state, rtol=0, atol=2e-5)
    np.testing.assert_allclose(step.predicted_states, ref.predicted_states, rtol=0, atol=3e-5)
