"""Trade studies: the study re-optimised at every point of its `trade:` section (mdo.study.trade_schema).

Order of solving. Each point warm-starts from the solution of one point nearer the base design (the study's own
parameter values), fixed by the plan and not by what happens to finish first: the points are sorted by their
distance to the base design (parameters scaled by their swept span), and each point's parent is the nearest
point before it in that order. A point's wave is its parent's plus one; the waves run one after the other,
the points of a wave side by side. So the solutions, and trade.csv, do not depend on the executor or the
number of workers. A point whose parent is not certified starts from its nearest certified ancestor; a point
with none (the first, or `warm_start: false`) starts from the trade's strategy (heuristic or one AIDEA run
seeded `trade.seed + index`), which is also its fallback when the warm starts (from its WARM_TRIES nearest
certified ancestors, nearest first) are not certified.

Results directory:

    study.yaml, study.json         the trade study (what --resume checks)
    trade.csv                      one row per finished point, in plan order (nothing machine-dependent)
    timing.csv                     wall time per point
    trade_summary.json             the plan, every point's figures, the best point, the sensitivities
    figures/                       figure of merit against each swept parameter, the carpet (2-parameter
                                   grids), the sensitivities
    points/<id>/                   a results directory per point: study.yaml (the point's study), summary.json
                                   (the point's record, written last: a point is finished when it exists),
                                   solutions/, histories/, recorders/

A point whose optimisation fails (an exception, nothing certified, a worker process that dies) is recorded,
with its reason, as infeasible; the trade goes on.
"""
from __future__ import annotations

import logging
import os
import shutil
import sys
import time
from dataclasses import dataclass

import numpy as np

from mdo.errors import InputError
from mdo.study import results as R
from mdo.study.spec import Study
from mdo.study.trade_schema import TradeStudy, point_study

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PointTask:
    study_file: str
    point_id: str
    index: int
    values: tuple[float, ...]
    wave: int
    ancestors: tuple[str, ...]  # the points it may warm-start from, nearest first
    seed: int
    out: str


# --- the plan -----------------------------------------------------------------------------------------
def _normalised(trade: TradeStudy, values) -> np.ndarray:
    lo = np.array([p.lower for p in trade.parameters])
    span = np.array([p.upper - p.lower for p in trade.parameters])
    return (np.asarray(values, dtype=float) - lo) / np.where(span > 0, span, 1.0)


def point_ids(n: int) -> list[str]:
    w = max(2, len(str(n - 1)))
    return [f"p{i:0{w}d}" for i in range(n)]


def plan_points(study: Study, out: str | None = None) -> list[PointTask]:
    """Every point of the trade with its wave and the points it may warm-start from (see the module
    docstring); in plan (index) order."""
    trade = _trade_of(study)
    out = out or study.outputs.dir
    n = len(trade.points)
    ids = point_ids(n)
    X = _normalised(trade, trade.points)
    base = _normalised(trade, [study.parameters[p][0] for p in trade.names])
    # rounded so that points equally far on a regular grid tie exactly, and the tie goes to the lower index
    d0 = np.round(np.linalg.norm(X - base, axis=1), 12)
    order = sorted(range(n), key=lambda i: (d0[i], i))
    parent: dict[int, int | None] = {}
    wave: dict[int, int] = {}
    for k, i in enumerate(order):
        if k == 0 or not trade.warm_start:
            parent[i], wave[i] = None, 0
            continue
        earlier = order[:k]
        dist = np.round(np.linalg.norm(X[earlier] - X[i], axis=1), 12)
        j = earlier[int(np.argmin(dist))]  # argmin: the first of equals, i.e. the one nearer the base
        parent[i], wave[i] = j, wave[j] + 1
    tasks = []
    for i in range(n):
        chain, j = [], parent[i]
        while j is not None:
            chain.append(ids[j])
            j = parent[j]
        tasks.append(PointTask(study.file, ids[i], i, tuple(trade.points[i]), wave[i], tuple(chain),
                               trade.seed + i, out))
    return tasks


