"""The value-only paths of the discipline components' `compute` against the general forms.

Each component's `compute` has fast value paths: one real node in float arithmetic with `math`,
the common region (spline grid, US76 layers, radius above the gravity soft floor) behind one
guard, and a region-split path for batches that leave it. The general forms are the
`*_with_derivatives` functions that `compute_partials` uses (atmosphere, gravity, altitude,
aerodynamic coefficients) and, where a component has none, the term-by-term formula of its
module notes written out here (flow conditions, rocket, equations of motion). The check is
that the speed work changed no physics: values agree to 1e-13 relative for 1, 2, 20 and 200
nodes, over states drawn region by region and mixed across regions, and a NaN at one node
leaves the other nodes' values alone.

"Relative" is against the size of the quantity's terms where it is a sum that can cancel
(the equations of motion, g_phi, C_L): a regrouped sum differs from the term-by-term one by
round-off of its largest term, not of its (possibly tiny) total.
"""
from __future__ import annotations

import numpy as np
import pytest

from disciplines import atmosphere as atm, constants as C, geodesy as geo, gravity as grav, us76 as us76_exact
from disciplines.aerodynamics import AERO_SET_A, AERO_SET_B, Aerodynamics, FlowConditions, aero_coefficients
from disciplines.dynamics import EquationsOfMotion
from disciplines.propulsion import Rocket
from helpers import run_component

RTOL = 1e-13
NODES = (1, 2, 20, 200)
SINGLE_NODE_DRAWS = 12       # states per region evaluated one node at a time
SEED = 20261213

# ---------------------------------------------------------------------------------- state samplers
# Each sampler maps (rng, n) to one batch of inputs; its regions are the branches of the model.

HALF_PI = 0.5 * np.pi
H_REGIONS = {                                  # the common region first (the NaN test starts there)
    "layers": (us76_exact.Z_LOW, us76_exact.Z_TOP_LAYERS),
    "far below -5 km": (-2.0e7, -1.0e6),
    "below -5 km": (-2.0e5, us76_exact.Z_LOW),
    "86-125 km fit": (us76_exact.Z_TOP_LAYERS, us76_exact.Z_TOP_FIT),
    "tail inside the grid": (us76_exact.Z_TOP_FIT, atm.SMOOTH_Z_MAX - atm.SMOOTH_DZ),
    "last grid interval": (atm.SMOOTH_Z_MAX - atm.SMOOTH_DZ, atm.SMOOTH_Z_MAX),
    "above the grid": (atm.SMOOTH_Z_MAX, 3.0e6),
}
R_REGIONS = {
    "near Earth": (C.WGS84_A - 3.0e4, C.WGS84_A + 1.0e6),
    "far out": (C.WGS84_A + 1.0e6, 1.0e8),
    "above the floor": (grav._R_FLOOR, 2.0 * grav._R_FLOOR),
    "inside the soft floor": (-1.0e7, grav._R_FLOOR),
}


def _uniform(rng, n, lo, hi):
    return rng.uniform(lo, hi, n)


def _pick(rng, n, regions: dict, region: str):
    """n values from the named region, or from a random region each for region "mixed"."""
    if region != "mixed":
        return _uniform(rng, n, *regions[region])
    names = list(regions)
    return np.array([_uniform(rng, 1, *regions[names[k]])[0] for k in rng.integers(0, len(names), n)])


def _latitudes(rng, n):
    lat = rng.uniform(-HALF_PI, HALF_PI, n)
    wild = rng.random(n) < 0.2                  # wrapped latitudes are valid inputs of the formulas
    lat[wild] = rng.uniform(-10.0, 10.0, np.count_nonzero(wild))
    return lat


def atmosphere_states(rng, n, region):
    return {"h": _pick(rng, n, H_REGIONS, region)}


def radius_states(rng, n, region):
    return {"r": _pick(rng, n, R_REGIONS, region), "lat": _latitudes(rng, n)}


