"""online.generalization: what a sampled mutation run found unchecked in ``generalize``.

A caller's ``t_end`` sets the last step time (``K = ⌈t_end / dt⌉`` steps), whatever the
duration; the error for a foreign reference table is the whole documented message.
"""

import numpy as np
import pytest

from drake_dmp.online.generalization import generalize
from drake_dmp.online.references import ReferenceTable


@pytest.mark.parametrize(
    ("t_end", "dt", "steps"), [(0.37, 0.01, 37), (0.305, 0.01, 31), (2.5, 0.05, 50)]
)
def test_t_end_sets_the_last_step_time(primitives, t_end, dt, steps):
    """``⌈t_end / dt⌉`` steps of ``dt``: not the default 1.5 τ (1.5 s here)."""
    out = generalize(primitives, primitives.goal + 0.3, t_end=t_end, dt=dt)
    assert len(out.trajectory.times) == steps + 1
    np.testing.assert_allclose(out.trajectory.times, np.arange(steps + 1) * dt, atol=1e-12)
    assert out.weights.shape[0] == out.states.shape[0] == out.residuals.shape[0] == steps + 1
    # the same motion as the default run over their common steps (t_end only cuts or extends)
    default = generalize(primitives, primitives.goal + 0.3, dt=dt)
    common = min(steps, len(default.trajectory.times) - 1) + 1
    np.testing.assert_allclose(out.states[:common], default.states[:common], rtol=0, atol=1e-12)


def test_a_table_of_other_primitives_is_refused_with_the_whole_message(primitives):
    table = ReferenceTable(primitives, dt=0.01)
    with pytest.raises(
        ValueError, match=r"^references must be a ReferenceTable built from primitives$"
    ):
        generalize(primitives, [1.0, 1.0], references="not a table")
    out = generalize(primitives, [1.0, 1.0], references=table, t_end=0.05)
    assert len(out.trajectory.times) == 6
