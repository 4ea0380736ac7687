"""Aerodynamics and flow conditions: the aerodynamics table of docs/physics.md, partials, bad input."""
from __future__ import annotations

import numpy as np
import openmdao.api as om
import pytest
from scipy.optimize import minimize_scalar

from disciplines.aerodynamics import AERO_SET_A, AERO_SET_B, Aerodynamics, FlowConditions, aero_coefficients
from helpers import partials_error, run_component
from mdo.errors import InputError

RTOL_PARTIALS = 1e-6


# docs/physics.md, "What each set gives" (values as printed there).
# M: (A: C_D0, C_La, (L/D)max, alpha_opt[deg]), (B: C_D0, C_La, (L/D)max, alpha_opt[deg]),
#    (B at 10 deg: C_L, C_D), (B at 40 deg: C_L, C_D)
TABLE = {
    1.2: ((0.096, 1.38, 1.84, 14), (0.040, 3.26, 4.5, 6), (0.55, 0.14), (1.25, 1.10)),
    2.0: ((0.094, 1.03, 1.68, 16), (0.036, 1.80, 3.6, 8), (0.32, 0.092), (0.84, 0.75)),
    3.0: ((0.088, 0.74, 1.57, 17), (0.029, 1.24, 3.3, 8), (0.23, 0.070), (0.69, 0.61)),
    5.0: ((0.077, 0.52, 1.55, 18), (0.022, 0.87, 3.2, 9), (0.17, 0.053), (0.58, 0.52)),
    8.0: ((0.071, 0.40, 1.54, 19), (0.020, 0.67, 3.1, 9), (0.14, 0.044), (0.53, 0.47)),
    20.0: ((0.069, 0.29, 1.50, 20), (0.018, 0.47, 2.9, 11), (0.11, 0.037), (0.47, 0.42)),
}


def assert_printed(value: float, printed: float, decimals: int, what: str) -> None:
    """The value rounds to the printed number: within half a unit of its last printed digit."""
    half = 0.5 * 10.0 ** (-decimals)
    assert abs(value - printed) <= half + 1e-12, f"{what}: {value:.5f} does not print as {printed}"


def _ld_max(mach, params):
    res = minimize_scalar(lambda a: -np.divide(*aero_coefficients(a, mach, params)),
                          bounds=(np.radians(1.0), np.radians(40.0)), method="bounded",
                          options={"xatol": 1e-10})
    return -res.fun, np.degrees(res.x)


# The table's decimals: keep the trailing zeros the reference prints (0.040, 1.10, 0.070, ...).
_DEC_CD0 = 3
_DEC_CLA = 2


@pytest.mark.parametrize("mach", sorted(TABLE))
@pytest.mark.parametrize("set_name", ["A", "B"])
def test_reference_table_cd0_cla_ldmax(mach, set_name):
    params = AERO_SET_A if set_name == "A" else AERO_SET_B
    cd0, cla, ldmax, alpha_opt = TABLE[mach][0 if set_name == "A" else 1]
    assert_printed(float(aero_coefficients(0.0, mach, params)[1]), cd0, _DEC_CD0, f"{set_name} C_D0 M{mach}")
    # The table's C_La is the slope of C_L over the first half degree (it includes the start of
    # the crossflow term); the analytic slope at alpha = 0 (C_Na - C_A0) is within 0.015 of it.
    a_half = np.radians(0.5)
    slope = float(aero_coefficients(a_half, mach, params)[0]) / a_half
    assert_printed(slope, cla, _DEC_CLA, f"{set_name} C_La M{mach}")
    dcl_da0 = float(aero_coefficients(0.0, mach, params, derivatives=True)[2])
    assert abs(dcl_da0 - cla) < 0.015
    ld, a_opt = _ld_max(mach, params)
    assert_printed(ld, ldmax, 2 if set_name == "A" else 1, f"{set_name} (L/D)max M{mach}")
    assert_printed(a_opt, alpha_opt, 0, f"{set_name} alpha at (L/D)max M{mach}")


@pytest.mark.parametrize("mach", sorted(TABLE))
def test_reference_table_set_b_at_10_and_40_deg(mach):
    for (cl_ref, cd_ref), alpha_deg in zip(TABLE[mach][2:], (10.0, 40.0)):
        cl, cd = aero_coefficients(np.radians(alpha_deg), mach, AERO_SET_B)
        # decimals as printed: C_L always 2; C_D 2 or 3 (0.14, 0.092, ...)
        dec_cd = 3 if cd_ref < 0.1 else 2
        assert_printed(float(cl), cl_ref, 2, f"B C_L({alpha_deg}) M{mach}")
        assert_printed(float(cd), cd_ref, dec_cd, f"B C_D({alpha_deg}) M{mach}")


def test_theory_limits():
    """Modified-Newtonian growth at large alpha and a C_La that falls like linear theory."""
    for params in (AERO_SET_A, AERO_SET_B):
        _, cd30 = aero_coefficients(np.radians(30.0), 20.0, params)
        _, cd60 = aero_coefficients(np.radians(60.0), 20.0, params)
        assert cd60 > 2.0 * cd30
        slopes = [float(aero_coefficients(0.0, m, params, derivatives=True)[2]) for m in (2.0, 4.0, 8.0)]
        assert slopes[0] > slopes[1] > slopes[2] > 0