def flow_states(rng, n, region):
    return {"v": rng.uniform(-8000.0, 8000.0, n), "a": rng.uniform(200.0, 400.0, n),
            "rho": rng.uniform(0.0, 2.0, n)}


MACH_REGIONS = {"subsonic": (0.0, 0.9), "transonic": (0.9, 1.1), "supersonic": (1.1, 8.0),
                "hypersonic": (8.0, 30.0), "reversed": (-5.0, 0.0)}


def aero_states(rng, n, region):
    return {"alpha": rng.uniform(-np.pi, np.pi, n), "mach": _pick(rng, n, MACH_REGIONS, region),
            "q": rng.uniform(0.0, 1.0e5, n), "S_ref": rng.uniform(100.0, 500.0, 1)}


def rocket_states(rng, n, region):
    return {"throttle": rng.uniform(-0.2, 1.2, n), "p": rng.uniform(0.0, 2.0e5, n),
            "F_vac": rng.uniform(1.0e6, 8.0e6, 1), "Isp": rng.uniform(300.0, 470.0, 1),
            "A_e": rng.uniform(1.0, 12.0, 1)}


def eom_states(rng, n, region):
    return {"r": rng.uniform(C.WGS84_A - 1e4, C.WGS84_A + 5e5, n), "lon": rng.uniform(-np.pi, np.pi, n),
            "lat": rng.uniform(-1.4, 1.4, n), "v": rng.uniform(50.0, 8000.0, n) * rng.choice([-1.0, 1.0], n),
            "gamma": rng.uniform(-1.4, 1.4, n), "chi": rng.uniform(-4.0, 4.0, n),
            "m": rng.uniform(5e4, 3e5, n), "alpha": rng.uniform(-1.0, 1.0, n), "bank": rng.uniform(-1.5, 1.5, n),
            "thrust": rng.uniform(0.0, 5e6, n), "lift": rng.uniform(-3e6, 3e6, n), "drag": rng.uniform(0.0, 2e6, n),
            "mdot": rng.uniform(0.0, 1e3, n), "g_r": rng.uniform(-10.0, -8.0, n), "g_phi": rng.uniform(-0.05, 0.05, n)}


# ------------------------------------------------------------------------------- general forms
# Each returns {output: (value, scale)}: the general form's value and the size of its terms.

def atmosphere_general(smooth):
    general = atm.us76_smooth_with_derivatives if smooth else us76_exact.us76_with_derivatives

    def values(x):
        vals, _ = general(x["h"])
        return {k: (v, np.abs(v)) for k, v in zip(("T", "p", "rho", "a"), vals)}
    return values


def gravity_general(x):
    r, lat = x["r"], x["lat"]
    g_r, g_phi = grav.gravity_with_derivatives(r, lat)[:2]
    r_eff, _, mu_r2, k = grav._zonal_terms(r)
    (_, _, _), d, _ = grav._legendre(np.sin(lat))
    phi_scale = mu_r2 * np.abs(np.cos(lat)) * sum(np.abs(kn * dn) for kn, dn in zip(k, d))
    return {"g_r": (g_r, np.abs(g_r)), "g_phi": (g_phi, phi_scale)}


def altitude_general(x):
    radius = geo.ellipsoid_radius(x["lat"])[0]
    return {"h": (x["r"] - radius, np.maximum(np.abs(x["r"]), radius))}


def flow_general(x):
    v, a, rho = x["v"], x["a"], x["rho"]
    mach, q = v / a, 0.5 * rho * v * v
    return {"mach": (mach, np.abs(mach)), "q": (q, q)}


