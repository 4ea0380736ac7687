"""BackoffScipyDriver: SLSQP backs off from points where the model raises AnalysisError."""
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
