"""BLAS thread pools: importing mdo leaves the host process's alone; the platform caps them where it
runs its own work (mdo.blas_threads: the mdo command, the worker processes of mdo.parallel).

Each check runs in a fresh interpreter (this test process has capped its own pools in conftest.py).
It first sets the pools to 3 threads, a count that no cap of the platform's gives, so a change is
seen on any machine.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

PRELUDE = """
import json, os, sys
import numpy, scipy.linalg
from threadpoolctl import threadpool_info, threadpool_limits
threadpool_limits(limits=3, user_api="blas")
def blas():
    return sorted((i["filepath"], i["num_threads"]) for i in threadpool_info() if i["user_api"] == "blas")
ENV = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS")
def env():
    return {k: os.environ.get(k) for k in ENV}
"""


def _run(code: str, **env) -> dict:
    full = {k: v for k, v in os.environ.items() if k != "MDO_BLAS_THREADS"}
    full.update(env, OPENMDAO_REPORTS="0")
    out = subprocess.run([sys.executable, "-c", PRELUDE + code], capture_output=True, text=True, cwd=ROOT,
                         env=full, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_importing_mdo_and_the_disciplines_leaves_the_blas_pools_and_their_variables_alone():
    r = _run("""
before, env0 = blas(), env()
import mdo, mdo.optimize, mdo.propagation, mdo.transcription, mdo.study, mdo.parallel, mdo.cli
from mdo.optimize import AIDEADriver
import disciplines.ode, disciplines.ascent
print(json.dumps({"before": before, "after": blas(), "env0": env0, "env1": env()}))
""")
    assert r["before"], "threadpoolctl sees no BLAS pool: nothing to check"
    assert all(n == 3 for _, n in r["before"])
    assert r["after"] == r["before"]
    assert r["env1"] == r["env0"]


@pytest.mark.parametrize("setting,expected", [(None, 1), ("2", 2), ("0", 3), ("many", 3)])
def test_limit_blas_threads_caps_every_pool_at_the_setting(setting, expected):
    env = {} if setting is None else {"MDO_BLAS_THREADS": setting}
    r = _run("""
from mdo.blas_threads import limit_blas_threads
cap = limit_blas_threads()
print(json.dumps({"cap": cap, "after": blas()}))
""", **env)
    assert r["after"] and all(n == expected for _, n in r["after"])
    assert r["cap"] == (None if expected == 3 else expected)


def test_the_mdo_command_caps_the_pools_before_its_work():
    study = ROOT / "studies" / "ssto_ascent_quick.yaml"
    r = _run(f"""
import contextlib, io
from mdo.cli import main
with contextlib.redirect_stdout(io.StringIO()):
    rc = main(["check", {str(study)!r}])
print(json.dumps({{"rc": rc, "after": blas()}}))
""")
    assert r["rc"] == 0
    assert r["after"] and all(n == 1 for _, n in r["after"])


def test_the_worker_processes_of_run_tasks_cap_their_pools():
    """Spawned workers (runs of a study, trade points): one thread each, while the parent that only
    imported mdo keeps its 3."""
    r = _run("""
from mdo.parallel import run_tasks
import test_blas_threads as T
res = run_tasks(T.worker_blas_threads, [0, 1], workers=2)
print(json.dumps({"workers": res, "parent": blas()}))
""", PYTHONPATH=os.pathsep.join([str(ROOT / "tests"), str(ROOT)]))
    assert all(n == 3 for _, n in r["parent"])
    assert len(r["workers"]) == 2
    for w in r["workers"]:
        assert w and all(n == 1 for _, n in w)


def worker_blas_threads(_task):
    """Run in a worker: its BLAS pools' thread counts (after loading scipy's)."""
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_info

    return sorted((i["filepath"], i["num_threads"]) for i in threadpool_info() if i["user_api"] == "blas")
