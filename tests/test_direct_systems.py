"""Direct tests of entry points that were only used indirectly: GeneralizedDmp.set_goal,
CanonicalSystem.set_phase, DmpMpc.step_from_memory and (slow) solve_grasp."""

import numpy as np
import pytest
from planar import GOAL
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_dmp.online.generalization import generalize
from drake_dmp.online.mpc import DmpMpc, MpcMemory
from drake_dmp.online.obstacles import Polytope
from drake_dmp.systems import CanonicalSystem, DmpBank, GeneralizedDmp

DT = 0.01


# -- CanonicalSystem.set_phase -----------------------------------------------------------------
def test_set_phase_then_phase_grows_at_one_over_tau():
    system = CanonicalSystem(duration=2.0)
    simulator = Simulator(system)
    context = simulator.get_mutable_context()
    system.set_phase(context, 0.3)
    assert system.get_phase_output_port().Eval(context)[0] == 0.3
    simulator.AdvanceTo(0.8)
    assert system.get_phase_output_port().Eval(context)[0] == pytest.approx(0.3 + 0.8 / 2.0)
    system.set_phase(context, 1.7)  # past the end: allowed, the phase keeps growing
    simulator.AdvanceTo(1.0)
    assert system.get_phase_output_port().Eval(context)[0] == pytest.approx(1.7 + 0.2 / 2.0)
    fresh = system.CreateDefaultContext()  # another context keeps its own default phase
    assert system.get_phase_output_port().Eval(fresh)[0] == 0.0


@pytest.mark.parametrize("phase", [np.nan, np.inf, -np.inf])
def test_set_phase_rejects_non_finite(phase):
    system = CanonicalSystem(duration=1.0)
    with pytest.raises(ValueError, match="phase must be finite; got"):
        system.set_phase(system.CreateDefaultContext(), phase)


def _dmp_diagram(primitives, **goal):
    builder = DiagramBuilder()
    canonical = builder.AddSystem(CanonicalSystem(duration=primitives.duration))
    bank = builder.AddSystem(DmpBank(primitives, dt=DT))
    builder.Connect(canonical.get_phase_output_port(), bank.get_phase_input_port())
    dmp, _ = GeneralizedDmp.AddToBuilder(builder, bank, **goal)
    return builder.Build(), canonical, dmp


# -- GeneralizedDmp.set_goal -------------------------------------------------------------------
def test_set_goal_moves_the_attractor_like_generalize(primitives):
    """A goal set in the Context: the Drake DS (8) follows ``generalize(goal=...)``."""
    diagram, _, dmp = _dmp_diagram(primitives)
    simulator = Simulator(diagram)
    context = dmp.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    goal = np.array([1.3, 0.6])
    q0 = np.array([0.1, 0.4])
    dmp.set_goal(context, goal)
    np.testing.assert_array_equal(dmp.goal(context), goal)
    dmp.set_state(context, q0)  # after the goal: the state is stored relative to it
    np.testing.assert_allclose(dmp.GetOutputPort("position").Eval(context), q0, atol=1e-15)
    simulator.AdvanceTo(1.5)
    q_end = dmp.GetOutputPort("position").Eval(context)
    ref = generalize(primitives, q0, goal=goal, dt=DT, t_end=1.5)
    np.testing.assert_allclose(q_end, ref.trajectory.positions[-1], atol=1e-9)
    np.testing.assert_allclose(q_end, goal, atol=1e-3)  # it converges to the new goal
    default = _dmp_diagram(primitives)[2]  # the default goal stays the primitives'
    np.testing.assert_array_equal(default.goal(default.CreateDefaultContext()), primitives.goal)


def test_set_goal_mid_motion_moves_the_position_continuously(primitives):
    """A goal changed mid-motion: no jump of the position (before: the whole motion was
    translated by the goal's change at once), and the motion continues as the DS (8) does
    from that state toward the new goal (numpy loop of ``generalized_step``)."""
    from drake_dmp.online.generalization import generalized_step

    diagram, _, dmp = _dmp_diagram(primitives)
    simulator = Simulator(diagram)
    context = dmp.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    q0 = np.array([0.1, 0.4])
    dmp.set_state(context, q0)
    position = dmp.GetOutputPort("position")
    trace = [position.Eval(context).copy()]
    for k in range(1, 41):  # to t = 0.4 s, mid-motion
        simulator.AdvanceTo(k * DT)
        trace.append(position.Eval(context).copy())
    x_switch = dmp.get_state(context).copy()
    q_switch = position.Eval(context).copy()
    new_goal = GOAL + np.array([0.3, -0.25])
    dmp.set_goal(context, new_goal)
    np.testing.assert_allclose(position.Eval(context), q_switch, atol=1e-15)
    np.testing.assert_array_equal(dmp.get_state(context)[:, 1], x_switch[:, 1])
    after = []
    for k in range(41, 151):
        simulator.AdvanceTo(k * DT)
        after.append(position.Eval(context).copy())
    steps = np.abs(np.diff(np.array(trace + after), axis=0)).max(axis=1)
    assert steps[40] <= 1.5 * steps[:40].max()  # the step across the switch is a normal one
    np.testing.assert_allclose(after[-1], new_goal, atol=2e-3)
    table = dmp.references  # the DS (8) in numpy from the same state, new goal
    x = np.column_stack([q_switch - new_goal, x_switch[:, 1]])
    for k in range(40, 150):
        R, u = table.window(k, 0)
        x, _ = generalized_step(x, R[0], u[0], table.A_d, table.B_d)
        np.testing.assert_allclose(x[:, 0] + new_goal, after[k - 40], atol=1e-9)


