"""SpaceplaneODE: the discipline components wired into one dymos-style ODE group per propulsion mode.

Execution order (all feed-forward, no solver needed):

    altitude (r, lat -> h)        gravity (r, lat -> g_r, g_phi)
    atmosphere (h -> T, p, rho, a)
    flow (v, a, rho -> mach, q)
    aero (alpha, mach, q, S_ref -> CL, CD, lift, drag)
    propulsion: rocket (throttle, p, F_vac, Isp, A_e, m, m_dry -> thrust, mdot)
            or air-breathing (h, mach, throttle -> thrust_available, mdot_available, isp)
               then depletion (thrust_available, mdot_available, m, m_dry -> thrust, mdot)
    eom (states, alpha, bank, thrust, lift, drag, mdot, g_r, g_phi -> state rates)

Every variable is promoted under its own name, so the group's inputs are the states
(r, lon, lat, v, gamma, chi, m), the controls (alpha, throttle, bank) and the static
parameters (S_ref, m_dry, and F_vac, Isp, A_e in rocket mode), and its outputs include the state
rates (tagged for dymos), h, mach, q, thrust, lift, drag, rho, p, CL, CD (and isp in air-breathing
mode). Thrust and propellant flow fade to zero as m falls below m_dry (propellant depletion,
disciplines.propulsion; option depletion_width).

`python -m disciplines.ode` evaluates both modes at the paper's initial state and prints the rates.
"""
from __future__ import annotations

import argparse
import sys

import numpy as np
import openmdao.api as om

from disciplines.aerodynamics import Aerodynamics, FlowConditions
from disciplines.dynamics import EquationsOfMotion
from disciplines.geodesy import Altitude
from disciplines.gravity import Gravity
from disciplines.atmosphere import Atmosphere
from disciplines.constants import WGS84_A
from disciplines.propulsion import DEPLETION_WIDTH, AirbreathingEngine, PropellantDepletion, Rocket
from mdo.errors import InputError

MODES = ("airbreathing", "rocket")
STATES = ("r", "lon", "lat", "v", "gamma", "chi", "m")
CONTROLS = ("alpha", "throttle", "bank")


class SpaceplaneODE(om.Group):
    """The spaceplane ODE for one propulsion mode ("airbreathing" or "rocket")."""

    #: Values outside these (SI) ranges are physically impossible for the model: a study that sets a bound,
    #: an initial value, a parameter or a control-law value outside them is rejected when it is read.
    input_domain = {"r": (0.0, None), "v": (0.0, None), "m": (0.0, None), "throttle": (0.0, 1.0),
                    "S_ref": (0.0, None), "F_vac": (0.0, None), "Isp": (0.0, None), "A_e": (0.0, None),
                    "m_dry": (0.0, None)}

    def __init__(self, num_nodes=1, mode="airbreathing", smooth_atmosphere=True, **kwargs):
        super().__init__(num_nodes=num_nodes, mode=mode, smooth_atmosphere=smooth_atmosphere, **kwargs)

    def initialize(self):
        self.options.declare("num_nodes", types=int, default=1, lower=1)
        self.options.declare("mode", default="airbreathing", types=str, desc="propulsion mode: " + ", ".join(MODES))
        self.options.declare("smooth_atmosphere", types=bool, default=True,
                             desc="C2 spline atmosphere (True) or the exact US76 layers (False)")
        self.options.declare("aero_options", types=dict, default={},
                             desc="options passed to Aerodynamics (preset, single parameters)")
        self.options.declare("engine_options", types=dict, default={},
                             desc="options passed to AirbreathingEngine (preset, single parameters)")
        self.options.declare("depletion_width", types=(int, float), default=DEPLETION_WIDTH,
                             desc="kg below the dry mass over which thrust and propellant flow fade to zero")

    def setup(self):
        nn = self.options["num_nodes"]
        mode = self.options["mode"]
        if mode not in MODES:
            raise InputError(f"SpaceplaneODE mode must be one of {', '.join(MODES)}, found {mode!r}", key="mode")
        self.add_subsystem("altitude", Altitude(num_nodes=nn), promotes=["*"])
        self.add_subsystem("gravity", Gravity(num_nodes=nn), promotes=["*"])
        self.add_subsystem("atmosphere", Atmosphere(num_nodes=nn, smooth=self.options["smooth_atmosphere"]),
                           promotes=["*"])
        self.add_subsystem("flow", FlowConditions(num_nodes=nn), promotes=["*"])
        self.add_subsystem("aero", Aerodynamics(num_nodes=nn, **self.options["aero_options"]), promotes=["*"])
        width = self.options["depletion_width"]
        if mode == "rocket":
            self.add_subsystem("propulsion", Rocket(num_nodes=nn, depletion_width=width), promotes=["*"])
        else:
            # the engine FMU knows nothing of the vehicle's mass: depletion follows it
            self.add_subsystem("propulsion", AirbreathingEngine(num_nodes=nn, **self.options["engine_options"]),
                               promotes_inputs=["*"],
                               promotes_outputs=[("thrust", "thrust_available"), ("mdot", "mdot_available"), "*"])
            self.add_subsystem("depletion", PropellantDepletion(num_nodes=nn, depletion_width=width),
                               promotes=["*"])
        self.add_subsystem("eom", EquationsOfMotion(num_nodes=nn), promotes=["*"])
        # Defaults where several components share one promoted input.
        self.set_input_defaults("r", np.full(nn, WGS84_A + 5000.0), units="m")
        self.set_input_defaults("lat", np.zeros(nn), units="rad")
        self.set_input_defaults("v", np.full(nn, 400.0), units="m/s")
        self.set_input_defaults("alpha", np.zeros(nn), units="rad")
        self.set_input_defaults("throttle", np.ones(nn), units=None)
        self.set_input_defaults("m", np.full(nn, 2.47e5), units="kg")


