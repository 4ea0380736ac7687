"""Flow conditions and aerodynamic coefficients of the spaceplane.

`FlowConditions` turns speed and the atmosphere into Mach number and dynamic pressure.
`Aerodynamics` gives C_L and C_D as smooth functions of angle of attack and Mach
(docs/physics.md), then lift and drag on the reference area.

The model is written in body axes, following Jorgensen's normal-force form (a linear
term plus a crossflow/Newtonian sin^2 term) and then rotated into wind axes:

    beta(M) = ((M^2 - 1)^2 + delta^4)^(1/4)    C-infinity bridge of sqrt|M^2 - 1|
    C_Na(M) = c_h + c_s / beta                 linear-theory slope with a hypersonic floor
    K_N(M)  = k_h + k_s / beta                 crossflow (Newtonian) coefficient
    C_A0(M) = a_h + da / (1 + ((M - 1)/tau_M)^2)^(n/2)
    C_N = C_Na sin(a) cos(a) + K_N sin(a)^2
    C_L = C_N cos(a) - C_A0 sin(a),   C_D = C_N sin(a) + C_A0 cos(a)

Two parameter sets: "B" (baseline winged SSTO, the default) and "A" (least-squares fit
to the public FESTIP FSS-5 tables, a pessimistic lifting body). Both reproduce the reference's
"what each set gives" table at its printed precision (tests/test_aerodynamics.py); note that the
table's C_La column is the slope of C_L over the first 0.5 deg of alpha, which includes the start
of the crossflow term, and reads up to 0.01/rad above the analytic slope at alpha = 0 (C_Na - C_A0).

Out-of-range inputs (documented behaviour, nothing raises at run time):
- angle of attack: the formulas are trigonometric and so finite and C-infinity for any
  real alpha. The intended range is 0..60 deg; below 0 the K_N sin^2 term keeps its sign
  (the model is not odd in alpha), above 60 deg it continues the Newtonian-like growth.
- Mach: beta >= delta > 0 for every real M, so M <= 0 (or any finite M) stays finite and
  smooth; the coefficients are even in beta, so M < 0 mirrors |M| only in beta, not in C_A0.
- q and S_ref enter linearly.
Only invalid *options* (non-positive delta, tau_M or n) raise, at setup, as `InputError`.
"""
from __future__ import annotations

import math

import numpy as np

from disciplines.common import (FLOAT_ERRORS, NodeComponent, const as _c, declare_preset_options, node_arrays,
                                one_real_node, preset_parameters)
from mdo.errors import InputError
from mdo.jit import PointKernel, jitable

#: Parameter set B: baseline "winged SSTO" with S_ref = 300 m^2 (recommended, docs/physics.md).
AERO_SET_B = dict(c_h=0.35, c_s=2.6, delta=0.8, k_h=1.0, k_s=-0.8, a_h=0.018, delta_a=0.022, tau_M=2.0, n=2.0)
#: Parameter set A: least-squares fit to the FESTIP FSS-5 tables (M >= 1.1, alpha 0..40 deg).
AERO_SET_A = dict(c_h=0.2668, c_s=1.5644, delta=1.27, k_h=1.5443, k_s=-1.4103, a_h=0.0691, delta_a=0.0274,
                  tau_M=4.422, n=4.0)
AERO_PRESETS = {"A": AERO_SET_A, "B": AERO_SET_B}
AERO_PARAMETERS = tuple(AERO_SET_B)


def _check_params(params: dict) -> None:
    for key in ("delta", "tau_M", "n"):
        val = params[key]
        if not np.isfinite(val) or val <= 0.0:
            raise InputError(f"aerodynamic parameter {key} must be a finite positive number, found {val!r}",
                             key=key)
    for key in AERO_PARAMETERS:
        if not np.isfinite(params[key]):
            raise InputError(f"aerodynamic parameter {key} must be finite, found {params[key]!r}", key=key)


_HALF = _c(0.5)


def _value_constants(p: dict) -> tuple:
    """The parameters as the value path uses them, folded once per component (floats)."""
    return (p["delta"] ** 4, float(p["c_h"]), float(p["c_s"]), float(p["k_h"]), float(p["k_s"]), float(p["a_h"]),
            float(p["delta_a"]), float(p["tau_M"]), 1.0, float(p["n"]))


def _array_constants(k: tuple) -> tuple:
    """``_value_constants`` for the array path: 0-d arrays (n stays a float: it selects a branch)."""
    return tuple(_c(x) for x in k[:-1]) + (k[-1],)