def aero_general(params):
    def values(x):
        cl, cd = aero_coefficients(x["alpha"], x["mach"], params, derivatives=True)[:2]
        # C_L = C_N cos(alpha) - C_A0 sin(alpha) can cancel: the scale is the size of the two terms
        sa, ca = np.sin(x["alpha"]), np.cos(x["alpha"])
        cn = cl * ca + cd * sa
        ca0 = cd * ca - cl * sa
        cl_scale = np.abs(cn * ca) + np.abs(ca0 * sa)
        cd_scale = np.abs(cn * sa) + np.abs(ca0 * ca)
        qs = x["q"] * x["S_ref"]
        return {"CL": (cl, cl_scale), "CD": (cd, cd_scale), "lift": (qs * cl, qs * cl_scale),
                "drag": (qs * cd, qs * cd_scale)}
    return values


def rocket_general(x):
    """Eq. (7): T = tau (F_vac - p A_e), mdot = tau F_vac / (g0 Isp)."""
    tau, p, f_vac, isp, a_e = x["throttle"], x["p"], x["F_vac"], x["Isp"], x["A_e"]
    thrust = tau * (f_vac - p * a_e)
    mdot = tau * f_vac / (C.G0 * isp)
    return {"thrust": (thrust, np.abs(tau) * (f_vac + p * a_e)), "mdot": (mdot, np.abs(mdot))}


def eom_general(omega=C.OMEGA_EARTH):
    """The rates term by term, as written in the notes of disciplines/dynamics.py."""
    def values(x):
        r, lat, v, g, c = x["r"], x["lat"], x["v"], x["gamma"], x["chi"]
        m, al, mu = x["m"], x["alpha"], x["bank"]
        g_r, g_p = x["g_r"], x["g_phi"]
        sg, cg, sc, cc, sp, cp = np.sin(g), np.cos(g), np.sin(c), np.cos(c), np.sin(lat), np.cos(lat)
        fv = (x["thrust"] * np.cos(al) - x["drag"]) / m
        fn = (x["thrust"] * np.sin(al) + x["lift"]) / m
        w2 = omega * omega
        v_terms = (fv, g_r * sg, g_p * cg * cc, w2 * r * cp * sg * cp, -w2 * r * cp * cg * sp * cc)
        g_terms = (fn * np.cos(mu) / v, g_r * cg / v, -g_p * sg * cc / v, v / r * cg, 2 * omega * cp * sc,
                   w2 * r / v * cp * cg * cp, w2 * r / v * cp * sg * sp * cc)
        c_terms = (fn * np.sin(mu) / (v * cg), -g_p * sc / (v * cg), v / r * cg * sc * np.tan(lat),
                   -2 * omega * np.tan(g) * cp * cc, 2 * omega * sp, w2 * r * sp * cp * sc / (v * cg))
        out = {"r_dot": (v * sg,), "lon_dot": (v * cg * sc / (r * cp),), "lat_dot": (v * cg * cc / r,),
               "v_dot": v_terms, "gamma_dot": g_terms, "chi_dot": c_terms, "m_dot": (-x["mdot"],)}
        return {k: (sum(t), sum(np.abs(ti) for ti in t)) for k, t in out.items()}
    return values


CASES = {
    "atmosphere smooth": (lambda nn: atm.Atmosphere(nn, smooth=True), atmosphere_states, H_REGIONS,
                          atmosphere_general(True)),
    "atmosphere exact": (lambda nn: atm.Atmosphere(nn, smooth=False), atmosphere_states, H_REGIONS,
                         atmosphere_general(False)),
    "gravity": (grav.Gravity, radius_states, R_REGIONS, gravity_general),
    "altitude": (geo.Altitude, radius_states, R_REGIONS, altitude_general),
    "flow conditions": (FlowConditions, flow_states, {"any": None}, flow_general),
    "aerodynamics B (n = 2)": (lambda nn: Aerodynamics(nn, preset="B"), aero_states, MACH_REGIONS,
                               aero_general(AERO_SET_B)),
    "aerodynamics A (n = 4)": (lambda nn: Aerodynamics(nn, preset="A"), aero_states, MACH_REGIONS,
                               aero_general(AERO_SET_A)),
    "aerodynamics n = 3": (lambda nn: Aerodynamics(nn, preset="B", n=3.0), aero_states, MACH_REGIONS,
                           aero_general(dict(AERO_SET_B, n=3.0))),
    "rocket": (Rocket, rocket_states, {"any": None}, rocket_general),
    "equations of motion": (EquationsOfMotion, eom_states, {"any": None}, eom_general()),
    "equations of motion, omega = 1e-3": (lambda nn: EquationsOfMotion(nn, omega=1e-3), eom_states, {"any": None},
                                          eom_general(1e-3)),
}