def _trade_of(study: Study) -> TradeStudy:
    if study.trade is None:
        raise InputError("the study has no trade section; `mdo trade` needs one (docs/study-format.md, "
                         "Trade studies)", file=study.file, key="trade")
    return study.trade


# --- one point (in a worker) --------------------------------------------------------------------------
_STUDIES: dict[str, Study] = {}


def _load(path: str) -> Study:
    if path not in _STUDIES:
        from mdo.study.schema import load

        _STUDIES[path] = load(path)
    return _STUDIES[path]


def _point_dir(out: str, pid: str) -> str:
    return os.path.join(out, "points", pid)


WARM_TRIES = 2  # warm starts tried per point: from its nearest certified ancestors, nearest first


def _warm_guesses(task: PointTask, point: Study, n: int = WARM_TRIES) -> list[tuple[str, dict]]:
    """[(ancestor id, guess)] from the best solutions of the point's n nearest certified ancestors, the
    point's own parameters and initial state put in. Each guess is re-shot (its controls and durations flown
    with the point's parameters, zero defects): on the ascent at 350 m^2 that start certified in 35
    evaluations where the neighbour's own segment states (defects left for the NLP to close) made SLSQP fail;
    and where SLSQP fails from the parent's solution, the grandparent's often certifies (38 evaluations
    there): the NLP is that sensitive to where it starts."""
    from mdo.study import strategies

    out = []
    for anc in task.ancestors:
        if len(out) == n:
            break
        d = _point_dir(task.out, anc)
        try:
            rec = R.read_json(os.path.join(d, "summary.json"))
        except (OSError, ValueError):
            continue
        if not rec.get("certified") or not rec.get("best"):
            continue
        g = R.guess_from_json(R.read_json(os.path.join(d, "solutions", f"{rec['best']['id']}.json"))["solution"])
        g["parameters"] = {p: np.atleast_1d(float(v)) for p, (v, _) in point.parameters.items()}
        first = g["phases"][next(iter(point.phases))]
        im = getattr(point.objective, "initial_mass", None)
        if im is not None:  # a free initial mass (minimum m0) starts where the neighbour's solution starts
            g["free_initial"] = {im.state: float(np.ravel(first["states"][im.state])[0])}
        g["initial"] = strategies.study_initial(point, g)
        for s, v in point.initial.items():
            if im is None or s != im.state:
                first["states"][s] = np.array(first["states"][s], dtype=float)
                first["states"][s][0] = v
        out.append((anc, g))
    return out


def _figure_of_merit(trade: TradeStudy, point: Study, r: dict) -> float | None:
    f = trade.figure_of_merit
    if f.kind == "objective":
        return r.get("objective_refined")
    final = r["_report"].final_state.get(f.phase, {})
    if f.state not in final or not np.isfinite(final[f.state]):
        return None
    if f.minus in point.parameters:
        return float(final[f.state] - point.parameters[f.minus][0])
    return float(final[f.state] - np.ravel(r["solution"]["vehicle"][f.minus])[0])  # the vehicle group's


def _solve_start(point: Study, trade: TradeStudy, rd: R.ResultsDir, run_id: str, strategy: str, make,
                 reshoot: bool, seed) -> dict:
    """One start of a point: the study runner's run (its first guesses, each converged and certified), each
    solution with the trade's figure of merit and its refined final states."""
    from mdo.study.runner import run_start

    def extra(r):
        if r is None:
            return {"figure_of_merit": None, "final_state": {}}
        return {"figure_of_merit": _figure_of_merit(trade, point, r), "final_state": r["_report"].final_state}

    return run_start(point, rd, run_id, strategy, seed, make, reshoot=reshoot, extra=extra)


def _reason(run: dict) -> str:
    if run["status"] != "ok":
        return run["error"]
    why = [s.get("error") or "; ".join(s.get("reasons") or []) for s in run["solutions"]]
    return " / ".join(w for w in why if w) or "no first guess"


