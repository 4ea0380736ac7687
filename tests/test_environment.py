"""Tests of the environment models: the US76 atmosphere (disciplines/us76.py, disciplines/atmosphere.py),
gravity (disciplines/gravity.py), altitude (disciplines/geodesy.py) and their components.

Reference numbers are typed in from their published sources (cited at each table); nothing
expected here is computed by the code under test.
"""
import numpy as np
import openmdao.api as om
import pytest

from disciplines import atmosphere as atm, constants as C, geodesy as geo, gravity as grav, us76 as us76_exact
from helpers import run_component

RNG_SEED = 20261212

# US76 [NOAA-S/T 76-1562 = NASA-TM-X-74335], Table I (T, p, rho) and Table III (a), the pages
# stepping in geometric altitude Z, printed to 5-6 significant figures.
# Columns: Z [m], T [K], p [Pa], rho [kg/m**3], a [m/s].
US76_GEOMETRIC = [
    (0.0, 288.150, 1.01325e5, 1.2250, 340.29),
    (5000.0, 255.676, 5.4048e4, 7.3643e-1, 320.55),
    (11000.0, 216.774, 2.2699e4, 3.6480e-1, 295.15),
    (20000.0, 216.650, 5.5293e3, 8.8910e-2, 295.07),
    (32000.0, 228.490, 8.8906e2, 1.3555e-2, 303.02),
    (47000.0, 269.684, 1.1585e2, 1.4965e-3, 329.21),
    (51000.0, 270.650, 7.0458e1, 9.0690e-4, 329.80),
    (71000.0, 216.846, 4.4795, 7.1966e-5, 295.20),
    # 86 km: the table prints the kinetic T = 186.87 K and the molecular-scale T_M = 186.95 K
    # (M/M0 = 0.999579, Table 8); the layer model's T is T_M. a from T_M (Table III: 274.10).
    (86000.0, 186.95, 3.7338e-1, 6.958e-6, 274.10),
]

# US76 Table I, below sea level (geometric Z = -5 km and -2.5 km): the layer-0 continuation.
US76_BELOW_SEA_LEVEL = [
    (-5000.0, 320.676, 1.77762e5, 1.93113, 358.986),
    (-2500.0, 304.406, 1.35205e5, 1.54731, 349.761),
]

# US76 Table I, pages stepping in geopotential altitude, at the layer bases (where T has its
# kinks and the spline form is worst). Columns: H [m'], T [K], p [Pa], rho [kg/m**3].
US76_LAYER_BASES = [
    (11000.0, 216.650, 2.26320e4, 3.63918e-1),
    (20000.0, 216.650, 5.47487e3, 8.80345e-2),
    (32000.0, 228.650, 8.68014e2, 1.32249e-2),
    (47000.0, 270.650, 1.10906e2, 1.42752e-3),
    (51000.0, 270.650, 6.69384e1, 8.61600e-4),
    (71000.0, 214.650, 3.95639, 6.42105e-5),
]

# COESA-76 above 86 km (docs/physics.md, values of pyatmos coesa76).
# Columns: Z [m], rho [kg/m**3], p [Pa].
COESA_HIGH = [
    (90000.0, 3.416e-6, 0.1836),
    (100000.0, 5.602e-7, 0.03201),
    (110000.0, 9.707e-8, 7.103e-3),
    (120000.0, 2.221e-8, 2.537e-3),
]

# Documented interpolation error of the smooth form against the exact one (module notes).
SMOOTH_ERROR = {"T": 0.0025, "p": 0.00013, "rho": 0.0025, "a": 0.00125}

# Geometric altitudes of the US76 layer breaks (kinks of the exact form).
BREAKS_Z = np.array([11000.0, 20000.0, 32000.0, 47000.0, 51000.0, 71000.0])
BREAKS_Z = C.R0_US76 * BREAKS_Z / (C.R0_US76 - BREAKS_Z)


def geopotential_to_geometric(h):
    return C.R0_US76 * h / (C.R0_US76 - h)


# --------------------------------------------------------------------------------------------
# check_partials helpers

def _run_partials(comp, inputs, method="cs"):
    prob = run_component(comp, inputs, complex_step=(method == "cs"))
    return prob, prob.check_partials(method=method, out_stream=None, compact_print=True)


