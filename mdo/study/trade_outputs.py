"""What a trade study writes: trade.csv and timing.csv, the sensitivities, trade_summary.json and its figures,
and the Markdown table `mdo trade` prints."""
from __future__ import annotations

import logging

import numpy as np

from mdo.study import results as R
from mdo.study.spec import Study
from mdo.study.trade_plan import PointTask
from mdo.study.trade_schema import TradeStudy

# one logger for the trade, as before it was split into modules
_log = logging.getLogger("mdo.study.trade")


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