def execute_point(task: PointTask) -> dict:
    """Solve one point into points/<id>/ and return its record (also written there, last, atomically)."""
    from mdo.study import strategies

    if not logging.getLogger().handlers:  # a worker process: say what goes wrong, not every detail
        logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    t0 = time.perf_counter()
    study = _load(task.study_file)
    trade = study.trade
    point = point_study(study, trade, task.values, task.point_id)
    rd = R.ResultsDir(_point_dir(task.out, task.point_id))
    if os.path.isdir(rd.path):  # what an interrupted attempt left
        shutil.rmtree(rd.path)
    rd.prepare(point, resume=False)
    from mdo.study.strategies import FirstGuesses

    starts = []
    warm = _warm_guesses(task, point) if trade.warm_start else []
    for anc, g in warm:
        starts.append((f"warm_{anc}", "warm", lambda anc=anc, g=g: FirstGuesses(
            "warm", [g], [f"warm start from {anc}"], 0, 0.0, {"from": anc}), True, None))
    if trade.strategy == "heuristic":
        starts.append(("heuristic", "heuristic", lambda: strategies.heuristic(point), True, None))
    else:
        starts.append(("aidea", "aidea", lambda: strategies.aidea_run(point, task.seed, progress=False), True,
                       task.seed))
    # OpenMDAO's per-problem folders (coloring files) of this point go into its own directory
    old_wd = os.environ.get("OPENMDAO_WORKDIR")
    os.environ["OPENMDAO_WORKDIR"] = rd.sub("openmdao")
    runs = []
    try:
        for run_id, strategy, make, reshoot, seed in starts:
            runs.append(_solve_start(point, trade, rd, run_id, strategy, make, reshoot, seed))
            if runs[-1]["certified"]:
                break
            _log.info("point %s: the %s start is not certified: %s", task.point_id, run_id, _reason(runs[-1]))
    finally:
        if old_wd is None:
            del os.environ["OPENMDAO_WORKDIR"]
        else:
            os.environ["OPENMDAO_WORKDIR"] = old_wd
    good = [dict(s, run=r["run"], strategy=r["strategy"]) for r in runs for s in r["solutions"] if s.get("certified")]
    best = min(good, key=lambda s: s["objective_refined"]) if good else None
    rec = _record(task, trade, status="certified" if best else "not certified",
                  warm_from=" ".join(a for a, _ in warm if f"warm_{a}" in {r["run"] for r in runs}) or None,
                  runs=runs, best=best,
                  reason=None if best else " | ".join(f"{r['run']}: {_reason(r)}" for r in runs),
                  wall_s=time.perf_counter() - t0)
    _drop_empty(rd, ("runs", "recorders", "figures"))
    R.write_json(rd.sub("summary.json"), rec)
    return rec


def _drop_empty(rd: R.ResultsDir, names) -> None:
    for d in names:
        if os.path.isdir(rd.sub(d)) and not os.listdir(rd.sub(d)):
            os.rmdir(rd.sub(d))


def _record(task: PointTask, trade: TradeStudy, status: str, warm_from=None, runs=(), best=None, reason=None,
            wall_s=0.0) -> dict:
    return {"point": task.point_id, "index": task.index, "values": dict(zip(trade.names, task.values)),
            "wave": task.wave, "ancestors": list(task.ancestors), "seed": task.seed, "status": status,
            "certified": best is not None, "warm_from": warm_from, "start": best["strategy"] if best else None,
            "objective": best["objective_refined"] if best else None,
            "figure_of_merit": best.get("figure_of_merit") if best else None,
            "evaluations": sum(int(r.get("evals") or 0) for r in runs), "reason": reason, "wall_s": wall_s,
            "best": best, "runs": list(runs)}


# --- the trade (in the caller) ------------------------------------------------------------------------
def finished_points(out: str, tasks: list[PointTask]) -> dict[str, dict]:
    """Records of the planned points that finished (their values as planned)."""
    done = {}
    for t in tasks:
        try:
            rec = R.read_json(os.path.join(_point_dir(out, t.point_id), "summary.json"))
        except (OSError, ValueError):
            continue
        if [rec.get("values", {}).get(k) for k in rec.get("values", {})] == list(t.values):
            done[t.point_id] = rec
    return done


