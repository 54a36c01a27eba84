"""Results pinned before the layout change (issue 7) stay the same.

``tests/golden_cases.py`` computes MPC rollouts (fig10, fig11, a hand-sized problem),
learning and generalisation on three LASA shapes and one grasp simulation; the arrays were
recorded on the code before the move (``python tests/golden_cases.py --record``) and were
bit-identical after it on the recording machine (``python tests/golden_cases.py``). Here
the tolerance is 1e-9 relative to each array's scale, so that another CPU's BLAS rounding
does not fail CI while any change of behaviour does.
"""

import numpy as np
import pytest
from golden_cases import GOLDEN, compute

pytestmark = pytest.mark.filterwarnings("ignore::drake_dmp.DemonstrationWarning")


@pytest.fixture(scope="module")
def values():
    return compute()


@pytest.fixture(scope="module")
def reference():
    with np.load(GOLDEN) as data:
        return {k: data[k] for k in data.files}


def test_same_arrays(values, reference):
    assert sorted(values) == sorted(reference)


@pytest.mark.parametrize("prefix", ["fig10", "fig11", "hand", "Sshape", "Angle", "WShape", "grasp"])
def test_golden_results_unchanged(values, reference, prefix):
    keys = [k for k in reference if k.startswith(prefix)]
    assert keys
    for k in keys:
        ref, new = reference[k], values[k]
        assert new.shape == ref.shape, k
        scale = max(1.0, float(np.max(np.abs(ref), initial=0.0)))
        np.testing.assert_allclose(new, ref, rtol=0, atol=1e-9 * scale, err_msg=k)
