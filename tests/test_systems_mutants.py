"""DmpMpcController: the port contract a sampled mutation run found unchecked.

Every output against the core :class:`~drake_dmp.online.mpc.DmpMpc` step taken by hand
from the memory the system should use; the ``status`` port against the code table of
its documentation (written out here, not read from ``systems.status``); the step index
``round(t / dt)`` from the Context time; non-finite constraint rows and states; a changed
input at a step already updated (solved again from the memory that step started from, not
from the one it left, nor the cached outputs); ``reset``; and the builder's horizon check.
"""

import logging

import numpy as np
import pytest
import test_systems
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_dmp.online.mpc import DmpMpc, StateConstraint
from drake_dmp.online.obstacles import Polytope
from drake_dmp.systems import (
    DmpBank,
    DmpMpcController,
    GeneralizedDmp,
    ObstacleConstraintExtractor,
)

DT, P = 0.01, 5
#: The ``status`` port's codes as the documentation tabulates them (systems/status.py).
STATUS_DOC = {"solved": 0, "fallback_shifted": 1, "fallback_soft": 2,
              "fallback_projector": 3, "blocked": 5}  # fmt: skip
QP_DOC = {"solved": 0, "solved_inaccurate": 1, "infeasible": 2, "max_iter": 3, "failed": 4}
X1 = np.array([[-0.9, 1.0], [0.35, 0.0]])  # left of BOX, moving +x
X2 = np.array([[-0.65, 0.0], [0.1, 1.0]])  # below BOX, moving +y
BOX = Polytope.box([-0.75, 0.25], [-0.55, 0.45])

prims = test_systems.prims  # the F = 2, D = 3 primitives (goal at the origin) and table
table = test_systems.table


def _context(mpc, table, x, *, k=0):
    ctrl = DmpMpcController(mpc)
    ctx = ctrl.CreateDefaultContext()
    R, u = table.window(k, P)
    ctrl.GetInputPort("reference_window").FixValue(ctx, R.ravel())
    ctrl.GetInputPort("forcing_window").FixValue(ctx, u.ravel())
    ctrl.GetInputPort("state").FixValue(ctx, np.asarray(x, float).ravel())
    ctx.SetTime(k * DT)
    return ctrl, ctx


def _outputs(ctrl, ctx):
    names = ("weights", "auxiliary", "next_state", "predicted_states", "status")
    return {name: ctrl.GetOutputPort(name).Eval(ctx).copy() for name in names}


def _expected(step):
    """The outputs of a core MpcStep, flattened as the ports document them."""
    return {
        "weights": step.weights.ravel(),
        "auxiliary": step.aux,
        "next_state": step.next_state.ravel(),
        "predicted_states": np.concatenate([step.predicted_states, step.end_state[None]]).ravel(),
        "status": np.array([STATUS_DOC[step.status.value], QP_DOC[step.qp_status.value]]),
    }


def _assert_outputs(got, want):
    for name, value in want.items():
        np.testing.assert_array_equal(got[name], value, err_msg=name)


def test_every_output_is_the_core_step_with_the_documented_status(prims, table):
    """A constrained step (λ̃ ≠ 0, the plan's end state on the last predicted slot) and a
    softened one (rows that contradict each other)."""
    H = np.zeros((P, 2, 2))
    E = np.zeros((P, 2))
    H[:, 0], E[:, 0] = (-1.0, 0.0), -0.85  # x ≥ -0.85
    softened = H.copy(), E.copy()
    softened[0][:, 1], softened[1][:, 1] = (1.0, 0.0), 0.9  # and x ≤ -0.9
    for (Hc, Ec), status in (((H[:, :1], E[:, :1]), "solved"), (softened, "fallback_soft")):
        C = Hc.shape[1]
        mpc = DmpMpc(prims, dt=DT, horizon=P, references=table, n_extra_constraints=C)
        ctrl, ctx = _context(mpc, table, X1)
        ctrl.GetInputPort("constraints").FixValue(ctx, np.r_[Hc.ravel(), Ec.ravel()])
        step, _ = mpc.step_from_memory(
            mpc.initial_memory(), 0, X1, references=table.window(0, P), extra_constraints=(Hc, Ec)
        )
        assert step.status.value == status
        got = _outputs(ctrl, ctx)
        _assert_outputs(got, _expected(step))
        assert ctrl.step_result(ctx).status is step.status
        assert ctrl.solve_ms(ctx) == ctrl.step_result(ctx).solve_ms >= 0.0
        if status == "solved":
            assert np.abs(got["auxiliary"]).max() > 1e-3  # the row needs λ̃
        else:
            assert got["status"][0] == 2
            assert got["status"][1] in (2, 3, 4)  # the main QP was not solved


