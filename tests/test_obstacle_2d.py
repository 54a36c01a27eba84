"""Simulator-driven tests of the 2-D diagrams (Fig. 8, 10, 11) and the obstacle CLI."""

import json

import numpy as np
import pytest

from drake_dmp.commands.cli import main
from drake_dmp.diagrams import obstacle_2d as o2
from drake_dmp.online.mpc import StateConstraint
from drake_dmp.online.obstacles import Polytope

T_END = 1.5


@pytest.fixture(scope="module")
def fig8_diagram():
    return o2.build_generalized_diagram(o2.fig8_primitives())


@pytest.fixture(scope="module")
def planar():
    return o2.planar_primitives()


def test_demo_start_reproduces_demo(fig8_diagram):
    """Started at demonstration d's initial state, the DS (8) follows demonstration d."""
    ps = o2.fig8_primitives()
    table = fig8_diagram.bank.references
    K = round(T_END / o2.DT)
    for d in range(ps.n_demos):
        x0 = table.states(0)[0, :, d]  # (F, 2), velocity per second
        run = o2.simulate_generalized(fig8_diagram, x0[:, 0] + ps.goal, x0[:, 1], t_end=T_END)
        ref = table.states(K)[:, :, d, :]
        # exactly the discrete reference of d (λ = e_d at every step) ...
        np.testing.assert_allclose(run.positions, ref[..., 0] + ps.goal, atol=1e-9)
        # ... and the continuous reproduction of the learned DS d within 0.1 % of the extent
        rep = ps.reproduce(d, times=run.times)
        extent = np.ptp(rep.positions)
        assert np.max(np.abs(run.positions - rep.positions)) < 1e-3 * extent


def test_proposition_1_residual_decays_with_A(fig8_diagram):
    """x[k+1] - R[k+1] λ[k] = Ā (x[k] - R[k] λ[k]) along a run started outside the hull."""
    gd = fig8_diagram
    table = gd.bank.references
    from pydrake.systems.analysis import Simulator

    sim = Simulator(gd.diagram)
    root = sim.get_mutable_context()
    gd.dmp.set_state(gd.dmp.GetMyMutableContextFromRoot(root), [1.8], [0.0])
    sim.Initialize()
    pctx = gd.projector.GetMyContextFromRoot(root)
    dctx = gd.dmp.GetMyContextFromRoot(root)
    prev = None
    for k in range(60):
        if k > 0:
            sim.AdvanceTo(k * o2.DT)
        x = gd.dmp.get_state(dctx)
        lam = gd.projector.GetOutputPort("weights").Eval(pctx).reshape(1, -1)
        R = table.states(k)[k]
        if prev is not None:
            x_prev, lam_prev, R_prev = prev
            lhs = x - np.einsum("fd,fdi->fi", lam_prev, R)
            rhs = (x_prev - np.einsum("fd,fdi->fi", lam_prev, R_prev)) @ table.A_d.T
            np.testing.assert_allclose(lhs, rhs, atol=1e-12)
        prev = (x, lam, R)


def test_fig8_all_runs_converge():
    result = o2.run_fig8()
    assert len(result.runs) >= 12
    assert sum(bool(r.pushes) for r in result.runs) == 3
    for r in result.runs:
        assert np.all(np.isfinite(r.positions))
        assert abs(r.positions[-1, 0] - result.goal[0]) < 0.01 * result.extent, r.label


def test_mpc_without_constraints_equals_projector_ds(planar):
    """The paper's claim: with no active constraint the MPC gives the motion of DS (8).

    Checked where (10) has a unique solution: the extreme demonstrations' starts (λ = e_d)
    and a start outside the hull. (At t = 0 the references are all at rest, the hull is
    almost a segment and an interior start has many optimal λ, told apart only by the
    κ = 1e-6 term, below the QP tolerance: there the two motions can differ.)
    """
    md = o2.build_mpc_diagram(planar, horizon=5)
    gd = o2.build_generalized_diagram(planar)
    x0 = gd.bank.references.states(0)[0]  # (F, D, 2), shifted positions
    starts = [  # (q0 in task units, qd0)
        (x0[:, 0, 0] + planar.goal, x0[:, 0, 1]),
        (x0[:, -1, 0] + planar.goal, x0[:, -1, 1]),
        (np.array([-0.1, 1.1]), np.zeros(2)),
    ]
    for q0, qd0 in starts:
        run_mpc, _ = o2.simulate_mpc(md, q0, qd0, t_end=1.2)
        run_ds = o2.simulate_generalized(gd, q0, qd0, t_end=1.2)
        assert np.all(run_mpc.status == 0)
        # the QP solver's accuracy (< 0.01 % of the extent), not a modelling difference
        np.testing.assert_allclose(run_mpc.positions, run_ds.positions, atol=1e-4)


