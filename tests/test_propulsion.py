"""Rocket (eq. 7) and the air-breathing surrogate: reference numbers of docs/physics.md, partials."""
from __future__ import annotations

import numpy as np
import openmdao.api as om
import pytest

from disciplines.us76 import us76
from disciplines.propulsion import (DEPLETION_WIDTH, THROTTLE_MARGIN, AirbreathingEngine, PropellantDepletion,
                                   Rocket, depletion_factor)
from helpers import partials_error, run_component
from mdo.fmu import FMUComponent
from mdo.fmu.build import engine_fmu_path
from mdo.errors import InputError

RTOL_PARTIALS = 1e-6


# ---------------------------------------------------------------------------------------------- rocket

def test_rocket_reference_numbers():
    """docs/physics.md with F_vac 4 MN, Isp 450 s, A_e 7 m^2: mdot_max 906.4 kg/s,
    T_SL 3.29 MN (Isp_SL 370 s), T(5 km) 3.62 MN. Pressures: US76 sea level and 5 km (section 1)."""
    prob = run_component(Rocket(num_nodes=3), dict(throttle=[1.0, 1.0, 0.5], p=[101325.0, 54048.0, 0.0]))
    thrust = prob.get_val("thrust", units="MN")
    mdot = prob.get_val("mdot")
    assert mdot[0] == pytest.approx(906.4, abs=0.05)
    assert thrust[0] == pytest.approx(3.29, abs=0.005)
    assert thrust[0] * 1e6 / (mdot[0] * 9.80665) == pytest.approx(370.0, abs=0.5)
    assert thrust[1] == pytest.approx(3.62, abs=0.005)
    assert thrust[2] == pytest.approx(2.0, rel=1e-15)   # vacuum, half throttle: tau F_vac
    assert mdot[2] == pytest.approx(0.5 * mdot[0], rel=1e-15)


def test_rocket_paper_890_kgs_reading():
    """The paper's Fig. 1 890 kg/s corresponds to Isp 458.3 s at 4 MN (section 5)."""
    prob = run_component(Rocket(num_nodes=1), dict(throttle=1.0, p=0.0, Isp=458.3))
    assert prob.get_val("mdot")[0] == pytest.approx(890.0, abs=0.1)


def test_rocket_partials():
    nn = 9
    rng = np.random.default_rng(21)
    prob = run_component(Rocket(num_nodes=nn), dict(throttle=rng.uniform(0.4, 1.0, nn), p=rng.uniform(0.0, 1.0e5, nn),
                                                    F_vac=3.8e6, Isp=445.0, A_e=6.5))
    assert partials_error(prob.check_partials(method="cs", out_stream=None)) < RTOL_PARTIALS


def test_rocket_bad_isp_raises():
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("rocket", Rocket(num_nodes=2), promotes=["*"])
    prob.setup()
    prob.set_val("Isp", 0.0)
    with pytest.raises(InputError, match="Isp"):
        prob.run_model()


def test_rocket_out_of_range_finite():
    tau = np.array([-1.0, 0.0, 2.0, 1e6])
    p = np.array([-1e5, 1e7, 0.0, 1e5])
    prob = run_component(Rocket(num_nodes=4), dict(throttle=tau, p=p))
    assert np.all(np.isfinite(prob.get_val("thrust"))) and np.all(np.isfinite(prob.get_val("mdot")))


# ---------------------------------------------------------------------------------------- air-breather

# docs/physics.md: (h [km], v [m/s]) -> Mach, baseline Isp [s] / T [MN], SABRE-like Isp / T.
AB_TABLE = [
    (5.0, 400.0, 1.25, 2831, 1.39, 2928, 1.44),
    (10.0, 600.0, 2.0, 3197, 1.57, 3367, 1.65),
    (15.0, 900.0, 3.05, 3311, 1.62, 3762, 1.84),
    (20.0, 1200.0, 4.1, 2841, 1.39, 3745, 1.84),
    (25.0, 1600.0, 5.4, 1803, 0.88, 3151, 1.55),
    (30.0, 1000.0, 3.3, 1020, 0.50, 1641, 0.80),
]


