"""AIDEADriver on OpenMDAO's constrained paraboloid.

f = (x-3)^2 + xy + (y+4)^2 - 3 with g = x + y in [0, 10]: the unconstrained minimum
(20/3, -22/3) has g = -2/3, so the constraint is active; on x + y = 0,
f = x^2 - 14x + 22, minimal at x = 7: the optimum is (7, -7), f = -27.
"""
import numpy as np
import openmdao.api as om
import pytest
from openmdao.core.analysis_error import AnalysisError

from mdo.errors import InputError
from mdo.optimize import AIDEADriver, SupportsDesignBatch

PARABOLOID = "f = (x-3)**2 + x*y + (y+4)**2 - 3"


def _f(x, y):
    return (x - 3) ** 2 + x * y + (y + 4) ** 2 - 3


def plain_paraboloid(constraint="g = x + y", **con_bounds):
    """The paraboloid with one constraint, unscaled, without a driver yet."""
    p = om.Problem(reports=False)
    p.model.add_subsystem("p", om.ExecComp(PARABOLOID), promotes=["*"])
    p.model.add_subsystem("c", om.ExecComp(constraint), promotes=["*"])
    p.model.add_design_var("x", lower=-50.0, upper=50.0)
    p.model.add_design_var("y", lower=-50.0, upper=50.0)
    p.model.add_objective("f")
    name = constraint.split("=")[0].strip()
    p.model.add_constraint(name, **(con_bounds or dict(lower=0.0, upper=10.0)))
    return p


class BatchParaboloid(om.Group):
    """The same model, plus the batch evaluator the trajectory group will offer."""

    def setup(self):
        self.add_subsystem("p", om.ExecComp(PARABOLOID), promotes=["*"])
        self.add_subsystem("c", om.ExecComp("g = x + y"), promotes=["*"])
        self.batch_calls = []

    def evaluate_design_batch(self, dv):
        x, y = dv["x"][:, 0], dv["y"][:, 0]
        self.batch_calls.append(len(x))
        return {"f": _f(x, y)[:, None], "g": (x + y)[:, None]}


class FailingComp(om.ExplicitComponent):
    def setup(self):
        self.add_input("x")
        self.add_output("bad")

    def compute(self, inputs, outputs):
        if inputs["x"][0] > 40.0:
            raise AnalysisError("outside the model's domain")
        outputs["bad"] = 0.0


def build(model=None, fail=False, recorder=None, **driver_opts):
    p = om.Problem(model, reports=False)
    if model is None:
        p.model.add_subsystem("p", om.ExecComp(PARABOLOID), promotes=["*"])
        p.model.add_subsystem("c", om.ExecComp("g = x + y"), promotes=["*"])
        if fail:
            p.model.add_subsystem("fail", FailingComp(), promotes=["*"])
            p.model.add_constraint("bad", upper=1.0)  # a response, so the driver's runs include it
    p.model.add_design_var("x", lower=-50.0, upper=50.0)
    # scaled: the driver must unscale for the model and for the batch evaluator
    p.model.add_design_var("y", lower=-50.0, upper=50.0, ref=10.0)
    p.model.add_objective("f", ref=2.0)
    p.model.add_constraint("g", lower=0.0, upper=10.0)
    opts = dict(seed=3, max_evals=3000, progress=False)
    opts.update(driver_opts)
    p.driver = AIDEADriver(**opts)
    if recorder is not None:
        p.driver.add_recorder(recorder)
    p.setup()
    return p


def build_batch(**kw):
    p = om.Problem(BatchParaboloid(), reports=False)
    p.model.add_design_var("x", lower=-50.0, upper=50.0)
    p.model.add_design_var("y", lower=-50.0, upper=50.0, ref=10.0)
    p.model.add_objective("f", ref=2.0)
    p.model.add_constraint("g", lower=0.0, upper=10.0)
    opts = dict(seed=3, max_evals=3000, progress=False)
    opts.update(kw.pop("driver_opts", {}))
    p.driver = AIDEADriver(**opts)
    if "recorder" in kw:
        p.driver.add_recorder(kw["recorder"])
    p.setup()
    return p


def test_constrained_paraboloid_point_by_point():
    p = build()
    p.run_driver()
    x, y = p.get_val("x")[0], p.get_val("y")[0]
    assert x == pytest.approx(7.0, abs=0.05) and y == pytest.approx(-7.0, abs=0.05)
    assert p.get_val("f")[0] == pytest.approx(-27.0, abs=2e-3)
    assert p.get_val("g")[0] > -1e-3
    res = p.driver.aidea_result
    assert res.nfev == 3000
    # the penalised objective is in driver units (objective ref = 2)
    assert res.fun == pytest.approx(-27.0 / 2, abs=1e-3)