def test_the_step_index_is_the_rounded_context_time(prims, table):
    """A row active only for t < 1.5 dt binds the prediction of step 1 at k = 0; at
    t = 2.6 dt (k = 3) and at t = 0 the outputs are the core step of that k."""
    row = StateConstraint(np.array([-1.0, 0.0]), -0.86, t_end=1.5 * DT)  # x ≥ -0.86
    mpc = DmpMpc(prims, dt=DT, horizon=P, references=table, constraints=[row])
    for time, k in ((0.0, 0), (2.6 * DT, 3)):
        ctrl, ctx = _context(mpc, table, X1, k=k)
        ctx.SetTime(time)
        step, _ = mpc.step_from_memory(mpc.initial_memory(), k, X1, references=table.window(k, P))
        _assert_outputs(_outputs(ctrl, ctx), _expected(step))
        np.testing.assert_array_equal(
            ctrl.step_result(ctx).constraint_active, step.constraint_active
        )
    first, _ = mpc.step_from_memory(mpc.initial_memory(), 0, X1, references=table.window(0, P))
    later, _ = mpc.step_from_memory(mpc.initial_memory(), 1, X1, references=table.window(0, P))
    assert first.constraint_active.any()
    assert not later.constraint_active.any()  # so k = 0 and k = 1 differ at t = 0


@pytest.mark.parametrize(
    ("where", "value"),
    [("H", np.nan), ("E", np.inf), ("H", -np.inf)],
    ids=["H-nan", "E-inf", "H-ninf"],
)
def test_a_non_finite_constraint_row_is_ignored(prims, table, caplog, where, value):
    """The row is dropped (a zero row: inactive) with a warning; the other rows hold."""
    mpc = DmpMpc(prims, dt=DT, horizon=P, references=table, n_extra_constraints=2)
    H = np.zeros((P, 2, 2))
    E = np.zeros((P, 2))
    H[:, 0], E[:, 0] = (-1.0, 0.0), -0.85  # x ≥ -0.85
    H[:, 1], E[:, 1] = (1.0, 0.0), 0.9  # x ≤ -0.9 (contradicts row 0 where it is active)
    bad_H, bad_E = H.copy(), E.copy()
    if where == "H":
        bad_H[:, 1, 0] = value
    else:
        bad_E[:, 1] = value
    ctrl, ctx = _context(mpc, table, X1)
    ctrl.GetInputPort("constraints").FixValue(ctx, np.r_[bad_H.ravel(), bad_E.ravel()])
    H[:, 1], E[:, 1] = 0.0, 0.0
    step, _ = mpc.step_from_memory(
        mpc.initial_memory(), 0, X1, references=table.window(0, P), extra_constraints=(H, E)
    )
    with caplog.at_level(logging.WARNING, logger="drake_dmp.systems.mpc_controller"):
        got = _outputs(ctrl, ctx)
    assert step.status.value == "solved"
    _assert_outputs(got, _expected(step))
    assert f"MPC step 0: {P} non-finite constraint rows ignored" in caplog.messages


