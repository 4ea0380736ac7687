"""A gradient driver that backs off from failed model evaluations.

OpenMDAO's `ScipyOptimizeDriver` stores the first exception raised while it evaluates the
model and re-raises it at the next constraint call, so one line-search trial that leaves a
model's domain (a propagation that diverges and raises `AnalysisError`) ends the whole solve.
pyOptSparse drivers instead report such a point as failed and the optimiser backs off.

`BackoffScipyDriver` gives SLSQP the same behaviour: when the model raises `AnalysisError`
while evaluating the objective at a trial point, that point gets the objective of the last
good point plus a large margin, and the constraint values of the last good point. SLSQP's
line search sees a much worse merit value and shortens the step. Any other exception, and an
`AnalysisError` during a gradient evaluation (the optimiser only asks for gradients at
accepted points), still propagate as before.

It also hands SLSQP its constraints as two vector functions (the equalities and the inequalities)
instead of OpenMDAO's one scalar function per constraint element: with hundreds of elements
(multiple-shooting defects, path constraints) SciPy's calls of those functions were about a tenth of
a solve of dymos's climb (profiled). The vectors hold the same values in the same order, so SLSQP
takes the same steps.

Option `restarts`: SLSQP stops when a step changes the objective by less than `tol`, which a poor
quasi-Newton model can make happen far from the optimum (on the ascent, 100 to 250 kg above it from
some starts). With restarts > 0 a successful solve is followed by another from its solution, with a
fresh model, while that still gains more than `tol`.
"""
from __future__ import annotations

import logging

import numpy as np
import openmdao.api as om
import openmdao.drivers.scipy_optimizer as _scipy_optimizer

log = logging.getLogger(__name__)

# the DriverResult fields a restart adds to
_COUNTS = ("model_evals", "deriv_evals", "model_time", "deriv_time")


class BackoffScipyDriver(om.ScipyOptimizeDriver):
    """`ScipyOptimizeDriver` whose objective treats an `AnalysisError` as a failed, worse point.

    Option `failure_margin` (driver-scaled objective units) is added to the last good objective
    at a failed point. `failed_evaluations` counts the failed points of the last run. Option
    `restarts`: see the module docstring; `result` counts the evaluations of every solve.
    """

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.failed_evaluations = 0
        self._last_good = None

    def _declare_options(self):
        super()._declare_options()
        self.options.declare("failure_margin", default=1e6, lower=0.0,
                             desc="added to the last good (scaled) objective at a point where the model "
                                  "raised AnalysisError")
        self.options.declare("restarts", default=0, types=int, lower=0,
                             desc="after a solve that succeeds, solve again from its solution (a fresh "
                                  "quasi-Newton model) up to this many times, while a solve still lowers the "
                                  "scaled objective by more than tol")

    def run(self):
        self.failed_evaluations = 0
        self._last_good = None
        fail = self._solve()
        for _ in range(self.options["restarts"]):
            if fail or self._scipy_optimize_result is None:
                break
            # model units: OpenMDAO's _set_design_var sets the value as it is (the unscaling is in _set_design_vars)
            before = float(self._scipy_optimize_result.fun)
            x_before = {k: np.copy(v) for k, v in self.get_design_var_values(driver_scaling=False).items()}
            counts = [getattr(self.result, f) for f in _COUNTS]
            again = self._solve()  # (OpenMDAO's run resets the result's counts)
            for f, earlier in zip(_COUNTS, counts):
                setattr(self.result, f, getattr(self.result, f) + earlier)
            after = float(self._scipy_optimize_result.fun)
            if again or not after <= before:  # the restart went wrong: back to the solution it started from
                for name, value in x_before.items():
                    self._set_design_var(name, value)
                self._run_solve_nonlinear()
                break
            log.debug("SLSQP restarted from its solution: objective %.10g -> %.10g", before, after)
            if before - after <= self.options["tol"]:
                break
        return fail

    def _solve(self):
        """One SLSQP run (any other optimizer: the base driver's run); True if it failed."""
        if self.options["optimizer"] != "SLSQP":
            return super().run()
        # OpenMDAO's run builds the per-element constraints and calls its module's `minimize`: that call
        # gets them merged, for this run only
        real = _scipy_optimizer.minimize

        def minimize(fun, x0, *args, constraints=(), **kwargs):
            return real(fun, x0, *args, constraints=_merged_constraints(self, constraints), **kwargs)

        _scipy_optimizer.minimize = minimize
        try:
            return super().run()
        finally:
            _scipy_optimizer.minimize = real

    def _objfunc(self, x_new):
        f_new = super()._objfunc(x_new)
        exc = self._exc_info
        if exc is None:
            self._last_good = (f_new, {k: np.copy(v) for k, v in self._con_cache.items()})
            return f_new
        if not issubclass(exc[0], om.AnalysisError) or self._last_good is None:
            return f_new  # the base class re-raises it at the next constraint call
        self._exc_info = None
        self.failed_evaluations += 1
        f_good, cons_good = self._last_good
        self._con_cache = {k: np.copy(v) for k, v in cons_good.items()}
        log.info("model evaluation failed at a trial point (%s); backing off", exc[1])
        return f_good + self.options["failure_margin"] * (1.0 + abs(f_good))


