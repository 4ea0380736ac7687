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

from mdo.errors import InputError
from mdo.study import results as R
from mdo.study.spec import Study
from mdo.study.trade_outputs import sensitivities, table_md, write_trade_csv, write_trade_outputs
from mdo.study.trade_plan import PointTask, plan_points, point_ids, point_summary_path, read_point_summary, trade_of
from mdo.study.trade_point import WARM_TRIES, drop_empty, execute_point, point_record
from mdo.study.trade_point import _figure_of_merit, _warm_guesses  # noqa: F401  (the tests reach them here)
from mdo.study.trade_schema import TradeStudy, point_study

__all__ = ["run_trade", "finished_points", "plan_points", "point_ids", "PointTask", "execute_point", "WARM_TRIES",
           "sensitivities", "table_md", "write_trade_csv", "write_trade_outputs", "point_study", "TradeStudy"]

_log = logging.getLogger(__name__)


def finished_points(out: str, tasks: list[PointTask]) -> dict[str, dict]:
    """Records of the planned points that finished (their values as planned)."""
    done = {}
    for t in tasks:
        rec = read_point_summary(out, t.point_id)
        if rec is not None and [rec.get("values", {}).get(k) for k in rec.get("values", {})] == list(t.values):
            done[t.point_id] = rec
    return done


def run_trade(study: Study, workers: int = 1, executor: str = "local", out: str | None = None,
              resume: bool = False, progress: bool | None = None) -> dict:
    """Run (or resume) the trade study; returns the trade summary. Ctrl-C or SIGTERM stops after saving the
    finished points (the outputs then cover those; --resume completes them)."""
    from mdo.parallel import EXECUTORS, Interruptible, Progress, run_tasks

    trade = trade_of(study)
    if executor not in EXECUTORS:
        raise InputError(f"one of {', '.join(EXECUTORS)} expected, found {executor!r}", key="--executor")
    out = out or study.outputs.dir
    rd = R.ResultsDir(out)
    rd.prepare(study, resume)
    drop_empty(rd, ("runs", "solutions", "histories", "recorders"))  # a trade keeps these per point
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
            rec = point_record(task, trade, status="failed", reason=f"{type(rec).__name__}: {rec}")
            R.write_json(point_summary_path(out, task.point_id), rec)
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
