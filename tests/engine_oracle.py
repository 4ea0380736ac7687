"""Numpy oracle of the air-breathing engine surrogate (docs/physics.md).

This is the numpy implementation that `disciplines.propulsion.AirbreathingEngine` had
before it became the FMU: the FMU tests compare the C code against it. Its physics stays
independent of the C code (numpy, with the exact US76 atmosphere of `disciplines.us76`,
a separate implementation from the C one inside the FMU); only the options and the parameter
checks are the discipline's own (`declare_airbreathing_options`, `airbreathing_parameters`).
"""
from __future__ import annotations

import numpy as np

from disciplines.common import NodeComponent
from disciplines.constants import G0
from disciplines.us76 import us76_with_derivatives
from disciplines.propulsion import AB_SABRE, airbreathing_parameters, declare_airbreathing_options


def airbreathing_performance(rho, a, mach, throttle, params: dict | None = None, derivatives: bool = False):
    """Isp [s], fuel flow [kg/s] and thrust [N] of the surrogate from rho, a (the atmosphere at h), M and tau.

    With derivatives=True also returns the partials of (isp, thrust) w.r.t. rho, a, mach and
    throttle as a dict keyed (output, input); mdot depends only on throttle (slope mdot_max).
    Complex inputs are supported, for complex step.
    """
    pr = AB_SABRE if params is None else params
    n = pr["n"]
    dm = (mach - pr["mach_pk"]) / pr["w_mach"]
    gauss = np.exp(-dm * dm)
    x = rho * mach * a / pr["rhov_ref"]
    s = (x * x) ** (0.5 * n)          # |x|^n, smooth and sign-safe for even n
    base = 1.0 + s
    fcap = x * base ** (-1.0 / n)
    ktau = 1.0 + pr["k_tau"] * (1.0 - throttle)
    isp = pr["isp_pk"] * gauss * fcap * ktau
    mdot = throttle * pr["mdot_max"]
    thrust = mdot * G0 * isp
    if not derivatives:
        return isp, mdot, thrust

    dfcap_dx = base ** (-1.0 / n - 1.0)
    dgauss_dm = -2.0 * dm / pr["w_mach"] * gauss
    core = pr["isp_pk"] * ktau
    disp_dx = core * gauss * dfcap_dx
    d = {
        ("isp", "rho"): disp_dx * mach * a / pr["rhov_ref"],
        ("isp", "a"): disp_dx * rho * mach / pr["rhov_ref"],
        ("isp", "mach"): core * (dgauss_dm * fcap + gauss * dfcap_dx * rho * a / pr["rhov_ref"]),
        ("isp", "throttle"): -pr["k_tau"] * pr["isp_pk"] * gauss * fcap,
    }
    k = mdot * G0
    for wrt in ("rho", "a", "mach"):
        d["thrust", wrt] = k * d["isp", wrt]
    d["thrust", "throttle"] = pr["mdot_max"] * G0 * isp + k * d["isp", "throttle"]
    return isp, mdot, thrust, d


def _exact_atmosphere(h):
    """rho, a, d rho/dh and d a/dh of the exact US76 layers (with the model's extensions)."""
    (_, _, rho, a), (_, _, drho, da) = us76_with_derivatives(h)
    return rho, a, drho, da


def engine(h, mach, throttle, params: dict | None = None):
    """(thrust, mdot, isp) and jac[r][c] = d output r / d input c, inputs (h, mach, throttle)."""
    h, mach, throttle = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (h, mach, throttle)))
    pr = dict(AB_SABRE, **(params or {}))
    rho, a, drho, da = _exact_atmosphere(h)
    isp, mdot, thrust, d = airbreathing_performance(rho, a, mach, throttle, pr, derivatives=True)
    zero = np.zeros_like(isp)
    jac = [[d[o, "rho"] * drho + d[o, "a"] * da, d[o, "mach"], d[o, "throttle"]] for o in ("thrust",)]
    jac.append([zero, zero, zero + pr["mdot_max"]])
    jac.append([d["isp", "rho"] * drho + d["isp", "a"] * da, d["isp", "mach"], d["isp", "throttle"]])
    return (thrust, np.broadcast_to(mdot, isp.shape).copy(), isp), jac


class AirbreathingEngine(NodeComponent):
    """SABRE-like air-breathing surrogate: thrust, fuel flow and Isp from (h, M, tau).

    Options: `preset` ("sabre", the default, or "baseline") and any single parameter
    (isp_pk [s], mach_pk, w_mach, rhov_ref [kg/(m^2 s)], n, k_tau, mdot_max [kg/s]) to override it.
    """

    def initialize(self):
        super().initialize()
        declare_airbreathing_options(self.options)

    def setup(self):
        # the options and their checks are the discipline's own; only the physics is separate
        self._params = airbreathing_parameters(self.options)
        nn = self.options["num_nodes"]
        self.add_input("h", val=np.full(nn, 5000.0), units="m", desc="altitude")
        self.add_input("mach", val=np.full(nn, 1.25), units=None, desc="flight Mach number")
        self.add_input("throttle", val=np.ones(nn), units=None, desc="throttle setting tau")
        self.add_output("thrust", val=np.zeros(nn), units="N", desc="net thrust along body x")
        self.add_output("mdot", val=np.zeros(nn), units="kg/s", desc="fuel mass flow (positive)")
        self.add_output("isp", val=np.zeros(nn), units="s", desc="fuel specific impulse")
        ar = np.arange(nn)
        self.declare_partials(["thrust", "isp"], ["h", "mach", "throttle"], rows=ar, cols=ar)
        self.declare_partials("mdot", "throttle", rows=ar, cols=ar, val=self._params["mdot_max"])

    def compute(self, inputs, outputs):
        rho, a, _, _ = _exact_atmosphere(inputs["h"])
        isp, mdot, thrust = airbreathing_performance(rho, a, inputs["mach"], inputs["throttle"], self._params)
        outputs["isp"] = isp
        outputs["mdot"] = mdot
        outputs["thrust"] = thrust

    def compute_partials(self, inputs, partials):
        rho, a, drho, da = _exact_atmosphere(inputs["h"])
        _, _, _, d = airbreathing_performance(rho, a, inputs["mach"], inputs["throttle"], self._params,
                                              derivatives=True)
        for out in ("isp", "thrust"):
            partials[out, "h"] = d[out, "rho"] * drho + d[out, "a"] * da
            partials[out, "mach"] = d[out, "mach"]
            partials[out, "throttle"] = d[out, "throttle"]


NumpyEngine = AirbreathingEngine
