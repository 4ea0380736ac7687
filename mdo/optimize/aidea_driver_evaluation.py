"""How the AIDEA driver evaluates candidates: through the model's (or a subsystem's) batch evaluator when
there is one, else point by point, spread over the executor; rows [objective, constraint vector] in driver
units."""
from __future__ import annotations

import logging

import numpy as np
from openmdao.core.driver import RecordingDebugging

from mdo.optimize.aidea_driver_design import _unscale
from mdo.optimize.penalty import scale as _scale

# one logger for the whole driver, as before it was split into modules
log = logging.getLogger("mdo.optimize.driver")


class _Evaluation:
    """The evaluation part of `mdo.optimize.driver.AIDEADriver` (a mixin of the driver's own state)."""

    def _response_names(self) -> set:
        return {self._obj_name, *self._cons}

    def _find_batch_evaluator(self):
        """The model, or the outermost subsystem, with evaluate_design_batch whose responses cover the driver's.

        A Trajectory tells its responses without evaluating (its batch evaluator's `responses`); any other
        candidate subsystem is probed once at the current design point (not counted in the budget).
        """
        model = self._problem().model
        if callable(getattr(model, "evaluate_design_batch", None)):
            return model
        need = self._response_names()
        for sub in model.system_iter(recurse=True):
            if not callable(getattr(sub, "evaluate_design_batch", None)):
                continue
            batch = getattr(sub, "batch", None)
            if batch is not None and callable(getattr(batch, "responses", None)):
                covered = need <= set(batch.responses())
            else:
                covered = self._probe(sub, need)
            if covered:
                log.info("AIDEA driver: batch evaluation by subsystem %r", sub.pathname)
                return sub
            log.info("AIDEA driver: subsystem %r has evaluate_design_batch but does not compute every response "
                     "of the driver; not used", sub.pathname)
        return None

    def _probe(self, sub, need) -> bool:
        x = self._current_point()
        dv = {name: _unscale(x[s], self._designvars[name])[None, :] for name, s in self._layout}
        try:
            return need <= set(sub.evaluate_design_batch(dv))
        except Exception as err:
            log.debug("probe of %s's batch evaluator failed: %s", sub.pathname, err)
            return False

    def _rows(self, obj, cons, n: int) -> np.ndarray:
        g = self.penalty.flatten(cons, n)
        return np.hstack([np.asarray(obj, dtype=float).reshape(n, 1), g])

    def _eval_batch_model(self, x: np.ndarray) -> np.ndarray:
        dv = {name: _unscale(x[:, s], self._designvars[name]) for name, s in self._layout}
        n = x.shape[0]
        try:
            out = self._batch_system.evaluate_design_batch(dv)
            obj = _scale(np.asarray(out[self._obj_name], dtype=float).reshape(n), self._objs[self._obj_name])
            cons = {c: _scale(np.asarray(out[c], dtype=float).reshape(n, -1), self._cons[c]) for c in self._cons}
            return self._rows(obj, cons, n)
        except Exception as err:
            log.warning("batch evaluation of %d candidates failed: %s; marking them infeasible", len(x), err)
            return np.full((n, 1 + self.penalty.size), np.nan)

    def _eval_point(self, x: np.ndarray) -> np.ndarray:
        self._set_x(x)
        record = self._record_mode == "evaluation"
        try:
            if record:
                with RecordingDebugging(self._get_name(), self.iter_count, self) as rec:
                    self.iter_count += 1
                    self._run_solve_nonlinear()
                    rec.abs = rec.rel = 0.0
            else:
                self.iter_count += 1
                self._run_solve_nonlinear()
            obj = self.get_objective_values(driver_scaling=True)[self._obj_name]
            cons = self.get_constraint_values(driver_scaling=True)
        except Exception as err:  # AnalysisError or any failure: an infeasible candidate
            log.debug("model evaluation failed: %s", err)
            self._problem().model._clear_iprint()
            return np.full(1 + self.penalty.size, np.nan)
        return self._rows(np.atleast_1d(obj), {c: np.atleast_2d(v) for c, v in cons.items()}, 1)[0]

    def _eval_local(self, x: np.ndarray) -> np.ndarray:
        if self._use_batch:
            return self._eval_batch_model(x)
        return np.vstack([self._eval_point(row) for row in x]).reshape(len(x), 1 + self.penalty.size)

    def _fitness(self, x: np.ndarray) -> np.ndarray:
        """Rows (n, 1 + m): the objective and the constraint vector of each candidate (aidea's constrained form)."""
        x = np.atleast_2d(x)
        return np.asarray(self._executor.map_batch(self._eval_local, x)).reshape(len(x), 1 + self.penalty.size)
