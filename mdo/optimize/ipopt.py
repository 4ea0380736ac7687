"""IPOPT as an OpenMDAO driver, through cyipopt (the optional extra `ipopt`).

`IpoptDriver` works on any OpenMDAO problem (the project's trajectories, dymos phases, textbook
models). It hands IPOPT

- the design variables and their bounds, in the driver's scaling (ref/ref0, scaler/adder);
- every constraint as one row block of g(x) with cl <= g <= cu: equality (cl = cu), one- and
  two-sided inequality; linear constraints' Jacobian is computed once and kept;
- the Jacobian in sparse triplet form: the nonzero pattern is the one OpenMDAO's total colouring
  found (`driver.declare_coloring()`), so IPOPT's linear algebra sees the real sparsity; without
  a colouring the pattern is dense;
- no Hessian: IPOPT's limited-memory quasi-Newton update (`hessian_approximation`
  `limited-memory`) approximates it.

Failed trial points. When the model raises `AnalysisError` at a point (or its objective or
constraints are not finite there), the objective or constraint callback reports an evaluation error
to IPOPT (cyipopt's `CyIpoptEvaluationError`); IPOPT then cuts its line-search step and tries a
shorter one, the same back-off `BackoffScipyDriver` gives SLSQP. One bad trial point never ends the
solve; `failed_evaluations` counts them. IPOPT asks for derivatives only at points whose values it
accepted; if the derivatives fail or are not finite there, IPOPT stops with an invalid-number
status (reported, not raised). Any other exception is a bug and propagates.

IPOPT calls objective, constraints, gradient and Jacobian separately with the same x; consecutive
calls at one x share one model run and one total Jacobian.
"""
from __future__ import annotations

import logging

import numpy as np
import openmdao.api as om
from openmdao.core.driver import Driver, RecordingDebugging

from mdo.errors import InputError
from mdo.optimize.ipopt_evaluation import IpoptEvaluation, _Callbacks, cyipopt_module as _cyipopt

log = logging.getLogger(__name__)

#: IPOPT's own default for "no bound": |bound| >= 1e19 is infinite to it
_IPOPT_INF = 1e19
#: the statuses IPOPT reports as converged (Solve_Succeeded, Solved_To_Acceptable_Level)
_SUCCESS = (0, 1)


def _finite_bound(b, size, sign):
    """Bounds as a float array of `size`; None and |b| >= 1e19 become IPOPT's infinity."""
    if b is None:
        return np.full(size, sign * 1e20)
    out = np.broadcast_to(np.asarray(b, dtype=float), (size,)).copy()
    out[np.abs(out) >= _IPOPT_INF] = np.sign(out[np.abs(out) >= _IPOPT_INF]) * 1e20
    return out


def _add_option(nlp, key, val):
    """One IPOPT option; an integer given for a real-valued option is taken as that real."""
    tries = [val, float(val)] if isinstance(val, int) and not isinstance(val, bool) else [val]
    for v in tries:
        try:
            nlp.add_option(key, v)
            return
        except TypeError:
            pass
    nlp.close()
    raise InputError(f"IPOPT rejected the option {key} = {val!r}: not an IPOPT option, or not a value of its "
                     f"type", key=f"opt_settings.{key}")


class _Layout:
    """Where each design variable and each constraint sits in IPOPT's x and g vectors."""

    def __init__(self, dv_sizes: dict, con_sizes: dict):
        self.dv_slices, i = {}, 0
        for name, size in dv_sizes.items():
            self.dv_slices[name] = slice(i, i + size)
            i += size
        self.n = i
        self.con_slices, j = {}, 0
        for name, size in con_sizes.items():
            self.con_slices[name] = slice(j, j + size)
            j += size
        self.m = j