def assert_partials_rel(data, rtol=1e-6):
    """Element-wise |J_fwd - J_ref| <= rtol*|J_ref| (with a floor of 1e-12 of the block's size)."""
    checked = 0
    for comp, pairs in data.items():
        for key, d in pairs.items():
            j_fwd = np.asarray(d["J_fwd"])
            j_ref = np.asarray(d["J_fd"])
            scale = max(np.max(np.abs(j_ref)), 1e-300)
            err = np.abs(j_fwd - j_ref)
            bound = rtol * np.abs(j_ref) + 1e-12 * scale
            worst = np.max(err / bound)
            assert worst <= 1.0, f"{comp} {key}: partials differ by {worst:.3g} x tolerance"
            checked += 1
    assert checked > 0


def _valid_altitudes(rng, n, lo, hi):
    z = rng.uniform(lo, hi, n)
    # Keep clear of the kinks so that a one-sided branch is well defined at every point.
    near = np.min(np.abs(z[:, None] - np.r_[BREAKS_Z, 86000.0, 125000.0][None, :]), axis=1)
    return z[near > 1.0]


@pytest.mark.parametrize("smooth", [True, False])
def test_atmosphere_check_partials(smooth):
    rng = np.random.default_rng(RNG_SEED)
    z = np.r_[_valid_altitudes(rng, 40, -1000.0, 125000.0),
              [-40000.0, -6000.0, 140000.0, 160000.0, 400000.0]]
    _, data = _run_partials(atm.Atmosphere(z.size, smooth=smooth), {"h": z})
    assert_partials_rel(data)


def test_atmosphere_check_partials_fd():
    # The same partials against central differences (no complex arithmetic), away from the
    # kinks. FD round-off, about eps*|f|/step, is added to the 1e-6 relative bound.
    rng = np.random.default_rng(RNG_SEED + 1)
    z = _valid_altitudes(rng, 20, 0.0, 120000.0)
    step = 1e-2
    for smooth in (True, False):
        prob = om.Problem()
        prob.model.add_subsystem("comp", atm.Atmosphere(z.size, smooth=smooth), promotes=["*"])
        prob.setup()
        prob.set_val("h", z)
        prob.run_model()
        data = prob.check_partials(method="fd", form="central", step=step, out_stream=None)
        for (of, wrt), d in data["comp"].items():
            f = np.abs(prob.get_val(of))
            j_fwd, j_fd = np.diag(d["J_fwd"]), np.diag(d["J_fd"])
            bound = 1e-6 * np.abs(j_fd) + 4.0 * np.finfo(float).eps * f / step
            assert np.all(np.abs(j_fwd - j_fd) <= bound), (smooth, of)
            np.testing.assert_array_equal(d["J_fwd"] - np.diag(j_fwd), 0.0)


@pytest.mark.parametrize("comp_class,seed,h_low", [(grav.Gravity, RNG_SEED + 2, -5e3), (geo.Altitude, RNG_SEED + 3, -30e3)])
def test_radius_latitude_components_check_partials(comp_class, seed, h_low):
    rng = np.random.default_rng(seed)
    n = 40
    r = C.WGS84_A + rng.uniform(h_low, 1e6, n)
    lat = rng.uniform(-0.5 * np.pi, 0.5 * np.pi, n)
    _, data = _run_partials(comp_class(n), {"r": r, "lat": lat})
    assert_partials_rel(data)


def test_gravity_check_partials_inside_soft_floor():
    r = np.array([-1e7, 0.0, 3e5, 9e5])
    lat = np.array([0.3, -1.0, 0.0, 1.2])
    _, data = _run_partials(grav.Gravity(r.size), {"r": r, "lat": lat})
    assert_partials_rel(data)


# --------------------------------------------------------------------------------------------
# Atmosphere values

def _rel(x, ref):
    return np.abs(np.asarray(x) / ref - 1.0)


@pytest.mark.parametrize("row", US76_GEOMETRIC + US76_BELOW_SEA_LEVEL,
                         ids=lambda r: f"{r[0]:.0f}m")
def test_us76_exact_against_published_table(row):
    z, t_ref, p_ref, rho_ref, a_ref = row
    t, p, rho, a = us76_exact.us76(z)
    assert _rel(t, t_ref) < 5e-4
    assert _rel(p, p_ref) < 5e-4
    assert _rel(rho, rho_ref) < 5e-4
    assert _rel(a, a_ref) < 5e-4


