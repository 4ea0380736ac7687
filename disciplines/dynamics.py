"""3-DOF variable-mass point over a rotating Earth (Vinh form, docs/physics.md).

States: r, lon (east positive), lat (geocentric, north positive), v (Earth-relative speed),
gamma (relative flight-path angle, up positive), chi (relative heading from north, clockwise:
90 deg is east), m. Thrust acts along body x, at alpha from the relative velocity in the
symmetry plane; a positive bank mu puts the lift to the right of the velocity (chi grows).

    F_v = (T cos a - D)/m,  F_n = (T sin a + L)/m
    r'   = v sin g
    lon' = v cos g sin c / (r cos p)
    lat' = v cos g cos c / r
    v'   = F_v + g_r sin g + g_p cos g cos c + w^2 r cos p (sin g cos p - cos g sin p cos c)
    g'   = [F_n cos mu + g_r cos g - g_p sin g cos c]/v + (v/r) cos g + 2 w cos p sin c
           + (w^2 r / v) cos p (cos g cos p + sin g sin p cos c)
    c'   = [F_n sin mu - g_p sin c]/(v cos g) + (v/r) cos g sin c tan p - 2 w (tan g cos p cos c - sin p)
           + w^2 r sin p cos p sin c / (v cos g)
    m'   = -mdot

g_r (< 0, radial) and g_phi (north) come from the gravity component.

Out-of-range inputs: the equations are singular only at v = 0, cos(gamma) = 0 and cos(lat) = 0
(division). They are left as they are (no clipping, which would make the partials wrong): these
states are far outside any ascent corridor, the propagator flags a candidate whose rates are not
finite, and the phase bounds (|lat| <= 45 deg, |gamma| <= 90 deg, v >= 200 m/s) keep an
optimiser away from them. Every other finite input gives finite, smooth rates. (The rates are
regrouped for speed in `_rates`, so a non-finite state such as r = inf may give NaN where the
term-by-term form gives inf; both are non-finite.)
"""
from __future__ import annotations

import math

import numpy as np

from disciplines.common import FLOAT_ERRORS, NodeComponent, node_arrays, one_real_node
from disciplines.constants import OMEGA_EARTH
from mdo.jit import PointKernel, jitable

_STATE_UNITS = {"r": "m", "lon": "rad", "lat": "rad", "v": "m/s", "gamma": "rad", "chi": "rad", "m": "kg"}
_RATE_UNITS = {"r": "m/s", "lon": "rad/s", "lat": "rad/s", "v": "m/s**2", "gamma": "rad/s", "chi": "rad/s",
               "m": "kg/s"}
_INPUTS = {"r": ("m", 6.383e6), "lon": ("rad", 0.0), "lat": ("rad", 0.0), "v": ("m/s", 400.0),
           "gamma": ("rad", 0.1), "chi": ("rad", 1.5707963267948966), "m": ("kg", 2.47e5),
           "alpha": ("rad", 0.0), "bank": ("rad", 0.0), "thrust": ("N", 0.0), "lift": ("N", 0.0),
           "drag": ("N", 0.0), "mdot": ("kg/s", 0.0), "g_r": ("m/s**2", -9.8), "g_phi": ("m/s**2", 0.0)}

#: Which inputs each rate depends on (the sparsity of the Jacobian).
_DEPENDS = {
    "r_dot": ("v", "gamma"),
    "lon_dot": ("r", "lat", "v", "gamma", "chi"),
    "lat_dot": ("r", "v", "gamma", "chi"),
    "v_dot": ("r", "lat", "gamma", "chi", "m", "alpha", "thrust", "drag", "g_r", "g_phi"),
    "gamma_dot": ("r", "lat", "v", "gamma", "chi", "m", "alpha", "bank", "thrust", "lift", "g_r", "g_phi"),
    "chi_dot": ("r", "lat", "v", "gamma", "chi", "m", "alpha", "bank", "thrust", "lift", "g_phi"),
    "m_dot": ("mdot",),
}


_KERNEL_INPUTS = ("r", "lat", "v", "gamma", "chi", "m", "alpha", "bank", "thrust", "lift", "drag", "g_r", "g_phi",
                  "mdot")
_RATES = ("r_dot", "lon_dot", "lat_dot", "v_dot", "gamma_dot", "chi_dot", "m_dot")


