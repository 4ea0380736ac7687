"""Fixtures shared by the FMU test modules (test_fmu_component, test_fmu_lifecycle).

Plain helper functions shared by several test modules live in tests/helpers.py.
"""
from __future__ import annotations

import atexit
import os
import shutil
import tempfile

import pytest

# One temporary folder for what the test run writes outside pytest's own tmp_path, removed when it ends
_RUN_TMP = tempfile.mkdtemp(prefix="mdo-tests-")
atexit.register(shutil.rmtree, _RUN_TMP, ignore_errors=True)

# OpenMDAO writes each problem's coloring files and reports under <workdir>/<problem name>_out: keep them out
# of the working tree (a subprocess a test starts inherits this too)
os.environ.setdefault("OPENMDAO_WORKDIR", os.path.join(_RUN_TMP, "openmdao"))
os.makedirs(os.environ["OPENMDAO_WORKDIR"], exist_ok=True)

# The platform's own runs (the CLI, its workers, the benchmarks) cap the BLAS thread pools; the tests' figures
# (evaluation counts, results to the bit, times) are those of such runs, so the test process does the same.
# Importing mdo alone does not (tests/test_blas_threads.py, in fresh interpreters).
from mdo.blas_threads import limit_blas_threads  # noqa: E402

limit_blas_threads()

try:  # hypothesis keeps its example database and caches out of the working tree as well
    from hypothesis.configuration import set_hypothesis_home_dir

    set_hypothesis_home_dir(os.path.join(_RUN_TMP, "hypothesis"))
except ImportError:
    pass


@pytest.fixture(scope="module")
def fmu3():
    """Path of the built FMI 3 engine surrogate (built on first use by `mdo fmu build` logic)."""
    from mdo.fmu import build as fmu_build

    return str(fmu_build.engine_fmu_path("3.0"))


@pytest.fixture(scope="module")
def fmu2():
    """Path of the built FMI 2 engine surrogate."""
    from mdo.fmu import build as fmu_build

    return str(fmu_build.engine_fmu_path("2.0"))


@pytest.fixture
def private_tmp(tmp_path, monkeypatch):
    """Unzip folders go here, so a test can see that none is left behind."""
    d = tmp_path / "tmp"
    d.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(d))
    return d
