"""IpoptDriver on constrained textbook problems with known answers, the back-off from failed trial points,
scaling, recording, evaluation counts, and two trajectory problems (the project's multiple-shooting
brachistochrone and dymos's own Radau brachistochrone) solved to the cycloid's time.

References: Hock & Schittkowski problem 71 (f* = 17.0140173); the Rosenbrock function in the unit disc
(cross-checked by scipy's SLSQP on the plain functions); the paraboloid with an equality and a two-sided
constraint (solved by hand below); Sellar (OpenMDAO's documented optimum); the cycloid through (0, 10) and
(10, 5) (test_brachistochrone.cycloid_time, a root-find on the analytic curve).
"""
from __future__ import annotations

import numpy as np
import openmdao.api as om
import pytest
from scipy.optimize import minimize

pytest.importorskip("cyipopt", reason="the 'ipopt' extra (cyipopt-wheels) is not installed")

from helpers import Bowl as BaseBowl  # noqa: E402
from mdo.errors import InputError  # noqa: E402
from mdo.optimize.ipopt import IpoptDriver  # noqa: E402

HS71_X = np.array([1.0, 4.74299963, 3.82114998, 1.37940829])
HS71_F = 17.0140173


class HS71(om.ExplicitComponent):
    """min x0 x3 (x0 + x1 + x2) + x2  s.t.  x0 x1 x2 x3 >= 25,  sum x_i^2 = 40,  1 <= x <= 5."""

    def setup(self):
        self.add_input("x", np.ones(4))
        self.add_output("f")
        self.add_output("prod")
        self.add_output("sumsq")
        self.declare_partials("*", "x")
        self.n_compute = self.n_partials = 0

    def compute(self, inputs, outputs):
        self.n_compute += 1
        x = inputs["x"]
        outputs["f"] = x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2]
        outputs["prod"] = np.prod(x)
        outputs["sumsq"] = x @ x

    def compute_partials(self, inputs, J):
        self.n_partials += 1
        x = inputs["x"]
        s = x[0] + x[1] + x[2]
        J["f", "x"] = [x[3] * s + x[0] * x[3], x[0] * x[3], x[0] * x[3] + 1.0, x[0] * s]
        J["prod", "x"] = [np.prod(np.delete(x, k)) for k in range(4)]
        J["sumsq", "x"] = 2.0 * x


def hs71(driver, x_ref=None, x_ref0=None, f_ref=None, c_ref=None):
    p = om.Problem(reports=False)
    p.model.add_subsystem("c", HS71(), promotes=["*"])
    p.model.add_design_var("x", lower=1.0, upper=5.0, ref=x_ref, ref0=x_ref0)
    p.model.add_objective("f", ref=f_ref)
    p.model.add_constraint("prod", lower=25.0, ref=c_ref)
    p.model.add_constraint("sumsq", equals=40.0, ref=c_ref)
    p.driver = driver
    p.setup()
    p.set_val("x", [1.0, 5.0, 5.0, 1.0])
    return p


def test_hs71():
    p = hs71(IpoptDriver(tol=1e-8))
    p.run_driver()
    assert p.driver.result.success, p.driver.result.exit_status
    assert p.get_val("f")[0] == pytest.approx(HS71_F, abs=1e-6)
    np.testing.assert_allclose(p.get_val("x"), HS71_X, atol=1e-6)
    assert p.get_val("sumsq")[0] == pytest.approx(40.0, abs=1e-7)      # the equality holds
    # the inequality is active; IPOPT relaxes bounds by bound_relax_factor (1e-8) relative
    assert p.get_val("prod")[0] >= 25.0 * (1.0 - 1e-8) - 1e-12
    assert p.get_val("prod")[0] == pytest.approx(25.0, abs=1e-6)
    assert "succeeded" in p.driver.result.exit_status.lower() or "optimal" in p.driver.result.exit_status.lower()