# ------------------------------------------------------------------------------------- checking

def _compute(prob, names, x):
    for k, v in x.items():
        prob.set_val(k, v)
    prob.run_model()
    return {k: prob.get_val(k).copy() for k in names}


def _worst(got, ref_scale):
    """Largest |got - ref| / scale over the nodes (0 where both are the same number, inf included)."""
    ref, scale = ref_scale
    if got.size == 0:
        return 0.0
    ref = np.broadcast_to(ref, got.shape)
    same = got == ref
    err = np.where(same, 0.0, np.abs(got - ref) / np.where(scale > 0, scale, np.inf))
    err = np.where(np.isnan(err) & ~same, np.inf, err)
    return float(np.max(err))


def _states(sampler, regions, rng, nn):
    """The batches for nn nodes: one per region (several for one node) and mixed ones."""
    draws = SINGLE_NODE_DRAWS if nn == 1 else 2
    names = list(regions) + (["mixed"] * 2 if len(regions) > 1 else [])
    return [(name, sampler(rng, nn, name)) for name in names for _ in range(draws)]


@pytest.mark.parametrize("nn", NODES)
@pytest.mark.parametrize("case", list(CASES))
def test_compute_equals_general_form(case, nn):
    factory, sampler, regions, general = CASES[case]
    rng = np.random.default_rng([SEED, list(CASES).index(case), nn])
    prob = None
    for region, x in _states(sampler, regions, rng, nn):
        ref = general(x)
        if prob is None:
            prob = run_component(factory(nn), x, complex_step=False)
        got = _compute(prob, ref, x)
        for name, ref_scale in ref.items():
            assert np.all(np.isfinite(got[name])), (case, region, name)
            worst = _worst(got[name], ref_scale)
            assert worst <= RTOL, f"{case}, {region}, {name}: relative difference {worst:.3g}"


NAN_INPUT = {"atmosphere smooth": "h", "atmosphere exact": "h", "gravity": "r", "altitude": "lat",
             "flow conditions": "v", "aerodynamics B (n = 2)": "mach", "aerodynamics A (n = 4)": "alpha",
             "aerodynamics n = 3": "mach", "rocket": "p", "equations of motion": "v",
             "equations of motion, omega = 1e-3": "lat"}


@pytest.mark.parametrize("nn", [1, 2, 20])
@pytest.mark.parametrize("case", list(CASES))
def test_nan_input_stays_at_its_node(case, nn):
    """A NaN input gives NaN at its node only: the other nodes keep their general-form values,
    whichever path the NaN sends the batch down (it fails every common-region guard)."""
    factory, sampler, regions, general = CASES[case]
    rng = np.random.default_rng([SEED + 1, list(CASES).index(case), nn])
    common = next(iter(regions))   # the common region first: the NaN must knock the batch off its fast path
    x = sampler(rng, nn, common)
    bad = dict(x)
    k = int(rng.integers(0, nn))
    bad[NAN_INPUT[case]] = x[NAN_INPUT[case]].copy()
    bad[NAN_INPUT[case]][k] = np.nan
    ref = general(x)
    prob = run_component(factory(nn), bad, complex_step=False)
    got = _compute(prob, ref, bad)
    keep = np.arange(nn) != k
    assert any(np.isnan(got[name][k]) for name in ref), (case, "no output is NaN at the NaN node")
    for name, (value, scale) in ref.items():
        value = np.broadcast_to(value, got[name].shape)
        worst = _worst(got[name][keep], (value[keep], scale[keep]))
        assert worst <= RTOL, f"{case}, {name}: other nodes moved by {worst:.3g}"


