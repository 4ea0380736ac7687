"""Runs of a study: which runs there are, their seeds, running them (serially or on local processes),
saving each as it finishes, resuming, and the summary made from the saved runs.

A run is one strategy from one seed: the heuristic (one run), AIDEA run i (seed = aidea.seed + i), random
run i (seed = random.seed + i). The seed of a run depends only on the study and the run, never on the
worker that runs it, so `--workers K` gives the same results as a serial run. A run's exception (or a
worker process that dies under it) is recorded as that run's failure and the other runs go on.
"""
from __future__ import annotations

import logging
import os
import sys
import time
import traceback
from dataclasses import dataclass

import numpy as np

from mdo.study import results as R
from mdo.study.spec import Study

_log = logging.getLogger(__name__)

STRATEGIES = ("heuristic", "aidea", "random")


@dataclass(frozen=True)
class RunTask:
    study_file: str
    run_id: str
    strategy: str
    index: int
    seed: int | None
    out: str
    progress: bool = False


def plan_runs(study: Study, strategies=None, runs: int | None = None, seed: int | None = None,
              out: str | None = None, progress: bool = False) -> list[RunTask]:
    from mdo.errors import InputError

    names = list(strategies or study.strategies)
    out = out or study.outputs.dir
    tasks = []
    for s in names:
        if getattr(study, s, None) is None:
            raise InputError(f"the study has no {s!r} section; it has {study.strategies}", file=study.file,
                             key="--strategy")
        if s == "heuristic":
            tasks.append(RunTask(study.file, "heuristic", s, 0, None, out, progress))
            continue
        sec = getattr(study, s)
        n = runs if runs is not None else sec.runs
        base = seed if seed is not None else sec.seed
        tasks += [RunTask(study.file, f"{s}_{i + 1:02d}", s, i, base + i, out, progress) for i in range(n)]
    return tasks


_STUDIES: dict[str, Study] = {}


def _study(path: str) -> Study:
    if path not in _STUDIES:
        from mdo.study.schema import load

        _STUDIES[path] = load(path)
    return _STUDIES[path]


def execute(task: RunTask) -> dict:
    """One run: first guesses from its strategy, each converged and certified; the run's record is saved."""
    from mdo.study import strategies

    if not logging.getLogger().handlers:  # a spawned worker: say what happens, but not every detail
        logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
        if os.environ.get("MDO_QUIET") == "1":
            from mdo.quiet import quiet_framework_warnings

            quiet_framework_warnings()
    study = _study(task.study_file)
    res = R.ResultsDir(task.out)
    make = {"heuristic": lambda: strategies.heuristic(study),
            "aidea": lambda: strategies.aidea_run(study, task.seed, progress=task.progress),
            "random": lambda: strategies.random_point(study, task.seed)}[task.strategy]
    rec = run_start(study, res, task.run_id, task.strategy, task.seed, make)
    rec["index"] = task.index
    R.write_json(res.sub("runs", f"{task.run_id}.json"), rec)
    return rec