@jitable
def _rates(r, lat, v, gam, chi, m, al, mu, thr, lift, drag, g_r, g_p, mdot, sin, cos, w2, w2x):
    """The seven state rates, in either arithmetic: numpy arrays with ufuncs and 0-d constants
    (w2 = omega^2, w2x = 2 omega), or one node's floats with ``math`` (the hot path of every
    propagation: at a few nodes each ufunc call's fixed cost counts, so factors are shared)."""
    sg, cg = sin(gam), cos(gam)
    sc, cc = sin(chi), cos(chi)
    sp, cp = sin(lat), cos(lat)
    fv = (thr * cos(al) - drag) / m
    fn = (thr * sin(al) + lift) / m
    vr = v / r
    lon_dot = vr * (cg * sc) / cp
    # gravity and the centrifugal term share two factors across the v, gamma and chi rates:
    # g_r sin g + g_p cos g cos c + w^2 r cos p (sin g cos p - cos g sin p cos c) = sin g gp + cos g gq
    w2rcp = w2 * r * cp
    gp = w2rcp * cp + g_r
    h = g_p - w2rcp * sp
    gq = cc * h
    v_dot = fv + sg * gp + cg * gq
    w2xcp = w2x * cp
    # (v/r) cos g is folded into the bracket as cos g (v^2/r)/v
    gamma_dot = (fn * cos(mu) + cg * (gp + v * vr) - sg * gq) / v + w2xcp * sc
    # (v/r) cos g sin c tan p is lon_dot sin p; the Coriolis term 2 w (tan g cos p cos c - sin p) is split
    chi_dot = ((fn * sin(mu) - sc * h) / v - w2xcp * cc * sg) / cg + (lon_dot + w2x) * sp
    return v * sg, lon_dot, vr * (cg * cc), v_dot, gamma_dot, chi_dot, -mdot