def _unit_in_last_place(x, sig):
    return 10.0 ** (np.floor(np.log10(abs(x))) - (sig - 1))


@pytest.mark.parametrize("row", US76_GEOMETRIC[:-1], ids=lambda r: f"{r[0]:.0f}m")
def test_us76_exact_to_printed_precision(row):
    # Stricter than 0.05 %: within one unit of the last printed figure (T to 0.001 K, p and
    # rho to 5 figures, a to 0.01 m/s). This is what catches a wrong geopotential radius
    # (6371 km instead of r0 moves T at 71 km by 3 units) or a slightly wrong gas constant.
    z, t_ref, p_ref, rho_ref, a_ref = row
    t, p, rho, a = us76_exact.us76(z)
    assert abs(t - t_ref) <= 1e-3
    assert abs(p - p_ref) <= _unit_in_last_place(p_ref, 5)
    assert abs(rho - rho_ref) <= _unit_in_last_place(rho_ref, 5)
    assert abs(a - a_ref) <= 1e-2


@pytest.mark.parametrize("row", US76_GEOMETRIC, ids=lambda r: f"{r[0]:.0f}m")
def test_us76_smooth_against_published_table(row):
    z, t_ref, p_ref, rho_ref, a_ref = row
    t, p, rho, a = atm.us76_smooth(z)
    assert _rel(t, t_ref) < 5e-4 + SMOOTH_ERROR["T"]
    assert _rel(p, p_ref) < 5e-4 + SMOOTH_ERROR["p"]
    assert _rel(rho, rho_ref) < 5e-4 + SMOOTH_ERROR["rho"]
    assert _rel(a, a_ref) < 5e-4 + SMOOTH_ERROR["a"]


@pytest.mark.parametrize("row", US76_LAYER_BASES, ids=lambda r: f"H{r[0]:.0f}")
def test_us76_at_layer_bases(row):
    h, t_ref, p_ref, rho_ref = row
    z = geopotential_to_geometric(h)
    t, p, rho, _ = us76_exact.us76(z)
    # Printed to 0.001 K and 6 figures, but the 6th figure of p and rho differs from the
    # defining recurrence (Table 4 base values) by up to 5 units: compare to 5 figures.
    assert abs(t - t_ref) <= 1e-3
    assert abs(p - p_ref) <= _unit_in_last_place(p_ref, 5)
    assert abs(rho - rho_ref) <= _unit_in_last_place(rho_ref, 5)
    # The spline form is at its worst at these kinks, but within its documented error.
    t, p, rho, _ = atm.us76_smooth(z)
    assert _rel(t, t_ref) < 5e-5 + SMOOTH_ERROR["T"]
    assert _rel(p, p_ref) < 5e-5 + SMOOTH_ERROR["p"]
    assert _rel(rho, rho_ref) < 5e-5 + SMOOTH_ERROR["rho"]


@pytest.mark.parametrize("fn", [us76_exact.us76, atm.us76_smooth], ids=["exact", "smooth"])
@pytest.mark.parametrize("row", COESA_HIGH, ids=lambda r: f"{r[0] / 1e3:.0f}km")
def test_above_86km_against_coesa(fn, row):
    z, rho_ref, p_ref = row
    _, p, rho, _ = fn(z)
    assert _rel(rho, rho_ref) < 0.03
    assert _rel(p, p_ref) < 0.03


def test_smooth_error_within_documented_bounds():
    err = atm.smooth_atmosphere_error(-1000.0, 125000.0, 5.0)
    for name, bound in SMOOTH_ERROR.items():
        assert err[name] < bound, (name, err[name])
    # Near the docs/physics.md figures (0.24 % rho, 0.012 % p, 0.12 % a), not trivially zero.
    assert err["rho"] > 0.001 and err["p"] > 5e-5 and err["a"] > 5e-4


def test_smooth_and_exact_agree_outside_the_grid():
    z = np.array([-60000.0, -5000.0 - 1.0, 150000.0 + 1.0, 3e5, 1e6])
    for e, s in zip(us76_exact.us76(z), atm.us76_smooth(z)):
        np.testing.assert_array_equal(e, s)