def run_start(study: Study, res: "R.ResultsDir", run_id: str, strategy: str, seed, make, reshoot: bool = True,
              extra=None) -> dict:
    """First guesses from make() (a strategy), each converged and certified (pipeline.solve_guess), their
    solutions and histories saved; returns the run's record. extra(r) -> dict adds figures of a converged
    solution to its entry (a trade's figure of merit). A strategy or a solve that raises is recorded as that
    run's or that solution's failure."""
    from mdo.study import pipeline

    t0 = time.perf_counter()
    rec = {"run": run_id, "strategy": strategy, "seed": seed, "status": "ok", "error": None, "solutions": []}
    try:
        fg = make()
    except Exception as err:
        _log.warning("run %s: the %s strategy failed: %s", run_id, strategy, err)
        rec.update(status="failed", error=f"{type(err).__name__}: {err}", traceback=traceback.format_exc(),
                   strategy_evals=0, nlp_evals=0, evals=0, certified=False, best_solution=None, objective=None,
                   wall_s=time.perf_counter() - t0)
        return rec
    rec.update(strategy_evals=fg.evals, strategy_s=fg.wall_s, strategy_info=fg.info)
    for k, (guess, label) in enumerate(zip(fg.guesses, fg.labels)):
        sid = f"{run_id}_{k + 1}"
        more = {}
        try:
            r = pipeline.solve_guess(study, guess, reshoot=reshoot, label=sid,
                                     recorder_dir=res.sub("recorders") if study.outputs.recorder else None)
            _save_solution(study, res, sid, guess, r)
            more = extra(r) if extra is not None else {}
        except Exception as err:  # one first guess that cannot be converged is that solution's failure
            _log.warning("%s (%s): %s: %s", sid, label, type(err).__name__, err)
            r = {"certified": False, "success": False, "error": f"{type(err).__name__}: {err}",
                 "objective_nlp": None, "objective_refined": None, "model_evals": 0}
            more = extra(None) if extra is not None else {}
        r = {key: v for key, v in r.items() if not key.startswith("_") and key != "solution"}
        rec["solutions"].append(dict(r, id=sid, label=label, **more))
    nlp_evals = sum(int(s.get("model_evals") or 0) for s in rec["solutions"])
    cert = [s for s in rec["solutions"] if s.get("certified")]
    best = min(cert, key=lambda s: s["objective_refined"]) if cert else None
    rec.update(nlp_evals=nlp_evals, evals=fg.evals + nlp_evals, wall_s=time.perf_counter() - t0,
               certified=bool(cert), best_solution=best["id"] if best else None,
               objective=best["objective_refined"] if best else None)
    return rec


def _save_solution(study, res, sid, guess, r) -> None:
    from mdo.transcription.history import time_history

    R.write_json(res.sub("solutions", f"{sid}.json"), {"first_guess": guess, "solution": r["solution"]})
    traj, n = r["_traj"], study.outputs.history_points
    R.write_table_csv(res.sub("histories", f"{sid}_nlp.csv"), r["_nlp_path"])
    for kind, g in (("refined", r["solution"]), ("guess", guess)):
        try:
            with np.errstate(all="ignore"):
                h = time_history(traj, g, method=study.certification.method, points_per_segment=n)
            R.write_table_csv(res.sub("histories", f"{sid}_{kind}.csv"), h)
        except Exception as err:  # a first guess that cannot be flown to its end has no history
            _log.info("%s: no %s history (%s)", sid, kind, err)


def run_study(study: Study, strategies=None, runs=None, seed=None, workers: int = 1, out: str | None = None,
              resume: bool = False, progress: bool | None = None, executor: str = "local") -> dict:
    """Run (or resume) the study's runs; returns the summary. Ctrl-C or SIGTERM stops after saving every
    finished run (the summary then covers those; --resume completes it). `executor`: "local" (processes,
    `workers` of them) or "mpi" (the ranks of an mpi4py.futures pool), as mdo.parallel.run_tasks."""
    out = out or study.outputs.dir
    rd = R.ResultsDir(out)
    rd.prepare(study, resume)
    tty = sys.stderr.isatty() if progress is None else progress
    tasks = plan_runs(study, strategies, runs, seed, out, progress=tty and workers <= 1 and executor != "mpi")
    done = rd.finished_runs() if resume else {}
    todo = [t for t in tasks if t.run_id not in done]
    if done:
        _log.info("resuming: %d of %d runs finished already", len(tasks) - len(todo), len(tasks))
    from mdo.parallel import Interruptible, Progress, run_tasks

    bar = Progress(len(todo), "run", study.name, tty, _log)

    def finished(task, rec):
        if isinstance(rec, BaseException):
            rec = {"run": task.run_id, "strategy": task.strategy, "index": task.index, "seed": task.seed,
                   "status": "failed", "error": f"{type(rec).__name__}: {rec}", "solutions": [], "evals": 0}
            R.write_json(rd.sub("runs", f"{task.run_id}.json"), rec)
        msg = (f"run {task.run_id}: " + (f"failed ({rec['error']})" if rec["status"] != "ok" else
               f"{sum(bool(s.get('certified')) for s in rec['solutions'])}/{len(rec['solutions'])} certified, "
               f"best {_fmt(study.objective.reported(rec.get('objective')))}, {rec.get('evals', 0)} evaluations, "
               f"{rec.get('wall_s', 0):.1f} s"))
        bar.done(msg)

    # OpenMDAO's per-problem folders (coloring files) go into the results, not the caller's working directory
    workdir = os.environ.get("OPENMDAO_WORKDIR")
    if workdir is None:
        os.environ["OPENMDAO_WORKDIR"] = rd.sub("openmdao")
    try:
        with Interruptible("runs", out, _log) as run:
            run_tasks(execute, todo, workers=workers, on_result=finished, executor=executor)
    finally:
        if workdir is None:
            del os.environ["OPENMDAO_WORKDIR"]
        bar.close()
    return write_summary(study, rd, [t.run_id for t in tasks], interrupted=run.interrupted)