@pytest.mark.parametrize("preset", ["sabre", "baseline"])
def test_airbreather_reference_table(preset):
    h = np.array([row[0] for row in AB_TABLE]) * 1e3
    v = np.array([row[1] for row in AB_TABLE])
    a = us76(h)[3]               # the table's Mach is v over the US76 speed of sound
    mach = v / a
    np.testing.assert_allclose(mach, [row[2] for row in AB_TABLE], atol=0.051)
    prob = run_component(AirbreathingEngine(num_nodes=h.size, preset=preset), dict(h=h, mach=mach, throttle=1.0))
    isp = prob.get_val("isp")
    thrust = prob.get_val("thrust", units="MN")
    col = 5 if preset == "sabre" else 3
    for i, row in enumerate(AB_TABLE):
        assert abs(isp[i] - row[col]) <= 0.5, f"Isp at {row[:2]}: {isp[i]:.2f} s, table {row[col]} s"
        assert abs(thrust[i] - row[col + 1]) <= 0.005, f"T at {row[:2]}: {thrust[i]:.4f} MN, table {row[col + 1]}"
    np.testing.assert_allclose(prob.get_val("mdot"), 50.0, rtol=1e-15)
    # thrust is fuel flow times effective exhaust speed
    np.testing.assert_allclose(prob.get_val("thrust"), 50.0 * 9.80665 * isp, rtol=1e-14)


def test_airbreather_part_throttle():
    """k_tau = 0.2: at tau = 0.8 the Isp is 4 % higher and the fuel flow 40 kg/s."""
    prob = run_component(AirbreathingEngine(num_nodes=2), dict(h=15e3, mach=3.0, throttle=[1.0, 0.8]))
    isp = prob.get_val("isp")
    assert isp[1] / isp[0] == pytest.approx(1.04, rel=1e-14)
    assert prob.get_val("mdot")[1] == pytest.approx(40.0, rel=1e-15)


@pytest.mark.parametrize("preset", ["sabre", "baseline"])
def test_airbreather_partials(preset):
    # altitudes away from the US76 layer breaks, where the exact model's slope jumps
    h = np.array([2e3, 6e3, 9e3, 14e3, 17e3, 24e3, 28e3, 40e3, 60e3, 100e3])
    rng = np.random.default_rng(8)
    nn = h.size
    prob = run_component(AirbreathingEngine(num_nodes=nn, preset=preset),
                         dict(h=h, mach=rng.uniform(0.5, 8.0, nn), throttle=rng.uniform(0.8, 1.0, nn)))
    # Central differences, not complex step: the engine may be evaluated in real arithmetic (the
    # FMU), where a complex step would only echo the component's own Jacobian.
    data = prob.check_partials(method="fd", form="central", step=1e-6, step_calc="rel_avg", out_stream=None)
    assert partials_error(data) < RTOL_PARTIALS


def test_airbreather_out_of_range_finite():
    """Far outside the atmosphere table and the Isp bell: finite. Outside the model's domain (throttle
    outside [0, 1]): the FMU's AnalysisError naming the input and the node; the discipline saturates."""
    h = np.array([-60e3, -5e3, 0.0, 86e3, 130e3, 1e6, 5e7])
    mach = np.array([0.0, 0.0, 1e-12, 30.0, 1e3, 1e4, 5.0])
    tau = np.array([0.0, 0.0, 0.5, 1.0, 1.0, 1.0, 1.0])
    at = np.arange(h.size)
    fmu = dict(fmu=str(engine_fmu_path("3.0")), num_nodes=h.size, variables={"altitude": "h"})
    for bad, said in ((dict(mach=mach, throttle=np.where(at == 4, 1.5, tau)), r"throttle\[4\] = 1.5"),
                      (dict(mach=mach, throttle=np.where(at == 0, -1.0, tau)), r"throttle\[0\] = -1")):
        with pytest.raises(om.AnalysisError, match=said + " is outside the model's domain"):
            run_component(FMUComponent(**fmu), dict(h=h, **bad))
        # the discipline saturates the command at the FMU's margin instead
        sat = run_component(AirbreathingEngine(num_nodes=h.size), dict(h=h, **bad))
        clipped = np.clip(bad["throttle"], -THROTTLE_MARGIN, 1 + THROTTLE_MARGIN)
        ref = run_component(AirbreathingEngine(num_nodes=h.size), dict(h=h, mach=mach, throttle=clipped))
        for name in ("thrust", "mdot", "isp"):
            assert np.array_equal(sat.get_val(name), ref.get_val(name)), name
    prob = run_component(AirbreathingEngine(num_nodes=h.size), dict(h=h, mach=mach, throttle=tau))
    for name in ("thrust", "mdot", "isp"):
        assert np.all(np.isfinite(prob.get_val(name))), name
    data = prob.check_partials(method="cs", out_stream=None)
    for comp in data.values():
        for pair in comp.values():
            if pair.get("J_fwd") is not None:
                assert np.all(np.isfinite(pair["J_fwd"]))