@jitable
def _coefficient_values(alpha, mach, k: tuple, sin, cos, sqrt):
    """C_L, C_D only (the compute path) with the fewest operations, in either arithmetic: numpy
    arrays with ``_array_constants`` and ufuncs, or one node's floats with ``math``."""
    delta4, c_h, c_s, k_h, k_s, a_h, delta_a, tau_m, one, n = k
    sa, ca = sin(alpha), cos(alpha)
    m2m1 = mach * mach - one
    beta = sqrt(sqrt(m2m1 * m2m1 + delta4))
    cna = c_s / beta + c_h
    kn = k_s / beta + k_h
    xm = (mach - one) / tau_m
    u = xm * xm + one
    if n == 2.0:
        ca0 = delta_a / u + a_h
    elif n == 4.0:
        ca0 = delta_a / (u * u) + a_h
    else:
        ca0 = delta_a * u ** (-0.5 * n) + a_h
    cn = sa * (cna * ca + kn * sa)
    return cn * ca - ca0 * sa, cn * sa + ca0 * ca


@jitable
def _forces(alpha, mach, q, s_ref, k, sin, cos, sqrt):
    """C_L, C_D, lift, drag in either arithmetic (the component's compute and its point kernel)."""
    cl, cd = _coefficient_values(alpha, mach, k, sin, cos, sqrt)
    qs = q * s_ref
    return cl, cd, qs * cl, qs * cd


@jitable
def _flow(v, a, rho, half):
    """Mach number and dynamic pressure."""
    return v / a, half * rho * v * v


def aero_coefficients(alpha, mach, params: dict | None = None, derivatives: bool = False):
    """C_L and C_D (and optionally their partials w.r.t. alpha and mach) of the smooth model.

    Vectorised over alpha and mach (broadcast). Complex inputs are supported, for complex step.
    Returns (CL, CD) or (CL, CD, dCL_dalpha, dCL_dmach, dCD_dalpha, dCD_dmach).
    """
    p = AERO_SET_B if params is None else params
    if not derivatives:
        return _coefficient_values(alpha, mach, _array_constants(_value_constants(p)), np.sin, np.cos, np.sqrt)
    sa, ca = np.sin(alpha), np.cos(alpha)
    m2m1 = mach * mach - 1.0
    beta4 = m2m1 * m2m1 + p["delta"] ** 4
    beta = beta4 ** 0.25
    cna = p["c_h"] + p["c_s"] / beta
    kn = p["k_h"] + p["k_s"] / beta
    xm = (mach - 1.0) / p["tau_M"]
    u = 1.0 + xm * xm
    ca0 = p["a_h"] + p["delta_a"] * u ** (-0.5 * p["n"])

    cn = cna * sa * ca + kn * sa * sa
    cl = cn * ca - ca0 * sa
    cd = cn * sa + ca0 * ca

    # d(beta)/dM = M (M^2 - 1) / beta^3, so d(1/beta)/dM = -M (M^2 - 1) / beta^5
    dinvb = -mach * m2m1 / (beta4 * beta)
    dcna = p["c_s"] * dinvb
    dkn = p["k_s"] * dinvb
    dca0 = -p["delta_a"] * p["n"] * u ** (-0.5 * p["n"] - 1.0) * xm / p["tau_M"]

    c2a, s2a = ca * ca - sa * sa, 2.0 * sa * ca
    dcn_da = cna * c2a + kn * s2a
    dcn_dm = dcna * sa * ca + dkn * sa * sa
    dcl_da = dcn_da * ca - cn * sa - ca0 * ca
    dcd_da = dcn_da * sa + cn * ca - ca0 * sa
    dcl_dm = dcn_dm * ca - dca0 * sa
    dcd_dm = dcn_dm * sa + dca0 * ca
    return cl, cd, dcl_da, dcl_dm, dcd_da, dcd_dm


class FlowConditions(NodeComponent):
    """Mach number M = v/a and dynamic pressure q = rho v^2 / 2.

    v may be any finite number (q is even in v, M changes sign with it); a comes from the
    atmosphere, which is positive for every finite altitude, so no guard is needed.
    """

    def initialize(self):
        super().initialize()

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_input("v", val=np.full(nn, 400.0), units="m/s", desc="Earth-relative speed")
        self.add_input("a", val=np.full(nn, 320.0), units="m/s", desc="speed of sound")
        self.add_input("rho", val=np.full(nn, 0.7), units="kg/m**3", desc="air density")
        self.add_output("mach", val=np.ones(nn), units=None, desc="Mach number")
        self.add_output("q", val=np.ones(nn), units="Pa", desc="dynamic pressure")
        ar = np.arange(nn)
        self.declare_partials("mach", ["v", "a"], rows=ar, cols=ar)
        self.declare_partials("q", ["v", "rho"], rows=ar, cols=ar)

    def compute(self, inputs, outputs):
        # three ufunc calls: a one-node float path would cost as much as it saves
        outputs["mach"], outputs["q"] = _flow(inputs["v"], inputs["a"], inputs["rho"], _HALF)

    def point_kernel(self):
        return PointKernel(_flow, ("v", "a", "rho"), ("mach", "q"), (0.5,))

    def compute_partials(self, inputs, partials):
        v, a, rho = inputs["v"], inputs["a"], inputs["rho"]
        partials["mach", "v"] = 1.0 / a
        partials["mach", "a"] = -v / (a * a)
        partials["q", "v"] = rho * v
        partials["q", "rho"] = 0.5 * v * v