def _fmt(v):
    return "-" if v is None else f"{v:.6g}"


def versions() -> dict:
    import fmpy
    import numpy
    import openmdao
    import scipy

    from mdo import __version__

    return {"mdo": __version__, "python": sys.version.split()[0], "numpy": numpy.__version__,
            "scipy": scipy.__version__, "openmdao": openmdao.__version__, "fmpy": fmpy.__version__}


def within_half_percent(value: float, best: float) -> bool:
    """The paper's "comparable to the best" test: value no more than 0.5 % of |best| above it (J may be
    negative, a payload objective's is)."""
    return value - best <= 0.005 * abs(best)


def write_summary(study: Study, rd: "R.ResultsDir", run_ids: list[str] | None = None,
                  interrupted: bool = False) -> dict:
    """summary.json, runs.csv and table.md from the saved runs (the planned ones, in plan order)."""
    saved = rd.finished_runs()
    ids = run_ids if run_ids is not None else sorted(saved)
    runs = [saved[i] for i in ids if i in saved]
    per = {}
    for s in STRATEGIES:
        rs = [r for r in runs if r["strategy"] == s]
        if not rs:
            continue
        objs = [r["objective"] for r in rs if r.get("objective") is not None]
        per[s] = {"runs": len(rs), "planned": sum(i.startswith(s) for i in ids),
                  "certified_runs": sum(bool(r.get("certified")) for r in rs),
                  "failed_runs": sum(r["status"] != "ok" for r in rs),
                  "best_objective": min(objs) if objs else None,
                  "evaluations": sum(int(r.get("evals") or 0) for r in rs),
                  "wall_s": sum(float(r.get("wall_s") or 0) for r in rs)}
        if objs:
            best = min(objs)
            per[s]["within_0.5%_of_strategy_best"] = sum(within_half_percent(o, best) for o in objs)
    best = None
    for r in runs:
        for sol in r["solutions"]:
            if sol.get("certified") and (best is None or sol["objective_refined"] < best["objective_refined"]):
                best = dict(sol, run=r["run"], strategy=r["strategy"])
    summary = {"study": {"name": study.name, "file": study.file, "digest": study.digest,
                         "description": study.description, "objective": study.objective.label,
                         "objective_units": study.objective.units,
                         "objective_reported_sign": study.objective.report_sign},
               "versions": versions(), "strategies": per, "best": best,
               "complete": all(i in saved for i in ids), "interrupted": interrupted, "runs": runs}
    R.write_json(rd.sub("summary.json"), summary)
    _runs_csv(rd, runs)
    R.atomic_write(rd.sub("table.md"), table_md(summary))
    return summary


