"""Altitude over the WGS-84 ellipsoid, and the Altitude component.

Altitude: h = r - R_ell(phi), R_ell = a b / sqrt(b^2 cos^2 phi + a^2 sin^2 phi), the radius of
the ellipsoid along the radial line. Against the exact height along the ellipsoid normal
the radial form reads high by at most 0.66 m for -5 ... 120 km (largest near 45 deg), zero on
the equator and the poles.

Evaluation: ``_altitude_kernel`` in numpy arrays, in one node's float arithmetic and compiled (the
point kernel); the partial from ``ellipsoid_radius``'s slope. Sources: docs/physics.md.
"""
from __future__ import annotations

import math

import numpy as np

from disciplines.common import FLOAT_ERRORS, NodeComponent, const as _c, one_real_node
from disciplines.constants import WGS84_A, WGS84_B
from mdo.jit import PointKernel, jitable


def ellipsoid_radius(lat):
    """Radius of the WGS-84 ellipsoid at geocentric latitude ``lat`` [rad] and its slope."""
    lat = np.asarray(lat)
    s, c = np.sin(lat), np.cos(lat)
    d = WGS84_B ** 2 * c * c + WGS84_A ** 2 * s * s
    rad = WGS84_A * WGS84_B / np.sqrt(d)
    drad = -WGS84_A * WGS84_B * (WGS84_A ** 2 - WGS84_B ** 2) * s * c / d ** 1.5
    return rad, drad


_ALTITUDE_CONSTANTS = (WGS84_A * WGS84_B, WGS84_B ** 2, WGS84_A ** 2)
_ALTITUDE_ARRAY = tuple(_c(k) for k in _ALTITUDE_CONSTANTS)


@jitable
def _altitude_kernel(r, lat, sin, cos, sqrt, k):
    """h = r - R_ell(lat): ellipsoid_radius without its slope, in the same operation order
    (numpy arrays with ``_ALTITUDE_ARRAY``, or floats with ``math`` and ``_ALTITUDE_CONSTANTS``)."""
    ab, b2, a2 = k
    s, c = sin(lat), cos(lat)
    return r - ab / sqrt(b2 * c * c + a2 * s * s)


def ellipsoid_altitude(r, lat):
    """Altitude over the WGS-84 ellipsoid along the radial line, h = r - R_ell(lat) [m]."""
    return _altitude_kernel(np.asarray(r), np.asarray(lat), np.sin, np.cos, np.sqrt, _ALTITUDE_ARRAY)



class Altitude(NodeComponent):
    """Altitude over the WGS-84 ellipsoid per node: ``r`` [m], ``lat`` [rad] -> ``h`` [m]."""

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_input("r", val=np.full(nn, WGS84_A), units="m", desc="geocentric radius")
        self.add_input("lat", val=np.zeros(nn), units="rad", desc="geocentric latitude")
        self.add_output("h", val=np.zeros(nn), units="m", desc="altitude over the ellipsoid")
        ar = self._diag()
        self.declare_partials("h", "r", rows=ar, cols=ar, val=1.0)
        self.declare_partials("h", "lat", rows=ar, cols=ar)
        self._one = nn == 1

    def compute(self, inputs, outputs):
        r, lat = inputs["r"], inputs["lat"]
        x = one_real_node(r, lat) if self._one else None
        if x is not None:
            try:
                outputs["h"] = np.array((_altitude_kernel(x[0], x[1], math.sin, math.cos, math.sqrt,
                                                          _ALTITUDE_CONSTANTS),))
                return
            except FLOAT_ERRORS:
                pass
        outputs["h"] = _altitude_kernel(r, lat, np.sin, np.cos, np.sqrt, _ALTITUDE_ARRAY)

    def point_kernel(self):
        return PointKernel(_altitude_kernel, ("r", "lat"), ("h",), (np.sin, np.cos, np.sqrt, _ALTITUDE_CONSTANTS))

    def compute_partials(self, inputs, partials):
        partials["h", "lat"] = -ellipsoid_radius(inputs["lat"])[1]
