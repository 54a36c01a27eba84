"""Optional numba compilation of the numeric kernels; every kernel also has a pure-numpy path.

A kernel is written once as plain Python loops over numpy arrays
(``nopython``-compatible); :func:`compiled` returns it compiled by ``numba.njit``
(``cache=True``: compiled once per machine, kept in ``__pycache__``), or ``None`` when
numba is not installed or is switched off with the environment variable
``DRAKE_DMP_NUMBA=0``. Callers then use their vectorised numpy implementation, which the
tests run as well and compare with the compiled one. numba is imported on the first call,
so importing the library stays cheap.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable
from functools import cache
from types import FunctionType

import numpy as np

logger = logging.getLogger(__name__)

#: Environment variable: ``0`` switches the compiled kernels off (numpy paths only).
ENVIRONMENT_VARIABLE = "DRAKE_DMP_NUMBA"


@cache
def numba_enabled() -> bool:
    """Whether numba is installed and not switched off by ``DRAKE_DMP_NUMBA=0``."""
    if os.environ.get(ENVIRONMENT_VARIABLE, "1").strip() == "0":
        return False
    try:
        import numba  # noqa: F401
    except ImportError:  # pragma: no cover - numba is a dependency
        logger.info("numba not installed: using the numpy kernels")
        return False
    return True


@cache
def compiled(kernel: Callable, helpers: tuple[str, ...] = ()) -> Callable | None:
    """``kernel`` compiled by ``numba.njit(cache=True)``, or None without numba (see module).

    ``helpers``: names of the module-level functions the kernel (or another helper) calls;
    they are compiled along and the kernel sees the compiled ones. They must live in the
    kernel's own module: numba's on-disk cache is keyed on that file, so a change of a
    helper elsewhere would leave a stale compiled kernel.

    Raises:
        ValueError: If a helper is defined in another file than the kernel.
    """
    if not numba_enabled():
        return None
    import numba

    def jit(fn: Callable, namespace: dict) -> Callable:
        fresh = FunctionType(fn.__code__, namespace, fn.__name__, fn.__defaults__)
        fresh.__qualname__ = fn.__qualname__
        fresh.__module__ = fn.__module__
        return numba.njit(cache=True, nogil=True)(fresh)

    if not helpers:
        return numba.njit(cache=True, nogil=True)(kernel)
    namespace = dict(kernel.__globals__)  # the helpers resolve each other here when compiled
    for name in helpers:
        where = kernel.__globals__[name].__code__.co_filename
        if where != kernel.__code__.co_filename:
            raise ValueError(
                f"helpers must be defined in the kernel's file {kernel.__code__.co_filename}; "
                f"{name!r} is in {where}"
            )
        namespace[name] = jit(kernel.__globals__[name], namespace)
    return jit(kernel, namespace)


def writable(a: np.ndarray) -> np.ndarray:
    """``a`` (any array-like) as a writable C-contiguous float array (a copy if it is not one).

    The compiled kernels are specialised on these flags: one type per argument keeps them
    at one compilation (read-only reference windows would add a second).
    """
    if (
        type(a) is np.ndarray
        and a.dtype == np.float64
        and a.flags.c_contiguous
        and a.flags.writeable
    ):
        return a
    return np.array(a, dtype=float, order="C")


def read_only(a: np.ndarray, dtype: type = np.float64) -> np.ndarray:
    """``a`` as a read-only C-contiguous array of ``dtype`` (a view when it is one already).

    For the compiled kernels' inputs that are read-only views already (the reference
    table's windows, cached constraint slots): one type per argument, and no copy.
    """
    if type(a) is np.ndarray and a.dtype == dtype and a.flags.c_contiguous:
        if not a.flags.writeable:
            return a
        view = a.view()
        view.setflags(write=False)
        return view
    out = np.array(a, dtype=dtype, order="C")
    out.setflags(write=False)
    return out