def test_a_non_finite_state_is_held_with_zeros_for_its_non_finite_entries(prims, table, caplog):
    mpc = DmpMpc(prims, dt=DT, horizon=P, references=table)
    x = np.array([[np.nan, np.inf], [-np.inf, 0.3]])
    ctrl, ctx = _context(mpc, table, x)
    with caplog.at_level(logging.WARNING, logger="drake_dmp.systems.mpc_controller"):
        got = _outputs(ctrl, ctx)
    assert "MPC step 0: non-finite input; holding the state" in caplog.messages
    hold = np.array([0.0, 0.0, 0.0, 0.3])
    np.testing.assert_array_equal(got["next_state"], hold)
    np.testing.assert_array_equal(got["predicted_states"], np.tile(hold, P + 1))
    np.testing.assert_array_equal(got["weights"], np.full(2 * 3, 1.0 / 3))
    np.testing.assert_array_equal(got["auxiliary"], np.zeros(2))
    np.testing.assert_array_equal(got["status"], [4, -1])
    assert ctrl.step_result(ctx) is None
    Simulator(ctrl, ctx).AdvanceTo(0.4 * DT)  # the update at t = 0 keeps the memory
    assert ctrl.memory(ctx).first
    assert ctrl.memory(ctx).plan is None


def test_a_changed_input_after_the_update_is_solved_from_the_memory_the_step_started_from(
    prims, table
):
    """Core obstacle faces are memory: step 0 from X1 stores faces that step 0 from X2, taken
    again after the update at t = 0 wrote its record, must not use (nor X1's outputs)."""
    mpc = DmpMpc(prims, dt=DT, horizon=P, references=table, obstacles=(BOX,))
    refs = table.window(0, P)
    after_x1 = mpc.step_from_memory(mpc.initial_memory(), 0, X1, references=refs)[1]
    fresh = mpc.step_from_memory(mpc.initial_memory(), 0, X2, references=refs)[0]
    stale = mpc.step_from_memory(after_x1, 0, X2, references=refs)[0]
    assert np.abs(fresh.weights - stale.weights).max() > 0.1  # the memory matters here
    ctrl, ctx = _context(mpc, table, X1)
    x1_outputs = _outputs(ctrl, ctx)
    Simulator(ctrl, ctx).AdvanceTo(0.4 * DT)  # the update at t = 0; k is still 0
    assert not ctrl.memory(ctx).first
    _assert_outputs(_outputs(ctrl, ctx), x1_outputs)  # the same inputs: the same outputs
    ctrl.GetInputPort("state").FixValue(ctx, X2.ravel())
    _assert_outputs(_outputs(ctrl, ctx), _expected(fresh))


def test_reset_forgets_the_memory(prims, table):
    mpc = DmpMpc(prims, dt=DT, horizon=P, references=table, obstacles=(BOX,))
    ctrl, ctx = _context(mpc, table, X1)
    Simulator(ctrl, ctx).AdvanceTo(1.4 * DT)  # updates at t = 0 and t = dt
    memory = ctrl.memory(ctx)
    assert memory.plan is not None
    assert memory.faces[0]
    ctrl.reset(ctx)
    assert ctrl.memory(ctx).plan is None
    assert ctrl.memory(ctx).first
    step, _ = mpc.step_from_memory(mpc.initial_memory(), 1, X1, references=table.window(0, P))
    _assert_outputs(_outputs(ctrl, ctx), _expected(step))


def test_the_builder_refuses_a_bank_of_another_horizon(prims, table):
    builder = DiagramBuilder()
    bank = builder.AddSystem(DmpBank(prims, horizon=P + 1, references=table))
    plant = builder.AddSystem(GeneralizedDmp(table))
    mpc = DmpMpc(prims, dt=DT, horizon=P, references=table)
    with pytest.raises(ValueError, match=rf"^bank.horizon must equal mpc.P={P}; got {P + 1}$"):
        DmpMpcController.AddToBuilder(builder, mpc, bank, plant)


# -- ObstacleConstraintExtractor ----------------------------------------------------------------
WALL = Polytope.box([0.0, -1.0], [1.0, 1.0])  # faces [+x, +y, -x, -y]