def test_airbreather_negative_mach_nodes_are_nan_and_the_others_exact():
    """A negative Mach is outside the engine FMU's domain: the FMU itself answers with an error for the
    whole call. Run by OpenMDAO, the engine discipline raises the same AnalysisError; evaluated on plain
    arrays by the batched propagator (FastODE), it does not hand those nodes to the FMU and gives them NaN
    (so that the propagation stops just those lanes), the other nodes' values being the FMU's own."""
    h = np.array([5e3, 12e3, 20e3, 25e3])
    mach = np.array([-0.08, 1.25, -3.0, 4.0])
    with pytest.raises(om.AnalysisError, match=r"mach\[0\] = -0.08 is outside the model's domain"):
        run_component(FMUComponent(fmu=str(engine_fmu_path("3.0")), num_nodes=h.size,
                                   variables={"altitude": "h"}), dict(h=h, mach=mach, throttle=1.0))
    with pytest.raises(om.AnalysisError, match=r"mach\[0\] = -0.08 is outside the engine's domain"):
        run_component(AirbreathingEngine(num_nodes=h.size), dict(h=h, mach=mach, throttle=1.0))
    ref = run_component(AirbreathingEngine(num_nodes=h.size), dict(h=h, mach=np.abs(mach), throttle=1.0))
    comp = ref.model.comp
    outs = {name: np.zeros(h.size) for name in ("thrust", "mdot", "isp")}
    comp.compute({"h": h, "mach": mach, "throttle": np.ones(h.size)}, outs)
    good = mach >= 0
    for name, v in outs.items():
        assert np.all(np.isnan(v[~good])), name
        assert np.array_equal(v[good], ref.get_val(name)[good]), name


def test_airbreather_bad_parameter_raises():
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("ab", AirbreathingEngine(num_nodes=1, rhov_ref=0.0))
    with pytest.raises(InputError, match="rhov_ref"):
        prob.setup()


# ---------------------------------------------------------------------------------- propellant depletion

M_DRY, WIDTH = 50.1e3, DEPLETION_WIDTH
EMPTY = M_DRY - WIDTH   # no thrust left at or below this mass


def test_depletion_factor_hand_values():
    """The quintic smoothstep: 0 below m_dry - w, 1 from m_dry up, 1/2 with slope 15/(8 w) half way,
    and the value and slope at s = 1/4: s^3 (10 - 15 s + 6 s^2) = 0.103515625, 30 s^2 (1 - s)^2 / w."""
    m = EMPTY + WIDTH * np.array([-3.0, 0.0, 0.25, 0.5, 1.0, 40.0])
    f, dfdm = depletion_factor(m, M_DRY, WIDTH, np.minimum, np.maximum)
    np.testing.assert_allclose(f, [0.0, 0.0, 0.103515625, 0.5, 1.0, 1.0], rtol=1e-14, atol=0.0)
    np.testing.assert_allclose(dfdm * WIDTH, [0.0, 0.0, 30 * 0.0625 * 0.5625, 1.875, 0.0, 0.0], rtol=1e-14,
                               atol=0.0)
    # C2 at both ends: the second derivative 60 s (1 - s)(1 - 2 s) / w^2 vanishes at s = 0 and 1
    eps = 1e-4
    for edge in (EMPTY, M_DRY):
        lo = depletion_factor(edge - eps, M_DRY, WIDTH, min, max)[1]
        hi = depletion_factor(edge + eps, M_DRY, WIDTH, min, max)[1]
        assert abs(hi - lo) < 1e-9 / WIDTH
    # float arithmetic (one node) and array arithmetic agree
    for mi, fi in zip(m, f):
        assert depletion_factor(float(mi), M_DRY, WIDTH, min, max)[0] == fi


def test_rocket_thrust_fades_to_zero_below_the_dry_mass():
    tau, p = np.array([1.0, 0.7, 1.0, 0.5, 0.9]), np.array([0.0, 2e4, 5e3, 0.0, 1e3])
    m = np.array([EMPTY - 10.0, EMPTY, EMPTY + 0.5 * WIDTH, M_DRY, 2.47e5])
    prob = run_component(Rocket(num_nodes=5), dict(throttle=tau, p=p, m=m))
    thrust, mdot = prob.get_val("thrust"), prob.get_val("mdot")
    net = tau * (4.0e6 - p * 7.0)
    flow = tau * 4.0e6 / (9.80665 * 450.0)
    np.testing.assert_array_equal(thrust[:2], 0.0)
    np.testing.assert_array_equal(mdot[:2], 0.0)
    np.testing.assert_allclose(thrust[2], 0.5 * net[2], rtol=1e-15)
    np.testing.assert_allclose(mdot[2], 0.5 * flow[2], rtol=1e-15)
    # from the dry mass up: eq. (7) to the last bit
    np.testing.assert_array_equal(thrust[3:], net[3:])
    np.testing.assert_array_equal(mdot[3:], flow[3:])