def run_trade(study: Study, workers: int = 1, executor: str = "local", out: str | None = None,
              resume: bool = False, progress: bool | None = None) -> dict:
    """Run (or resume) the trade study; returns the trade summary. Ctrl-C or SIGTERM stops after saving the
    finished points (the outputs then cover those; --resume completes them)."""
    from mdo.parallel import EXECUTORS, Interruptible, Progress, run_tasks

    trade = _trade_of(study)
    if executor not in EXECUTORS:
        raise InputError(f"one of {', '.join(EXECUTORS)} expected, found {executor!r}", key="--executor")
    out = out or study.outputs.dir
    rd = R.ResultsDir(out)
    rd.prepare(study, resume)
    _drop_empty(rd, ("runs", "solutions", "histories", "recorders"))  # a trade keeps these per point
    if not resume and os.path.isdir(rd.sub("points")):
        shutil.rmtree(rd.sub("points"))
    tasks = plan_points(study, out)
    records = finished_points(out, tasks) if resume else {}
    if records:
        _log.info("resuming: %d of %d points finished already", len(records), len(tasks))
    tty = sys.stderr.isatty() if progress is None else progress
    bar = Progress(len(tasks) - len(records), "point", study.name, tty, _log)

    def finished(task: PointTask, rec):
        if isinstance(rec, BaseException):
            rec = _record(task, trade, status="failed", reason=f"{type(rec).__name__}: {rec}")
            R.write_json(os.path.join(_point_dir(out, task.point_id), "summary.json"), rec)
        records[task.point_id] = rec
        write_trade_csv(rd, trade, tasks, records)
        shown = ", ".join(f"{k} = {v:.6g}" for k, v in rec["values"].items())
        msg = (f"point {task.point_id} ({shown}): " + (f"{trade.figure_of_merit.label} {rec['figure_of_merit']:.6g}"
               if rec["figure_of_merit"] is not None else f"{rec['status']} ({rec['reason']})")
               + f", {rec['evaluations']} evaluations, {rec['wall_s']:.1f} s")
        bar.done(msg)

    try:
        with Interruptible("points", out, _log) as run:
            for w in sorted({t.wave for t in tasks}):
                todo = [t for t in tasks if t.wave == w and t.point_id not in records]
                if todo:
                    run_tasks(execute_point, todo, workers=workers, on_result=finished, executor=executor)
    finally:
        bar.close()
    return write_trade_outputs(study, rd, tasks, records, interrupted=run.interrupted)


# --- outputs ------------------------------------------------------------------------------------------
def _column(p) -> str:
    return f"{p.name} ({p.units})" if p.units else p.name


def _blank(v):
    return "" if v is None else v


def write_trade_csv(rd: R.ResultsDir, trade: TradeStudy, tasks: list[PointTask], records: dict) -> None:
    """trade.csv (deterministic: no wall times) and timing.csv, finished points in plan order."""
    rows = [records[t.point_id] for t in tasks if t.point_id in records]
    cols: dict[str, list] = {"point": [r["point"] for r in rows]}
    for p in trade.parameters:
        cols[_column(p)] = [r["values"][p.name] for r in rows]
    for k in ("wave", "warm_from", "start", "status", "certified", "objective", "figure_of_merit", "evaluations",
              "reason"):
        cols[k] = [_blank(r.get(k)) for r in rows]
    R.write_table_csv(rd.sub("trade.csv"), cols)
    R.write_table_csv(rd.sub("timing.csv"), {"point": cols["point"],
                                             "wall_s": [round(float(r.get("wall_s") or 0.0), 3) for r in rows]})