def test_the_protocol_s_former_name_warns_and_is_the_protocol():
    import mdo.optimize as O

    with pytest.warns(DeprecationWarning, match="SupportsDesignBatch"):
        assert O.BatchEvaluator is SupportsDesignBatch


def test_batch_evaluator_and_point_by_point_give_identical_runs():
    a = build()
    a.run_driver()
    b = build_batch()
    assert isinstance(b.model, SupportsDesignBatch)
    b.run_driver()
    ra, rb = a.driver.aidea_result, b.driver.aidea_result
    assert np.array_equal(ra.x, rb.x) and ra.fun == rb.fun and ra.nfev == rb.nfev
    assert [h["best"] for h in ra.history] == [h["best"] for h in rb.history]
    # a generation is one call: 20 points (the local-search stencils come as 2*D = 4)
    assert max(b.model.batch_calls) == 20 and sum(b.model.batch_calls) == rb.nfev
    assert b.get_val("x")[0] == pytest.approx(a.get_val("x")[0], abs=0)


def test_clusters_start_a_gradient_driver():
    p = build(max_evals=2000)
    p.run_driver()
    clusters = p.driver.clusters
    assert clusters and clusters[0]["rank"] == 1
    assert [c["fun"] for c in clusters] == sorted(c["fun"] for c in clusters)
    dv = p.driver.set_cluster(1)
    assert p.get_val("x")[0] == pytest.approx(dv["x"][0]) and p.get_val("y")[0] == pytest.approx(dv["y"][0])
    # from the best cluster's point, SLSQP converges to the analytic optimum
    q = plain_paraboloid()
    q.driver = om.ScipyOptimizeDriver(optimizer="SLSQP", tol=1e-10, disp=False)
    q.setup()
    q.set_val("x", dv["x"])
    q.set_val("y", dv["y"])
    q.run_driver()
    assert q.get_val("x")[0] == pytest.approx(7.0, abs=1e-5) and q.get_val("f")[0] == pytest.approx(-27.0, abs=1e-8)


def test_recording_each_evaluation_and_each_generation(tmp_path):
    rec = om.SqliteRecorder(str(tmp_path / "points.sql"))
    p = build(max_evals=400, recorder=rec)
    p.run_driver()
    p.cleanup()
    cases = om.CaseReader(str(tmp_path / "points.sql")).list_cases("driver", out_stream=None)
    assert len(cases) == 400 + 1  # every evaluation, then the best point
    rec2 = om.SqliteRecorder(str(tmp_path / "gens.sql"))
    b = build_batch(recorder=rec2, driver_opts=dict(max_evals=400))
    b.run_driver()
    b.cleanup()
    reader = om.CaseReader(str(tmp_path / "gens.sql"))
    cases = reader.list_cases("driver", out_stream=None)
    assert len(cases) == len(b.driver.aidea_result.history) + 1
    last = reader.get_case(cases[-1])
    assert last.get_val("x")[0] == pytest.approx(b.get_val("x")[0])


def test_failing_model_points_are_infeasible_and_the_run_goes_on():
    p = build(fail=True, max_evals=1000)
    p.run_driver()
    res = p.driver.aidea_result
    assert res.n_failed > 0 and np.isfinite(res.fun)
    assert p.get_val("x")[0] <= 40.0


def test_design_variable_without_bounds_is_rejected():
    p = om.Problem(reports=False)
    p.model.add_subsystem("p", om.ExecComp(PARABOLOID), promotes=["*"])
    p.model.add_design_var("x", lower=-50.0)
    p.model.add_design_var("y", lower=-50.0, upper=50.0)
    p.model.add_objective("f")
    p.driver = AIDEADriver(max_evals=100, progress=False)
    p.setup()
    with pytest.raises(InputError, match="design variable x"):
        p.run_driver()


def test_equality_constraint_in_the_penalty():
    p = plain_paraboloid("h = x - y - 10", equals=0.0)
    p.driver = AIDEADriver(seed=1, max_evals=3000, progress=False)
    p.setup()
    p.run_driver()
    # on y = x - 10: f = 3x^2 - 28x + 42, minimal at x = 14/3 (f = -70/3)
    assert p.get_val("x")[0] == pytest.approx(14 / 3, abs=0.05)
    assert p.get_val("y")[0] == pytest.approx(14 / 3 - 10, abs=0.05)
    assert p.get_val("f")[0] == pytest.approx(-70 / 3, abs=2e-3)
    assert abs(p.get_val("h")[0]) < 1e-3


def test_progress_bar_shows_generation_evaluations_and_best(monkeypatch):
    import io

    class Tty(io.StringIO):
        def isatty(self):
            return True

    err = Tty()
    monkeypatch.setattr("sys.stderr", err)
    p = build(max_evals=200, progress=True)
    p.run_driver()
    text = err.getvalue()
    assert "AIDEA" in text and "gen=" in text and "best=" in text and "200/200" in text