def test_rocket_depletion_partials():
    nn = 12
    rng = np.random.default_rng(5)
    # masses across the transition (and both sides of it), none on its edges
    m = EMPTY + WIDTH * np.concatenate([rng.uniform(0.02, 0.98, nn - 3), [-0.5, 1.5, 30.0]])
    prob = run_component(Rocket(num_nodes=nn), dict(throttle=rng.uniform(0.4, 1.0, nn), p=rng.uniform(0, 1e5, nn),
                                                    m=m, m_dry=M_DRY, F_vac=3.8e6, Isp=445.0, A_e=6.5))
    assert partials_error(prob.check_partials(method="cs", out_stream=None)) < RTOL_PARTIALS


def test_propellant_depletion_component_values_and_partials():
    nn = 8
    rng = np.random.default_rng(9)
    thr, mdot = rng.uniform(5e5, 2e6, nn), rng.uniform(20.0, 50.0, nn)
    m = M_DRY - 250.0 + 250.0 * np.concatenate([rng.uniform(0.02, 0.98, nn - 2), [-1.0, 3.0]])
    prob = run_component(PropellantDepletion(num_nodes=nn, depletion_width=250.0),
                         dict(thrust_available=thr, mdot_available=mdot, m=m, m_dry=M_DRY))
    f = depletion_factor(m, M_DRY, 250.0, np.minimum, np.maximum)[0]
    np.testing.assert_allclose(prob.get_val("thrust"), f * thr, rtol=1e-15)
    np.testing.assert_allclose(prob.get_val("mdot"), f * mdot, rtol=1e-15)
    assert prob.get_val("thrust")[-2] == 0.0 and prob.get_val("mdot")[-1] == mdot[-1]
    assert partials_error(prob.check_partials(method="cs", out_stream=None)) < RTOL_PARTIALS


@pytest.mark.parametrize("comp", [Rocket, PropellantDepletion])
def test_depletion_width_must_be_positive(comp):
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("c", comp(num_nodes=1, depletion_width=0.0))
    with pytest.raises(InputError, match="depletion_width"):
        prob.setup()


@pytest.mark.parametrize("mode", ["airbreathing", "rocket"])
def test_depleting_ode_fused_equals_generic_equals_run_model(mode):
    """Masses in and around the depletion band through the three evaluations of the ODE."""
    from disciplines.ode import SpaceplaneODE
    from helpers import run_ode, spaceplane_inputs
    from mdo.propagation.fast_ode import FastODE
    states = ("r", "lon", "lat", "v", "gamma", "chi", "m")
    nn = 9
    inputs = spaceplane_inputs(nn, np.random.default_rng(3), mode)
    inputs["m"] = EMPTY + WIDTH * np.array([-1.0, 0.0, 0.1, 0.3, 0.5, 0.7, 0.95, 1.0, 5.0])
    p = run_ode(SpaceplaneODE, {"mode": mode}, nn, inputs)
    assert p.get_val("thrust")[0] == 0.0 and p.get_val("m_dot")[1] == 0.0
    assert 0.0 < p.get_val("thrust")[2] < p.get_val("thrust")[4] * 1.01
    ev = FastODE(SpaceplaneODE, {"mode": mode}, nn)
    for k, v in inputs.items():
        if k not in states and k not in ("alpha", "throttle"):
            ev.set_input(k, v)
    x = np.array([inputs[s] for s in states])
    u = np.array([inputs[c] for c in ("alpha", "throttle")])
    rates = [f"{s}_dot" for s in states]
    for fused in (True, False):
        out = np.full((len(states), nn), -1.0)
        ev.kernel(list(states), ["alpha", "throttle"], rates, fused=fused)(x, u, None, out)
        for i, s in enumerate(states):
            np.testing.assert_allclose(out[i], p.get_val(f"{s}_dot"), rtol=1e-14, atol=1e-300, err_msg=s)
        for name in ("thrust", "mdot"):
            np.testing.assert_allclose(ev.output(name), p.get_val(name), rtol=1e-14, atol=1e-300)