def test_set_goal_errors(primitives):
    _, _, dmp = _dmp_diagram(primitives)
    context = dmp.CreateDefaultContext()
    with pytest.raises(
        ValueError, match=r"goal must be a finite array of shape \(2,\); got \(3,\)"
    ):
        dmp.set_goal(context, [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match=r"goal must be a finite array of shape \(2,\)"):
        dmp.set_goal(context, [np.nan, 1.0])
    np.testing.assert_array_equal(dmp.goal(context), primitives.goal)  # unchanged by the errors


# -- DmpMpc.step_from_memory -------------------------------------------------------------------
def _x0(primitives, d):
    x0 = primitives.initial_states[:, d].copy()
    x0[:, 0] += GOAL
    return x0


def test_step_from_memory_chain_equals_run(primitives):
    """Threading the memory by hand is :meth:`run` (which uses ``step``), bit for bit."""
    box = Polytope.box([0.45, 0.55], [0.7, 0.8])
    options = {"dt": DT, "horizon": 5, "goal": GOAL, "obstacles": [box]}
    roll = DmpMpc(primitives, **options).run(_x0(primitives, 1), 40)
    mpc = DmpMpc(primitives, **options)
    memory, x = mpc.initial_memory(), _x0(primitives, 1)
    for k in range(40):
        step, memory = mpc.step_from_memory(memory, k, x)
        np.testing.assert_array_equal(step.next_state, roll.steps[k].next_state)
        np.testing.assert_array_equal(step.weights, roll.steps[k].weights)
        x = step.next_state
    assert not memory.first
    assert any(memory.faces[0])  # the obstacle's faces travel in the memory


def test_step_from_memory_is_a_function_of_its_arguments(primitives):
    box = Polytope.box([0.45, 0.55], [0.7, 0.8])
    mpc = DmpMpc(primitives, dt=DT, horizon=5, goal=GOAL, obstacles=[box])
    x = _x0(primitives, 1)
    memory = mpc.initial_memory()
    for k in range(25):  # a memory with a plan and obstacle faces
        step, memory = mpc.step_from_memory(memory, k, x)
        x = step.next_state
    snapshot = (memory.plan, [dict(f) for f in memory.faces], memory.first)
    a, mem_a = mpc.step_from_memory(memory, 25, x)
    other = mpc.step_from_memory(mpc.initial_memory(), 3, _x0(primitives, 4))  # in between
    b, mem_b = mpc.step_from_memory(memory, 25, x)
    assert other[0].next_state.tolist() != a.next_state.tolist()
    np.testing.assert_allclose(a.next_state, b.next_state, atol=1e-12)
    np.testing.assert_allclose(a.plan, b.plan, atol=1e-9)
    assert [dict(f) for f in mem_a.faces] == [dict(f) for f in mem_b.faces]
    # the memory passed in is left as it was
    assert memory.plan is snapshot[0]
    assert [dict(f) for f in memory.faces] == snapshot[1]
    assert memory.first == snapshot[2]
    # and the object's own memory is not touched by step_from_memory
    assert mpc.memory.first
    assert isinstance(mem_a, MpcMemory)


def test_step_from_memory_errors(primitives):
    mpc = DmpMpc(primitives, dt=DT, horizon=5, goal=GOAL)
    memory = mpc.initial_memory()
    with pytest.raises(ValueError, match="k must be a non-negative step index; got -1"):
        mpc.step_from_memory(memory, -1, _x0(primitives, 0))
    with pytest.raises(ValueError, match=r"x must be a finite array of shape \(2, 2\); got \(2,\)"):
        mpc.step_from_memory(memory, 0, np.zeros(2))
    with pytest.raises(ValueError, match="references must have shapes"):
        mpc.step_from_memory(memory, 0, _x0(primitives, 0), references=(np.zeros(3), np.zeros(3)))