def test_evaluation_counts_are_the_models_own():
    """result.model_evals / deriv_evals count the model runs and total-derivative computations: with no
    colouring, each is one compute / compute_partials of the only component."""
    p = hs71(IpoptDriver(tol=1e-8))
    comp = p.model.c
    comp.n_compute = comp.n_partials = 0
    p.run_driver()
    r = p.driver.result
    assert r.model_evals == comp.n_compute > 0
    assert r.deriv_evals == comp.n_partials > 0
    assert r.model_evals >= p.driver.nlp_iterations + 1          # IPOPT evaluates at least once an iteration
    # derivatives once per iterate (and once at the user's start, for IPOPT's gradient-based scaling)
    assert p.driver.nlp_iterations + 1 <= r.deriv_evals <= r.model_evals
    assert p.driver.failed_evaluations == 0
    assert r.model_time > 0.0 and r.deriv_time > 0.0


def test_scaling_is_honoured():
    """Very different refs give the same answer, and IPOPT really worked on the scaled variables.

    IPOPT relaxes every bound by bound_relax_factor (1e-8) times max(1, |scaled bound|): with refs that
    make the scaled bounds small (0.04 here) that is 1e-8 of the ref in model units, so the comparison
    switches the relaxation off."""
    ref, ref0 = 100.0, -3.0
    d = IpoptDriver(tol=1e-8)
    d.opt_settings["bound_relax_factor"] = 0.0
    p = hs71(d, x_ref=ref, x_ref0=ref0, f_ref=1e-3, c_ref=1e3)
    p.run_driver()
    assert p.driver.result.success, p.driver.result.exit_status
    np.testing.assert_allclose(p.get_val("x"), HS71_X, atol=1e-6)
    assert p.get_val("f")[0] == pytest.approx(HS71_F, abs=1e-6)
    info = p.driver.ipopt_info
    np.testing.assert_allclose(info["x"], (HS71_X - ref0) / (ref - ref0), atol=1e-7)
    assert info["obj_val"] == pytest.approx(HS71_F / 1e-3, rel=1e-7)
    np.testing.assert_allclose(info["g"], [25.0 / 1e3, 40.0 / 1e3], atol=1e-8)


def test_recording_sees_the_iterations(tmp_path):
    p = om.Problem(reports=False)
    p.model.add_subsystem("c", HS71(), promotes=["*"])
    p.model.add_design_var("x", lower=1.0, upper=5.0)
    p.model.add_objective("f")
    p.model.add_constraint("prod", lower=25.0)
    p.model.add_constraint("sumsq", equals=40.0)
    p.driver = IpoptDriver(tol=1e-8)
    db = str(tmp_path / "ipopt.sql")
    p.driver.add_recorder(om.SqliteRecorder(db))
    p.setup()
    p.set_val("x", [1.0, 5.0, 5.0, 1.0])
    p.run_driver()
    p.cleanup()
    cases = om.CaseReader(db).get_cases("driver", recurse=False)
    assert len(cases) == p.driver.iter_count == p.driver.result.model_evals
    np.testing.assert_allclose(cases[0].get_design_vars()["x"], [1.0, 5.0, 5.0, 1.0])
    last = cases[-1]
    np.testing.assert_allclose(last.get_design_vars()["x"], HS71_X, atol=1e-6)
    assert last.get_objectives()["f"][0] == pytest.approx(HS71_F, abs=1e-6)
    assert all(c.name.startswith("rank0:IPOPT|") for c in cases)