def sensitivities(trade: TradeStudy, records: list[dict]) -> dict:
    """Elasticity of the figure of merit to each swept parameter, (dF/F) / (dx/x), from a least-squares plane
    through the certified points; None where the points do not determine it."""
    pts = [r for r in records if r.get("figure_of_merit") is not None]
    names = trade.names
    out = {n: None for n in names}
    if len(pts) < len(names) + 1:
        return out
    X = np.array([[r["values"][n] for n in names] for r in pts], dtype=float)
    F = np.array([r["figure_of_merit"] for r in pts], dtype=float)
    A = np.column_stack([np.ones(len(F)), X - X.mean(axis=0)])
    coef, _, rank, _ = np.linalg.lstsq(A, F, rcond=None)
    if rank < A.shape[1] or F.mean() == 0:
        return out
    for k, n in enumerate(names):
        out[n] = float(coef[k + 1] * X[:, k].mean() / F.mean())
    return out


def write_trade_outputs(study: Study, rd: R.ResultsDir, tasks: list[PointTask], records: dict,
                        interrupted: bool = False) -> dict:
    from mdo.study.runner import versions
    from mdo.study.trade_plots import plot_trade

    trade = study.trade
    write_trade_csv(rd, trade, tasks, records)
    rows = [records[t.point_id] for t in tasks if t.point_id in records]
    good = [r for r in rows if r.get("figure_of_merit") is not None]
    f = trade.figure_of_merit
    best = (max if f.maximise else min)(good, key=lambda r: r["figure_of_merit"]) if good else None
    summary = {"study": {"name": study.name, "file": study.file, "digest": study.digest,
                         "objective": study.objective.label, "objective_units": study.objective.units},
               "versions": versions(), "design": trade.design, "strategy": trade.strategy,
               "warm_start": trade.warm_start,
               "parameters": [{"name": p.name, "units": p.units, "values": list(p.values), "from": p.lower,
                               "to": p.upper} for p in trade.parameters],
               "figure_of_merit": {"kind": f.kind, "label": f.label, "units": f.units, "maximise": f.maximise},
               "planned": len(tasks), "finished": len(rows), "certified": len(good),
               "complete": len(rows) == len(tasks), "interrupted": interrupted,
               "best": None if best is None else {k: best[k] for k in ("point", "values", "objective",
                                                                       "figure_of_merit")},
               "sensitivity": sensitivities(trade, rows),
               "points": [{k: v for k, v in r.items() if k not in ("runs", "best")} for r in rows]}
    R.write_json(rd.sub("trade_summary.json"), summary)
    try:
        summary["figures"] = plot_trade(rd.path, study, summary)
    except Exception as err:  # the figures never cost the results
        _log.warning("the trade figures could not be made: %s: %s", type(err).__name__, err)
        summary["figures"] = []
    return summary


def table_md(summary: dict) -> str:
    """The trade as a Markdown table (what `mdo trade` prints)."""
    f = summary["figure_of_merit"]
    names = [p["name"] for p in summary["parameters"]]
    units = {p["name"]: p["units"] for p in summary["parameters"]}
    head = [f"{n} ({units[n]})" if units[n] else n for n in names]
    lines = [f"# {summary['study']['name']}: {f['label']} ({f['units'] or ''})", "",
             "| point | " + " | ".join(head) + f" | {f['label']} | status | start | evaluations |",
             "|---" * (len(names) + 5) + "|"]
    for r in summary["points"]:
        fom = "-" if r["figure_of_merit"] is None else f"{r['figure_of_merit']:.7g}"
        st = r["status"] if r["certified"] else f"{r['status']}: {r['reason']}"
        start = r["start"] or "-"
        if r["start"] == "warm":
            start = f"warm ({r['warm_from']})"
        lines.append(f"| {r['point']} | " + " | ".join(f"{r['values'][n]:.6g}" for n in names)
                     + f" | {fom} | {st} | {start} | {r['evaluations']} |")
    lines.append("")
    lines.append(f"{summary['certified']}/{summary['planned']} points certified"
                 + ("" if summary["complete"] else f", {summary['finished']} finished"))
    s = {k: v for k, v in summary["sensitivity"].items() if v is not None}
    if s:
        lines.append("Elasticity of the figure of merit (dF/F per dx/x): "
                     + ", ".join(f"{k} {v:+.4f}" for k, v in s.items()))
    return "\n".join(lines) + "\n"
