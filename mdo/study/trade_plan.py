"""The plan of a trade study: its points in plan order, each with its wave and the points it may warm-start
from (the order of solving is told in `mdo.study.trade`), and where each point's results go."""
from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from mdo.errors import InputError
from mdo.study import results as R
from mdo.study.spec import Study
from mdo.study.trade_schema import TradeStudy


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
    trade = trade_of(study)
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


def trade_of(study: Study) -> TradeStudy:
    if study.trade is None:
        raise InputError("the study has no trade section; `mdo trade` needs one (docs/study-format.md, "
                         "Trade studies)", file=study.file, key="trade")
    return study.trade


def point_dir(out: str, pid: str) -> str:
    return os.path.join(out, "points", pid)


def point_summary_path(out: str, pid: str) -> str:
    """The point's record: written last, so a point that has one has finished."""
    return os.path.join(point_dir(out, pid), "summary.json")


def read_point_summary(out: str, pid: str) -> dict | None:
    """The point's record, or None where it has none (not finished, or its file cut short by a stop)."""
    try:
        return R.read_json(point_summary_path(out, pid))
    except (OSError, ValueError):
        return None
