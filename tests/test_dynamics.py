"""Equations of motion: an independent Cartesian check, analytic special cases, partials, bad input.

The Cartesian oracle below uses only definitions: position and Earth-relative velocity in ECEF
from the spherical state, the force directions from the angle definitions (alpha, bank), gravity
as the complex-step gradient of the zonal potential U(x, y, z), Newton's law in the rotating
frame, a = F/m + g - 2 w x v - w x (w x r), and the chain rule back to the spherical state
through the Jacobian of the spherical-to-Cartesian map (complex step, exact to round-off).
It shares no formula with disciplines/dynamics.py.
"""
from __future__ import annotations

import numpy as np
import openmdao.api as om

from disciplines.dynamics import EquationsOfMotion
from helpers import partials_error, run_component

RTOL_PARTIALS = 1e-6
# Constants typed in from docs/physics.md (not imported, to keep the oracle independent).
MU = 3.986004418e14
A_EQ = 6378137.0
J_N = {2: 1.08262668e-3, 3: -2.53265649e-6, 4: -1.61962159e-6}
OMEGA = 7.292115e-5
RATES = ("r_dot", "lon_dot", "lat_dot", "v_dot", "gamma_dot", "chi_dot", "m_dot")


# -------------------------------------------------------------------------------- Cartesian oracle

def _legendre(n, s):
    return {2: 0.5 * (3 * s**2 - 1), 3: 0.5 * (5 * s**3 - 3 * s), 4: (35 * s**4 - 30 * s**2 + 3) / 8}[n]


def potential(xyz):
    rr = np.sqrt(xyz[0] ** 2 + xyz[1] ** 2 + xyz[2] ** 2)
    s = xyz[2] / rr
    return MU / rr * (1.0 - sum(j * (A_EQ / rr) ** n * _legendre(n, s) for n, j in J_N.items()))


def gravity_cartesian(xyz):
    h = 1e-30
    g = np.empty(3)
    for i in range(3):
        xc = xyz.astype(complex)
        xc[i] += 1j * h
        g[i] = potential(xc).imag / h
    return g


def local_frame(lon, lat):
    """Unit vectors up, east, north at (lon, lat)."""
    up = np.array([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)])
    east = np.array([-np.sin(lon), np.cos(lon), 0.0 * lon])
    north = np.array([-np.sin(lat) * np.cos(lon), -np.sin(lat) * np.sin(lon), np.cos(lat)])
    return up, east, north


def spherical_to_cartesian(x):
    r, lon, lat, v, gam, chi = x
    up, east, north = local_frame(lon, lat)
    vhat = np.sin(gam) * up + np.cos(gam) * (np.sin(chi) * east + np.cos(chi) * north)
    return np.concatenate([r * up, v * vhat])


def oracle_rates(state, alpha, bank, thrust, lift, drag, m):
    """(r', lon', lat', v', gamma', chi') from Newton's law in ECEF and the chain rule."""
    r, lon, lat, v, gam, chi = state
    up, east, north = local_frame(lon, lat)
    horiz = np.sin(chi) * east + np.cos(chi) * north
    vhat = np.sin(gam) * up + np.cos(gam) * horiz
    lift0 = np.cos(gam) * up - np.sin(gam) * horiz          # lift direction at zero bank: up, normal to v
    side = np.cross(vhat, lift0)                              # to the right of the velocity
    ldir = np.cos(bank) * lift0 + np.sin(bank) * side
    force = thrust * (np.cos(alpha) * vhat + np.sin(alpha) * ldir) + lift * ldir - drag * vhat
    pos = r * up
    vel = v * vhat
    w = np.array([0.0, 0.0, OMEGA])
    g = gravity_cartesian(pos)
    acc = force / m + g - 2.0 * np.cross(w, vel) - np.cross(w, np.cross(w, pos))
    # Jacobian of the spherical-to-Cartesian map by complex step
    jac = np.empty((6, 6))
    for k in range(6):
        xc = np.array(state, dtype=complex)
        xc[k] += 1e-30j
        jac[:, k] = spherical_to_cartesian(xc).imag / 1e-30
    rates = np.linalg.solve(jac, np.concatenate([vel, acc]))
    return rates, float(g @ up), float(g @ north), float(g @ east)


def random_states(rng, n):
    return dict(
        r=A_EQ + rng.uniform(5e3, 120e3, n), lon=rng.uniform(-np.pi, np.pi, n),
        lat=rng.uniform(-np.radians(60), np.radians(60), n), v=rng.uniform(300.0, 7800.0, n),
        gamma=rng.uniform(-np.radians(60), np.radians(60), n), chi=rng.uniform(-np.pi, np.pi, n),
        m=rng.uniform(5e4, 2.5e5, n), alpha=rng.uniform(0.0, np.radians(60), n),
        bank=rng.uniform(-np.radians(80), np.radians(80), n), thrust=rng.uniform(0.0, 4e6, n),
        lift=rng.uniform(0.0, 5e6, n), drag=rng.uniform(0.0, 2e6, n), mdot=rng.uniform(0.0, 900.0, n))


