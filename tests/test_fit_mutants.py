"""learning.fit behaviours test_fit.py left open (sampled mutation run)."""

import numpy as np

from drake_dmp.learning.fit import repair_parameters
from drake_dmp.model.basis import constraint_violation
from drake_dmp.model.config import DmpConfig


def test_repair_puts_centres_and_widths_inside_the_constraints():
    """A nearly feasible point (two centres 0.02 too close, widths a little too wide and
    one below the floor): the repaired point meets (5) and the width floor; a feasible
    point is left as it is."""
    config = DmpConfig()
    n, n_samples = 5, 200
    c0 = np.array([0.1, 0.3, 0.33, 0.6, 0.8])
    sig0 = config.sigma_hat * (1.0 - c0) * np.array([1.05, 0.5, 1.02, 0.5, 1.1])
    sig0[1] = 0.5 * config.width_floor(n_samples)
    p = np.concatenate([c0, sig0])
    assert constraint_violation(c0, sig0, config, n_samples) > 1e-3
    repaired = repair_parameters(p, n, config, n_samples)
    c, sig = repaired[:n], repaired[n:]
    assert constraint_violation(c, sig, config, n_samples) <= 1e-12
    assert np.all(np.diff(c) >= config.delta_c - 1e-12)
    assert np.all(sig <= config.sigma_hat * (1.0 - c) + 1e-12)
    np.testing.assert_array_equal(repair_parameters(repaired, n, config, n_samples), repaired)