def _extractor(P=3, obstacle=WALL):
    ext = ObstacleConstraintExtractor((obstacle,), dt=DT, horizon=P)
    return ext, ext.CreateDefaultContext()


def _rows(ext, ctx):
    P = ext.horizon
    c = ext.GetOutputPort("constraints").Eval(ctx)
    return c[: P * 2].reshape(P, 1, 2), c[P * 2 :].reshape(P, 1)


def _toward_the_wall(P):
    """Every predicted state at x = -0.5 moving in +x: each ray enters through the -x face."""
    return np.tile(np.array([[-0.5, 1.0], [0.0, 0.0]]), (P + 1, 1, 1))


def test_extractor_remembers_a_face_for_every_step_of_the_window():
    """P + 1 ring slots: after the updates at k = 0..3 the window 5..7 of k = 4 holds the
    faces cast for steps 5, 6 and 7 (each x ≤ 0: h = +x, e = 0)."""
    P = 3
    ext, ctx = _extractor(P)
    ext.GetInputPort("predicted_states").FixValue(ctx, _toward_the_wall(P).ravel())
    Simulator(ext, ctx).AdvanceTo(3.6 * DT)  # updates at t = 0, dt, 2 dt, 3 dt; k = 4
    H, E = _rows(ext, ctx)
    np.testing.assert_allclose(H[:, 0], np.tile([1.0, 0.0], (P, 1)))
    np.testing.assert_allclose(E, 0.0, atol=1e-15)


def test_extractor_initialised_at_a_later_time_casts_that_window():
    P = 3
    ext, ctx = _extractor(P)
    ext.GetInputPort("predicted_states").FixValue(ctx, _toward_the_wall(P).ravel())
    ctx.SetTime(5 * DT)
    ext.ExecuteInitializationEvents(ctx)
    H, _ = _rows(ext, ctx)  # steps 6..8, cast from the first plan's states
    np.testing.assert_allclose(H[:, 0], np.tile([1.0, 0.0], (P, 1)))


def test_extractor_inside_port_at_the_times_of_the_predicted_states():
    """A wall moving +x at 1 unit/s: (0.015, 0) is inside it at t = dt (its x ≥ 0.01) and
    outside at 2 dt; the prediction X[0] of step k = 0 is for t = dt."""
    P = 3
    moving = Polytope.box([0.0, -1.0], [1.0, 1.0], velocity=[1.0, 0.0])
    assert moving.at_time(DT).contains([0.015, 0.0])
    assert not moving.at_time(2 * DT).contains([0.015, 0.0])
    ext, ctx = _extractor(P, moving)
    X = np.tile(np.array([[-5.0, 0.0], [0.0, 0.0]]), (P + 1, 1, 1))
    ext.GetInputPort("predicted_states").FixValue(ctx, X.ravel())
    update = ext.EvalUniquePeriodicDiscreteUpdate(ctx)
    ctx.SetDiscreteState(update)
    np.testing.assert_array_equal(ext.GetOutputPort("inside").Eval(ctx), [0.0])
    X[0, 0, 0] = 0.015
    ext.GetInputPort("predicted_states").FixValue(ctx, X.ravel())
    ctx.SetDiscreteState(ext.EvalUniquePeriodicDiscreteUpdate(ctx))
    np.testing.assert_array_equal(ext.GetOutputPort("inside").Eval(ctx), [1.0])
    # a non-finite window keeps the memory: the faces and the inside flag
    before = ext.GetOutputPort("constraints").Eval(ctx).copy()
    ext.GetInputPort("predicted_states").FixValue(ctx, np.full(X.size, np.nan))
    ctx.SetDiscreteState(ext.EvalUniquePeriodicDiscreteUpdate(ctx))
    np.testing.assert_array_equal(ext.GetOutputPort("inside").Eval(ctx), [1.0])
    np.testing.assert_array_equal(ext.GetOutputPort("constraints").Eval(ctx), before)
