"""dymos's own examples (their ODE classes unchanged) solved by the platform's multiple shooting from a
dymos-style linear guess, checked against dymos's own solve of the same problem computed here (Radau
collocation: a second method). The problems are those of benchmarks/bench_dymos_examples.py; the slow tests
are its full grids."""
from __future__ import annotations

import importlib.util
import os

import numpy as np
import pytest

pytest.importorskip("dymos")

_BENCH = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "benchmarks",
                      "bench_dymos_examples.py")
_spec = importlib.util.spec_from_file_location("bench_dymos_examples", _BENCH)
B = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(B)


def _ipopt_available():
    import importlib.util as u
    return u.find_spec("cyipopt") is not None


def test_brachistochrone_from_a_linear_guess_agrees_with_dymos():
    """The coarse grid (4 segments, 3 control nodes, 4 RK4 steps each), SLSQP, exact propagation derivatives:
    t_f equals dymos's Radau 10x3 answer to 1e-4 relative and the cycloid's 1.8016 s to 1e-3 s."""
    res = B.run("brachistochrone", drivers=("slsqp",), grid_ours=B.Brachistochrone.grid_quick)["slsqp"]
    ours, dymos = res["ours"], res["dymos"]
    assert dymos["converged"] and ours["converged"], (ours["status"], dymos["status"])
    assert ours["value"] == pytest.approx(dymos["value"], rel=1e-4)
    assert ours["value"] == pytest.approx(1.8016, abs=1e-3)


def test_the_linear_guess_interpolates_the_ends_at_each_segment_start():
    """mdo.transcription.guess.set_linear_guess: segment k of n starts at v0 + (v1 - v0) k / n (in the given
    units), the controls at their Chebyshev nodes likewise, equal segment durations."""
    from openmdao.core.driver import Driver
    P = B.MinTimeClimb()
    prob, _ = P.ours(Driver(), 4, 3, 2, "exact")
    traj = prob.model
    h = prob.get_val("phase0.design.states:h", units="m")
    np.testing.assert_allclose(h, 100.0 + (20000.0 - 100.0) * np.arange(4) / 4, rtol=1e-12)
    np.testing.assert_allclose(prob.get_val("phase0.design.t_duration"), 350.0 / 4)
    assert traj.phases["phase0"].spec.states[1].units == "ft"  # the ODE's own units for h (atmos reads ft)
    np.testing.assert_allclose(prob.get_val("phase0.design.controls:alpha"), 0.0)


def _climb_propagation_vs_solve_ivp():
    """The platform's RK4 propagation of MinTimeClimbODE over 20 s at alpha = 0.04 rad and an adaptive
    integration (solve_ivp, rtol 1e-10) of the same ODE run by OpenMDAO: final h (m) of each."""
    import openmdao.api as om
    from openmdao.core.driver import Driver
    from scipy.integrate import solve_ivp
    P = B.MinTimeClimb()
    prob, _ = P.ours(Driver(), 1, 2, 40, "exact")
    x0 = {"r": 0.0, "h": 100.0, "v": 135.964, "gam": 0.0, "m": 19030.468}
    units = {"h": "m"}
    for k, v in x0.items():
        prob.set_val(f"phase0.design.states:{k}", v, units=units.get(k))
    prob.set_val("phase0.design.controls:alpha", 0.04, units="rad")
    prob.set_val("phase0.design.t_duration", [20.0])
    prob.run_model()
    ours = {k: prob.get_val(f"phase0.propagate.x_final:{k}", units=units.get(k))[0] for k in x0}

    q = om.Problem(reports=False)
    q.model.add_subsystem("ode", P.ode()(num_nodes=1), promotes=["*"])
    q.model.set_input_defaults("h", 100.0, units="m")
    q.model.set_input_defaults("alpha", 0.04, units="rad")
    q.setup()
    q.set_val("S", 49.2386)
    q.set_val("Isp", 1600.0)
    q.set_val("throttle", 1.0)
    rates = ["flight_dynamics.r_dot", "flight_dynamics.h_dot", "flight_dynamics.v_dot", "flight_dynamics.gam_dot",
             "prop.m_dot"]

    def f(t, x):
        for k, v in zip(x0, x):
            if k != "r":
                q.set_val(k, v, units=units.get(k))
        q.run_model()
        return [float(q.get_val(n)[0]) for n in rates]

    sol = solve_ivp(f, (0.0, 20.0), list(x0.values()), rtol=1e-10, atol=1e-8)
    return ours, dict(zip(x0, sol.y[:, -1]))


def test_min_time_climb_propagation_matches_an_adaptive_integration_of_the_same_ode():
    # MinTimeClimbODE reads h in ft (the state's units, from the ODE input) and gives h_dot in m/s: the
    # rate is converted to the state's units (it was integrated 3.28x too slowly)
    ours, want = _climb_propagation_vs_solve_ivp()
    for k in want:
        assert ours[k] == pytest.approx(want[k], rel=1e-6, abs=1e-3), k


