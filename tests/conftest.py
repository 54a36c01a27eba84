"""Shared pytest setup: a non-interactive matplotlib backend, the planar primitives fixture."""

import matplotlib
import pytest
from planar import learn_planar

matplotlib.use("Agg", force=True)


@pytest.fixture(scope="module")
def primitives():
    """The planar primitives of ``planar.py`` (a test module may define its own)."""
    return learn_planar()
