"""One BLAS thread for the many tiny dense problems of this library (the one limiter).

The fits, projections and MPC steps are small dense problems; a multi-threaded OpenBLAS only
adds overhead, and on a loaded 2-core machine it made the fits 10-50 times slower and the
MPC's per-step p95 2-3 times worse (measured by the benchmarks). threadpoolctl finds the
BLAS libraries numpy and scipy loaded (``scipy_openblas`` included) and works after import.
"""

from __future__ import annotations

from threadpoolctl import threadpool_info, threadpool_limits


def one_blas_thread() -> threadpool_limits:
    """Limit BLAS to one thread; use it in a ``with`` block to restore the count after.

    Called without ``with``, the limit holds for the rest of the process (benchmarks,
    campaign workers).
    """
    return threadpool_limits(limits=1, user_api="blas")


def blas_threads() -> dict[str, int]:
    """BLAS library file name -> its current thread count (for benchmark reports)."""
    return {
        info["filepath"].rsplit("/", 1)[-1]: int(info["num_threads"])
        for info in threadpool_info()
        if info.get("user_api") == "blas"
    }