def run_eom(values: dict, complex_step: bool = False) -> om.Problem:
    return run_component(EquationsOfMotion(num_nodes=len(values["r"])), values, complex_step, name="eom")


def test_eom_against_cartesian_newton():
    n = 250
    rng = np.random.default_rng(2024)
    vals = random_states(rng, n)
    ref = np.empty((n, 6))
    g_r, g_phi = np.empty(n), np.empty(n)
    for i in range(n):
        state = [vals[k][i] for k in ("r", "lon", "lat", "v", "gamma", "chi")]
        ref[i], g_r[i], g_phi[i], g_east = oracle_rates(state, vals["alpha"][i], vals["bank"][i],
                                                        vals["thrust"][i], vals["lift"][i], vals["drag"][i],
                                                        vals["m"][i])
        assert abs(g_east) < 1e-12          # a zonal field has no east component
    vals.update(g_r=g_r, g_phi=g_phi)
    prob = run_eom(vals)
    got = np.column_stack([prob.get_val(name) for name in RATES[:6]])
    rel = np.abs(got - ref) / np.abs(ref)
    assert np.max(rel) < 1e-8, f"worst relative mismatch {np.max(rel):.2e}"
    np.testing.assert_array_equal(prob.get_val("m_dot"), -vals["mdot"])


def test_circular_orbit_without_rotation_is_equilibrium():
    """Non-rotating Earth, point-mass gravity, horizontal flight at circular speed: gamma' = 0, v' = 0."""
    r = A_EQ + 100e3
    g = -MU / r**2
    v = np.sqrt(-g * r)
    nn = 3
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("eom", EquationsOfMotion(num_nodes=nn, omega=0.0), promotes=["*"])
    prob.setup()
    for name, val in dict(r=r, lat=[0.0, 0.3, -0.7], chi=[0.2, 1.5, 3.0], v=v, gamma=0.0, g_r=g, g_phi=0.0,
                          thrust=0.0, lift=0.0, drag=0.0).items():
        prob.set_val(name, val)
    prob.run_model()
    np.testing.assert_allclose(prob.get_val("gamma_dot"), 0.0, atol=1e-17)
    np.testing.assert_allclose(prob.get_val("v_dot"), 0.0, atol=1e-12)
    # ground-track speed: along a great circle at v / r
    speed = np.hypot(prob.get_val("lat_dot"), prob.get_val("lon_dot") * np.cos([0.0, 0.3, -0.7]))
    np.testing.assert_allclose(speed, v / r, rtol=1e-14)


def test_bank_right_turns_right():
    """Flying east (chi = 90 deg), positive bank turns the heading towards south (chi grows)."""
    vals = dict(r=[A_EQ + 2e4] * 2, v=[1000.0] * 2, chi=[np.pi / 2] * 2, gamma=[0.0] * 2, lift=[1e6] * 2,
                bank=[0.3, -0.3], g_r=[-9.8] * 2)
    prob = run_eom(vals)
    chi_dot = prob.get_val("chi_dot")
    assert chi_dot[0] > 0 > chi_dot[1]


def test_eom_partials_random_states():
    nn = 20
    vals = random_states(np.random.default_rng(7), nn)
    vals.update(g_r=np.random.default_rng(8).uniform(-9.8, -9.4, nn),
                g_phi=np.random.default_rng(9).uniform(-2e-2, 2e-2, nn))
    prob = run_eom(vals, complex_step=True)
    assert partials_error(prob.check_partials(method="cs", out_stream=None)) < RTOL_PARTIALS


def test_eom_out_of_range_but_regular_states_finite():
    """Negative altitude, backwards flight, steep dives, huge alpha and bank: finite rates.

    (The equations are singular only at v = 0, cos(gamma) = 0 and cos(lat) = 0; see the module notes.)
    """
    vals = dict(r=[1.0e6, A_EQ - 5e4, A_EQ + 1e7], v=[-500.0, 1e-3, 2e4], gamma=[-1.5, 1.5, 3.0],
                chi=[10.0, -7.0, 0.0], lat=[1.5, -1.5, 4.0], alpha=[-3.0, 10.0, 1.0], bank=[7.0, -4.0, 0.0],
                m=[-1.0, 1e-3, 1e9], thrust=[1e8, -1e6, 0.0], lift=[-1e7, 0.0, 1e9], drag=[1e9, -1.0, 0.0])
    prob = run_eom(vals)
    for name in RATES:
        assert np.all(np.isfinite(prob.get_val(name))), name
