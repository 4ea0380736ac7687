"""Faults found by breaking the FMU layer on purpose, each with the test that would have caught it
(the broken-FMU corpus is tests/test_fmu_corpus.py).

- a process killed by a signal leaves its unzip folders behind: the next process sweeps them;
- SIGTERM to the `mdo` command exits through the normal clean-up (no folder left);
- the engine FMU returned negative thrust and Isp for Mach < 0 and a negative or excess fuel flow
  for throttle outside [0, 1], with no status: it now returns fmiError with a log naming the input,
  and the component raises an AnalysisError; the instance goes on working for the next point.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import openmdao.api as om
import pytest

from mdo.fmu import FMUComponent, FMUEvaluationError, sweep_stale_dirs

REPO = Path(__file__).resolve().parent.parent
RENAME = {"altitude": "h"}

MAKE_AND_DIE = """
import os, signal, sys
from mdo.fmu import FMUInstance
inst = FMUInstance(sys.argv[1], num_nodes=2, inputs=["altitude", "mach", "throttle"], outputs=["thrust"])
print(inst.unzip_dir, flush=True)
os.kill(os.getpid(), getattr(signal, sys.argv[2]))
"""


def _own_folders(tmp_path):
    return sorted(p.name for p in tmp_path.iterdir() if p.name.startswith("mdo-fmu-"))


@pytest.mark.parametrize("sig", ["SIGKILL", "SIGTERM"])
def test_folders_of_a_killed_process_are_swept_by_the_next_one(fmu3, tmp_path, sig):
    env = dict(os.environ, TMPDIR=str(tmp_path))
    dead = []
    for _ in range(2):  # the second killed process already sweeps the first's folder
        run = subprocess.run([sys.executable, "-c", MAKE_AND_DIE, fmu3, sig], env=env, capture_output=True,
                             text=True, timeout=120)
        assert run.returncode == -getattr(signal, sig), run.stderr
        dead.append(Path(run.stdout.strip()).name)
        assert _own_folders(tmp_path) == [dead[-1]]  # the signal skipped every clean-up
    alive = tmp_path / f"mdo-fmu-{os.getpid()}-held"  # a living process's folder is never touched
    alive.mkdir()
    script = ("import os, sys\nfrom mdo.fmu import FMUInstance\n"
              "i = FMUInstance(sys.argv[1], inputs=['altitude'], outputs=['thrust'])\n"
              "print(sorted(n for n in os.listdir(sys.argv[2]) if n.startswith('mdo-fmu-')))\ni.close()\n")
    run = subprocess.run([sys.executable, "-c", script, fmu3, str(tmp_path)], env=env, capture_output=True,
                         text=True, timeout=120, check=True)
    seen = eval(run.stdout)  # the list the next process saw while its own instance was open
    assert not set(dead) & set(seen)
    assert alive.name in seen and len(seen) == 2
    assert _own_folders(tmp_path) == [alive.name]


def test_sweep_keeps_other_names_and_living_owners(tmp_path):
    keep = [tmp_path / f"mdo-fmu-{os.getpid()}-x", tmp_path / "mdo-fmu-notapid", tmp_path / "other-1-x"]
    for p in keep:
        p.mkdir()
    gone = tmp_path / "mdo-fmu-999999999-abc"  # beyond any pid_max
    gone.mkdir()
    (gone / "f").write_text("x")
    assert sweep_stale_dirs(tmp_path) == [gone]
    assert all(p.is_dir() for p in keep) and not gone.exists()


def test_sigterm_to_the_cli_leaves_through_the_clean_up(tmp_path):
    """`mdo run` sent SIGTERM while its engine FMU is loaded: it exits through the clean-up and its
    unzip folder is gone (without a handler the process dies where it stands and leaves it)."""
    mdo = Path(sys.executable).parent / "mdo"
    env = dict(os.environ, TMPDIR=str(tmp_path))
    proc = subprocess.Popen([str(mdo), "run", str(REPO / "studies" / "ssto_ascent_quick.yaml"), "--strategy",
                             "heuristic", "--out", str(tmp_path / "results")], env=env, cwd=tmp_path,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not _own_folders(tmp_path) and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.05)
        assert _own_folders(tmp_path), "the run never loaded its FMU"
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    # 143 from the command's handler; 130 if the signal came once the runs had started, whose own
    # handler stops them, saves what is finished and exits as for Ctrl-C. Either way through the clean-up.
    assert proc.returncode in (128 + signal.SIGTERM, 130), err[-2000:]
    assert "Traceback" not in err
    assert _own_folders(tmp_path) == []


@pytest.mark.parametrize("version", ["3.0", "2.0"])
def test_inputs_outside_the_engine_domain_are_an_analysis_error_and_the_instance_recovers(fmu3, fmu2, version):
    path = fmu3 if version == "3.0" else fmu2
    nn = 5
    prob = om.Problem(reports=False)
    comp = prob.model.add_subsystem("c", FMUComponent(fmu=path, num_nodes=nn, variables=RENAME), promotes=["*"])
    prob.setup()
    prob.final_setup()
    good = {"h": np.linspace(5e3, 25e3, nn), "mach": np.linspace(0.5, 5.0, nn), "throttle": np.linspace(0.0, 1.0, nn)}
    ref = {}
    comp.compute(good, ref)
    node = 3 if version == "3.0" else 0  # the FMI 2 FMU sees one node per call; the component names it
    cases = [("mach", -0.25, r"mach\[%d\] = -0.25 is outside the model's domain \(Mach >= 0\)"),
             ("throttle", 1.01, r"throttle\[%d\] = 1.01 is outside the model's domain \(0 <= throttle <= 1\)"),
             ("throttle", -0.5, r"throttle\[%d\] = -0.5 is outside")]
    for name, value, said in cases:
        bad = {k: v.copy() for k, v in good.items()}
        bad[name][3] = value
        with pytest.raises(FMUEvaluationError, match=said % node) as info:
            comp.compute(bad, {})
        assert isinstance(info.value, om.AnalysisError) and path in str(info.value)
        if version == "2.0":
            assert "at node 3" in str(info.value)
        out = {}
        comp.compute(good, out)
        for k in ref:
            np.testing.assert_array_equal(out[k], ref[k])
    # the bounds themselves, and steps past them within the margin (finite differences at a bound),
    # are inside the domain: the formula as it is, fuel flow = throttle * 50 kg/s
    edge = dict(good, throttle=np.array([0.0, 1.0, 1.0 + 1e-9, -1e-9, 1.0 + 1e-5]), mach=np.array([0.0, 0, 1, 2, 3]))
    out = {}
    comp.compute(edge, out)
    assert np.all(np.isfinite(out["thrust"]))
    np.testing.assert_allclose(out["fuel_flow"], 50.0 * edge["throttle"], rtol=1e-15, atol=0)
    # NaN is not out of the domain: its node gives NaN, the others their values
    nan_in = dict(good, mach=np.where(np.arange(nn) == 2, np.nan, good["mach"]))
    out = {}
    comp.compute(nan_in, out)
    assert np.isnan(out["thrust"][2]) and np.all(np.isfinite(np.delete(out["thrust"], 2)))
    prob.cleanup()
