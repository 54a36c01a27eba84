"""A solved step's outputs: the compiled pass (with the SOLVED check) against the numpy path."""

import numpy as np
import pytest
from test_plan_check import D, F, P, _plan, _spec

from drake_dmp.compiled import numba_enabled
from drake_dmp.online.mpc.checks import clip_weights, plan_worst_numpy
from drake_dmp.online.mpc.step_outputs import step_outputs, step_outputs_numpy

pytestmark = pytest.mark.skipif(not numba_enabled(), reason="numba off: the numpy path only")


@pytest.mark.parametrize("with_limits", [False, True])
def test_compiled_outputs_equal_numpy_outputs(with_limits):
    spec = _spec(with_limits)
    rng = np.random.default_rng(5)
    for scale in (0.0, 1e-13, 1e-3):
        Hc, Ec, act, G, X = _plan(rng, scale)
        xs = rng.normal(0.0, 1.0, (F, 2))
        u = rng.normal(0.0, 5.0, (P + 1, F, D))
        u.setflags(write=False)  # as the reference table's windows
        out, worst, low = step_outputs(spec, xs, u, Hc, Ec, act, G, X)
        ref = step_outputs_numpy(spec, xs, u, G, X)
        for name, a, b in zip(out._fields, out, ref, strict=True):
            if name in ("next_state", "end_state"):  # a BLAS product in numpy: to rounding
                np.testing.assert_allclose(a, b, rtol=1e-14, atol=1e-14, err_msg=name)
            else:  # copies and sums in the same order
                np.testing.assert_array_equal(a, b, err_msg=name)
        assert worst == pytest.approx(plan_worst_numpy(spec, Hc, Ec, act, G, X), rel=1e-12)
        assert low == G[..., :D].min()
        assert (clip_weights(G, D) is G) == (low >= -1e-12)


def test_nan_plan_is_never_solved():
    spec = _spec(True)
    Hc, Ec, act, G, X = _plan(np.random.default_rng(6), 0.0)
    G[1, 2, 0] = np.nan
    u = np.ones((P + 1, F, D))
    _out, worst, _low = step_outputs(spec, np.zeros((F, 2)), u, Hc, Ec, act, G, X)
    assert worst == np.inf
