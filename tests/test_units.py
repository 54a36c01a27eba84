"""Learning, the projector QP (10) and the implicit DS (8) do not depend on the units.

(10) is ``‖x - Rλ‖²_H + κ lᵀλ``: with x, R scaled by s and κ by s the objective is s² times
the old one, so the weights are the same. Before, the degeneracy threshold of the support
enumeration was floored at 1 (absolute): data at the micrometre scale had weights 0.34 off.
Reference: the unscaled problem, and Clarabel (``project_qp``) on the scaled one.
"""

import numpy as np
import pytest

from drake_dmp import DemonstrationSet, generalize, learn
from drake_dmp.demonstrations.lasa import load_lasa
from drake_dmp.online.projector import DEFAULT_KAPPA, project, project_numpy, project_qp


def _problems(n, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        size = rng.uniform(0.01, 40.0)
        yield rng.normal(size=(2, 2)) * size, rng.normal(size=(2, 6, 2)) * size


@pytest.mark.parametrize("scale", [1e-12, 1e-6, 1e-3, 1e3, 1e9])
@pytest.mark.parametrize("solver", [project, project_numpy])
def test_weights_do_not_depend_on_the_units(scale, solver):
    for x, R in _problems(300):
        base = solver(x, R, kappa=DEFAULT_KAPPA).weights
        scaled = solver(scale * x, scale * R, kappa=DEFAULT_KAPPA * scale)
        np.testing.assert_allclose(scaled.weights, base, rtol=0, atol=1e-9)


def test_small_scale_weights_are_clarabels_optimum():
    """At the micrometre scale the enumeration's objective is no worse than Clarabel's."""
    for x, R in _problems(40, seed=1):
        x, R = 1e-6 * x, 1e-6 * R
        mine = project(x, R, kappa=1e-12)
        ref = project_qp(x, R, kappa=1e-12)
        scale = max(float(np.abs(ref.objective).max()), 1e-30)
        assert np.all(mine.objective <= ref.objective + 1e-7 * scale)


def test_a_scaled_motion_generalises_as_the_original():
    """LASA's Sshape scaled by 1e-6 (before: 0.17 of 43 units off at the end) and by 1e3."""
    demos = load_lasa("Sshape")
    out = {}
    for s in (1.0, 1e-6, 1e3):
        scaled = DemonstrationSet.from_arrays(
            [d.times for d in demos.demonstrations],
            [s * d.positions for d in demos.demonstrations],
            ends_at_rest=False,
        )
        prims = learn(scaled, n_basis=5)
        res = generalize(prims, s * np.array([-30.0, 10.0]), kappa=DEFAULT_KAPPA * s)
        out[s] = res.trajectory.positions / s
    extent = np.abs(out[1.0]).max()
    for s in (1e-6, 1e3):  # learning agrees to ~2e-9 relative across the scales
        np.testing.assert_allclose(out[s], out[1.0], rtol=0, atol=1e-6 * extent)


def _scaled_lasa(s):
    demos = load_lasa("Sshape")
    return DemonstrationSet.from_arrays(
        [d.times for d in demos.demonstrations],
        [s * d.positions for d in demos.demonstrations],
        ends_at_rest=False,
    )


@pytest.mark.parametrize("scale", [1e-20, 1e-12, 1e12])
def test_learning_does_not_depend_on_the_units(scale):
    """Before: held-rest and no-motion tests compared steps with 1e-12 (1 + max |q|), so at
    1e-12 every sample counted as held and two of Sshape's demonstrations were cut short."""
    base = _scaled_lasa(1.0).preprocess()
    scaled = _scaled_lasa(scale).preprocess()
    np.testing.assert_allclose(scaled.durations, base.durations, rtol=1e-12)
    np.testing.assert_allclose(scaled.positions / scale, base.positions, rtol=0, atol=1e-9 * 43)
    mine = learn(_scaled_lasa(scale), n_basis=5).reproduce(0).positions / scale
    theirs = learn(_scaled_lasa(1.0), n_basis=5).reproduce(0).positions
    np.testing.assert_allclose(mine, theirs, rtol=0, atol=1e-7 * np.abs(theirs).max())
