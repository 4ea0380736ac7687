"""One point of a trade study, solved in a worker: its warm starts from certified neighbours, its strategy's
start as the fallback, its figure of merit, its record (points/<id>/summary.json, written last)."""
from __future__ import annotations

import logging
import os
import shutil
import time

import numpy as np

from mdo.study import results as R
from mdo.study.spec import Study
from mdo.study.trade_plan import PointTask, point_dir, point_summary_path, read_point_summary
from mdo.study.trade_schema import TradeStudy, point_study

# one logger for the trade, as before it was split into modules
_log = logging.getLogger("mdo.study.trade")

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
        d = point_dir(task.out, anc)
        rec = read_point_summary(task.out, anc)
        if rec is None or not rec.get("certified") or not rec.get("best"):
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
    from mdo.study.runner import _study as cached_study  # a worker loads each study file once

    if not logging.getLogger().handlers:  # a worker process: say what goes wrong, not every detail
        logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    t0 = time.perf_counter()
    study = cached_study(task.study_file)
    trade = study.trade
    point = point_study(study, trade, task.values, task.point_id)
    rd = R.ResultsDir(point_dir(task.out, task.point_id))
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
    rec = point_record(task, trade, status="certified" if best else "not certified",
                       warm_from=" ".join(a for a, _ in warm if f"warm_{a}" in {r["run"] for r in runs}) or None,
                       runs=runs, best=best,
                       reason=None if best else " | ".join(f"{r['run']}: {_reason(r)}" for r in runs),
                       wall_s=time.perf_counter() - t0)
    drop_empty(rd, ("runs", "recorders", "figures"))
    R.write_json(point_summary_path(task.out, task.point_id), rec)
    return rec


def drop_empty(rd: R.ResultsDir, names) -> None:
    for d in names:
        if os.path.isdir(rd.sub(d)) and not os.listdir(rd.sub(d)):
            os.rmdir(rd.sub(d))


def point_record(task: PointTask, trade: TradeStudy, status: str, warm_from=None, runs=(), best=None,
                 reason=None, wall_s=0.0) -> dict:
    return {"point": task.point_id, "index": task.index, "values": dict(zip(trade.names, task.values)),
            "wave": task.wave, "ancestors": list(task.ancestors), "seed": task.seed, "status": status,
            "certified": best is not None, "warm_from": warm_from, "start": best["strategy"] if best else None,
            "objective": best["objective_refined"] if best else None,
            "figure_of_merit": best.get("figure_of_merit") if best else None,
            "evaluations": sum(int(r.get("evals") or 0) for r in runs), "reason": reason, "wall_s": wall_s,
            "best": best, "runs": list(runs)}
