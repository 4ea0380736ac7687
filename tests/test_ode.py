"""SpaceplaneODE: interface (promotions, dymos tags), the paper's initial state, derivatives, bad input."""
from __future__ import annotations

import numpy as np
import openmdao.api as om
import pytest

from disciplines import ode as ode_module
from disciplines.ode import SpaceplaneODE
from helpers import jacobian_error
from mdo.errors import InputError

STATES = {"r": "m", "lon": "rad", "lat": "rad", "v": "m/s", "gamma": "rad", "chi": "rad", "m": "kg"}
CONTROLS = ("alpha", "throttle", "bank")
RATES = tuple(f"{s}_dot" for s in STATES)
A_EQ = 6378137.0


def build(mode, nn, complex_step=False, smooth=True) -> om.Problem:
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("ode", SpaceplaneODE(num_nodes=nn, mode=mode, smooth_atmosphere=smooth),
                             promotes=["*"])
    prob.setup(force_alloc_complex=complex_step)
    return prob


def random_valid_state(rng, nn):
    return dict(r=A_EQ + rng.uniform(5e3, 100e3, nn), lon=rng.uniform(-np.pi, np.pi, nn),
                lat=rng.uniform(-0.7, 0.7, nn), v=rng.uniform(250.0, 7500.0, nn),
                gamma=rng.uniform(-0.5, 0.8, nn), chi=rng.uniform(-np.pi, np.pi, nn),
                m=rng.uniform(6e4, 2.47e5, nn), alpha=rng.uniform(0.0, np.radians(40.0), nn),
                throttle=rng.uniform(0.4, 1.0, nn), bank=rng.uniform(-0.5, 0.5, nn))


@pytest.mark.parametrize("mode", ["airbreathing", "rocket"])
def test_promoted_interface(mode):
    prob = build(mode, 3)
    prob.final_setup()
    # the group's free inputs are the ones fed by the automatic IVC
    ins = {m["prom_name"] for _, m in prob.model.list_inputs(out_stream=None, prom_name=True, is_indep_var=True)}
    expected = set(STATES) | set(CONTROLS) | {"S_ref", "m_dry"}
    if mode == "rocket":
        expected |= {"F_vac", "Isp", "A_e"}
    assert ins == expected
    outs = {m["prom_name"] for _, m in prob.model.list_outputs(out_stream=None, prom_name=True)}
    for name in RATES + ("h", "mach", "q", "thrust", "lift", "drag"):
        assert name in outs, name
    for state, units in STATES.items():
        tagged = prob.model.list_outputs(tags=[f"dymos.state_rate_source:{state}"], prom_name=True, out_stream=None)
        assert [m["prom_name"] for _, m in tagged] == [f"{state}_dot"]
        tagged = prob.model.list_outputs(tags=[f"dymos.state_units:{units}"], prom_name=True, out_stream=None)
        assert f"{state}_dot" in [m["prom_name"] for _, m in tagged]
    assert (prob.get_val("r_dot").shape, prob.get_val("S_ref").shape) == ((3,), (1,))


@pytest.mark.parametrize("mode", ["airbreathing", "rocket"])
def test_paper_initial_state(mode):
    """Numbers of docs/physics.md: M0 = 1.248 (section 1), q = 58.9 kPa and qS = 17.7 MN (section 4),
    air-breather T = 1.44 MN (section 5), rocket T(5 km) = 3.62 MN and mdot 906.4 kg/s (section 5),
    g_r = -9.7988 m/s^2 at 5 km equatorial (section 2)."""
    res = ode_module.evaluate_initial_state(mode)
    assert res["mach"][0] == pytest.approx(1.248, abs=5e-4)
    assert res["q"][0] == pytest.approx(58.9, abs=0.05)
    assert res["q"][0] * 1e3 * 300.0 == pytest.approx(17.7e6, rel=0.003)
    if mode == "airbreathing":
        assert res["thrust"][0] == pytest.approx(1440.0, abs=5.0)
        assert res["m_dot"][0] == pytest.approx(-50.0, rel=1e-15)
    else:
        assert res["thrust"][0] == pytest.approx(3620.0, abs=5.0)
        assert res["m_dot"][0] == pytest.approx(-906.4, abs=0.05)
    assert res["r_dot"][0] == pytest.approx(400.0 * np.sin(np.radians(6.0)), rel=1e-12)
    # equatorial, heading east: stays in the equatorial plane up to the J3 drift (lat' ~ 0)
    assert abs(res["lat_dot"][0]) < 1e-12
    prob = build(mode, 1)
    for name, val in {**ode_module.PAPER_INITIAL_STATE, **ode_module.PAPER_CONTROLS}.items():
        prob.set_val(name, val)
    prob.run_model()
    assert prob.get_val("g_r")[0] == pytest.approx(-9.7988, abs=5e-5)


