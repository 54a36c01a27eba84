"""The SOLVED check's largest violation: compiled loop, numpy path and plan_breaches agree."""

import dataclasses

import numpy as np
import pytest

from drake_dmp.compiled import compiled, numba_enabled
from drake_dmp.online.mpc.checks import plan_breaches, plan_worst, plan_worst_numpy
from drake_dmp.online.mpc.plan_loops import plan_worst_loops
from drake_dmp.online.mpc.types import MpcSpec

F, D, P, C = 3, 4, 5, 2


def _spec(with_limits: bool) -> MpcSpec:
    lim = np.array([[-1.0, 1.0], [-np.inf, 0.5], [-0.2, np.inf]]) if with_limits else None
    vel = np.array([[-2.0, 2.0]] * F) if with_limits else None
    return MpcSpec(
        F=F, D=D, P=P, C=C, H=np.eye(2), kappa=0.0, nu=1e4, smoothing=0.0,
        soft_penalty=1e6, goal=np.array([0.1, -0.2, 0.3]), position_limits=lim,
        velocity_limits=vel, A_d=np.eye(2), B_d=np.array([0.0, 1.0]),
    )  # fmt: skip


def _plan(rng, scale):
    lam = rng.uniform(0.0, 1.0, (F, P + 1, D))
    lam /= lam.sum(-1, keepdims=True)
    lam += rng.normal(0.0, scale, lam.shape)  # off the simplex by ~scale
    G = np.concatenate([lam, rng.normal(0.0, 10.0, (F, P + 1, 1))], axis=-1)
    X = rng.normal(0.0, 0.7, (F, P, 2))
    Hc = rng.normal(0.0, 1.0, (P, C, F))
    Hc[:, 1, 1:] = 0.0  # a single-DoF row
    Ec = rng.normal(0.0, 1.0, (P, C))
    act = rng.uniform(size=(P, C)) < 0.6
    return Hc, Ec, act, G, X


@pytest.mark.parametrize("with_limits", [False, True])
def test_worst_equals_plan_breaches(with_limits):
    spec = _spec(with_limits)
    rng = np.random.default_rng(3)
    for scale in (0.0, 1e-9, 1e-3):
        for _ in range(20):
            Hc, Ec, act, G, X = _plan(rng, scale)
            ref = plan_breaches(spec, 0, Hc, Ec, act, G, X)[0]
            assert plan_worst_numpy(spec, Hc, Ec, act, G, X) == ref
            assert plan_worst(spec, Hc, Ec, act, G, X) == pytest.approx(ref, rel=1e-12, abs=1e-15)


@pytest.mark.skipif(not numba_enabled(), reason="numba off: the numpy path only")
def test_compiled_loop_is_used_and_agrees_without_rows():
    assert compiled(plan_worst_loops) is not None
    spec = _spec(True)
    Hc, Ec, act, G, X = _plan(np.random.default_rng(4), 1e-3)
    act[:] = False
    ref = plan_breaches(spec, 0, Hc, Ec, act, G, X)[0]
    assert plan_worst(spec, Hc, Ec, act, G, X) == pytest.approx(ref, rel=1e-12)


@pytest.mark.parametrize("where", ["weights", "aux", "position", "velocity"])
def test_a_nan_is_an_infinite_violation(where):
    spec = _spec(False)
    Hc, Ec, act, G, X = _plan(np.random.default_rng(5), 0.0)
    act[:] = False  # no row reads the states: only the NaN check can see them
    if where == "weights":
        G[1, 2, 0] = np.nan
    elif where == "aux":
        G[0, 1, D] = np.nan
    else:
        X[2, 3, 0 if where == "position" else 1] = np.nan
    assert plan_worst(spec, Hc, Ec, act, G, X) == np.inf
    assert plan_worst_numpy(spec, Hc, Ec, act, G, X) == np.inf


def test_infinite_limits_are_absent():
    spec = dataclasses.replace(_spec(True), velocity_limits=None)
    Hc, Ec, act, G, X = _plan(np.random.default_rng(6), 0.0)
    act[:] = False
    X[1, :, 0] = -50.0  # far below DoF 1's absent lower limit (-inf), within its upper one
    X[0, :, 0] = 0.0
    X[2, :, 0] = 0.0
    worst = plan_worst(spec, Hc, Ec, act, G, X)
    assert worst == pytest.approx(plan_breaches(spec, 0, Hc, Ec, act, G, X)[0], abs=1e-15)
    assert worst < 1e-12