class EquationsOfMotion(NodeComponent):
    """State rates of the rotating-Earth 3-DOF equations, with analytic sparse partials."""

    def initialize(self):
        super().initialize()
        self.options.declare("omega", types=float, default=OMEGA_EARTH, desc="Earth rotation rate, rad/s")

    def setup(self):
        nn = self.options["num_nodes"]
        for name, (units, val) in _INPUTS.items():
            self.add_input(name, val=np.full(nn, val), units=units)
        for state, units in _RATE_UNITS.items():
            self.add_output(f"{state}_dot", val=np.zeros(nn), units=units,
                            tags=[f"dymos.state_rate_source:{state}", f"dymos.state_units:{_STATE_UNITS[state]}"])
        ar = np.arange(nn)
        for out, wrts in _DEPENDS.items():
            self.declare_partials(out, list(wrts), rows=ar, cols=ar)
        w = self.options["omega"]
        self._w_floats = (w * w, 2.0 * w)
        # 0-d arrays: as ufunc operands they skip the Python-scalar conversion of each call
        self._w_arrays = tuple(np.array(c) for c in self._w_floats)
        self._one = nn == 1

    def compute(self, inputs, outputs):
        args = [inputs[name] for name in _KERNEL_INPUTS]
        x = one_real_node(*args) if self._one else None
        rates = None
        if x is not None:
            try:
                rates = node_arrays(*_rates(*x, math.sin, math.cos, *self._w_floats))
            except FLOAT_ERRORS:
                pass
        if rates is None:
            rates = _rates(*args, np.sin, np.cos, *self._w_arrays)
        for name, val in zip(_RATES, rates):
            outputs[name] = val

    def point_kernel(self):
        return PointKernel(_rates, _KERNEL_INPUTS, _RATES, (np.sin, np.cos) + self._w_floats)

    def compute_partials(self, inputs, J):
        w = self.options["omega"]
        r, lat, v = inputs["r"], inputs["lat"], inputs["v"]
        gam, chi, m = inputs["gamma"], inputs["chi"], inputs["m"]
        al, mu = inputs["alpha"], inputs["bank"]
        thr, lift, drag = inputs["thrust"], inputs["lift"], inputs["drag"]
        g_r, g_p = inputs["g_r"], inputs["g_phi"]
        sg, cg = np.sin(gam), np.cos(gam)
        sc, cc = np.sin(chi), np.cos(chi)
        sp, cp = np.sin(lat), np.cos(lat)
        sa, ca = np.sin(al), np.cos(al)
        smu, cmu = np.sin(mu), np.cos(mu)
        tp, tg = sp / cp, sg / cg
        fv = (thr * ca - drag) / m
        fn = (thr * sa + lift) / m
        w2 = w * w
        w2r = w2 * r
        c2p = cp * cp - sp * sp

        J["r_dot", "v"] = sg
        J["r_dot", "gamma"] = v * cg

        lon_dot = v * cg * sc / (r * cp)
        J["lon_dot", "v"] = cg * sc / (r * cp)
        J["lon_dot", "gamma"] = -v * sg * sc / (r * cp)
        J["lon_dot", "chi"] = v * cg * cc / (r * cp)
        J["lon_dot", "r"] = -lon_dot / r
        J["lon_dot", "lat"] = lon_dot * tp

        J["lat_dot", "v"] = cg * cc / r
        J["lat_dot", "gamma"] = -v * sg * cc / r
        J["lat_dot", "chi"] = -v * cg * sc / r
        J["lat_dot", "r"] = -v * cg * cc / (r * r)

        J["v_dot", "thrust"] = ca / m
        J["v_dot", "drag"] = -1.0 / m
        J["v_dot", "alpha"] = -thr * sa / m
        J["v_dot", "m"] = -fv / m
        J["v_dot", "g_r"] = sg
        J["v_dot", "g_phi"] = cg * cc
        J["v_dot", "gamma"] = g_r * cg - g_p * sg * cc + w2r * cp * (cg * cp + sg * sp * cc)
        J["v_dot", "chi"] = -g_p * cg * sc + w2r * cp * cg * sp * sc
        J["v_dot", "r"] = w2 * cp * (sg * cp - cg * sp * cc)
        J["v_dot", "lat"] = w2r * (-2.0 * sg * sp * cp - cg * cc * c2p)

        bracket = fn * cmu + g_r * cg - g_p * sg * cc
        rot = cp * (cg * cp + sg * sp * cc)
        J["gamma_dot", "thrust"] = sa * cmu / (m * v)
        J["gamma_dot", "lift"] = cmu / (m * v)
        J["gamma_dot", "alpha"] = thr * ca * cmu / (m * v)
        J["gamma_dot", "m"] = -fn * cmu / (m * v)
        J["gamma_dot", "bank"] = -fn * smu / v
        J["gamma_dot", "g_r"] = cg / v
        J["gamma_dot", "g_phi"] = -sg * cc / v
        J["gamma_dot", "v"] = -bracket / (v * v) + cg / r - w2r / (v * v) * rot
        J["gamma_dot", "gamma"] = ((-g_r * sg - g_p * cg * cc) / v - v / r * sg
                                   + w2r / v * cp * (-sg * cp + cg * sp * cc))
        J["gamma_dot", "chi"] = g_p * sg * sc / v + 2.0 * w * cp * cc - w2r / v * cp * sg * sp * sc
        J["gamma_dot", "r"] = -v / (r * r) * cg + w2 / v * rot
        J["gamma_dot", "lat"] = -2.0 * w * sp * sc + w2r / v * (-2.0 * cg * sp * cp + sg * cc * c2p)

        num = fn * smu - g_p * sc + w2r * sp * cp * sc
        vcg = v * cg
        J["chi_dot", "thrust"] = sa * smu / (m * vcg)
        J["chi_dot", "lift"] = smu / (m * vcg)
        J["chi_dot", "alpha"] = thr * ca * smu / (m * vcg)
        J["chi_dot", "m"] = -fn * smu / (m * vcg)
        J["chi_dot", "bank"] = fn * cmu / vcg
        J["chi_dot", "g_phi"] = -sc / vcg
        J["chi_dot", "v"] = -num / (v * vcg) + cg * sc * tp / r
        J["chi_dot", "gamma"] = num * sg / (v * cg * cg) - v / r * sg * sc * tp - 2.0 * w * cp * cc / (cg * cg)
        J["chi_dot", "chi"] = ((-g_p * cc + w2r * sp * cp * cc) / vcg + v / r * cg * cc * tp
                               + 2.0 * w * tg * cp * sc)
        J["chi_dot", "r"] = w2 * sp * cp * sc / vcg - v / (r * r) * cg * sc * tp
        J["chi_dot", "lat"] = (w2r * c2p * sc / vcg + v / r * cg * sc / (cp * cp)
                               + 2.0 * w * (tg * sp * cc + cp))

        J["m_dot", "mdot"] = -1.0