def test_fig10_constraint_holds_every_step():
    result = o2.run_fig10(starts=o2.FIG10_STARTS[:1])
    run = result.runs[0]
    c = o2.FIG10_CONSTRAINT
    active = run.times < c.t_end - 1e-9
    g = run.positions[active] @ c.normal + c.offset
    assert np.max(g) <= 1e-6  # every step while the constraint is active
    assert np.max(run.violation) <= 1e-6
    assert np.max(g) > -1e-3  # and it is active (the motion rests on it)
    assert np.linalg.norm(run.positions[-1] - result.goal) < 0.01 * result.extent
    data = o2.summary(result)
    assert data["runs"][0]["max_constraint_violation"] <= 1e-6


def test_fig11_no_penetration_and_convergence():
    result = o2.run_fig11()
    assert len(result.runs) >= 8
    for r in result.runs:
        assert np.min(r.signed_distance) >= 0.0, r.label
        assert np.linalg.norm(r.positions[-1] - result.goal) < 0.01 * result.extent, r.label
    # some runs really touch the obstacle (the constraints were needed)
    assert min(np.min(r.signed_distance) for r in result.runs) < 1e-3


@pytest.mark.parametrize("paper_extractor", [True, False])
def test_fault_start_inside_obstacle_reports_status_no_nan(planar, paper_extractor):
    """Start inside: the controller pushes the state out, no NaN (the extractor flags it)."""
    from pydrake.systems.analysis import Simulator

    obstacle = Polytope.from_vertices_2d(o2.FIG11_OBSTACLE_VERTICES)
    md = o2.build_mpc_diagram(
        planar, horizon=5, obstacles=(obstacle,), paper_extractor=paper_extractor
    )
    assert (md.extractor is not None) == paper_extractor
    if paper_extractor:
        sim = Simulator(md.diagram)
        root = sim.get_mutable_context()
        md.dmp.set_state(md.dmp.GetMyMutableContextFromRoot(root), [-0.46, 0.33])  # inside
        sim.Initialize()
        ectx = md.extractor.GetMyContextFromRoot(root)
        assert md.extractor.GetOutputPort("inside").Eval(ectx)[0] == 1.0
        sim.AdvanceTo(0.3)
        assert md.extractor.GetOutputPort("inside").Eval(ectx)[0] == 0.0
    run, _ = o2.simulate_mpc(md, [-0.46, 0.33], t_end=0.3)
    assert obstacle.signed_distance(run.positions[0]) < 0
    assert np.all(obstacle.signed_distance(run.positions[2:]) > 0)  # out after 2 steps
    assert np.all(np.isfinite(run.positions))
    assert np.all(np.isfinite(run.velocities))


def test_fault_contradictory_constraints_report_status_no_nan(planar):
    cons = (
        StateConstraint(normal=[1.0, 0.0], offset=0.8),  # x <= -0.8
        StateConstraint(normal=[-1.0, 0.0], offset=-0.6),  # x >= -0.6
    )
    md = o2.build_mpc_diagram(planar, horizon=5, constraints=cons)
    run, _ = o2.simulate_mpc(md, [-0.9, 0.5], t_end=0.2)
    assert np.all(run.status[:-1] != 0)
    assert np.all(np.isfinite(run.positions))


