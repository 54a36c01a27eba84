"""model.dynamics behaviours the other tests left open (sampled mutation run)."""

import numpy as np
import pytest

from drake_dmp.model.config import DmpConfig
from drake_dmp.model.dynamics import system_matrices

CFG = DmpConfig()


def test_system_matrices_default_to_normalised_time():
    """Without τ: (2) in normalised time, A = [[0, 1], [α, β]] and B = [0, 1]."""
    A, B = system_matrices(CFG)
    np.testing.assert_array_equal(A, [[0.0, 1.0], [CFG.alpha, CFG.beta]])
    np.testing.assert_array_equal(B, [0.0, 1.0])


@pytest.mark.parametrize("tau", [1e-200, 1e-160])
def test_a_duration_whose_square_underflows_is_rejected(tau):
    """τ² = 0 (1e-200) or α/τ² = inf (1e-160, τ² subnormal): a ValueError naming τ, not a
    system with infinite entries."""
    with pytest.raises(ValueError, match=r"^tau \(the motion duration\) must be a positive number"):
        system_matrices(CFG, tau)