def test_rosenbrock_in_the_unit_disc():
    """min (1 - x)^2 + 100 (y - x^2)^2 s.t. x^2 + y^2 <= 1: the answer of scipy's SLSQP on the plain
    functions (and MATLAB's documented (0.7864, 0.6177), f 0.045674)."""
    p = om.Problem(reports=False)
    p.model.add_subsystem("f", om.ExecComp("f = (1 - x)**2 + 100 * (y - x**2)**2"), promotes=["*"])
    p.model.add_subsystem("c", om.ExecComp("r2 = x**2 + y**2"), promotes=["*"])
    p.model.add_design_var("x", lower=-2.0, upper=2.0)
    p.model.add_design_var("y", lower=-2.0, upper=2.0)
    p.model.add_objective("f")
    p.model.add_constraint("r2", upper=1.0)
    p.driver = IpoptDriver(tol=1e-9)
    p.setup()
    p.set_val("x", -1.2)
    p.set_val("y", 0.5)
    p.run_driver()
    ref = minimize(lambda z: (1 - z[0]) ** 2 + 100 * (z[1] - z[0] ** 2) ** 2, [0.0, 0.0], method="SLSQP",
                   constraints=[{"type": "ineq", "fun": lambda z: 1.0 - z @ z}], options={"ftol": 1e-14})
    assert p.driver.result.success, p.driver.result.exit_status
    xy = np.array([p.get_val("x")[0], p.get_val("y")[0]])
    np.testing.assert_allclose(xy, ref.x, atol=1e-6)
    np.testing.assert_allclose(xy, [0.7864, 0.6177], atol=1e-4)
    assert p.get_val("f")[0] == pytest.approx(0.045674, abs=1e-6)


def test_paraboloid_with_linear_equality_and_two_sided_constraint():
    """min (x-3)^2 + xy + (y+4)^2 - 3 s.t. x + y = 1 (declared linear), 0 <= x <= 5 (a two-sided
    constraint, the design variable itself unbounded). On x + y = 1, f = x^2 - 15 x + 31, whose
    minimum x = 7.5 is cut by x <= 5: the answer is x = 5, y = -4, f = -19."""
    p = om.Problem(reports=False)
    p.model.add_subsystem("f", om.ExecComp("f = (x - 3)**2 + x * y + (y + 4)**2 - 3"), promotes=["*"])
    p.model.add_subsystem("s", om.ExecComp("s = x + y"), promotes=["*"])
    p.model.add_subsystem("cx", om.ExecComp("cx = 1.0 * x"), promotes=["*"])
    p.model.add_design_var("x")
    p.model.add_design_var("y")
    p.model.add_objective("f")
    p.model.add_constraint("s", equals=1.0, linear=True)
    p.model.add_constraint("cx", lower=0.0, upper=5.0)
    p.driver = IpoptDriver(tol=1e-9)
    p.setup()
    p.set_val("x", 0.5)
    p.set_val("y", 0.5)
    p.run_driver()
    assert p.driver.result.success, p.driver.result.exit_status
    assert p.get_val("x")[0] == pytest.approx(5.0, abs=1e-6)
    assert p.get_val("y")[0] == pytest.approx(-4.0, abs=1e-6)
    assert p.get_val("f")[0] == pytest.approx(-19.0, abs=1e-6)
    # the linear constraint's Jacobian was computed once, before the iterations
    assert p.driver._lin_cons == ["s"]
    np.testing.assert_allclose(p.driver._lin_vals, [1.0, 1.0])


def test_sellar():
    """OpenMDAO's Sellar problem (a coupled pair solved by Newton inside the model): z = (1.9776, 0),
    x = 0, obj 3.18339 (OpenMDAO's documented answer)."""
    from openmdao.test_suite.components.sellar import SellarDerivatives

    p = om.Problem(model=SellarDerivatives(), reports=False)
    p.model.nonlinear_solver = om.NewtonSolver(solve_subsystems=False, iprint=-1, atol=1e-12, rtol=1e-12)
    p.model.linear_solver = om.DirectSolver()
    p.model.add_design_var("z", lower=np.array([-10.0, 0.0]), upper=np.array([10.0, 10.0]))
    p.model.add_design_var("x", lower=0.0, upper=10.0)
    p.model.add_objective("obj")
    p.model.add_constraint("con1", upper=0.0)
    p.model.add_constraint("con2", upper=0.0)
    p.driver = IpoptDriver(tol=1e-9)
    p.setup()
    p.run_driver()
    assert p.driver.result.success, p.driver.result.exit_status
    assert p.get_val("obj")[0] == pytest.approx(3.18339395, abs=1e-6)
    np.testing.assert_allclose(p.get_val("z"), [1.97763888, 0.0], atol=1e-6)
    assert p.get_val("x")[0] == pytest.approx(0.0, abs=1e-6)


