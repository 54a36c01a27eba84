"""Shared pytest setup: a non-interactive matplotlib backend, the planar primitives, the Panda."""

import matplotlib
import pytest
from planar import learn_planar

matplotlib.use("Agg", force=True)


@pytest.fixture(scope="module")
def primitives():
    """The planar primitives of ``planar.py`` (a test module may define its own)."""
    return learn_planar()


@pytest.fixture(scope="module")
def arm():
    """The Panda in a discrete plant (2 ms) with its SceneGraph (``drake_dmp.arm``)."""
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    from drake_dmp.arm.plant import add_panda

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 2e-3)
    return add_panda(plant, scene_graph)


class KernelRun:
    """How a test runs a numba kernel: as plain Python loops, or compiled."""

    def __init__(self, python: bool):
        self.python = python

    def __call__(self, kernel):
        """The kernel itself (Python loops) or ``compiled(kernel)``."""
        from drake_dmp.compiled import compiled

        return kernel if self.python else compiled(kernel)


@pytest.fixture(params=["python", "compiled"])
def kernel_run(request):
    """Each kernel test twice: its loops in Python, and compiled (skipped without numba)."""
    from drake_dmp.compiled import numba_enabled

    if request.param == "compiled" and not numba_enabled():
        pytest.skip("numba not installed or DRAKE_DMP_NUMBA=0")
    return KernelRun(request.param == "python")