class Aerodynamics(NodeComponent):
    """Lift and drag from the smooth C_L, C_D(alpha, M) model on the reference area S_ref.

    Options: `preset` ("A" or "B", default "B") and any single model parameter
    (c_h, c_s, delta, k_h, k_s, a_h, delta_a, tau_M, n), which overrides the preset's value.
    """

    def initialize(self):
        super().initialize()
        declare_preset_options(self.options, AERO_PRESETS, "B", "model parameter")

    def model_parameters(self) -> dict:
        return preset_parameters(self.options, AERO_PRESETS)

    def setup(self):
        self._params = self.model_parameters()
        _check_params(self._params)
        self._floats = _value_constants(self._params)
        self._arrays = _array_constants(self._floats)
        self._one = self.options["num_nodes"] == 1
        nn = self.options["num_nodes"]
        self.add_input("alpha", val=np.zeros(nn), units="rad", desc="angle of attack")
        self.add_input("mach", val=np.full(nn, 2.0), units=None, desc="Mach number")
        self.add_input("q", val=np.zeros(nn), units="Pa", desc="dynamic pressure")
        self.add_input("S_ref", val=300.0, shape=(1,), units="m**2", desc="aerodynamic reference area",
                       tags=["dymos.static_target"])
        self.add_output("CL", val=np.zeros(nn), units=None, desc="lift coefficient")
        self.add_output("CD", val=np.zeros(nn), units=None, desc="drag coefficient")
        self.add_output("lift", val=np.zeros(nn), units="N", desc="lift force")
        self.add_output("drag", val=np.zeros(nn), units="N", desc="drag force")
        ar = np.arange(nn)
        self.declare_partials(["CL", "CD", "lift", "drag"], ["alpha", "mach"], rows=ar, cols=ar)
        self.declare_partials(["lift", "drag"], "q", rows=ar, cols=ar)
        self.declare_partials(["lift", "drag"], "S_ref", rows=ar, cols=np.zeros(nn, dtype=int))

    def compute(self, inputs, outputs):
        alpha, mach, q, s_ref = inputs["alpha"], inputs["mach"], inputs["q"], inputs["S_ref"]
        x = one_real_node(alpha, mach, q, s_ref) if self._one else None
        if x is not None:
            try:
                vals = node_arrays(*_forces(*x, self._floats, math.sin, math.cos, math.sqrt))
                outputs["CL"], outputs["CD"], outputs["lift"], outputs["drag"] = vals
                return
            except FLOAT_ERRORS:
                pass
        outputs["CL"], outputs["CD"], outputs["lift"], outputs["drag"] = _forces(
            alpha, mach, q, s_ref, self._arrays, np.sin, np.cos, np.sqrt)

    def point_kernel(self):
        return PointKernel(_forces, ("alpha", "mach", "q", "S_ref"), ("CL", "CD", "lift", "drag"),
                           (self._floats, np.sin, np.cos, np.sqrt))

    def compute_partials(self, inputs, partials):
        cl, cd, cl_a, cl_m, cd_a, cd_m = aero_coefficients(inputs["alpha"], inputs["mach"], self._params,
                                                           derivatives=True)
        q, s = inputs["q"], inputs["S_ref"]
        qs = q * s
        partials["CL", "alpha"] = cl_a
        partials["CL", "mach"] = cl_m
        partials["CD", "alpha"] = cd_a
        partials["CD", "mach"] = cd_m
        partials["lift", "alpha"] = qs * cl_a
        partials["lift", "mach"] = qs * cl_m
        partials["drag", "alpha"] = qs * cd_a
        partials["drag", "mach"] = qs * cd_m
        partials["lift", "q"] = s * cl
        partials["drag", "q"] = s * cd
        partials["lift", "S_ref"] = q * cl
        partials["drag", "S_ref"] = q * cd