class Bowl(BaseBowl):
    """Undefined for x > 3.5; the optimum under x + y <= 1.5 is (2.75, -1.25), close to the edge of the
    domain, so IPOPT's steps cross it."""

    edge = 3.5


def bowl_problem(driver, comp=Bowl):
    p = om.Problem(reports=False)
    p.model.add_subsystem("bowl", comp(), promotes=["*"])
    p.model.add_design_var("x", lower=-10.0, upper=10.0)
    p.model.add_design_var("y", lower=-10.0, upper=10.0)
    p.model.add_objective("f")
    p.model.add_constraint("g", upper=1.5)
    p.driver = driver
    p.setup()
    return p


def test_backs_off_from_failed_trial_points():
    p = bowl_problem(IpoptDriver(tol=1e-9))
    p.run_driver()
    assert p.driver.result.success, p.driver.result.exit_status
    assert p.driver.failed_evaluations >= 1
    assert max(p.model.bowl.trials) > 3.5                       # it did step into the undefined region
    assert p.driver.failed_evaluations == sum(x > 3.5 for x in p.model.bowl.trials)
    assert p.get_val("x")[0] == pytest.approx(2.75, abs=1e-6)
    assert p.get_val("y")[0] == pytest.approx(-1.25, abs=1e-6)


def test_backs_off_from_non_finite_values():
    """A model that returns NaN outside its domain (instead of raising) is backed off from too."""
    class NaNBowl(Bowl):
        def compute(self, inputs, outputs):
            try:
                super().compute(inputs, outputs)
            except om.AnalysisError:
                outputs["f"] = np.nan
                outputs["g"] = inputs["x"][0] + inputs["y"][0]

    p = bowl_problem(IpoptDriver(tol=1e-9), comp=NaNBowl)
    p.run_driver()
    assert p.driver.result.success, p.driver.result.exit_status
    assert p.driver.failed_evaluations == sum(x > 3.5 for x in p.model.bowl.trials) >= 1
    assert p.get_val("x")[0] == pytest.approx(2.75, abs=1e-6)
    assert p.get_val("y")[0] == pytest.approx(-1.25, abs=1e-6)


def test_other_exceptions_propagate():
    class Broken(Bowl):
        def compute(self, inputs, outputs):
            if inputs["x"][0] > 3.5:
                raise RuntimeError("a bug, not a domain error")
            super().compute(inputs, outputs)

    p = bowl_problem(IpoptDriver(), comp=Broken)
    with pytest.raises(RuntimeError, match="a bug"):
        p.run_driver()


def test_failure_at_the_start_is_reported_not_raised():
    p = bowl_problem(IpoptDriver())
    p.set_val("x", 5.0)
    res = p.run_driver()
    assert not res.success
    assert "starting point" in res.exit_status


def test_non_finite_start_is_reported_not_raised():
    class NaNAtStart(Bowl):
        def compute(self, inputs, outputs):
            super().compute(inputs, outputs)
            if inputs["x"][0] == 0.0:
                outputs["g"] = np.inf

    res = bowl_problem(IpoptDriver(), comp=NaNAtStart).run_driver()
    assert not res.success
    assert "starting point" in res.exit_status


def test_opt_settings_reach_ipopt():
    d = IpoptDriver(tol=1e-10)
    d.opt_settings["max_iter"] = 3
    d.opt_settings["bound_relax_factor"] = 0  # an integer for a real option is taken as the real
    p = hs71(d)
    p.run_driver()
    assert not p.driver.result.success
    assert p.driver.nlp_iterations == 3
    assert p.driver.ipopt_info["status"] == -1                     # Maximum_Iterations_Exceeded


def test_bad_settings_raise_input_errors():
    d = IpoptDriver()
    d.opt_settings["max_iter"] = [3]
    p = hs71(d)
    with pytest.raises(InputError, match="opt_settings"):
        p.run_driver()
    d = IpoptDriver()
    d.opt_settings["no_such_option"] = 1
    with pytest.raises(InputError, match="opt_settings.no_such_option"):
        hs71(d).run_driver()
    with pytest.raises(InputError, match="hessian_approximation"):
        hs71(IpoptDriver(hessian_approximation="exact")).final_setup()