class IpoptDriver(IpoptEvaluation, Driver):
    """OpenMDAO driver running IPOPT (interior point, filter line search) on the problem.

    Options: `tol` (IPOPT's relative convergence tolerance on the scaled NLP), `max_iter`,
    `print_level` (0 silent .. 12), `linear_solver` (the wheel ships MUMPS), `hessian_approximation`,
    `mu_strategy`, `nlp_scaling_method`. `opt_settings` (a dict attribute, as on OpenMDAO's other
    optimiser drivers) takes any IPOPT option by its IPOPT name and overrides those options.

    After a run: `result` (success, model_evals, deriv_evals, runtime, exit_status = IPOPT's status
    message), `nlp_iterations` (IPOPT iterations), `failed_evaluations` (trial points where the model
    raised AnalysisError or gave non-finite values), `ipopt_info` (cyipopt's info dict: x, g, obj_val,
    multipliers, status).
    """

    def __init__(self, **kwargs):
        _cyipopt()  # fail early, with the install hint, where the extra is absent
        super().__init__(**kwargs)
        self.supports["optimization"] = True
        self.supports["inequality_constraints"] = True
        self.supports["equality_constraints"] = True
        self.supports["two_sided_constraints"] = True
        self.supports["linear_constraints"] = True
        self.supports["simultaneous_derivatives"] = True
        self.supports["total_jac_sparsity"] = True
        self.supports["gradients"] = True
        self.supports["multiple_objectives"] = False
        self.supports["integer_design_vars"] = False
        self.supports["distributed_design_vars"] = False
        self.supports["active_set"] = False
        self.supports._read_only = True
        self.opt_settings = {}
        self.nlp_iterations = 0
        self.failed_evaluations = 0
        self.ipopt_info = None
        self.fail = False
        self._model_ran = False
        self._reset_cache()

    def _declare_options(self):
        # 1e-6, not IPOPT's 1e-8: derivatives by finite differences (the transcription's default) leave
        # ~1e-7 of noise in the dual infeasibility, and IPOPT then wanders at 1e-8 until max_iter
        self.options.declare("tol", default=1e-6, lower=0.0,
                             desc="IPOPT's relative convergence tolerance (option 'tol') on the driver-scaled NLP")
        self.options.declare("max_iter", default=3000, lower=0, types=int,
                             desc="largest number of IPOPT iterations")
        self.options.declare("print_level", default=0, lower=0, upper=12, types=int,
                             desc="IPOPT's console output level (0 silent, 5 IPOPT's default)")
        self.options.declare("linear_solver", default="mumps",
                             desc="IPOPT's sparse linear solver ('mumps' is the one the wheel ships)")
        self.options.declare("hessian_approximation", default="limited-memory",
                             values=["limited-memory", "exact"],
                             desc="'limited-memory' (L-BFGS); 'exact' is not available: the driver "
                                  "has no Hessian of the Lagrangian")
        self.options.declare("mu_strategy", default="monotone", values=["monotone", "adaptive"],
                             desc="IPOPT's barrier parameter update")
        self.options.declare("nlp_scaling_method", default="gradient-based",
                             values=["gradient-based", "none", "equilibration-based", "user-scaling"],
                             desc="IPOPT's own scaling on top of the driver scaling")

    def _get_name(self):
        return "IPOPT"

    def _setup_driver(self, problem):
        super()._setup_driver(problem)
        if len(self._objs) > 1:
            raise InputError(f"IpoptDriver takes one objective; the problem has {len(self._objs)}: "
                             f"{sorted(self._objs)}", key="objective")
        if self.options["hessian_approximation"] == "exact":
            raise InputError("IpoptDriver has no Hessian of the Lagrangian: expected "
                             "'limited-memory', found 'exact'", key="hessian_approximation")
        self._model_ran = False

    # ------------------------------------------------------------------ run
    def run(self):
        self.result.reset()
        problem = self._problem()
        model = problem.model
        self.iter_count = 0
        self.nlp_iterations = 0
        self.failed_evaluations = 0
        self.ipopt_info = None
        self._total_jac = None
        self._total_jac_linear = None
        self._exit_message = "NOT_RUN"
        self._reset_cache()
        self._check_for_missing_objective()
        self._check_for_invalid_desvar_values()

        with RecordingDebugging(self._get_name(), self.iter_count, self):
            self.iter_count += 1
            try:
                with model._relevance.nonlinear_active("iter", active=False):
                    self._run_solve_nonlinear()
            except om.AnalysisError as exc:
                model._clear_iprint()
                self._exit_message = f"the model failed at the starting point: {exc}"
                log.warning("IPOPT not started: %s", self._exit_message)
                self.fail = True
                return True
        self._model_ran = True
        problem.get_total_coloring(self._coloring_info, run_model=False)

        self._setup_nlp()
        x0 = np.concatenate([np.atleast_1d(v).ravel()
                             for v in self.get_design_var_values(driver_scaling=True).values()])
        self._remember_current(x0)
        if not (np.isfinite(self._f_cur) and np.all(np.isfinite(self._g_cur))):
            self._exit_message = "the model gave non-finite objective or constraints at the starting point"
            log.warning("IPOPT not started: %s", self._exit_message)
            self.fail = True
            return True
        nlp = _cyipopt().Problem(n=int(self._layout.n), m=int(self._layout.m), problem_obj=_Callbacks(self),
                               lb=self._lb, ub=self._ub, cl=self._cl, cu=self._cu)
        for key, val in self._ipopt_options().items():
            _add_option(nlp, key, val)
        try:
            x, info = nlp.solve(x0)
        finally:
            nlp.close()
        self.ipopt_info = info
        status = int(info["status"])
        msg = info["status_msg"]
        msg = msg.decode() if isinstance(msg, bytes) else str(msg)
        self._exit_message = f"{msg} (IPOPT status {status})"
        self.fail = status not in _SUCCESS

        # leave the model at IPOPT's answer (it may not be the last point evaluated)
        if not self._at(x) or not self._cur_ok:
            self._evaluate(x)
        log.info("IPOPT: %s; %d iterations, %d model evaluations (%d failed), %d derivative evaluations",
                 self._exit_message, self.nlp_iterations, self.result.model_evals,
                 self.failed_evaluations, self.result.deriv_evals)
        return self.fail

    def get_exit_status(self):
        return getattr(self, "_exit_message", "NOT_RUN")

    def _ipopt_options(self) -> dict:
        o = self.options
        opts = {"tol": float(o["tol"]), "max_iter": int(o["max_iter"]), "print_level": int(o["print_level"]),
                "linear_solver": o["linear_solver"], "hessian_approximation": o["hessian_approximation"],
                "mu_strategy": o["mu_strategy"], "nlp_scaling_method": o["nlp_scaling_method"],
                "sb": "yes"}  # no IPOPT banner on stdout
        for key, val in self.opt_settings.items():
            if not isinstance(key, str) or not isinstance(val, (str, int, float)):
                raise InputError(f"IPOPT options are name: str|int|float pairs; found {key!r}: {val!r}",
                                 key="opt_settings")
            opts[key] = val
        return opts

    # ------------------------------------------------------------------ the NLP's layout
    def _setup_nlp(self):
        dvs = self._designvars
        dv_bounds = self._autoscaler.get_bounds_scaling("design_var")
        con_bounds = self._autoscaler.get_bounds_scaling("constraint")
        self._obj_name = next(iter(self._objs))
        self._dv_names = list(dvs)
        self._nl_cons = [n for n in self._get_ordered_nl_responses() if n in self._cons]
        self._lin_cons = [n for n, m in self._cons.items() if m["linear"]]
        sizes = {n: self._con_size(n) for n in self._nl_cons + self._lin_cons}
        self._layout = lay = _Layout({n: dvs[n]["size"] for n in self._dv_names}, sizes)

        self._lb = np.empty(lay.n)
        self._ub = np.empty(lay.n)
        for name, sl in lay.dv_slices.items():
            size = sl.stop - sl.start
            self._lb[sl] = _finite_bound(dv_bounds[name].lower, size, -1.0)
            self._ub[sl] = _finite_bound(dv_bounds[name].upper, size, 1.0)
        self._cl = np.empty(lay.m)
        self._cu = np.empty(lay.m)
        for name, sl in lay.con_slices.items():
            size = sl.stop - sl.start
            b = con_bounds[name]
            if self._cons[name]["equals"] is not None:
                self._cl[sl] = self._cu[sl] = np.broadcast_to(np.asarray(b.equals, float), (size,))
            else:
                self._cl[sl] = _finite_bound(b.lower, size, -1.0)
                self._cu[sl] = _finite_bound(b.upper, size, 1.0)

        self._lin_jac = None
        if self._lin_cons:
            self._lin_jac = np.atleast_2d(self._compute_totals(of=self._lin_cons, wrt=self._dv_names,
                                                               return_format="array"))
        self._setup_structure()

    def _con_size(self, name):
        meta = self._cons[name]
        if meta["indices"] is not None:
            return meta["indices"].indexed_src_size
        return meta["global_size"] if meta["distributed"] else meta["size"]

    def _setup_structure(self):
        """Rows and columns of the constraint Jacobian's nonzeros: the total colouring's pattern for the
        nonlinear constraints (dense where there is none), the nonzeros of the fixed linear Jacobian."""
        lay = self._layout
        n_nl = sum(lay.con_slices[c].stop - lay.con_slices[c].start for c in self._nl_cons)
        pattern = self._coloring_pattern(n_nl)
        if pattern is None:
            rows, cols = np.divmod(np.arange(n_nl * lay.n), lay.n)
            self.sparse_jacobian = False
        else:
            rows, cols = pattern
            self.sparse_jacobian = True
        self._nl_rows, self._nl_cols = rows.astype(np.int64), cols.astype(np.int64)
        if self._lin_jac is not None:
            lr, lc = np.nonzero(self._lin_jac)
            self._lin_vals = self._lin_jac[lr, lc]
            self._lin_rows = (lr + n_nl).astype(np.int64)
            self._lin_cols = lc.astype(np.int64)
        else:
            self._lin_vals = np.zeros(0)
            self._lin_rows = self._lin_cols = np.zeros(0, np.int64)
        self._jac_rows = np.concatenate([self._nl_rows, self._lin_rows])
        self._jac_cols = np.concatenate([self._nl_cols, self._lin_cols])
        log.debug("IPOPT Jacobian: %d x %d, %d nonzeros (%s)", lay.m, lay.n, self._jac_rows.size,
                  "colouring pattern" if self.sparse_jacobian else "dense")

    def _coloring_pattern(self, n_nl):
        coloring = self._coloring_info.coloring
        if coloring is None or n_nl == 0:
            return None
        try:
            sparsity = coloring.get_subjac_sparsity()
        except RuntimeError:
            sparsity = None
        if not sparsity:
            return None
        lay = self._layout
        rows, cols = [], []
        for con in self._nl_cons:
            sub = sparsity.get(con) or sparsity.get(self._cons[con]["source"])
            if sub is None:
                log.debug("no colouring sparsity for constraint %s: dense Jacobian", con)
                return None
            r0 = lay.con_slices[con].start
            for dv in self._dv_names:
                blk = sub.get(dv) or sub.get(self._designvars[dv]["source"])
                if blk is None:
                    log.debug("no colouring sparsity for %s wrt %s: dense Jacobian", con, dv)
                    return None
                r, c, _ = blk
                rows.append(np.asarray(r) + r0)
                cols.append(np.asarray(c) + lay.dv_slices[dv].start)
        return np.concatenate(rows), np.concatenate(cols)
