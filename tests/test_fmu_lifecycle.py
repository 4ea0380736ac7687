"""FMUComponent life cycle: one instance per setup, freed on cleanup and at exit, owned unzip
folders, pickling by path, spawned process pools."""
from __future__ import annotations

import multiprocessing as mp
import pickle
import subprocess
import sys
import textwrap

import numpy as np
import openmdao.api as om
import pytest

from engine_oracle import engine
from mdo.fmu import FMUComponent

RENAME = {"altitude": "h", "fuel_flow": "mdot"}


def _problem(path, nn=3):
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("c", FMUComponent(fmu=path, num_nodes=nn, variables=RENAME), promotes=["*"])
    return prob


def test_no_stale_folders_after_100_setup_cleanup_cycles(fmu3, fmu2, private_tmp):
    for i in range(100):
        prob = _problem(fmu3 if i % 2 else fmu2)
        prob.setup()
        prob.run_model()
        assert len(list(private_tmp.iterdir())) == 1  # exactly the live instance's folder
        prob.cleanup()
    assert list(private_tmp.iterdir()) == []


def test_setup_again_replaces_the_instance(fmu3, private_tmp):
    prob = _problem(fmu3)
    prob.setup()
    first = prob.model.c.instance
    first_dir = first.unzip_dir
    prob.setup()
    prob.run_model()
    assert prob.model.c.instance is not first
    assert not (private_tmp / first_dir).exists()
    assert len(list(private_tmp.iterdir())) == 1
    np.testing.assert_allclose(prob.get_val("thrust"), engine(5000.0, 1.25, 1.0)[0][0], rtol=1e-12)
    prob.cleanup()
    assert list(private_tmp.iterdir()) == []


def test_unreferenced_instance_is_freed(fmu3, private_tmp):
    import gc

    from mdo.fmu import FMUInstance

    inst = FMUInstance(fmu3, num_nodes=2, inputs=["altitude", "mach", "throttle"], outputs=["thrust"])
    assert len(list(private_tmp.iterdir())) == 1
    del inst
    gc.collect()
    assert list(private_tmp.iterdir()) == []


def test_freed_at_interpreter_exit(fmu3, tmp_path):
    """A process that never calls cleanup leaves no unzip folder behind."""
    script = textwrap.dedent(f"""
        import tempfile
        tempfile.tempdir = {str(tmp_path)!r}
        import openmdao.api as om
        from mdo.fmu import FMUComponent
        prob = om.Problem(reports=False)
        prob.model.add_subsystem("c", FMUComponent(fmu={fmu3!r}, num_nodes=4))
        prob.setup()
        prob.run_model()
        import os
        assert any(n.startswith("mdo-fmu-") for n in os.listdir({str(tmp_path)!r}))
        KEEP = prob  # still referenced at exit
    """)
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith("mdo-fmu-")] == []


def test_two_instances_of_one_fmu_are_independent(fmu3):
    a, b = _problem(fmu3, 2), _problem(fmu3, 5)
    a.setup()
    b.setup()
    a.set_val("h", [1e3, 2e3])
    b.set_val("h", np.linspace(1e4, 3e4, 5))
    a.run_model()
    b.run_model()
    np.testing.assert_allclose(a.get_val("thrust"), engine([1e3, 2e3], 1.25, 1.0)[0][0], rtol=1e-12)
    np.testing.assert_allclose(b.get_val("thrust"), engine(np.linspace(1e4, 3e4, 5), 1.25, 1.0)[0][0], rtol=1e-12)
    a.cleanup()
    b.run_model()  # freeing one instance leaves the other working
    b.cleanup()


@pytest.mark.parametrize("which", ["fmu3", "fmu2"])
def test_pickle_round_trip_after_setup(which, request):
    path = request.getfixturevalue(which)
    prob = _problem(path, 4)
    prob.setup()
    prob.final_setup()
    comp = prob.model.c
    clone = pickle.loads(pickle.dumps(comp))
    assert clone.instance is not comp.instance and clone.instance.unzip_dir != comp.instance.unzip_dir
    ins = {"h": np.array([3e3, 8e3, 15e3, 25e3]), "mach": np.array([1.0, 2.0, 3.5, 5.0]), "throttle": np.ones(4)}
    out = {}
    clone.compute(ins, out)
    ref, _ = engine(ins["h"], ins["mach"], ins["throttle"])
    np.testing.assert_allclose(out["thrust"], ref[0], rtol=1e-12)
    clone.cleanup()
    prob.cleanup()


def _evaluate_in_worker(comp, h):
    """Runs in a spawned worker: the component arrives pickled (by path) and is evaluated there."""
    nn = h.size
    out = {}
    comp.compute({"h": h, "mach": np.full(nn, 3.0), "throttle": np.full(nn, 0.9)}, out)
    return out["thrust"]


def _build_and_run_in_worker(path, h):
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("c", FMUComponent(fmu=path, num_nodes=h.size, variables=RENAME), promotes=["*"])
    prob.setup()
    prob.set_val("h", h)
    prob.set_val("mach", 3.0)
    prob.set_val("throttle", 0.9)
    prob.run_model()
    thrust = prob.get_val("thrust").copy()
    prob.cleanup()
    return thrust


def test_spawned_process_pool_evaluates_the_component(fmu3, fmu2):
    # Spawned workers import this module by name; pytest's own entry point carries the main guard.
    prob = _problem(fmu3, 5)
    prob.setup()
    prob.final_setup()
    comp = prob.model.c
    hs = [np.linspace(2e3, 20e3, 5) + 1e3 * k for k in range(4)]
    ctx = mp.get_context("spawn")
    with ctx.Pool(2) as pool:
        by_component = pool.starmap(_evaluate_in_worker, [(comp, h) for h in hs])
        by_path = pool.starmap(_build_and_run_in_worker, [(fmu2, h) for h in hs])
    for h, a, b in zip(hs, by_component, by_path):
        ref = engine(h, 3.0, 0.9)[0][0]
        np.testing.assert_allclose(a, ref, rtol=1e-12)
        np.testing.assert_allclose(b, ref, rtol=1e-12)
    prob.cleanup()


def test_forked_child_exit_leaves_the_parent_instance_alone(fmu3, private_tmp):
    import os

    prob = _problem(fmu3, 2)
    prob.setup()
    prob.run_model()
    folder = prob.model.c.instance.unzip_dir
    pid = os.fork()
    if pid == 0:  # child: exit through the normal path, which runs the exit hooks
        try:
            prob.model.c.instance.close()
        finally:
            os._exit(0)
    os.waitpid(pid, 0)
    assert os.path.isdir(folder)
    prob.set_val("h", [3e3, 4e3])
    prob.run_model()
    np.testing.assert_allclose(prob.get_val("thrust"), engine([3e3, 4e3], 1.25, 1.0)[0][0], rtol=1e-12)
    prob.cleanup()
    assert not os.path.exists(folder)