# ------------------------------------------------------------------------- paths really taken

def _count_calls(monkeypatch, module, name):
    calls = []
    original = getattr(module, name)

    def counted(*args, **kwargs):
        calls.append(1)
        return original(*args, **kwargs)
    monkeypatch.setattr(module, name, counted)
    return calls


@pytest.mark.parametrize("smooth,split", [(True, (atm, "_smooth_values_split")), (False, (us76_exact, "_split_values"))])
def test_atmosphere_batches_take_the_fast_and_the_split_paths(monkeypatch, smooth, split):
    """The samples above reach each path: common-region batches skip the split, mixed ones use it,
    one node inside the grid takes the float path."""
    split_calls = _count_calls(monkeypatch, *split)
    one_calls = _count_calls(monkeypatch, atm, "_smooth_values_one")
    rng = np.random.default_rng(SEED + 2)
    prob = run_component(atm.Atmosphere(20, smooth=smooth), {"h": atmosphere_states(rng, 20, "layers")["h"]},
                         complex_step=False)
    assert split_calls == []
    _compute(prob, ["T"], {"h": atmosphere_states(rng, 20, "mixed")["h"]})
    assert split_calls
    if smooth:
        run_component(atm.Atmosphere(1, smooth=True), {"h": np.array([3.0e4])}, complex_step=False)
        assert one_calls


def test_gravity_batches_take_the_fast_and_the_general_paths(monkeypatch):
    general_calls = _count_calls(monkeypatch, grav, "gravity_with_derivatives")
    rng = np.random.default_rng(SEED + 3)
    prob = run_component(grav.Gravity(20), radius_states(rng, 20, "near Earth"), complex_step=False)
    assert general_calls == []
    _compute(prob, ["g_r"], radius_states(rng, 20, "inside the soft floor"))
    assert general_calls


SINGULAR = {"atmosphere smooth": {"h": np.inf}, "atmosphere exact": {"h": -np.inf}, "gravity": {"r": np.inf},
            "altitude": {"lat": np.inf}, "flow conditions": {"a": 0.0}, "aerodynamics B (n = 2)": {"mach": np.inf},
            "aerodynamics A (n = 4)": {"alpha": np.inf}, "aerodynamics n = 3": {"mach": -np.inf},
            "rocket": {"p": np.inf}, "equations of motion": {"v": 0.0},
            "equations of motion, omega = 1e-3": {"r": np.inf}}


@pytest.mark.parametrize("case", list(CASES))
def test_one_node_gives_the_array_answer_on_singular_input(case):
    """Where float arithmetic raises (x/0, math.sin(inf), overflow) the one-node path hands the
    node to the array path: one node gives what the same node gives inside a batch."""
    factory, sampler, regions, general = CASES[case]
    rng = np.random.default_rng([SEED + 4, list(CASES).index(case)])
    x = sampler(rng, 1, next(iter(regions)))
    for name, value in SINGULAR[case].items():
        x[name] = np.array([value])
    twice = {k: (v if k in ("S_ref", "F_vac", "Isp", "A_e") else np.repeat(v, 2)) for k, v in x.items()}
    with np.errstate(all="ignore"):            # inf and NaN are the point here
        names = list(general(x))
        one = _compute(run_component(factory(1), x, complex_step=False), names, x)
        batch = _compute(run_component(factory(2), twice, complex_step=False), names, twice)
    for name in names:
        np.testing.assert_array_equal(one[name], batch[name][:1], err_msg=f"{case}, {name}")
