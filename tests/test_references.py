"""Tests for drake_dmp.online.references: ZOH reference tables of learned primitives."""

import numpy as np
import pytest

from drake_dmp import learn
from drake_dmp.demonstrations.synthetic import minimum_jerk_set
from drake_dmp.model.dynamics import system_matrices, zoh
from drake_dmp.online.references import ReferenceTable, reference_window

STARTS = np.array([[0.0, 0.0], [0.2, 0.5], [0.5, 0.1], [-0.2, 0.3], [0.3, -0.2], [0.1, 0.6]])


@pytest.fixture(scope="module")
def primitives():
    demos = minimum_jerk_set(STARTS, [1.0, 1.0], duration=1.0)
    return learn(demos, 5, optimize_basis=False)


def test_window_shapes_and_recursion(primitives):
    table = ReferenceTable(primitives, dt=0.01, duration=1.3)
    R, u = table.window(7, 10)
    assert R.shape == (11, 2, 6, 2)
    assert u.shape == (11, 2, 6)
    A, B = system_matrices(primitives.config, 1.3)
    Ad, Bd = zoh(A, B, 0.01)
    nxt = R[:-1] @ Ad.T + u[:-1, ..., None] * Bd
    np.testing.assert_allclose(nxt, R[1:], rtol=0, atol=1e-14)
    np.testing.assert_allclose(u[0], primitives.forcing((7.5) * 0.01 / 1.3))


def test_initial_states_in_real_time(primitives):
    table = ReferenceTable(primitives, dt=0.01, duration=2.0)
    R, _ = table.window(0, 0)
    np.testing.assert_allclose(R[0, ..., 0], primitives.initial_states[..., 0])
    np.testing.assert_allclose(R[0, ..., 1], primitives.initial_states[..., 1] / 2.0)


@pytest.mark.parametrize("tau", [1.0, 2.5])
def test_matches_continuous_reproduction(primitives, tau):
    """Midpoint-held forcing reproduces the accurate continuous integration closely."""
    dt = 0.01
    table = ReferenceTable(primitives, dt=dt, duration=tau)
    k_end = round(1.2 * tau / dt)
    for d in range(primitives.n_demos):
        ref = table.reference_trajectory(d, k_end, goal=primitives.goals[d])
        # reproduce() runs at the demonstration's own duration (1 s): rescale time
        rep = primitives.reproduce(d, times=ref.times / tau)
        np.testing.assert_allclose(ref.positions, rep.positions, atol=1e-4)
        np.testing.assert_allclose(
            ref.velocities * tau, rep.velocities, atol=5e-3
        )  # 0.3 % of the peak


def test_extends_beyond_end_and_stays_settled(primitives):
    table = ReferenceTable(primitives, dt=0.01, t_end=0.5)
    assert table.n_steps == 51  # inputs for steps 0 .. 50
    R, u = table.window(400, 5)
    assert table.n_steps >= 406
    assert np.abs(R).max() < 1e-6
    assert np.abs(u).max() < 1e-6
    R2, _ = reference_window(primitives, 400, 5, dt=0.01)
    np.testing.assert_allclose(R, R2, atol=1e-15)


def _recurrence(table, k_end):
    """States 0 .. k_end and inputs 0 .. k_end - 1 by the plain recurrence (no table)."""
    x, u = [table.window(0, 0)[0][0]], []
    for j in range(k_end):
        u.append(table.forcing_at(j))
        x.append(x[-1] @ table.A_d.T + u[-1][..., None] * table.B_d)
    return np.array(x), np.array(u)


@pytest.mark.parametrize(("dt", "tau"), [(0.01, 1.0), (0.02, 0.5)])
def test_at_rest_the_table_stops_growing_and_stays_exact(primitives, dt, tau):
    """A controller that runs on (any k) gets the exact references in bounded memory.

    Before: every window beyond the table grew it by doubling, so step 4e6 of a 1 s motion
    at 100 Hz held 1.3 GB and stalled for 37 s; step 1e15 could not be served at all.
    """
    table = ReferenceTable(primitives, dt=dt, duration=tau)
    R, u = table.window(10**15, 4)  # far beyond the motion: served from the rest
    rest = table.rest_step
    assert rest is not None
    assert table.n_steps <= 2 * rest + 2  # stopped near the rest
    n_stored = table.n_steps
    X, U = _recurrence(table, rest + 50)
    np.testing.assert_array_equal(R, np.broadcast_to(X[rest], R.shape))
    assert not np.any(u)
    # windows across the end of the table equal the recurrence bit for bit
    for k in (rest - 3, n_stored - 2, n_stored + 7):
        Rk, uk = table.window(k, 6)
        for i in range(7):
            j = k + i
            np.testing.assert_array_equal(Rk[i], X[min(j, rest + 50)])
            np.testing.assert_array_equal(uk[i], U[min(j, rest + 49)])
        assert not Rk.flags.writeable
        assert not uk.flags.writeable
    assert table.states(n_stored + 10).shape[0] == n_stored + 11
    assert table.inputs(n_stored + 10).shape[0] == n_stored + 11
    assert table.n_steps == n_stored  # nothing more was stored


def test_a_step_long_after_the_motion_is_served_from_the_rest(primitives):
    from drake_dmp.online.mpc import DmpMpc, MpcStatus

    mpc = DmpMpc(primitives, dt=0.01, horizon=5)
    x = np.array([[0.9, 0.1], [1.05, -0.2]])  # near the goal
    step = mpc.step(10**12, x)
    assert step.status is MpcStatus.SOLVED
    rest = mpc.references.rest_step
    assert mpc.references.n_steps <= 2 * rest + 2
    # the same step as at the first step of the rest, computed from the stored table
    fresh = DmpMpc(primitives, dt=0.01, horizon=5)
    same = fresh.step(rest, x)
    np.testing.assert_array_equal(step.next_state, same.next_state)
    np.testing.assert_array_equal(step.weights, same.weights)


def test_start_sampling_option(primitives):
    table = ReferenceTable(primitives, dt=0.02, input_phase="start")
    np.testing.assert_allclose(
        table.inputs(3)[3], primitives.forcing(3 * 0.02 / primitives.duration)
    )


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"dt": 0.0}, "dt must be a positive"),
        ({"dt": 0.01, "duration": -1.0}, "duration must be a positive"),
        ({"dt": 0.01, "input_phase": "end"}, "input_phase must be"),
    ],
)
def test_errors(primitives, kwargs, match):
    with pytest.raises(ValueError, match=match):
        ReferenceTable(primitives, **kwargs)


def test_window_errors(primitives):
    table = ReferenceTable(primitives, dt=0.01)
    with pytest.raises(ValueError, match="k must be a non-negative"):
        table.window(-1, 3)
    with pytest.raises(ValueError, match="horizon must be >= 0"):
        table.window(0, -3)