def test_gas_relations():
    z = np.linspace(-1000.0, 125000.0, 2000)
    t, p, rho, a = us76_exact.us76(z)
    np.testing.assert_allclose(p, rho * C.R_AIR * t, rtol=1e-12)
    np.testing.assert_allclose(a, np.sqrt(1.4 * C.R_AIR * t), rtol=1e-12)
    t, p, rho, a = atm.us76_smooth(z)
    np.testing.assert_allclose(a, np.sqrt(1.4 * C.R_AIR * t), rtol=1e-12)
    np.testing.assert_allclose(p, rho * C.R_AIR * t,
                               rtol=SMOOTH_ERROR["rho"] + SMOOTH_ERROR["T"])


def test_tail_scale_height():
    # Far above 125 km the density scale height relaxes to the documented 10 km.
    z = np.array([300e3, 310e3])
    _, _, rho, _ = us76_exact.us76(z)
    np.testing.assert_allclose(np.log(rho[0] / rho[1]), 1.0, rtol=1e-6)


@pytest.mark.parametrize("fn", [us76_exact.us76_with_derivatives, atm.us76_smooth_with_derivatives],
                         ids=["exact", "smooth"])
def test_no_nan_for_finite_input(fn):
    z = np.r_[np.linspace(-50e3, 1000e3, 20001), -1e12, -C.R0_US76, -1e7, 1e7, 1e12, 0.0]
    vals, ders = fn(z)
    for v in vals + ders:
        assert np.all(np.isfinite(v))
    t, p, rho, a = vals
    assert np.all(t > 0) and np.all(a > 0) and np.all(p >= 0) and np.all(rho >= 0)
    inside = (z > -50e3) & (z < 1000e3)
    assert np.all(p[inside] > 0) and np.all(rho[inside] > 0)
    # Density falls monotonically with altitude everywhere.
    order = np.argsort(z)
    assert np.all(np.diff(rho[order]) <= 0)


def test_components_finite_for_wild_states():
    nn = 6
    prob = om.Problem()
    prob.model.add_subsystem("alt", geo.Altitude(nn), promotes=["*"])
    prob.model.add_subsystem("atm", atm.Atmosphere(nn), promotes=["*"])
    prob.model.add_subsystem("grav", grav.Gravity(nn), promotes=["*"])
    prob.setup()
    prob.set_val("r", [0.0, -1e7, 1e3, C.WGS84_A - 50e3, C.WGS84_A + 1e6, 1e12])
    prob.set_val("lat", [0.0, 10.0, -3.0, 1.5707963267948966, 0.2, -0.7])
    prob.run_model()
    for name in ("h", "T", "p", "rho", "a", "g_r", "g_phi"):
        assert np.all(np.isfinite(prob.get_val(name))), name
    j = prob.compute_totals(of=["rho", "a", "g_r", "g_phi"], wrt=["r", "lat"])
    for key, block in j.items():
        assert np.all(np.isfinite(block)), key


# --------------------------------------------------------------------------------------------
# Smoothness

def _dlnrho(fn, z):
    (_, _, rho, _), (_, _, drho, _) = fn(np.asarray(z, dtype=float))
    return drho / rho


def test_exact_has_documented_slope_jump_at_11km():
    zb = BREAKS_Z[0]
    left, right = _dlnrho(us76_exact.us76_with_derivatives, [zb - 1e-3, zb + 1e-3]) * 1e3
    # docs/physics.md: -0.128 -> -0.158 1/km (per km of geopotential altitude;
    # dH/dZ = 0.9965 there).
    assert left == pytest.approx(-0.128 * 0.9965, rel=3e-3)
    assert right == pytest.approx(-0.158 * 0.9965, rel=3e-3)


def test_smooth_slope_is_continuous_at_11km():
    zb = BREAKS_Z[0]
    for delta in (1e-1, 1e-3):
        left, right = _dlnrho(atm.us76_smooth_with_derivatives, [zb - delta, zb + delta])
        assert abs(left - right) < 1e-4 * abs(left) * delta / 1e-1 + 1e-12
    # C2: the curvature of ln rho matches across a spline knot (11 km) to first order in the step.
    d = 1e-2
    f = _dlnrho(atm.us76_smooth_with_derivatives, [11000.0 - d, 11000.0, 11000.0 + d])
    curv_left, curv_right = (f[1] - f[0]) / d, (f[2] - f[1]) / d
    assert abs(curv_left - curv_right) < 1e-3 * abs(curv_left)