def test_lift_drag_scale_with_q_sref():
    nn = 4
    rng = np.random.default_rng(11)
    vals = dict(alpha=rng.uniform(0, 1, nn), mach=rng.uniform(1.1, 20, nn), q=rng.uniform(1e3, 8e4, nn), S_ref=300.0)
    prob = run_component(Aerodynamics(num_nodes=nn), vals, complex_step=False)
    cl, cd = aero_coefficients(vals["alpha"], vals["mach"], AERO_SET_B)
    np.testing.assert_allclose(prob.get_val("lift"), vals["q"] * 300.0 * cl, rtol=1e-14)
    np.testing.assert_allclose(prob.get_val("drag"), vals["q"] * 300.0 * cd, rtol=1e-14)


def test_options_override_preset():
    nn = 3
    vals = dict(alpha=np.radians([2.0, 10.0, 30.0]), mach=np.array([1.5, 4.0, 12.0]), q=5e4, S_ref=250.0)
    ref = run_component(Aerodynamics(num_nodes=nn, preset="B"), vals, complex_step=False)
    over = run_component(Aerodynamics(num_nodes=nn, preset="A", **AERO_SET_B), vals, complex_step=False)
    np.testing.assert_array_equal(ref.get_val("CL"), over.get_val("CL"))
    np.testing.assert_array_equal(ref.get_val("CD"), over.get_val("CD"))
    other = run_component(Aerodynamics(num_nodes=nn, c_s=3.0), vals, complex_step=False)
    assert np.all(other.get_val("CL") != ref.get_val("CL"))


@pytest.mark.parametrize("preset", ["A", "B"])
def test_aerodynamics_partials(preset):
    nn = 12
    rng = np.random.default_rng(3)
    vals = dict(alpha=rng.uniform(0.0, np.radians(60.0), nn), mach=rng.uniform(0.3, 25.0, nn),
                q=rng.uniform(0.0, 1.2e5, nn), S_ref=rng.uniform(200.0, 400.0))
    prob = run_component(Aerodynamics(num_nodes=nn, preset=preset), vals)
    data = prob.check_partials(method="cs", out_stream=None)
    assert partials_error(data) < RTOL_PARTIALS


def test_flow_conditions_values_and_partials():
    # docs/physics.md: at 5 km, a = 320.5 m/s, rho = 0.73643 -> M = 1.248 at 400 m/s,
    # and q = 58.9 kPa.
    prob = run_component(FlowConditions(num_nodes=1), dict(v=400.0, a=320.5, rho=0.73643))
    assert prob.get_val("mach")[0] == pytest.approx(1.248, abs=5e-4)
    assert prob.get_val("q", units="kPa")[0] == pytest.approx(58.9, abs=0.05)
    nn = 7
    rng = np.random.default_rng(5)
    prob = run_component(FlowConditions(num_nodes=nn), dict(v=rng.uniform(100, 8000, nn), a=rng.uniform(270, 350, nn),
                                                            rho=rng.uniform(1e-8, 1.3, nn)))
    assert partials_error(prob.check_partials(method="cs", out_stream=None)) < RTOL_PARTIALS


def test_out_of_range_inputs_stay_finite():
    """alpha outside 0..60 deg, Mach <= 0 and huge Mach extend smoothly: no NaN, finite partials."""
    alpha = np.radians(np.array([-90.0, -10.0, 0.0, 60.0, 75.0, 180.0, 400.0]))
    mach = np.array([-3.0, 0.0, 1.0, 1e-9, 1e3, 1e6, -1e4])
    nn = alpha.size
    prob = run_component(Aerodynamics(num_nodes=nn), dict(alpha=alpha, mach=mach, q=np.linspace(-1e3, 2e5, nn)))
    for name in ("CL", "CD", "lift", "drag"):
        assert np.all(np.isfinite(prob.get_val(name)))
    data = prob.check_partials(method="cs", out_stream=None)
    for comp in data.values():
        for pair in comp.values():
            if pair.get("J_fwd") is not None:
                assert np.all(np.isfinite(pair["J_fwd"]))
    assert partials_error(data) < RTOL_PARTIALS
    # near M = 1 the bridge is smooth: no jump between just below and just above
    cl_lo, _ = aero_coefficients(0.1, 1.0 - 1e-8, AERO_SET_B)
    cl_hi, _ = aero_coefficients(0.1, 1.0 + 1e-8, AERO_SET_B)
    assert abs(cl_hi - cl_lo) < 1e-7


@pytest.mark.parametrize("key,val", [("delta", 0.0), ("tau_M", -1.0), ("n", 0.0), ("c_h", float("nan"))])
def test_bad_parameters_raise_input_error(key, val):
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("aero", Aerodynamics(num_nodes=2, **{key: val}))
    with pytest.raises(InputError, match=key):
        prob.setup()
