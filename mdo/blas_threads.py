"""The BLAS thread pools of the processes in which the platform runs its own work.

Every linear-algebra problem here is small and dense (SLSQP's QP subproblems, a few hundred rows),
where multithreaded OpenBLAS only adds synchronisation: on a 2-core machine that is also busy with
other processes, scipy 1.17's SLSQP iteration measured 54 ms with the default pool against 1.8 ms
with one thread (101 variables, 150 constraints). So the `mdo` command, the worker processes that
`mdo.parallel` starts (runs of a study, trade points, candidates) and the benchmarks cap the pools
(numpy's and scipy's OpenBLAS) at `MDO_BLAS_THREADS` threads (default 1; 0 leaves them alone).
Importing `mdo` changes nothing: a user's own script keeps the pools it has, and calls
`limit_blas_threads()` itself if it wants the cap.
"""
from __future__ import annotations

import logging
import os

logger = logging.getLogger(__name__)


def limit_blas_threads() -> int | None:
    """Cap this process's BLAS thread pools at MDO_BLAS_THREADS (default 1); returns the cap, or None
    if the pools were left alone (MDO_BLAS_THREADS=0, or not a whole number: then with a warning)."""
    setting = os.environ.get("MDO_BLAS_THREADS", "1").strip()
    try:
        n = int(setting)
    except ValueError:
        logger.warning("MDO_BLAS_THREADS=%r is not a whole number; BLAS threads left alone", setting)
        return None
    if n <= 0:
        return None
    # The pools must be loaded before they can be limited: scipy.linalg brings scipy's own OpenBLAS.
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=n, user_api="blas")
    return n
