"""demonstrations.loops on their documented contracts (sampled mutation run)."""

import numpy as np
from scipy.interpolate import CubicSpline

from drake_dmp.demonstrations.loops import is_uniform_loops, spline_loops


def test_spline_kernel_takes_ordinary_grids_and_gives_scipys_values(kernel_run):
    """Uniform and mildly non-uniform grids need no row interchange: the kernel accepts
    them (returns True) and writes SciPy's not-a-knot spline, bit for bit."""
    loops = kernel_run(spline_loops)
    rng = np.random.default_rng(3)
    for x in (np.linspace(0.0, 2.0, 40), np.cumsum(rng.uniform(0.8, 1.2, 25))):
        y = np.cumsum(rng.standard_normal((len(x), 2)), axis=0)
        query = np.sort(rng.uniform(x[0], x[-1], 30))
        out = np.full((len(query), 2), np.nan)
        assert loops(x, y, query, out)
        np.testing.assert_array_equal(out, CubicSpline(x, y, axis=0)(query))


def test_uniformity_tolerance_is_relative_to_the_mean_spacing(kernel_run):
    """Spacing 1 ms: a sample 1e-8 s off (1e-5 of the spacing) is not uniform, 1e-10 s
    off (1e-7) is; the same with a spacing of 10 s."""
    loops = kernel_run(is_uniform_loops)
    for dt in (1e-3, 10.0):
        t = dt * np.arange(5.0)
        for offset, uniform in ((1e-5, False), (1e-7, True)):
            shifted = t.copy()
            shifted[2] += offset * dt
            assert bool(loops(shifted)) == uniform
