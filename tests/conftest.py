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
