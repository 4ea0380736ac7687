"""Counted, fault-tolerant evaluation of the objective for AIDEA.

Maps working coordinates (unit cube or raw) to the caller's coordinates, calls
the objective on a batch or point by point, turns NaN, a wrong value or an
exception into +inf (an infeasible point that still counts), enforces the
evaluation budget and keeps the best point ever evaluated.

With a constraint layout (`mdo.optimize.penalty.PenaltyLayout`) the function
returns the objective and the constraint vector of each point -- a tuple
(f (n,), g (n, m)) or one array (n, 1 + m) -- and the fitness AIDEA sees is the
layout's eq. 5 penalty; `full` gives all three to the constrained local search.
"""
from __future__ import annotations

import logging
from typing import Callable

import numpy as np

log = logging.getLogger(__name__)


class BudgetError(RuntimeError):
    """More evaluations were asked for than the budget has left (a bug in the caller)."""


class Evaluator:
    def __init__(self, fun: Callable, lower: np.ndarray, upper: np.ndarray, space: str,
                 max_evals: int, batch: bool = True, layout=None):
        self.fun = fun
        self.lower = lower
        self.upper = upper
        self.range = upper - lower
        self.unit = space == "unit"
        self.max_evals = int(max_evals)
        self.batch = batch
        self.layout = layout
        self.m = 0 if layout is None else layout.size
        self.nfev = 0
        self.n_failed = 0
        self.best_x = None  # raw coordinates
        self.best_f = np.inf

    @property
    def remaining(self) -> int:
        return self.max_evals - self.nfev

    def to_raw(self, xw: np.ndarray) -> np.ndarray:
        return self.lower + xw * self.range if self.unit else np.array(xw, dtype=float)

    def to_unit(self, xr: np.ndarray) -> np.ndarray:
        return (xr - self.lower) / self.range

    def to_work(self, xr: np.ndarray) -> np.ndarray:
        return self.to_unit(xr) if self.unit else np.array(xr, dtype=float)

    def work_to_unit(self, xw: np.ndarray) -> np.ndarray:
        return np.array(xw, dtype=float) if self.unit else self.to_unit(xw)

    def unit_to_work(self, xu: np.ndarray) -> np.ndarray:
        return np.array(xu, dtype=float) if self.unit else self.lower + xu * self.range

    def __call__(self, xw: np.ndarray) -> np.ndarray:
        return self.full(xw)[0]

    def full(self, xw: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(phi (n,), f (n,), g (n, m)) at the rows of xw; counts n evaluations."""
        xw = np.atleast_2d(xw)
        n = xw.shape[0]
        if n > self.remaining:
            raise BudgetError(f"{n} evaluations asked for, {self.remaining} left of {self.max_evals}")
        xr = self.to_raw(xw)
        rows = self._batch(xr) if self.batch else np.vstack([self._one(x, point=True) for x in xr])
        f, g = rows[:, 0].copy(), rows[:, 1:]
        if self.layout is None:
            phi = np.where(np.isnan(f), np.inf, f)
        else:
            phi = self.layout(f, g)
        self.n_failed += int(np.isinf(phi).sum())
        self.nfev += n
        k = int(np.argmin(phi))
        if phi[k] < self.best_f or self.best_x is None:
            self.best_f, self.best_x = float(phi[k]), xr[k].copy()
        return phi, f, g

    def _rows(self, out, n: int) -> np.ndarray:
        """The function's output as (n, 1 + m) rows; raises ValueError on a wrong shape."""
        if self.layout is None:
            f = np.asarray(out, dtype=float).reshape(-1)
            if f.size != n:
                raise ValueError(f"objective returned {f.size} values for {n} points")
            return f[:, None]
        if isinstance(out, tuple):
            f = np.asarray(out[0], dtype=float).reshape(n, 1)
            g = np.asarray(out[1], dtype=float).reshape(n, self.m)
            return np.hstack([f, g])
        return np.asarray(out, dtype=float).reshape(n, 1 + self.m)

    def _batch(self, xr: np.ndarray) -> np.ndarray:
        try:
            return self._rows(self.fun(xr), xr.shape[0])
        except Exception as err:  # one bad point must not sink the batch: retry one by one
            log.debug("batch evaluation failed (%s); evaluating the %d points one by one", err, xr.shape[0])
            return np.vstack([self._one(x, point=False) for x in xr])

    def _one(self, x: np.ndarray, point: bool) -> np.ndarray:
        try:
            out = self.fun(x.copy()) if point else self.fun(x[None, :])
            if point and self.layout is not None and isinstance(out, tuple):
                out = (np.atleast_1d(out[0]), np.atleast_2d(out[1]))
            return self._rows(out, 1)
        except Exception as err:
            log.debug("objective failed at %s: %s", x, err)
            return np.full((1, 1 + self.m), np.nan)
