"""BackoffScipyDriver: SLSQP backs off from points where the model raises AnalysisError."""
import numpy as np
import openmdao.api as om
import pytest

from helpers import Bowl as BaseBowl
from mdo.optimize.gradient import BackoffScipyDriver


class Bowl(BaseBowl):
    """Undefined for x > 4: SLSQP's first step from x = 0 (a unit-Hessian Newton step, to x = 6) lands in
    the undefined region."""

    edge = 4.0


def build(driver):
    p = om.Problem(reports=False)
    p.model.add_subsystem("bowl", Bowl(), promotes=["*"])
    p.model.add_design_var("x", lower=-10.0, upper=10.0)
    p.model.add_design_var("y", lower=-10.0, upper=10.0)
    p.model.add_objective("f")
    p.model.add_constraint("g", upper=1.5)     # active: the optimum is (2.75, -1.25)
    p.driver = driver
    p.setup()
    return p


def test_plain_scipy_driver_dies_on_the_failed_trial():
    p = build(om.ScipyOptimizeDriver(optimizer="SLSQP", tol=1e-10, disp=False))
    with pytest.raises(om.AnalysisError):
        p.run_driver()


def test_backoff_driver_converges_through_failed_trials():
    p = build(BackoffScipyDriver(optimizer="SLSQP", tol=1e-10, disp=False))
    p.run_driver()
    assert p.driver.result.success
    assert p.driver.failed_evaluations >= 1
    assert max(p.model.bowl.trials) > 4.0           # it did step into the undefined region
    # on x + y = 1.5: f = (x-3)^2 + (2.5-x)^2, minimal at x = 2.75
    assert p.get_val("x")[0] == pytest.approx(2.75, abs=1e-6)
    assert p.get_val("y")[0] == pytest.approx(-1.25, abs=1e-6)


def test_other_exceptions_still_propagate():
    class Broken(Bowl):
        def compute(self, inputs, outputs):
            if inputs["x"][0] > 4.0:
                raise RuntimeError("a bug, not a domain error")
            super().compute(inputs, outputs)

    p = om.Problem(reports=False)
    p.model.add_subsystem("bowl", Broken(), promotes=["*"])
    p.model.add_design_var("x", lower=-10.0, upper=10.0)
    p.model.add_objective("f")
    p.driver = BackoffScipyDriver(optimizer="SLSQP", disp=False)
    p.setup()
    with pytest.raises(RuntimeError, match="a bug"):
        p.run_driver()


def _constrained(driver):
    """Equalities, double- and one-sided inequalities, a linear constraint and an indexed one, all active or
    near: SLSQP sees every kind of element OpenMDAO's driver makes."""
    p = om.Problem(reports=False)
    p.model.add_subsystem("c", om.ExecComp(
        ["f = (x[0] - 1)**2 + (x[1] - 2)**2 + (x[2] - 3)**2 + x[0] * x[1]", "s = x[0] + x[1] + x[2]",
         "q = x**2", "d = x[0] - x[2]", "lin = 2 * x[0] - x[1]", "cube = x**3"],
        x={"shape": 3}, q={"shape": 3}, cube={"shape": 3}), promotes=["*"])
    p.model.add_design_var("x", lower=-10.0, upper=10.0)
    p.model.add_objective("f")
    p.model.add_constraint("s", equals=3.0)
    p.model.add_constraint("q", lower=-1.0, upper=[4.0, 9.0, 2.0])
    p.model.add_constraint("d", upper=0.5)
    p.model.add_constraint("x", indices=[1], lower=-1.0, alias="x1_floor")
    p.model.add_constraint("lin", upper=1.0, linear=True)
    p.model.add_constraint("cube", indices=[0, 2], lower=-50.0, ref=10.0)
    p.driver = driver
    p.setup()
    p.set_val("x", [0.3, 0.4, 0.5])
    return p


