"""IpoptDriver's evaluations at x (one model run and one total Jacobian per point, shared by IPOPT's
separate callbacks; failed trial points reported as evaluation errors) and the callback object cyipopt
calls (mdo.optimize.ipopt: the driver and its set-up)."""
from __future__ import annotations

import logging

import numpy as np
import openmdao.api as om
from openmdao.core.driver import RecordingDebugging


log = logging.getLogger("mdo.optimize.ipopt")  # the driver's logger: one name for its messages


def cyipopt_module():
    """cyipopt, imported where it is used, or an ImportError that says how to install it."""
    try:
        import cyipopt
    except ImportError as exc:  # the optional extra is not installed
        raise ImportError("IpoptDriver needs cyipopt: install the 'ipopt' extra "
                          "(pip install 'spaceplane-mdo[ipopt]', which brings the cyipopt-wheels "
                          "wheel with IPOPT inside)") from exc
    return cyipopt


class IpoptEvaluation:
    """The evaluation half of IpoptDriver (a mixin: the driver holds the layout, names and counters)."""

    # ------------------------------------------------------------------ evaluations at x
    def _reset_cache(self):
        self._x_cur = None
        self._cur_ok = False
        self._f_cur = None
        self._g_cur = None
        self._jac_cur = None

    def _at(self, x):
        return self._x_cur is not None and np.array_equal(x, self._x_cur)

    def _remember_current(self, x):
        """Cache the values of the model as it stands (just run at x)."""
        self._x_cur = np.array(x, dtype=float, copy=True)
        self._cur_ok = True
        self._jac_cur = None
        self._f_cur = float(np.asarray(self.get_objective_values(driver_scaling=True)[self._obj_name]).ravel()[0])
        cons = self.get_constraint_values(driver_scaling=True)
        g = np.empty(self._layout.m)
        for name, sl in self._layout.con_slices.items():
            g[sl] = np.asarray(cons[name]).ravel()
        self._g_cur = g

    def _evaluate(self, x):
        """Run the model at x (driver-scaled), recording the case. False where it raised AnalysisError or
        gave a non-finite objective or constraint."""
        if self._at(x):
            return self._cur_ok
        model = self._problem().model
        self._vectors["design_var"].set_data(np.asarray(x, dtype=float), driver_scaling=True)
        self._set_design_vars(driver_scaling=True)
        with RecordingDebugging(self._get_name(), self.iter_count, self):
            self.iter_count += 1
            try:
                with model._relevance.nonlinear_active("iter", active=self._model_ran):
                    self._run_solve_nonlinear()
            except om.AnalysisError as exc:
                model._clear_iprint()
                return self._failed(x, f"the model raised AnalysisError: {exc}")
        self._remember_current(x)
        if not (np.isfinite(self._f_cur) and np.all(np.isfinite(self._g_cur))):
            return self._failed(x, "non-finite objective or constraint values")
        return True

    def _failed(self, x, why):
        self.failed_evaluations += 1
        self._x_cur = np.array(x, dtype=float, copy=True)
        self._cur_ok = False
        self._jac_cur = None
        log.info("failed model evaluation at an IPOPT trial point (%s); IPOPT cuts its step", why)
        return False

    def _jacobian_at(self, x):
        """Total Jacobian of [objective; nonlinear constraints] at x, driver-scaled, dense array."""
        if not self._evaluate(x):
            raise cyipopt_module().CyIpoptEvaluationError("the model failed where IPOPT asked for derivatives")
        if self._jac_cur is None:
            try:
                J = self._compute_totals(of=[self._obj_name] + self._nl_cons, wrt=self._dv_names,
                                         return_format="array")
            except om.AnalysisError as exc:
                self._problem().model._clear_iprint()
                log.warning("derivatives failed at an accepted point (%s)", exc)
                raise cyipopt_module().CyIpoptEvaluationError(str(exc)) from exc
            J = np.atleast_2d(np.asarray(J, dtype=float))
            if not np.all(np.isfinite(J)):
                # IPOPT only differentiates at points it accepted: there is no step to cut, it stops
                # with an invalid-number status (reported in result.exit_status)
                log.warning("non-finite total derivatives at an accepted point")
                raise cyipopt_module().CyIpoptEvaluationError("non-finite total derivatives")
            self._jac_cur = J
        return self._jac_cur

    def _objective(self, x):
        if not self._evaluate(x):
            raise cyipopt_module().CyIpoptEvaluationError("the model failed at this trial point")
        return self._f_cur

    def _constraints(self, x):
        if not self._evaluate(x):
            raise cyipopt_module().CyIpoptEvaluationError("the model failed at this trial point")
        return self._g_cur.copy()

    def _gradient(self, x):
        return self._jacobian_at(x)[0].copy()

    def _jacobian(self, x):
        J = self._jacobian_at(x)[1:]
        return np.concatenate([J[self._nl_rows, self._nl_cols], self._lin_vals])

    def _intermediate(self, alg_mod, iter_count, *args):
        self.nlp_iterations = int(iter_count)
        return True


class _Callbacks:
    """The object cyipopt calls back; a separate one so that IPOPT sees only its own interface."""

    def __init__(self, driver):
        self._d = driver

    def objective(self, x):
        return self._d._objective(x)

    def gradient(self, x):
        return self._d._gradient(x)

    def constraints(self, x):
        return self._d._constraints(x)

    def jacobian(self, x):
        return self._d._jacobian(x)

    def jacobianstructure(self):
        return self._d._jac_rows, self._d._jac_cols

    def intermediate(self, alg_mod, iter_count, obj_value, inf_pr, inf_du, mu, d_norm, regularization_size,
                     alpha_du, alpha_pr, ls_trials):
        return self._d._intermediate(alg_mod, iter_count)