def _runs_csv(rd, runs) -> None:
    cols = {k: [] for k in ("run", "strategy", "seed", "status", "certified", "objective", "solutions",
                            "certified_solutions", "strategy_evals", "nlp_evals", "evals", "wall_s", "error")}
    for r in runs:
        cols["run"].append(r["run"])
        cols["strategy"].append(r["strategy"])
        cols["seed"].append("" if r.get("seed") is None else r["seed"])
        cols["status"].append(r["status"])
        cols["certified"].append(bool(r.get("certified")))
        cols["objective"].append("" if r.get("objective") is None else r["objective"])
        cols["solutions"].append(len(r["solutions"]))
        cols["certified_solutions"].append(sum(bool(s.get("certified")) for s in r["solutions"]))
        for k in ("strategy_evals", "nlp_evals", "evals"):
            cols[k].append(int(r.get(k) or 0))
        cols["wall_s"].append(round(float(r.get("wall_s") or 0), 3))
        cols["error"].append(r.get("error") or "")
    R.write_table_csv(rd.sub("runs.csv"), cols)


def _first_reasons(reasons: list[str], n: int = 2) -> str:
    """The first reasons a solution was not certified (the run's JSON has them all)."""
    more = f" (+{len(reasons) - n} more in runs/)" if len(reasons) > n else ""
    return "; ".join(reasons[:n]) + more


def table_md(summary: dict) -> str:
    """The paper's Table II layout: per run, min/mean/max of the refined objectives of its certified
    solutions, and its model evaluations; then one line per strategy."""
    lab, units = summary["study"]["objective"], summary["study"].get("objective_units") or ""
    sign = summary["study"].get("objective_reported_sign", 1.0)  # the table reports sign * J (see Objective)
    lines = [f"# {summary['study']['name']}: {lab}", ""]
    for s, st in summary["strategies"].items():
        lines += [f"## {s}", "", f"| run | seed | certified | {lab} min ({units}) | mean | max | evaluations (x1e5) "
                  "| wall (s) |", "|---|---|---|---|---|---|---|---|"]
        for r in summary["runs"]:
            if r["strategy"] != s:
                continue
            objs = [sign * x["objective_refined"] for x in r["solutions"] if x.get("certified")]
            mn, me, mx = (f"{np.min(objs):.7g}", f"{np.mean(objs):.7g}", f"{np.max(objs):.7g}") if objs else \
                ("-", "-", "-")
            cert = f"{len(objs)}/{len(r['solutions'])}" if r["status"] == "ok" else f"failed: {r['error']}"
            lines.append(f"| {r['run']} | {r.get('seed') if r.get('seed') is not None else '-'} | {cert} | {mn} | "
                         f"{me} | {mx} | {int(r.get('evals') or 0) / 1e5:.4g} | {float(r.get('wall_s') or 0):.1f} |")
        notes = [f"- {x['id']} ({x['label']}): " + (x.get("error") or _first_reasons(x.get("reasons") or []))
                 for r in summary["runs"] if r["strategy"] == s for x in r["solutions"] if not x.get("certified")]
        if notes:
            lines += ["", "Not certified:"] + notes
        best = None if st["best_objective"] is None else sign * st["best_objective"]
        lines += ["", f"{st['certified_runs']}/{st['runs']} runs certified" + (f" of {st['planned']} planned"
                  if st["planned"] != st["runs"] else "") + (f"; best {best:.1f} {units}" if best is not None else "")
                  + (f"; {st['within_0.5%_of_strategy_best']} within 0.5 % of it" if best is not None else "")
                  + f"; {st['evaluations']} evaluations, {st['wall_s']:.0f} s of run time", ""]
    b = summary.get("best")
    if b:
        pay = "" if b.get("payload_refined") is None or sign < 0 else \
            f"; payload {b['payload_refined']:.1f} {units}"  # the payload constraint of a minimum-m0 study
        lines.append(f"Best certified solution: {sign * b['objective_refined']:.1f} {units} ({b['strategy']} run "
                     f"{b['run']}, {b['label']}){pay}")
    return "\n".join(lines) + "\n"
