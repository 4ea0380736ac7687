"""spaceplane-mdo: phased multiple-shooting trajectories, AIDEA global search and FMU disciplines on OpenMDAO.

Importing the package leaves the host process's BLAS thread pools alone: the `mdo` command, its
worker processes and the benchmarks cap them where they run the platform's own work
(`mdo.blas_threads`).
"""
from __future__ import annotations

import os
from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("spaceplane-mdo")
except PackageNotFoundError:  # a source tree that was never installed
    __version__ = "0+unknown"

# Under mpi4py.futures (`mpiexec -n N python -m mpi4py.futures -m mdo.cli trade ...`) every rank solves whole
# problems of its own (trade points, runs of a study): OpenMDAO must not spread one problem over the MPI job
# (which needs PETSc). It reads this once, when it is first imported, which is after this package.
if "mpi4py.futures" in __import__("sys").modules:
    os.environ.setdefault("OPENMDAO_USE_MPI", "0")