def test_cli_writes_png_and_json(tmp_path):
    png, js = tmp_path / "fig8.png", tmp_path / "fig8.json"
    assert main(["obstacle", "--scenario", "fig8", "--png", str(png), "--json", str(js)]) == 0
    assert png.stat().st_size > 10_000
    data = json.loads(js.read_text())
    assert data["scenario"] == "fig8"
    run = data["runs"][0]
    for key in ("start", "min_signed_distance", "final_goal_distance", "max_constraint_violation"):
        assert key in run
    assert set(run["solve_ms"]) == {"median", "p95"}


def test_run_scenario_rejects_unknown_name():
    with pytest.raises(ValueError, match="scenario must be one of"):
        o2.run_scenario("fig9")


def _interleaved(md, starts, t_end):
    """Positions and statuses of one Simulator per start on ``md``, stepped in turns."""
    from pydrake.systems.analysis import Simulator

    sims = []
    for q0 in starts:
        sim = Simulator(md.diagram)
        md.dmp.set_state(md.dmp.GetMyMutableContextFromRoot(sim.get_mutable_context()), q0)
        sim.Initialize()
        sims.append(sim)
    K = round(t_end / o2.DT)
    out = [([], []) for _ in sims]
    for k in range(K + 1):
        for sim, (q, st) in zip(sims, out, strict=True):
            if k > 0:
                sim.AdvanceTo(k * o2.DT)
            root = sim.get_context()
            x = md.dmp.get_state(md.dmp.GetMyContextFromRoot(root))
            q.append(x[:, 0] + md.mpc.goal)
            st.append(md.controller.GetOutputPort("status").Eval(
                md.controller.GetMyContextFromRoot(root))[0])  # fmt: skip
    return [(np.array(q), np.array(st)) for q, st in out]


@pytest.mark.parametrize("case", ["inside_obstacle", "transient_contradiction"])
def test_two_simulators_on_one_diagram_match_fresh_runs(planar, case):
    """The controller's memory is Context state: interleaved Simulators = fresh diagrams."""
    if case == "inside_obstacle":
        obstacle = Polytope.from_vertices_2d(o2.FIG11_OBSTACLE_VERTICES)
        starts = ([-0.46, 0.33], o2.fig11_starts()[4])  # inside; one that touches it

        def build():
            return o2.build_mpc_diagram(planar, horizon=5, obstacles=(obstacle,), margin=1e-4)
    else:  # x <= -0.8 and x >= -0.6 for 0.05 <= t < 0.15: shifted, then softened plans
        cons = (
            StateConstraint(normal=[1.0, 0.0], offset=0.8, t_start=0.05, t_end=0.15),
            StateConstraint(normal=[-1.0, 0.0], offset=-0.6, t_start=0.05, t_end=0.15),
        )
        starts = ([-0.9, 0.5], [-0.5, 0.9])

        def build():
            return o2.build_mpc_diagram(planar, horizon=5, constraints=cons)

    t_end = 0.4
    shared = build()
    both = _interleaved(shared, starts, t_end)
    again = _interleaved(shared, starts[::-1], t_end)[::-1]  # same diagram, reused
    for i, q0 in enumerate(starts):
        fresh, _ = o2.simulate_mpc(build(), q0, t_end=t_end)
        assert np.any(fresh.status != 0) or case == "inside_obstacle" or i == 1
        for q, st in (both[i], again[i]):
            np.testing.assert_allclose(q, fresh.positions, rtol=0, atol=1e-12)
            np.testing.assert_array_equal(st, fresh.status)


def test_start_inside_obstacle_with_velocity_limits_exits_at_the_limit(planar):
    """Softened steps keep velocity limits hard: out through the face at <= 2/s, no fling."""
    obstacle = Polytope.from_vertices_2d(o2.FIG11_OBSTACLE_VERTICES)
    md = o2.build_mpc_diagram(
        planar, horizon=5, obstacles=(obstacle,), margin=1e-4, velocity_limits=[2.0, 2.0]
    )
    run, _ = o2.simulate_mpc(md, [-0.46, 0.33], t_end=1.5)
    assert run.status[0] == 2  # softened
    assert np.all(np.abs(run.velocities) <= 2.0 + 1e-6)
    assert np.all(obstacle.signed_distance(run.positions[10:]) >= 0)
    assert np.linalg.norm(run.positions[-1] - planar.goal) < 1e-2
