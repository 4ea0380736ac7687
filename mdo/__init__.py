"""spaceplane-mdo: phased multiple-shooting trajectories, AIDEA global search and FMU disciplines on OpenMDAO.

Importing the package caps the BLAS thread pools (numpy's and scipy's OpenBLAS) at one thread.
Every linear-algebra problem here is small and dense (SLSQP's QP subproblems, a few hundred
rows), where multithreaded OpenBLAS only adds synchronisation: on a 2-core machine that is
also busy with other processes, scipy 1.17's SLSQP iteration measured 54 ms with the default
pool against 1.8 ms with one thread (101 variables, 150 constraints). Set the environment
variable MDO_BLAS_THREADS to another count (0 leaves the pools alone) to change it.
"""
from __future__ import annotations

import logging
import os
from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("spaceplane-mdo")
except PackageNotFoundError:  # a source tree that was never installed
    __version__ = "0+unknown"

logger = logging.getLogger(__name__)


def _limit_blas_threads() -> None:
    setting = os.environ.get("MDO_BLAS_THREADS", "1").strip()
    try:
        n = int(setting)
    except ValueError:
        logger.warning("MDO_BLAS_THREADS=%r is not a whole number; BLAS threads left alone", setting)
        return
    if n <= 0:
        return
    # The pools must be loaded before they can be limited: scipy.linalg brings scipy's own OpenBLAS.
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=n, user_api="blas")


_limit_blas_threads()

# Under mpi4py.futures (`mpiexec -n N python -m mpi4py.futures -m mdo.cli trade ...`) every rank solves whole
# problems of its own (trade points, runs of a study): OpenMDAO must not spread one problem over the MPI job
# (which needs PETSc). It reads this once, when it is first imported, which is after this package.
if "mpi4py.futures" in __import__("sys").modules:
    os.environ.setdefault("OPENMDAO_USE_MPI", "0")