def test_exact_joins_are_c1():
    # 86 km (layers -> fit) and 125 km (fit -> tail): value and slope continuous.
    for zj in (86000.0, 125000.0):
        z = np.array([zj - 1e-6, zj + 1e-6])
        vals, ders = us76_exact.us76_with_derivatives(z)
        for v in vals:
            assert abs(v[1] / v[0] - 1.0) < 1e-9
        for dv, v in zip(ders, vals):
            assert abs(dv[1] - dv[0]) <= 1e-7 * abs(dv[0]) + 1e-12 * abs(v[0]), zj


def test_smooth_grid_ends_are_c1():
    for zj in (atm.SMOOTH_Z_MIN, atm.SMOOTH_Z_MAX):
        z = np.array([zj - 1e-6, zj + 1e-6])
        vals, ders = atm.us76_smooth_with_derivatives(z)
        for v, dv in zip(vals, ders):
            assert abs(v[1] / v[0] - 1.0) < 1e-9
            assert abs(dv[1] - dv[0]) <= 1e-6 * abs(dv[0]) + 1e-9 * abs(v[0])


# --------------------------------------------------------------------------------------------
# Gravity

def potential(r, lat):
    """Zonal potential U(r, phi), written independently with numpy's Legendre polynomials."""
    s = np.sin(lat)
    u = 1.0
    for n, jn in ((2, C.J2), (3, C.J3), (4, C.J4)):
        coef = np.zeros(n + 1)
        coef[n] = 1.0
        u = u - jn * (C.WGS84_A / r) ** n * np.polynomial.legendre.legval(s, coef)
    return C.MU_EARTH / r * u


def test_gravity_is_gradient_of_potential():
    rng = np.random.default_rng(RNG_SEED + 4)
    r = C.WGS84_A + rng.uniform(0.0, 1e6, 30)
    lat = rng.uniform(-1.5, 1.5, 30)
    g_r, g_phi = grav.gravity(r, lat)
    dr, dlat = 1.0, 1e-5
    fd_r = (potential(r + dr, lat) - potential(r - dr, lat)) / (2 * dr)
    fd_phi = (potential(r, lat + dlat) - potential(r, lat - dlat)) / (2 * dlat) / r
    # Central-difference error: round-off eps*U/h ~ 1e-8 (r), 1e-9 m/s**2 (phi); truncation less.
    np.testing.assert_allclose(g_r, fd_r, rtol=0, atol=5e-8)
    np.testing.assert_allclose(g_phi, fd_phi, rtol=0, atol=5e-9)
    assert np.max(np.abs(g_phi)) > 1e-3    # the test would notice a missing J2 term


def test_gravity_equator_values():
    # docs/physics.md.
    g_r, g_phi = grav.gravity(C.WGS84_A + np.array([5e3, 100e3]), 0.0)
    assert g_r[0] == pytest.approx(-9.7988, abs=5e-5)
    assert g_r[1] == pytest.approx(-9.5131, abs=5e-5)
    assert g_phi == pytest.approx([-3.7e-5, -3.44e-5], abs=1.5e-6)


def test_circular_speed_at_100km():
    # docs/physics.md: WGS-84 + J2-J4, relative speed of a prograde circular orbit.
    r = C.WGS84_A + 100e3
    g_r, _ = grav.gravity(r, 0.0)
    v_rel = np.sqrt(r * abs(g_r)) - C.OMEGA_EARTH * r
    assert v_rel == pytest.approx(7377.9, abs=0.1)


def test_gravity_constants():
    assert C.WGS84_B == pytest.approx(6356752.3142, abs=1e-4)
    assert C.WGS84_E2 == pytest.approx(6.69437999014e-3, rel=1e-11)


# --------------------------------------------------------------------------------------------
# Altitude

