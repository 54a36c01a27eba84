"""Tests for drake_dmp.compiled: the optional numba compilation helper."""

import numpy as np
import pytest

from drake_dmp.compiled import compiled, numba_enabled, read_only, writable
from drake_dmp.online.mpc.kernel_loops import KERNEL_HELPERS, kernel_solve


def _uses_outside_helper(x):
    return np.sum(x)  # stands for a kernel; its "helper" below lives in another file


def test_writable_copies_only_when_needed():
    a = np.zeros((2, 3))
    assert writable(a) is a
    ro = np.zeros((2, 3))
    ro.setflags(write=False)
    out = writable(ro)
    assert out is not ro
    assert out.flags.writeable
    assert writable(np.zeros((3, 2)).T).flags.c_contiguous


def test_read_only_views_instead_of_copies():
    ro = np.arange(6.0).reshape(2, 3)
    ro.setflags(write=False)
    assert read_only(ro) is ro
    a = np.arange(6.0).reshape(2, 3)
    view = read_only(a)
    assert not view.flags.writeable
    assert np.shares_memory(view, a)  # a view: no copy
    assert a.flags.writeable  # the caller's array keeps its flag
    t = read_only(a.T)  # not C-contiguous: a read-only copy
    assert t.flags.c_contiguous
    assert not t.flags.writeable
    np.testing.assert_array_equal(t, a.T)
    mask = read_only(np.array([[True, False]]), np.bool_)
    assert mask.dtype == np.bool_
    assert not mask.flags.writeable
    assert read_only([1, 2]).dtype == np.float64


@pytest.mark.skipif(not numba_enabled(), reason="numba not installed or DRAKE_DMP_NUMBA=0")
def test_helpers_must_share_the_kernel_file():
    assert compiled(kernel_solve, KERNEL_HELPERS) is not None
    globals()["outside"] = writable  # defined in drake_dmp/compiled.py
    with pytest.raises(ValueError, match="helpers must be defined in the kernel's file"):
        compiled(_uses_outside_helper, ("outside",))