def test_main_prints_both_modes(capsys):
    assert ode_module.main([]) == 0
    out = capsys.readouterr().out
    assert "airbreathing mode" in out and "rocket mode" in out
    assert "v_dot" in out and "m/s**2" in out


@pytest.mark.parametrize("mode", ["airbreathing", "rocket"])
@pytest.mark.parametrize("smooth", [True, False])
def test_group_derivatives_complex_step(mode, smooth):
    nn = 6
    prob = build(mode, nn, complex_step=True, smooth=smooth)
    for name, val in random_valid_state(np.random.default_rng(99), nn).items():
        prob.set_val(name, val)
    prob.run_model()
    if mode == "airbreathing":
        # The engine may compute in real arithmetic (the FMU): complex step would only echo its own
        # Jacobian, so its partials are checked by central differences.
        prob.model.ode.propulsion.set_check_partial_options(wrt="*", method="fd", form="central", step=1e-6,
                                                            step_calc="rel_avg")
    # every component's analytic partials at the states the group passes them
    part = prob.check_partials(method="cs", out_stream=None)
    worst = 0.0
    for comp in part.values():
        worst = max(worst, jacobian_error({k: v for k, v in comp.items() if v.get("J_fwd") is not None}))
    assert worst < 1e-6
    # the group's total derivatives (chain rule across the connections): complex step, and for the
    # air-breathing mode central differences too (see above; step 1e-6 relative: ~2e-7 truncation and
    # round-off error at these states)
    of = list(RATES) + ["h", "mach", "q", "thrust", "lift", "drag"]
    wrt = list(STATES) + list(CONTROLS) + ["S_ref"] + (["F_vac", "Isp", "A_e"] if mode == "rocket" else [])
    tot = prob.check_totals(of=of, wrt=wrt, method="cs", out_stream=None)
    assert jacobian_error(tot) < 1e-6
    if mode == "airbreathing":
        tot = prob.check_totals(of=of, wrt=wrt, method="fd", form="central", step=1e-6, step_calc="rel_avg",
                                out_stream=None)
        assert jacobian_error(tot) < 1e-6


@pytest.mark.parametrize("mode", ["airbreathing", "rocket"])
def test_out_of_range_inputs_no_nan(mode):
    """Negative altitude, alpha outside 0..60 deg, backwards flight, altitude far above the atmosphere."""
    r = np.array([A_EQ - 50e3, A_EQ - 1e3, A_EQ + 2e6, A_EQ + 30e3, A_EQ + 10e3])
    vals = dict(r=r, v=[300.0, 50.0, 8000.0, -200.0, 1e4], alpha=[-1.0, 1.5, 3.0, 0.2, -0.5],
                gamma=[0.1, -1.2, 0.0, 0.3, 1.2], throttle=[1.0, 0.0, 1.5, -0.2, 1.0], m=[2e5, 1e3, 5e4, 1e5, 1e5],
                lat=[0.0, 0.5, -1.2, 0.0, 0.1], bank=[0.0, 3.0, -2.0, 0.0, 0.0])
    prob = build(mode, r.size)
    for name, val in vals.items():
        prob.set_val(name, val)
    if mode == "airbreathing":
        # The engine FMU refuses throttle outside [0, 1] and Mach < 0 (its formula would give a
        # negative fuel flow, thrust and Isp). Backwards flight is an AnalysisError here (the batched
        # propagator gets NaN at that node instead: test_propulsion); the throttle command saturates.
        with pytest.raises(om.AnalysisError, match=r"mach\[3\] = -0.6\d* is outside the engine's domain"):
            prob.run_model()
        prob.set_val("v", [300.0, 50.0, 8000.0, 200.0, 1e4])
    prob.run_model()
    for name in RATES + ("h", "mach", "q", "thrust", "lift", "drag"):
        assert np.all(np.isfinite(prob.get_val(name))), name
    totals = prob.compute_totals(of=list(RATES), wrt=list(STATES) + list(CONTROLS))
    for val in totals.values():
        assert np.all(np.isfinite(val))


def test_bad_mode_raises():
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("ode", SpaceplaneODE(num_nodes=1, mode="scramjet"))
    with pytest.raises(InputError, match="scramjet"):
        prob.setup()


def test_positional_num_nodes_as_in_the_interface():
    from disciplines.aerodynamics import Aerodynamics, FlowConditions
    from disciplines.dynamics import EquationsOfMotion
    from disciplines.propulsion import AirbreathingEngine, Rocket

    for cls in (FlowConditions, Aerodynamics, Rocket, AirbreathingEngine, EquationsOfMotion):
        assert cls(7).options["num_nodes"] == 7
    ode = SpaceplaneODE(5, "rocket")
    assert (ode.options["num_nodes"], ode.options["mode"]) == (5, "rocket")
