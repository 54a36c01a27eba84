"""Each Drake system in isolation (FixValue / Eval / EvalUniquePeriodicDiscreteUpdate)."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_dmp.demonstrations.recordings import DemonstrationSet
from drake_dmp.demonstrations.synthetic import minimum_jerk
from drake_dmp.learning.learn import learn
from drake_dmp.online.mpc import DmpMpc
from drake_dmp.online.obstacles import Polytope
from drake_dmp.online.projector import project, project_qp
from drake_dmp.online.references import ReferenceTable
from drake_dmp.systems import (
    CanonicalSystem,
    ConvexCombinationProjector,
    DmpBank,
    DmpMpcController,
    GeneralizedDmp,
    ObstacleConstraintExtractor,
)

DT = 0.01


@pytest.fixture(scope="module")
def prims():
    """F = 2, D = 3 minimum-jerk primitives (goal at the origin)."""
    starts = [[-1.0, 0.5], [-0.8, 0.9], [-1.1, 0.2]]
    demos = [minimum_jerk(s, [0.0, 0.0], duration=1.0) for s in starts]
    return learn(DemonstrationSet(demos, dof_names=["x", "y"]), 5, progress=False)


@pytest.fixture(scope="module")
def table(prims):
    return ReferenceTable(prims, dt=DT)


def _feedthrough(system, out: str) -> bool:
    port = system.GetOutputPort(out).get_index()
    return any(system.HasDirectFeedthrough(i, port) for i in range(system.num_input_ports()))


# -- CanonicalSystem ----------------------------------------------------------------------------
def test_canonical_phase_rate_and_parameter():
    sys = CanonicalSystem(duration=2.0)
    ctx = sys.CreateDefaultContext()
    assert sys.get_phase_output_port().Eval(ctx)[0] == 0.0
    assert sys.EvalTimeDerivatives(ctx).CopyToVector()[0] == pytest.approx(0.5)
    sys.set_duration(ctx, 4.0)
    assert sys.duration(ctx) == 4.0
    assert sys.EvalTimeDerivatives(ctx).CopyToVector()[0] == pytest.approx(0.25)
    sim = Simulator(sys)
    sys.set_duration(sim.get_mutable_context(), 4.0)
    sim.AdvanceTo(1.0)
    phase = sys.get_phase_output_port().Eval(sim.get_context())[0]
    assert phase == pytest.approx(0.25, abs=1e-12)


def test_canonical_rejects_bad_duration():
    with pytest.raises(ValueError, match="duration must be a positive"):
        CanonicalSystem(duration=0.0)
    sys = CanonicalSystem(duration=1.0)
    with pytest.raises(ValueError, match="duration must be a positive"):
        sys.set_duration(sys.CreateDefaultContext(), -1.0)


# -- DmpBank ------------------------------------------------------------------------------------
def test_bank_windows_match_table(prims, table):
    P = 4
    bank = DmpBank(prims, horizon=P, references=table)
    ctx = bank.CreateDefaultContext()
    k = 37
    bank.get_phase_input_port().FixValue(ctx, [k * DT / table.duration])
    R, u = table.window(k, P)
    np.testing.assert_array_equal(bank.GetOutputPort("reference_window").Eval(ctx), R.ravel())
    np.testing.assert_array_equal(bank.GetOutputPort("forcing_window").Eval(ctx), u.ravel())
    np.testing.assert_array_equal(bank.GetOutputPort("reference_states").Eval(ctx), R[0].ravel())
    np.testing.assert_array_equal(bank.GetOutputPort("forcing").Eval(ctx), u[0].ravel())
    # independent: the forcing values are the primitives' own u(s) at the step midpoint
    np.testing.assert_allclose(u[0], prims.forcing((k + 0.5) * DT / table.duration))


def test_bank_validation(prims):
    with pytest.raises(ValueError, match="horizon must be an integer >= 0"):
        DmpBank(prims, dt=DT, horizon=-1)
    with pytest.raises(ValueError, match="dt must be given"):
        DmpBank(prims)


# -- ConvexCombinationProjector -----------------------------------------------------------------
def test_projector_matches_core_and_clarabel(prims, table):
    F, D = prims.n_dofs, prims.n_demos
    proj = ConvexCombinationProjector(F, D, kappa=1e-6)
    ctx = proj.CreateDefaultContext()
    R = table.states(20)[20]  # (F, D, 2)
    rng = np.random.default_rng(0)
    x = R.mean(axis=1) + 0.3 * rng.normal(size=(F, 2))
    proj.GetInputPort("state").FixValue(ctx, x.ravel())
    proj.GetInputPort("reference_states").FixValue(ctx, R.ravel())
    lam = proj.GetOutputPort("weights").Eval(ctx).reshape(F, D)
    res = proj.GetOutputPort("residual").Eval(ctx).reshape(F, 2)
    assert np.all(lam >= 0)
    np.testing.assert_allclose(lam.sum(axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(lam, project(x, R, kappa=1e-6).weights, atol=1e-12)
    np.testing.assert_allclose(res, x - np.einsum("fd,fdi->fi", lam, R), atol=1e-12)
    ref = project_qp(x, R, kappa=1e-6, backend="clarabel")
    np.testing.assert_allclose(res, ref.residual, atol=1e-6)
    assert proj.solve_ms(ctx) >= 0


def test_projector_validation():
    with pytest.raises(ValueError, match="kappa must be a finite number >= 0"):
        ConvexCombinationProjector(2, 3, kappa=-1.0)
    with pytest.raises(ValueError, match="n_dofs and n_demos must be >= 1"):
        ConvexCombinationProjector(0, 3)


# -- GeneralizedDmp -----------------------------------------------------------------------------
def test_generalized_dmp_update_and_no_feedthrough(prims, table):
    F, D = prims.n_dofs, prims.n_demos
    dmp = GeneralizedDmp(table, goal=[0.5, -0.5])
    for out in ("state", "task_state", "position"):
        assert not _feedthrough(dmp, out)
    ctx = dmp.CreateDefaultContext()
    dmp.set_state(ctx, [0.1, 0.2], [1.0, -1.0])
    x = dmp.get_state(ctx)
    np.testing.assert_allclose(x, [[-0.4, 1.0], [0.7, -1.0]])
    np.testing.assert_allclose(dmp.GetOutputPort("position").Eval(ctx), [0.1, 0.2])
    np.testing.assert_allclose(dmp.GetOutputPort("task_state").Eval(ctx), [0.1, 1.0, 0.2, -1.0])
    lam = np.full((F, D), 1.0 / D)
    u = np.arange(F * D, dtype=float).reshape(F, D)
    aux = np.array([2.0, -3.0])
    dmp.GetInputPort("weights").FixValue(ctx, lam.ravel())
    dmp.GetInputPort("forcing").FixValue(ctx, u.ravel())
    dmp.GetInputPort("auxiliary").FixValue(ctx, aux)
    nxt = dmp.EvalUniquePeriodicDiscreteUpdate(ctx).get_vector().CopyToVector().reshape(F, 2)
    for f in range(F):
        v = u[f] @ lam[f] + aux[f]
        np.testing.assert_allclose(nxt[f], table.A_d @ x[f] + table.B_d * v, atol=1e-14)


def test_generalized_dmp_nonfinite_input_holds_state(prims, table, caplog):
    F, D = prims.n_dofs, prims.n_demos
    dmp = GeneralizedDmp(table)
    sim = Simulator(dmp)
    ctx = sim.get_mutable_context()
    x0 = dmp.get_state(ctx).copy()
    dmp.GetInputPort("weights").FixValue(ctx, np.full(F * D, np.nan))
    dmp.GetInputPort("forcing").FixValue(ctx, np.zeros(F * D))
    sim.AdvanceTo(0.05)
    np.testing.assert_array_equal(dmp.get_state(ctx), x0)
    assert "input port 'weights' is not finite" in caplog.text


def test_generalized_dmp_validation(table):
    with pytest.raises(ValueError, match=r"goal must be a finite array of shape \(2,\)"):
        GeneralizedDmp(table, goal=[0.0])
    dmp = GeneralizedDmp(table)
    with pytest.raises(ValueError, match=r"q must be a finite array of shape \(2,\)"):
        dmp.set_state(dmp.CreateDefaultContext(), [np.nan, 0.0])


# -- DmpMpcController ---------------------------------------------------------------------------
def _controller_context(prims, table, *, n_extra=0, P=5):
    mpc = DmpMpc(prims, dt=DT, horizon=P, references=table, n_extra_constraints=n_extra)
    ctrl = DmpMpcController(mpc)
    ctx = ctrl.CreateDefaultContext()
    R, u = table.window(0, P)
    ctrl.GetInputPort("reference_window").FixValue(ctx, R.ravel())
    ctrl.GetInputPort("forcing_window").FixValue(ctx, u.ravel())
    return mpc, ctrl, ctx


def test_controller_matches_core_step(prims, table):
    F, D, P = prims.n_dofs, prims.n_demos, 5
    _, ctrl, ctx = _controller_context(prims, table, P=P)
    x = np.array([[-0.9, 0.1], [0.6, 0.0]])
    ctrl.GetInputPort("state").FixValue(ctx, x.ravel())
    ref = DmpMpc(prims, dt=DT, horizon=P, references=table).step(0, x)
    np.testing.assert_allclose(
        ctrl.GetOutputPort("weights").Eval(ctx), ref.weights.ravel(), atol=1e-9
    )
    np.testing.assert_allclose(
        ctrl.GetOutputPort("next_state").Eval(ctx), ref.next_state.ravel(), atol=1e-9
    )
    pred = ctrl.GetOutputPort("predicted_states").Eval(ctx).reshape(P + 1, F, 2)
    np.testing.assert_allclose(pred[:P], ref.predicted_states, atol=1e-9)
    np.testing.assert_array_equal(ctrl.GetOutputPort("status").Eval(ctx), [0, 0])
    lam = ctrl.GetOutputPort("weights").Eval(ctx).reshape(F, D)
    np.testing.assert_allclose(lam.sum(axis=1), 1.0, atol=1e-6)
    assert _feedthrough(ctrl, "weights")


def test_controller_invalid_state_gives_status_not_nan(prims, table):
    F = prims.n_dofs
    _, ctrl, ctx = _controller_context(prims, table)
    ctrl.GetInputPort("state").FixValue(ctx, np.full(F * 2, np.nan))
    assert ctrl.GetOutputPort("status").Eval(ctx)[0] == 4
    for out in ("weights", "auxiliary", "next_state", "predicted_states"):
        assert np.all(np.isfinite(ctrl.GetOutputPort(out).Eval(ctx))), out


def test_controller_contradictory_constraints_fall_back(prims, table):
    F, P = prims.n_dofs, 5
    _, ctrl, ctx = _controller_context(prims, table, n_extra=2, P=P)
    x = np.array([[-0.9, 0.0], [0.5, 0.0]])
    ctrl.GetInputPort("state").FixValue(ctx, x.ravel())
    H = np.zeros((P, 2, F))
    E = np.zeros((P, 2))
    H[:, 0] = [1.0, 0.0]  # x <= -1
    E[:, 0] = 1.0
    H[:, 1] = [-1.0, 0.0]  # x >= -0.5
    E[:, 1] = -0.5
    ctrl.GetInputPort("constraints").FixValue(ctx, np.r_[H.ravel(), E.ravel()])
    status = ctrl.GetOutputPort("status").Eval(ctx)
    assert status[0] in (2, 3)
    assert status[1] != 0
    for out in ("weights", "auxiliary", "next_state", "predicted_states"):
        assert np.all(np.isfinite(ctrl.GetOutputPort(out).Eval(ctx))), out


# -- ObstacleConstraintExtractor ----------------------------------------------------------------
def test_extractor_ray_cast_face_and_memory():
    P = 3
    box = Polytope.box([0.0, -1.0], [1.0, 1.0])  # faces [+x, +y, -x, -y]
    ext = ObstacleConstraintExtractor((box,), dt=DT, horizon=P)
    assert not _feedthrough(ext, "constraints")
    ctx = ext.CreateDefaultContext()
    np.testing.assert_array_equal(ext.GetOutputPort("constraints").Eval(ctx), 0.0)
    # every predicted state at x = -0.5 moving in +x: the ray enters through the -x face
    X = np.tile(np.array([[-0.5, 1.0], [0.0, 0.0]]), (P + 1, 1, 1))
    ext.GetInputPort("predicted_states").FixValue(ctx, X.ravel())
    new = ext.EvalUniquePeriodicDiscreteUpdate(ctx)
    ctx.SetDiscreteState(new)
    ctx.SetTime(DT)  # step k = 1: the cast at k = 0 was for step 0 + 1 + P = 4
    c = ext.GetOutputPort("constraints").Eval(ctx)
    H, E = c[: P * 2].reshape(P, 1, 2), c[P * 2 :].reshape(P, 1)
    # window k+1..k+P = 2..4: only step 4 (p = 2) is constrained, by h = +x, e = 0 (x <= 0)
    np.testing.assert_allclose(H[2, 0], [1.0, 0.0])
    np.testing.assert_allclose(E[2, 0], 0.0, atol=1e-15)
    np.testing.assert_array_equal(H[:2], 0.0)
    # moving away: the ray misses, the new step stays free
    X[:, 0, 1] = -1.0
    ext.GetInputPort("predicted_states").FixValue(ctx, X.ravel())
    ctx.SetDiscreteState(ext.EvalUniquePeriodicDiscreteUpdate(ctx))
    ctx.SetTime(2 * DT)
    H = ext.GetOutputPort("constraints").Eval(ctx)[: P * 2].reshape(P, 1, 2)
    np.testing.assert_allclose(H[1, 0], [1.0, 0.0])  # step 4 remembered
    np.testing.assert_array_equal(H[2], 0.0)  # step 5 free


def test_extractor_validation():
    with pytest.raises(ValueError, match="obstacles must hold at least one Polytope"):
        ObstacleConstraintExtractor((), dt=DT, horizon=3)
    box = Polytope.box([0.0, 0.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="horizon must be an integer >= 1"):
        ObstacleConstraintExtractor((box,), dt=DT, horizon=0)
    with pytest.raises(ValueError, match="margin must be a finite number >= 0"):
        ObstacleConstraintExtractor((box,), dt=DT, horizon=3, margin=-1.0)


# -- closed loops build -------------------------------------------------------------------------
def test_closed_loops_build(prims, table):
    builder = DiagramBuilder()
    can = builder.AddSystem(CanonicalSystem(duration=table.duration))
    bank = builder.AddSystem(DmpBank(prims, horizon=0, references=table))
    builder.Connect(can.get_phase_output_port(), bank.get_phase_input_port())
    GeneralizedDmp.AddToBuilder(builder, bank)
    builder.Build()

    P = 4
    builder = DiagramBuilder()
    can = builder.AddSystem(CanonicalSystem(duration=table.duration))
    bank = builder.AddSystem(DmpBank(prims, horizon=P, references=table))
    builder.Connect(can.get_phase_output_port(), bank.get_phase_input_port())
    plant = builder.AddSystem(GeneralizedDmp(table))
    box = Polytope.box([-0.5, 0.2], [-0.3, 0.4])
    ext = builder.AddSystem(ObstacleConstraintExtractor((box,), dt=DT, horizon=P))
    mpc = DmpMpc(prims, dt=DT, horizon=P, references=table, n_extra_constraints=1)
    DmpMpcController.AddToBuilder(builder, mpc, bank, plant, extractor=ext)
    diagram = builder.Build()
    Simulator(diagram).AdvanceTo(3 * DT)