#: the published optimum of dymos's Goddard rocket test (h_f = 18745 ft, asserted there to 1e-4)
_GODDARD_PUBLISHED_FT = 18745.0


@pytest.mark.slow
@pytest.mark.parametrize("driver", ["slsqp", "ipopt"])
@pytest.mark.parametrize("problem", ["brachistochrone", "min_time_climb", "goddard"])
def test_full_grid_agrees_with_dymos(problem, driver):
    """The benchmark's grids: both converge and the objectives agree to 0.5 % (dymos's SLSQP does not
    converge on Goddard: there ours must converge and agree with dymos's objective and the published one)."""
    if driver == "ipopt" and not _ipopt_available():
        pytest.skip("the ipopt extra (cyipopt) is not installed")
    res = B.run(problem, drivers=(driver,))[driver]
    ours, dymos = res["ours"], res["dymos"]
    if not (problem == "goddard" and driver == "slsqp"):
        assert dymos["converged"], dymos["status"]
    assert ours["converged"], ours["status"]
    assert ours["value"] == pytest.approx(dymos["value"], rel=5e-3)
    if problem == "goddard":
        assert ours["value"] == pytest.approx(_GODDARD_PUBLISHED_FT, rel=5e-3)


def test_exact_jacobian_values_are_the_propagations_own():
    """mdo.transcription.exact takes the lanes' values from its tangent propagation when nothing stops a lane
    (no validity checks, no interval peaks): they must be the component's propagation (the transcription's
    evaluate) to the bit, and a lane with a non-finite input stays non-finite in values and Jacobian."""
    from openmdao.core.driver import Driver
    from mdo.transcription.exact import SegmentTangents
    prob, _ = B.MinTimeClimb().ours(Driver(), 4, 3, 2, "exact", "linear")
    prob.run_model()
    comp = prob.model.phase0.propagate
    N, tr = prob.model.phases["phase0"].numerics, comp.options["transcription"]
    z = comp._z(comp._inputs) * (1.0 + 1e-3 * np.random.default_rng(3).standard_normal((4, 1)))
    pv = comp._pvals(comp._inputs)
    y, J, _ = SegmentTangents(N, tr).jacobian(z, pv)
    assert np.array_equal(y, tr.evaluate(N, z, pv)[:, :y.shape[1]])
    assert np.all(np.isfinite(J))
    z[2, 0] = np.nan
    y2, J2, _ = SegmentTangents(N, tr).jacobian(z, pv)
    assert np.all(np.isnan(J2[2])) and not np.all(np.isfinite(y2[2]))
    assert np.array_equal(J2[[0, 1, 3]], J[[0, 1, 3]])


def test_min_time_climb_fast_ode_batches_the_thrust_table_and_agrees_with_run_model():
    """The climb's thrust table (MetaModelStructuredComp, cubic) runs through the batched table kernel in the
    fast evaluator (OpenMDAO loops over the nodes and recomputes spline coefficients at each: most of the
    climb's time per iteration before), and the whole ODE's rates there agree with OpenMDAO's run_model of
    MinTimeClimbODE at the same inputs, inside the table and beyond it (h and Mach extrapolated)."""
    import openmdao.api as om
    from mdo.propagation.fast_ode import FastODE
    ode = B.MinTimeClimb.ode()
    nn = 12
    rng = np.random.default_rng(11)
    vals = {"h": rng.uniform(-2000.0, 25000.0, nn), "v": rng.uniform(80.0, 700.0, nn),
            "gam": rng.uniform(-0.5, 0.5, nn), "alpha": rng.uniform(-0.14, 0.14, nn),
            "m": rng.uniform(16000.0, 19500.0, nn)}
    ev = FastODE(ode, {}, nn)
    table = [st for st in ev.steps if isinstance(st.comp, om.MetaModelStructuredComp)]
    assert table and all(st.compute is not st.comp.compute for st in table)
    p = om.Problem(reports=False)
    p.model.add_subsystem("ode", ode(num_nodes=nn), promotes=["*"])
    for name, (val, units) in ev.ambiguous.items():
        p.model.set_input_defaults(name, val=val, units=units)
    p.setup()
    for k, v in vals.items():
        units = ev.input_meta[k]["units"]
        ev.set_input(k, v)
        p.set_val(k, v, units=units)
    ev.evaluate()
    p.run_model()
    assert np.max(p.get_val("aero.mach")) > 1.8 and np.min(vals["h"]) < 0.0  # extrapolated somewhere
    for rate in ("flight_dynamics.v_dot", "flight_dynamics.gam_dot", "prop.m_dot", "flight_dynamics.h_dot"):
        want = p.get_val(rate)
        assert np.allclose(ev.output(rate), want, rtol=1e-12, atol=1e-12 * np.max(np.abs(want))), rate
