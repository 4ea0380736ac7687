"""WGS-84 J2-J4 gravity: the zonal field's radial and north components, and the Gravity component.

Gravity: the zonal field of U(r, phi) = (mu/r) [1 - sum_{n=2..4} J_n (a/r)^n P_n(sin phi)],
g = grad U, components along the outward radial (g_r < 0) and local north (g_phi).
Radii below 1000 km are mapped through a soft floor (``disciplines.common.soft_floor``), only so
that absurd candidates (r <= 0) give finite numbers.

Evaluation: ``gravity`` gives values only (above the soft floor, the common case, the folded polynomial
``_gravity_kernel`` behind one min/max guard; below it, or NaN, the term-by-term form); one real node in
float arithmetic through the same kernel; ``_gravity_point`` is the compiled kernels' form;
``gravity_with_derivatives`` the term-by-term form of the partials. They agree to round-off.
Sources: docs/physics.md.
"""
from __future__ import annotations

import math

import numpy as np

from disciplines.common import FLOAT_ERRORS, NodeComponent, const as _c, node_arrays, one_real_node, soft_floor
from disciplines.constants import J2, J3, J4, MU_EARTH, WGS84_A
from mdo.jit import PointKernel, jitable

_R_FLOOR = 1.0e6                  # m, soft floor of the gravity radius
_R_FLOOR_WIDTH = 0.5e6


def _legendre(s):
    """P_n, P_n' and P_n'' (n = 2, 3, 4) at s = sin(lat)."""
    s2 = s * s
    p = (0.5 * (3.0 * s2 - 1.0),
         0.5 * (5.0 * s2 - 3.0) * s,
         0.125 * ((35.0 * s2 - 30.0) * s2 + 3.0))
    dp = (3.0 * s,
          0.5 * (15.0 * s2 - 3.0),
          0.5 * (35.0 * s2 - 15.0) * s)
    ddp = (3.0,
           15.0 * s,
           0.5 * (105.0 * s2 - 15.0))
    return p, dp, ddp


def _zonal_terms(r):
    """Soft-floored radius, its slope, mu/r^2 and k_n = J_n (a/r)^n for n = 2, 3, 4."""
    r_eff, dr_eff = soft_floor(np.asarray(r), _R_FLOOR, _R_FLOOR_WIDTH)
    q = WGS84_A / r_eff
    q2 = q * q
    k = (J2 * q2, J3 * q2 * q, J4 * q2 * q2)
    return r_eff, dr_eff, MU_EARTH / (r_eff * r_eff), k


# The same field as polynomials in q = a/r and s = sin(lat), coefficients folded:
#   g_r   = -(mu/a^2) q^2 [1 + q^2 ((A1 s^2 + A0) + q (s (B1 s^2 + B0) + q ((C2 s^2 + C1) s^2 + C0)))]
#         (evaluated as -(mu/a^2) q^4 (...) - (mu/a^2) q^2, sharing -(mu/a^2) q^4 with g_phi)
#   g_phi = -(mu/a^2) q^4 cos(lat) [s (3 J2 + q^2 (E1 s^2 + E0)) + q (F1 s^2 + F0)]
# (-3 J2 P2, -4 J3 P3/s, -5 J4 P4 and the P_n' of the north component, expanded.)
_GRAVITY_CONSTANTS = (WGS84_A, -MU_EARTH / WGS84_A ** 2, -4.5 * J2, 1.5 * J2, -10.0 * J3, 6.0 * J3,
                      -21.875 * J4, 18.75 * J4, -1.875 * J4, 3.0 * J2, 17.5 * J4, -7.5 * J4,
                      7.5 * J3, -1.5 * J3)
_GRAVITY_ARRAY = tuple(_c(k) for k in _GRAVITY_CONSTANTS)


@jitable
def _gravity_point(r, lat, sin, cos, k):
    """``_gravity_kernel`` at the soft-floored radius, so at any radius (NaN gives NaN): the compiled
    form of ``gravity``. An RK stage of a candidate that is diving out of the model's domain can reach
    absurd radii (seen: -1e100 m) before the step's end stops it; with a floor test here instead, that
    one stage sent every node of its batch back to the components' numpy code."""
    if r < _R_FLOOR:
        r = _R_FLOOR - _R_FLOOR_WIDTH * np.tanh(min((_R_FLOOR - r) / _R_FLOOR_WIDTH, 40.0))
    return _gravity_kernel(r, lat, sin, cos, k)