def _merged_constraints(driver, constraints):
    """OpenMDAO's per-element SLSQP constraints (dicts whose args are [name, double-sided, index]) as one
    vector constraint per type, in the order SLSQP stacks them (its equalities, then its inequalities, each
    in list order); anything else is returned unchanged."""
    kinds = {"eq": [], "ineq": []}
    for c in constraints:
        args = c.get("args") if isinstance(c, dict) else None
        if not (isinstance(args, list) and len(args) == 3 and args[0] in driver._cons and c["type"] in kinds):
            return constraints
        kinds[c["type"]].append(tuple(args))
    return [_Elements(driver, kind, elements).as_dict() for kind, elements in kinds.items() if elements]


def _element_terms(bounds, meta, dbl, j):
    """(sign, offset) of one element's value sign * c + offset, and its gradient's sign, by the rules of
    OpenMDAO's `_confunc` (scaled bounds) and `_congradfunc` (the constraint's own lower bound)."""
    if meta["equals"] is not None:
        return 1.0, -bounds.equals[j], 1.0
    upper = np.inf if bounds.upper is None else bounds.upper[j]
    lower = -np.inf if bounds.lower is None else bounds.lower[j]
    down = dbl or np.isneginf(lower)
    lo = meta["lower"]
    lo = lo[j] if isinstance(lo, np.ndarray) else lo
    return (-1.0 if down else 1.0), (upper if down else -lower), \
        (-1.0 if (dbl or lo is None or np.isneginf(lo)) else 1.0)


class _Elements:
    """The values and gradients of a list of constraint elements, each as OpenMDAO's driver gives it for one
    element (`_confunc`, `_congradfunc`): c - equals, c - lower or upper - c, from the driver's caches. The
    values are sign * c + offset, which is the same floating-point operation as OpenMDAO's subtraction."""

    def __init__(self, driver, kind, elements):
        self.driver, self.kind = driver, kind
        bounds = driver._autoscaler.get_bounds_scaling("constraint")
        names = list(dict.fromkeys(name for name, _, _ in elements))
        start = dict(zip(names, np.cumsum([0] + [driver._cons[n]["size"] for n in names[:-1]])))
        self.names = names
        self.pos = np.array([start[name] + j for name, _, j in elements], dtype=int)
        self.rows = np.array([driver._con_idx[name] + j for name, _, j in elements], dtype=int)
        self.linear = np.array([bool(driver._cons[name]["linear"]) for name, _, _ in elements])
        terms = np.array([_element_terms(bounds[name], driver._cons[name], dbl, j) for name, dbl, j in elements])
        self.sign, self.offset, self.gsign = terms.T

    def values(self, x):
        d = self.driver
        if d._exc_info is not None:
            d._reraise()
        flat = np.concatenate([np.ravel(d._con_cache[n]) for n in self.names])
        return self.sign * flat[self.pos] + self.offset

    def jacobian(self, x):
        d = self.driver
        if d._exc_info is not None:
            d._reraise()
        out = np.empty((self.pos.size, len(x)))
        nonlinear = ~self.linear
        if nonlinear.any():
            if d._grad_cache is None:
                d._gradfunc(x)
            out[nonlinear] = self.gsign[nonlinear, None] * np.asarray(d._grad_cache)[self.rows[nonlinear]]
        if self.linear.any():
            out[self.linear] = self.gsign[self.linear, None] * np.asarray(d._lincongrad_cache)[self.rows[self.linear]]
        return out

    def as_dict(self):
        return {"type": self.kind, "fun": self.values, "jac": self.jacobian}
