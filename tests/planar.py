"""The planar test problem shared by the MPC and system tests.

Six minimum-jerk demonstrations from :data:`STARTS` to :data:`GOAL` (1 s), learned with five
fixed basis functions; the ``primitives`` fixture in ``conftest.py`` learns them once per
module.
"""

import numpy as np

from drake_dmp import learn
from drake_dmp.demonstrations.synthetic import minimum_jerk_set
from drake_dmp.online.mpc import DmpMpc

STARTS = np.array([[0.0, 0.0], [0.2, 0.5], [0.5, 0.1], [-0.2, 0.3], [0.3, -0.2], [0.1, 0.6]])
GOAL = np.array([1.0, 1.0])


def learn_planar():
    """The learned planar primitives (5 fixed basis functions)."""
    return learn(minimum_jerk_set(STARTS, GOAL, duration=1.0), 5, optimize_basis=False)


def start_state(primitives, d):
    """Demonstration d's initial state in absolute coordinates (F, 2)."""
    x0 = primitives.initial_states[:, d].copy()
    x0[:, 0] += GOAL
    return x0


def make_mpc(name, primitives, **options):
    """The condensed formulation, or the sparse one on backend ``name``."""
    if name == "condensed":
        return DmpMpc(primitives, **options)
    return DmpMpc(primitives, formulation="sparse", backend=name, **options)


def make_solves_fail(mpc, monkeypatch, status=None):
    """Every solve of ``mpc``'s own formulation reports ``status`` (default FAILED), its
    plan kept as a failed QP's: the fallbacks run although no input makes them."""
    from drake_dmp.online.qp import QpStatus

    status = QpStatus.FAILED if status is None else status
    solve = mpc._formulation.solve

    def failing(*args):
        _ok, _st, _raw, G, X, ms = solve(*args)
        return False, status, "made to fail", G, X, ms

    monkeypatch.setattr(mpc._formulation, "solve", failing)
