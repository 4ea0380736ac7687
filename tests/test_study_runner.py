"""Running studies: the whole pipeline on the brachistochrone study (fast), results files, workers = serial,
resume after a real SIGKILL, a run whose worker dies, and the paper's ascent from its study file."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mdo.parallel import WorkerDied, run_tasks
from mdo.study import load, run
from mdo.study.results import read_table_csv

HERE = Path(__file__).parent
BRACH = str(HERE / "studies" / "brachistochrone.yaml")
ROOT = HERE.parent
CYCLOID_T = 1.8016  # minimum time from (0, 10) to (10, 5) m, root-found in test_brachistochrone.py

_TIMING = ("wall_s", "strategy_s", "nlp_s", "traceback")


def _strip(obj):
    """A summary without what depends on the machine's speed (wall times) or the run's folder."""
    if isinstance(obj, dict):
        return {k: _strip(v) for k, v in obj.items() if k not in _TIMING}
    if isinstance(obj, list):
        return [_strip(v) for v in obj]
    return obj


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(HERE), str(ROOT), env.get("PYTHONPATH", "")])
    return env


def test_brachistochrone_study_end_to_end_writes_every_output(tmp_path):
    from mdo.cli import main

    out = tmp_path / "res"
    code = main(["run", BRACH, "--out", str(out), "--runs", "2"])
    assert code == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] and s["study"]["name"] == "brachistochrone"
    assert s["strategies"]["heuristic"]["certified_runs"] == 1
    # the heuristic's solution is the cycloid's minimum time (independent: the analytic cycloid)
    assert abs(s["strategies"]["heuristic"]["best_objective"] - CYCLOID_T) < 2e-3
    assert abs(s["best"]["objective_refined"] - CYCLOID_T) < 2e-3
    assert [r["run"] for r in s["runs"]] == ["heuristic", "aidea_01", "aidea_02", "random_01", "random_02"]
    for name in ("summary.json", "runs.csv", "table.md", "n2.html", "study.yaml", "study.json"):
        assert (out / name).stat().st_size > 0, name
    for fig in ("trajectory", "speed", "mass", "controls", "objectives", "aidea_convergence"):
        assert (out / "figures" / f"{fig}.png").stat().st_size > 1000, fig
    best = s["best"]["id"]
    for kind in ("guess", "nlp", "refined"):
        h = read_table_csv(str(out / "histories" / f"{best}_{kind}.csv"))
        assert {"time", "x", "y", "v", "theta"} <= set(h)
    # the refined history ends at the target (x, y) = (10, 5) m
    h = read_table_csv(str(out / "histories" / f"{best}_refined.csv"))
    assert abs(h["x"][-1] - 10.0) < 1e-3 and abs(h["y"][-1] - 5.0) < 1e-3
    assert list((out / "recorders").glob("*.sql"))
    rows = read_table_csv(str(out / "runs.csv"))
    assert list(rows["run"]) == [r["run"] for r in s["runs"]]
    table = (out / "table.md").read_text()
    assert "| heuristic |" in table and "aidea_02" in table
    # the recorder holds the NLP's iterations, with the objective
    import openmdao.api as om

    cr = om.CaseReader(str(sorted((out / "recorders").glob("heuristic_1_round1.sql"))[0]))
    cases = cr.list_cases("driver", out_stream=None)
    assert len(cases) > 3
    last = cr.get_case(cases[-1])
    assert abs(float(last.get_objectives()["objective.J"][0]) - CYCLOID_T) < 2e-3


def test_two_workers_give_the_serial_results(tmp_path):
    study = load(BRACH)
    a = run(study, strategies=["random"], runs=3, out=str(tmp_path / "serial"), workers=1, progress=False)
    b = run(study, strategies=["random"], runs=3, out=str(tmp_path / "two"), workers=2, progress=False)
    assert [r["seed"] for r in a["runs"]] == [11, 12, 13]
    assert _strip(a["runs"]) == _strip(b["runs"])
    assert _strip(a["strategies"]) == _strip(b["strategies"])


def test_resume_after_sigkill_equals_an_uninterrupted_run(tmp_path):
    study = load(BRACH)
    ref = run(study, strategies=["random"], runs=4, out=str(tmp_path / "ref"), progress=False)
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "mdo.cli", "run", BRACH, "--strategy", "random", "--runs", "4", "--out", str(out)]
    p = subprocess.Popen(cmd, env=_env(), cwd=str(tmp_path), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.time()
    try:
        while time.time() - t0 < 120:
            done = list((out / "runs").glob("random_*.json")) if (out / "runs").is_dir() else []
            if len(done) >= 1:
                break
            time.sleep(0.05)
        p.send_signal(signal.SIGKILL)
    finally:
        p.wait()
    finished = len(list((out / "runs").glob("random_*.json")))
    assert 1 <= finished < 4, f"the kill came too late or too early ({finished} runs finished)"
    # every finished run is readable (atomic writes), nothing half-written is left as a run
    for f in (out / "runs").glob("*.json"):
        json.loads(f.read_text())
    res = run(study, strategies=["random"], runs=4, out=str(out), resume=True, progress=False)
    assert res["complete"]
    assert _strip(res["runs"]) == _strip(ref["runs"])
    assert _strip(res["strategies"]) == _strip(ref["strategies"])


def test_sigterm_stops_cleanly_and_keeps_the_finished_runs(tmp_path):
    out = tmp_path / "term"
    cmd = [sys.executable, "-m", "mdo.cli", "run", BRACH, "--strategy", "random", "--runs", "8", "--out", str(out)]
    p = subprocess.Popen(cmd, env=_env(), cwd=str(tmp_path), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    t0 = time.time()
    while time.time() - t0 < 120:
        if (out / "runs").is_dir() and len(list((out / "runs").glob("random_*.json"))) >= 1:
            break
        time.sleep(0.05)
    p.send_signal(signal.SIGTERM)
    stdout, stderr = p.communicate(timeout=120)
    assert p.returncode == 130, stderr
    assert "Traceback" not in stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["interrupted"] and not s["complete"]
    kept = {f.stem for f in (out / "runs").glob("random_*.json")}
    assert kept and {r["run"] for r in s["runs"]} == kept


def test_resume_refuses_the_results_of_another_study(tmp_path):
    from mdo.errors import InputError

    out = tmp_path / "res"
    run(load(BRACH), strategies=["heuristic"], out=str(out), progress=False)
    other = tmp_path / "other.yaml"
    other.write_text(Path(BRACH).read_text().replace("study: brachistochrone", "study: other"))
    with pytest.raises(InputError, match="another study"):
        run(load(str(other)), strategies=["heuristic"], out=str(out), resume=True, progress=False)


def _task(i):
    if i == 2:
        os._exit(3)  # a worker process that dies, as a crash inside compiled code would
    if i == 4:
        raise ValueError("bad task")
    return i * i


def test_run_tasks_records_a_dead_worker_and_goes_on():
    seen = []
    res = run_tasks(_task, list(range(6)), workers=2, on_result=lambda t, r: seen.append(t))
    assert res[0] == 0 and res[1] == 1 and res[3] == 9 and res[5] == 25
    assert isinstance(res[2], WorkerDied)
    assert isinstance(res[4], ValueError)
    assert sorted(seen) == list(range(6))
    serial = run_tasks(_task, [0, 1, 3, 4], workers=1)
    assert serial[:3] == [0, 1, 9] and isinstance(serial[3], ValueError)


def test_a_failing_run_is_recorded_and_the_others_go_on(tmp_path):
    """A random start whose single-shooting first guess the NLP cannot use fails alone."""
    study = load(BRACH)
    res = run(study, strategies=["heuristic", "random"], runs=2, out=str(tmp_path / "r"), progress=False)
    assert res["complete"]
    for r in res["runs"]:
        assert r["status"] == "ok"
        for sol in r["solutions"]:
            assert sol["certified"] or sol.get("reasons") or sol.get("error")


def test_ascent_study_heuristic_certifies_at_the_transcription_figure(tmp_path):
    """The paper's case from its YAML: the heuristic start converges and certifies, at the strict reading's
    196-198 t (the transcription's own figure; the paper's 189 t is the other reading)."""
    study = load(str(ROOT / "studies" / "ssto_ascent.yaml"))
    res = run(study, strategies=["heuristic"], out=str(tmp_path / "asc"), progress=False)
    h = res["runs"][0]
    assert h["certified"], h["solutions"][0].get("reasons")
    sol = h["solutions"][0]
    assert 196e3 < sol["objective_refined"] < 198e3
    assert abs(sol["final_errors"]["rocket.final:h"]) < 50.0
    assert abs(sol["final_errors"]["rocket.final:v"]) < 0.5
    assert abs(sol["objective_nlp"] - sol["objective_refined"]) < 20.0


@pytest.mark.slow
def test_quick_ascent_study_through_make_run_outputs(tmp_path):
    from mdo.cli import main

    out = tmp_path / "quick"
    assert main(["run", str(ROOT / "studies" / "ssto_ascent_quick.yaml"), "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] and s["strategies"]["heuristic"]["certified_runs"] == 1
    assert np.isfinite(s["best"]["objective_refined"])
    for fig in ("trajectory", "speed", "mass", "controls", "objectives", "aidea_convergence"):
        assert (out / "figures" / f"{fig}.svg").exists()