def test_merged_constraints_give_slsqp_the_same_steps(monkeypatch):
    import openmdao.drivers.scipy_optimizer as so
    import scipy.optimize

    plain = _constrained(om.ScipyOptimizeDriver(optimizer="SLSQP", tol=1e-12, disp=False))
    plain.run_driver()
    handed = []

    def spy(*args, constraints=(), **kwargs):
        handed.append(constraints)
        return scipy.optimize.minimize(*args, constraints=constraints, **kwargs)

    monkeypatch.setattr(so, "minimize", spy)
    merged = _constrained(BackoffScipyDriver(optimizer="SLSQP", tol=1e-12, disp=False))
    merged.run_driver()
    # one equality block and one inequality block instead of 1 + 2*3 + 1 + 1 + 1 + 2 elements
    assert [c["type"] for c in handed[0]] == ["eq", "ineq"]
    assert len(handed[0][0]["fun"](merged.driver.get_design_var_values()["x"])) == 1
    assert plain.driver.result.success and merged.driver.result.success
    assert merged.driver._scipy_optimize_result.nit == plain.driver._scipy_optimize_result.nit
    assert merged.get_val("x").tolist() == plain.get_val("x").tolist()  # bit for bit
    assert merged.get_val("f")[0] == plain.get_val("f")[0]
    # the optimum honours every constraint
    x = merged.get_val("x")
    assert x.sum() == pytest.approx(3.0, abs=1e-9)
    assert np.all(x ** 2 <= np.array([4.0, 9.0, 2.0]) + 1e-9)
    assert x[0] - x[2] <= 0.5 + 1e-9 and 2 * x[0] - x[1] <= 1.0 + 1e-9 and x[1] >= -1.0 - 1e-9
    # OpenMDAO's module is left as it was
    assert so.minimize is spy


def _rosenbrock(restarts, **x_scaling):
    p = om.Problem(reports=False)
    p.model.add_subsystem("c", om.ExecComp("f = (1 - x)**2 + 100 * (y - x**2)**2"), promotes=["*"])
    p.model.add_design_var("x", lower=-5.0, upper=5.0, **x_scaling)
    p.model.add_design_var("y", lower=-5.0, upper=5.0)
    p.model.add_objective("f")
    # a loose tol: SLSQP declares success on a small step half way along the valley
    p.driver = BackoffScipyDriver(optimizer="SLSQP", tol=0.1, disp=False, restarts=restarts)
    p.setup()
    p.set_val("x", -1.2)
    p.set_val("y", 1.0)
    p.run_driver()
    return p


def test_a_restart_from_an_early_stop_goes_on_down():
    once, again, more = _rosenbrock(0), _rosenbrock(1), _rosenbrock(5)
    assert once.driver.result.success and again.driver.result.success and more.driver.result.success
    f0, f1, f5 = (float(p.get_val("f")[0]) for p in (once, again, more))
    assert f0 > 1.0  # the early stop, far from the minimum f = 0 at (1, 1)
    assert f0 - f1 > 0.1  # the restart gains more than tol
    assert f5 <= f1
    # the evaluations of every solve are counted
    assert again.driver.result.model_evals > once.driver.result.model_evals


def test_a_restart_that_fails_leaves_the_solution_it_started_from(monkeypatch):
    first = _rosenbrock(0, ref=3.0, ref0=-1.0)
    x0, f0 = first.get_val("x").copy(), float(first.get_val("f")[0])
    p = om.Problem(reports=False)
    p.model.add_subsystem("c", om.ExecComp("f = (1 - x)**2 + 100 * (y - x**2)**2"), promotes=["*"])
    # driver scaling and units on the design variables: restored in the model's own units and scale
    p.model.add_design_var("x", lower=-5.0, upper=5.0, ref=3.0, ref0=-1.0)
    p.model.add_design_var("y", lower=-5.0, upper=5.0)
    p.model.add_objective("f")
    p.driver = BackoffScipyDriver(optimizer="SLSQP", tol=0.1, disp=False, restarts=1)
    p.setup()
    p.set_val("x", -1.2)
    p.set_val("y", 1.0)
    solve = p.driver._solve
    calls = []

    def second_goes_astray():
        calls.append(1)
        if len(calls) == 1:
            return solve()
        # the restart fails and leaves the model somewhere worse
        p.set_val("x", 4.0)
        p.run_model()
        return True

    monkeypatch.setattr(p.driver, "_solve", second_goes_astray)
    p.run_driver()
    assert len(calls) == 2
    assert p.driver.result.success
    assert p.get_val("x").tolist() == x0.tolist()
    assert float(p.get_val("f")[0]) == f0  # the model was run at the restored point