def test_multiple_shooting_brachistochrone():
    """The project's multiple-shooting transcription (brachistochrone_ode) with IPOPT and the total
    colouring's sparse Jacobian: the cycloid's time."""
    from brachistochrone_ode import brachistochrone, initial_guess
    from test_brachistochrone import cycloid_time

    from mdo.transcription.guess import set_guess, single_to_multiple

    p, traj = brachistochrone("multiple", nseg=4, nc=4, steps=10, method="rk4", npath=3, driver=False)
    p.driver = IpoptDriver()
    p.driver.declare_coloring(show_summary=False, show_sparsity=False)
    p.final_setup()
    g = single_to_multiple(traj, initial_guess(traj, 11, nseg=4, nc=4))
    for d in g["phases"].values():
        d["controls"]["theta"][:] = 1.0
        d["t_duration"][:] = 0.5
    set_guess(p, traj, single_to_multiple(traj, g))
    p.run_driver()
    assert p.driver.result.success, p.driver.result.exit_status
    assert p.get_val("objective.J")[0] == pytest.approx(cycloid_time(), abs=1e-3)
    assert p.get_val("p0.propagate.x_final:x")[-1] == pytest.approx(10.0, abs=1e-6)
    assert p.get_val("p0.propagate.x_final:y")[-1] == pytest.approx(5.0, abs=1e-6)
    lay = p.driver._layout
    assert p.driver.sparse_jacobian
    assert p.driver._jac_rows.size < 0.5 * lay.m * lay.n           # the colouring's pattern, not dense


def _dymos_brachistochrone(driver):
    dm = pytest.importorskip("dymos")
    from dymos.examples.brachistochrone.brachistochrone_ode import BrachistochroneODE

    p = om.Problem(reports=False)
    p.driver = driver
    p.driver.declare_coloring(show_summary=False, show_sparsity=False)
    traj = dm.Trajectory()
    phase = dm.Phase(ode_class=BrachistochroneODE, transcription=dm.Radau(num_segments=10, order=3))
    traj.add_phase("phase0", phase)
    p.model.add_subsystem("traj", traj)
    phase.set_time_options(fix_initial=True, duration_bounds=(0.5, 10.0))
    phase.add_state("x", fix_initial=True, fix_final=True)
    phase.add_state("y", fix_initial=True, fix_final=True)
    phase.add_state("v", fix_initial=True, fix_final=False)
    phase.add_control("theta", continuity=True, rate_continuity=True, units="deg", lower=0.01, upper=179.9)
    phase.add_parameter("g", units="m/s**2", val=9.80665, opt=False)
    phase.add_objective("time", loc="final", scaler=10.0)
    p.model.linear_solver = om.DirectSolver()
    p.setup()
    phase.set_time_val(initial=0.0, duration=2.0)
    phase.set_state_val("x", [0.0, 10.0])
    phase.set_state_val("y", [10.0, 5.0])
    phase.set_state_val("v", [0.0, 9.9])
    phase.set_control_val("theta", [5.0, 100.5])
    p.run_driver()
    return p, float(p.get_val("traj.phase0.timeseries.time")[-1, 0])


def test_dymos_brachistochrone_with_ipopt():
    """dymos's own Radau brachistochrone, unchanged, with IpoptDriver: the cycloid's time and dymos's
    answer with SLSQP on the same grid."""
    from test_brachistochrone import cycloid_time

    p, t_ipopt = _dymos_brachistochrone(IpoptDriver(tol=1e-8))
    assert p.driver.result.success, p.driver.result.exit_status
    assert p.driver.sparse_jacobian
    _, t_slsqp = _dymos_brachistochrone(om.ScipyOptimizeDriver(optimizer="SLSQP", tol=1e-10, disp=False))
    assert t_ipopt == pytest.approx(t_slsqp, abs=1e-5)
    assert t_ipopt == pytest.approx(cycloid_time(), abs=1e-3)