def geodetic_height(r, lat):
    """Exact height along the ellipsoid normal, by fixed-point iteration on geodetic latitude."""
    a, e2 = C.WGS84_A, C.WGS84_E2
    p, z = r * np.cos(lat), r * np.sin(lat)
    phi = np.arctan2(z, p * (1.0 - e2))
    for _ in range(20):
        w = np.sqrt(1.0 - e2 * np.sin(phi) ** 2)
        n = a / w
        h = p * np.cos(phi) + z * np.sin(phi) - a * w
        phi = np.arctan2(z, p * (1.0 - e2 * n / (n + h)))
    return h


def test_altitude_against_geodetic_height():
    lat = np.radians(np.linspace(-90.0, 90.0, 721))[:, None]
    h_true = np.linspace(0.0, 120e3, 25)[None, :]
    # Points at the true geodetic height h over the ellipsoid, built from geodetic latitude.
    a, e2 = C.WGS84_A, C.WGS84_E2
    n = a / np.sqrt(1.0 - e2 * np.sin(lat) ** 2)
    p = (n + h_true) * np.cos(lat)
    z = (n * (1.0 - e2) + h_true) * np.sin(lat)
    r, lat_gc = np.hypot(p, z), np.arctan2(z, p)
    err = geo.ellipsoid_altitude(r, lat_gc) - h_true
    assert np.max(np.abs(err)) < 1.0             # documented: < 0.66 m, near 45 deg
    assert np.max(np.abs(err)) > 0.3             # and not trivially zero
    # The independent iteration recovers the true heights (so the construction is right).
    np.testing.assert_allclose(geodetic_height(r, lat_gc), np.broadcast_to(h_true, r.shape),
                               atol=1e-6)
    # Equator: exactly r - a.
    assert geo.ellipsoid_altitude(C.WGS84_A + 5e3, 0.0) == pytest.approx(5e3, abs=1e-9)


# --------------------------------------------------------------------------------------------
# Components

def test_components_match_functions_and_options():
    nn = 4
    r = C.WGS84_A + np.array([5e3, 30e3, 80e3, 120e3])
    lat = np.array([0.0, 0.2, -0.4, 0.6])
    prob = om.Problem()
    prob.model.add_subsystem("alt", geo.Altitude(num_nodes=nn), promotes=["*"])
    prob.model.add_subsystem("atm", atm.Atmosphere(nn, smooth=False), promotes=["*"])
    prob.model.add_subsystem("grav", grav.Gravity(nn), promotes=["*"])
    prob.setup()
    prob.set_val("r", r)
    prob.set_val("lat", lat)
    prob.run_model()
    h = geo.ellipsoid_altitude(r, lat)
    np.testing.assert_allclose(prob.get_val("h"), h, rtol=1e-15)
    for name, v in zip(("T", "p", "rho", "a"), us76_exact.us76(h)):
        np.testing.assert_allclose(prob.get_val(name), v, rtol=1e-15)
    g_r, g_phi = grav.gravity(r, lat)
    np.testing.assert_allclose(prob.get_val("g_r"), g_r, rtol=1e-15)
    np.testing.assert_allclose(prob.get_val("g_phi"), g_phi, rtol=1e-15)
    with pytest.raises(ValueError, match="num_nodes"):
        atm.Atmosphere(0)
    with pytest.raises(ValueError, match="smooth"):
        atm.Atmosphere(3, smooth="yes")


def test_the_former_environment_module_warns_and_re_exports_the_models(monkeypatch):
    """disciplines.environment is kept for one release: importing it warns, and its names are the
    new modules' own objects (not copies)."""
    import importlib
    import sys

    monkeypatch.delitem(sys.modules, "disciplines.environment", raising=False)
    with pytest.warns(DeprecationWarning, match="disciplines.environment is deprecated"):
        env = importlib.import_module("disciplines.environment")
    assert env.Atmosphere is atm.Atmosphere and env.us76_smooth is atm.us76_smooth
    assert env.us76 is us76_exact.us76 and env.Z_TOP_FIT == us76_exact.Z_TOP_FIT
    assert env.Gravity is grav.Gravity and env.gravity_with_derivatives is grav.gravity_with_derivatives
    assert env.Altitude is geo.Altitude and env.ellipsoid_radius is geo.ellipsoid_radius
    assert (env.G0, env.WGS84_A, env.OMEGA_EARTH, env.R_AIR) == (C.G0, C.WGS84_A, C.OMEGA_EARTH, C.R_AIR)
    for name in env.__all__:
        assert hasattr(env, name), name