@jitable
def _gravity_kernel(r, lat, sin, cos, k):
    """g_r, g_phi above the soft floor, in either arithmetic: numpy arrays with ``k`` =
    ``_GRAVITY_ARRAY`` or one node's floats with ``math`` functions and ``_GRAVITY_CONSTANTS``."""
    a, kmu, a1, a0, b1, b0, c2, c1, c0, j2x3, e1, e0, f1, f0 = k
    s = sin(lat)
    s2 = s * s
    q = a / r
    q2 = q * q
    kq2 = kmu * q2
    kq4 = kq2 * q2
    g_r = kq4 * ((a1 * s2 + a0) + q * (s * (b1 * s2 + b0) + q * ((c2 * s2 + c1) * s2 + c0))) + kq2
    g_phi = kq4 * cos(lat) * (s * (j2x3 + q2 * (e1 * s2 + e0)) + q * (f1 * s2 + f0))
    return g_r, g_phi


def gravity(r, lat):
    """Radial (outward, negative) and north components ``(g_r, g_phi)`` [m/s**2].

    r: geocentric radius [m]; lat: geocentric latitude [rad]; broadcast against each other.
    g = grad U with U = (mu/r) [1 - sum J_n (a/r)^n P_n(sin lat)], n = 2, 3, 4.
    """
    r, lat = np.asarray(r), np.asarray(lat)
    # the soft floor is the identity above _R_FLOOR; below it (or NaN, or empty) the term-by-term form
    if not (r.size and np.minimum.reduce(r.real, axis=None) >= _R_FLOOR):
        return gravity_with_derivatives(r, lat)[:2]
    return _gravity_kernel(r, lat, np.sin, np.cos, _GRAVITY_ARRAY)


def gravity_with_derivatives(r, lat):
    """``(g_r, g_phi, dg_r/dr, dg_r/dlat, dg_phi/dr, dg_phi/dlat)`` of ``gravity``."""
    lat = np.asarray(lat)
    r_eff, dr_eff, mu_r2, (k2, k3, k4) = _zonal_terms(r)
    s, c = np.sin(lat), np.cos(lat)
    (p2, p3, p4), (d2, d3, d4), (dd2, dd3, dd4) = _legendre(s)
    sum_d = k2 * d2 + k3 * d3 + k4 * d4
    g_r = -mu_r2 * (1.0 - 3.0 * k2 * p2 - 4.0 * k3 * p3 - 5.0 * k4 * p4)
    g_phi = -mu_r2 * c * sum_d
    # d/dr of mu k_n / r^2 is -(n + 2)/r times it; d/dlat of P_n(sin lat) is P_n' cos lat.
    dgr_dr = mu_r2 / r_eff * (2.0 - 12.0 * k2 * p2 - 20.0 * k3 * p3 - 30.0 * k4 * p4)
    dgr_dlat = mu_r2 * c * (3.0 * k2 * d2 + 4.0 * k3 * d3 + 5.0 * k4 * d4)
    dgphi_dr = mu_r2 * c / r_eff * (4.0 * k2 * d2 + 5.0 * k3 * d3 + 6.0 * k4 * d4)
    dgphi_dlat = -mu_r2 * (c * c * (k2 * dd2 + k3 * dd3 + k4 * dd4) - s * sum_d)
    return g_r, g_phi, dgr_dr * dr_eff, dgr_dlat, dgphi_dr * dr_eff, dgphi_dlat



class Gravity(NodeComponent):
    """WGS-84 J2-J4 gravity per node: ``r`` [m], ``lat`` [rad] -> ``g_r``, ``g_phi`` [m/s**2]."""

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_input("r", val=np.full(nn, WGS84_A), units="m", desc="geocentric radius")
        self.add_input("lat", val=np.zeros(nn), units="rad", desc="geocentric latitude")
        self.add_output("g_r", val=np.full(nn, -9.8), units="m/s**2",
                        desc="radial gravity, positive outward")
        self.add_output("g_phi", val=np.zeros(nn), units="m/s**2",
                        desc="northward gravity")
        ar = self._diag()
        self.declare_partials(["g_r", "g_phi"], ["r", "lat"], rows=ar, cols=ar)
        self._one = nn == 1

    def compute(self, inputs, outputs):
        r, lat = inputs["r"], inputs["lat"]
        x = one_real_node(r, lat) if self._one else None
        g = None
        if x is not None and x[0] >= _R_FLOOR:
            try:
                g = _gravity_kernel(x[0], x[1], math.sin, math.cos, _GRAVITY_CONSTANTS)
            except FLOAT_ERRORS:
                pass
        g_r, g_phi = gravity(r, lat) if g is None else node_arrays(*g)
        outputs["g_r"] = g_r
        outputs["g_phi"] = g_phi

    def point_kernel(self):
        return PointKernel(_gravity_point, ("r", "lat"), ("g_r", "g_phi"), (np.sin, np.cos, _GRAVITY_CONSTANTS))

    def compute_partials(self, inputs, partials):
        _, _, grr, grl, gpr, gpl = gravity_with_derivatives(inputs["r"], inputs["lat"])
        partials["g_r", "r"] = grr
        partials["g_r", "lat"] = grl
        partials["g_phi", "r"] = gpr
        partials["g_phi", "lat"] = gpl
