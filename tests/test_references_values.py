"""ReferenceTable details that mutation testing found untested: phases, the growth of the
table, read-only arrays, goals and durations of the helpers."""

import numpy as np
import pytest

from drake_dmp import learn
from drake_dmp.demonstrations.synthetic import minimum_jerk_set
from drake_dmp.online.references import ReferenceTable, reference_window

STARTS = np.array([[0.0, 0.0], [0.2, 0.5], [0.5, 0.1]])
GOAL = np.array([1.0, 1.0])


@pytest.fixture(scope="module")
def primitives():
    return learn(minimum_jerk_set(STARTS, GOAL, duration=1.0), 5, optimize_basis=False)


def test_phases_are_k_dt_over_tau(primitives):
    table = ReferenceTable(primitives, dt=0.01, duration=2.0)
    assert table.phase(50) == pytest.approx(0.25, rel=1e-15)
    np.testing.assert_allclose(table.phase(np.array([0, 1, 200])), [0.0, 0.005, 1.0], rtol=1e-15)
    assert table.input_phases(50) == pytest.approx(50.5 * 0.01 / 2.0, rel=1e-15)  # midpoint
    start = ReferenceTable(primitives, dt=0.01, duration=2.0, input_phase="start")
    assert start.input_phases(50) == pytest.approx(0.25, rel=1e-15)
    np.testing.assert_allclose(table.forcing_at(7), primitives.forcing(7.5 * 0.005))


def test_growth_matches_a_table_built_long(primitives):
    long = ReferenceTable(primitives, dt=0.01, t_end=3.0)
    grown = ReferenceTable(primitives, dt=0.01, t_end=0.05)
    n0 = grown.n_steps
    for k in (n0 - 1, n0, n0 + 1, 3 * n0 + 7, 290):  # at, just past and far past the end
        np.testing.assert_array_equal(grown.states(k), long.states(k))
        np.testing.assert_array_equal(grown.inputs(k), long.inputs(k))
        assert grown.states(k).shape[0] == k + 1
        assert grown.inputs(k).shape[0] == k + 1
        assert grown.n_steps >= k + 1
    assert grown.inputs().shape[0] == grown.n_steps
    assert grown.states().shape[0] == grown.n_steps + 1


def test_arrays_are_read_only(primitives):
    table = ReferenceTable(primitives, dt=0.01, t_end=0.05)
    table.window(40, 10)  # grown beyond its first size
    R, u = table.window(40, 10)
    for a in (R, u, table.states(), table.inputs()):
        with pytest.raises(ValueError, match="read-only"):
            a[0] = 0.0


def test_reference_trajectory_goal_and_names(primitives):
    table = ReferenceTable(primitives, dt=0.01)
    goal = np.array([2.0, -1.0])
    shifted = table.reference_trajectory(1, 20, goal=goal)
    default = table.reference_trajectory(1, 20)
    np.testing.assert_allclose(
        shifted.positions - default.positions, np.tile(goal - primitives.goal, (21, 1))
    )
    np.testing.assert_allclose(shifted.positions, table.states(20)[:, :, 1, 0] + goal)
    assert shifted.dof_names == primitives.dof_names
    np.testing.assert_allclose(shifted.times, np.arange(21) * 0.01)


def test_reference_window_uses_its_duration(primitives):
    R, u = reference_window(primitives, 30, 5, dt=0.01, duration=1.7)
    R_ref, u_ref = ReferenceTable(primitives, dt=0.01, duration=1.7).window(30, 5)
    np.testing.assert_array_equal(R, R_ref)
    np.testing.assert_array_equal(u, u_ref)
    R_default, _ = reference_window(primitives, 30, 5, dt=0.01)
    assert np.abs(R_default - R).max() > 1e-3


@pytest.mark.parametrize("duration", [0.0, -1.0])
def test_duration_must_be_positive(primitives, duration):
    with pytest.raises(ValueError, match="duration must be a positive number of seconds"):
        ReferenceTable(primitives, dt=0.01, duration=duration)


def test_discrete_dynamics_are_read_only(primitives):
    table = ReferenceTable(primitives, dt=0.01)
    for a in (table.A_d, table.B_d):
        with pytest.raises(ValueError, match="read-only"):
            a[0] = 0.0


def test_default_window_is_one_step_and_stored_states_match_n_steps(primitives):
    table = ReferenceTable(primitives, dt=0.01)
    R, u = table.window(3)
    assert R.shape == (1, 2, 3, 2)
    assert u.shape == (1, 2, 3)
    np.testing.assert_array_equal(R[0], table.states(3)[3])
    assert table.states().shape[0] == table.n_steps + 1
    assert table.inputs().shape[0] == table.n_steps


@pytest.mark.parametrize(
    ("call", "kind", "match"),
    [
        (lambda t: t.window(2.5, 3), ValueError, r"k must be an integer; got 2\.5"),
        (lambda t: t.window("3", 3), TypeError, r"k must be an integer; got str"),
        (lambda t: t.window(2, 1.5), ValueError, r"horizon must be an integer; got 1\.5"),
        (lambda t: t.states(-1), ValueError, r"k_end must be a non-negative step index; got -1"),
        (lambda t: t.inputs("5"), TypeError, r"k_end must be an integer; got str"),
        (lambda t: t.reference_trajectory(3, 10), ValueError, r"d must be in \[0, 3\); got 3"),
        (lambda t: t.reference_trajectory(-1, 10), ValueError, r"d must be an integer >= 0"),
        (lambda t: t.reference_trajectory(0, 10, goal=[1j, 0.0]), TypeError, r"goal must be an"),
        (lambda t: t.reference_trajectory(0, 10, goal=[0.0] * 3), ValueError, r"goal must have"),
    ],
)  # fmt: skip
def test_index_and_goal_errors(primitives, call, kind, match):
    """Before: window(2.5) truncated to step 2, window('3') parsed, d = -1 gave the last one."""
    with pytest.raises(kind, match=match):
        call(ReferenceTable(primitives, dt=0.01))


@pytest.mark.parametrize(
    ("kwargs", "kind", "match"),
    [
        ({"primitives": "p"}, TypeError, r"primitives must be a PrimitiveSet; got str"),
        ({"duration": "1"}, TypeError, r"duration must be a finite number \(seconds\); got str"),
    ],
)
def test_constructor_names_the_argument(primitives, kwargs, kind, match):
    with pytest.raises(kind, match=match):
        ReferenceTable(**{"primitives": primitives, "dt": 0.01, **kwargs})