# The paper's initial state (the paper's Table I) and the heuristic phase-1 controls.
PAPER_INITIAL_STATE = {"r": WGS84_A + 5000.0, "lon": 0.0, "lat": 0.0, "v": 400.0, "gamma": np.radians(6.0),
                       "chi": np.radians(90.0), "m": 2.47e5}
PAPER_CONTROLS = {"alpha": np.radians(5.0), "throttle": 1.0, "bank": 0.0}

_REPORT = (("r_dot", "m/s"), ("lon_dot", "deg/s"), ("lat_dot", "deg/s"), ("v_dot", "m/s**2"),
           ("gamma_dot", "deg/s"), ("chi_dot", "deg/s"), ("m_dot", "kg/s"),
           ("h", "km"), ("mach", None), ("q", "kPa"), ("thrust", "kN"), ("lift", "kN"), ("drag", "kN"))


def evaluate_initial_state(mode: str, smooth_atmosphere: bool = True) -> dict:
    """Run the ODE once at the paper's initial state and controls; {name: (value, units)}."""
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("ode", SpaceplaneODE(num_nodes=1, mode=mode, smooth_atmosphere=smooth_atmosphere),
                             promotes=["*"])
    prob.setup()
    for name, val in {**PAPER_INITIAL_STATE, **PAPER_CONTROLS}.items():
        prob.set_val(name, val)
    prob.run_model()
    return {name: (float(prob.get_val(name, units=units)[0]), units or "-") for name, units in _REPORT}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m disciplines.ode",
                                     description="Evaluate the spaceplane ODE at the paper's initial state.")
    parser.add_argument("--exact-atmosphere", action="store_true", help="use the exact US76 layers")
    args = parser.parse_args(argv)
    print("Paper's initial state: h0 = 5 km, lat 0, lon 0, v0 = 400 m/s, gamma0 = 6 deg, chi0 = 90 deg, "
          "m0 = 2.47e5 kg; alpha = 5 deg, throttle = 1, bank = 0")
    for mode in MODES:
        res = evaluate_initial_state(mode, smooth_atmosphere=not args.exact_atmosphere)
        print(f"\n{mode} mode")
        for name, (val, units) in res.items():
            print(f"  {name:10s} {val:14.6g} {units}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
