"""Vehicle mass model: dry mass from the sizing variables, and the payload it leaves.

    m_dry   = k_structure S_ref + F_vac / (TW_rocket g0) + k_ab mdot_ab_max + m_systems
    payload = m_final - m_dry

A first-order, linear sizing law: enough for the optimiser to trade wing area, rocket size and
air-breathing engine size against propellant, not a structural analysis. The coefficients come
from public magnitudes (docs/physics.md):

- rocket engine, TW_rocket = 60 (vacuum thrust over installed engine weight). RS-25: 2279 kN
  vacuum for 3.18 t, i.e. T/W about 73 for the bare engine; 60 leaves ~20 % for thrust structure,
  gimbals and feed lines. At F_vac = 4 MN: 6.8 t.
- air-breathing engine, k_ab = 257 kg per kg/s of maximum fuel flow. SABRE (Reaction Engines, as
  quoted publicly): thrust/weight up to 14 in air-breathing mode, 1.96 MN at sea level with
  Isp about 3600 s, i.e. 1.96e6 / (3600 g0) = 55.5 kg/s of hydrogen for 14.3 t of engine:
  Isp / (T/W) = 3600 / 14 = 257 s. At the paper's 50 kg/s: 12.9 t.
- structure (wing, body, tanks, thermal protection, landing gear), k_structure = 88 kg per m^2 of
  aerodynamic reference area, and fixed systems (avionics, power, reaction control) 4 t. These two
  are calibrated so that the defaults (S_ref 300 m^2) give m_dry = 50.1 t: the class of Skylon C1
  (41 t unladen with its two combined-cycle engines, 12 t payload; Skylon D1 quotes 15 t payload),
  plus a separate rocket engine. With the paper's final mass of about 58 t (247 t - 189 t of
  propellant) the payload is then about 7.9 t, positive and of the right order.

All inputs enter linearly, so any finite input gives a finite output (a negative size gives a
negative mass contribution: the optimiser's bounds, not this model, keep sizes physical).
Non-positive TW_rocket is rejected at setup with `InputError`.

`EngineSizing` scales the air-breathing engine: fuel flow and intake capture area grow together
with the engine scale s (1 = the paper's 50 kg/s engine, A_c = 42.8 m^2), so the surrogate's
capture reference (rho V)_ref = mdot_max / (f_st A_c) (docs/physics.md) stays at 40 kg/(m^2 s)
unless the capture area is resized on its own (`capture_ratio`).

`SpaceplaneVehicle` is the vehicle group a co-design study names (`vehicle: group:`): design
inputs S_ref, F_vac, ab_scale (and capture_ratio), outputs the dry mass and the engine's FMU
parameters mdot_max and rhov_ref, which the study connects to every phase that has them.
"""
from __future__ import annotations

import numpy as np
import openmdao.api as om

from disciplines.constants import G0
from mdo.errors import InputError

K_STRUCTURE = 88.0     # kg/m^2 of S_ref
TW_ROCKET = 60.0       # installed vacuum thrust-to-weight of the rocket engines
K_AIRBREATHER = 257.0  # kg of air-breathing engine per kg/s of max fuel flow (SABRE: 3600 s / T/W 14)
M_SYSTEMS = 4000.0     # kg, fixed systems mass
MDOT_AB_REF = 50.0     # kg/s, fuel flow at full throttle of the engine of scale 1 (the paper's)
F_ST = 0.0292          # stoichiometric hydrogen-air fuel-to-air ratio
RHOV_REF = 40.0        # kg/(m^2 s), the surrogate's capture reference at scale 1 (sabre preset)
K_EXIT_AREA = 1.75e-6  # m^2 of nozzle exit area per N of vacuum thrust: the ascent's 7 m^2 at 4 MN (physics.md)
A_CAPTURE_REF = MDOT_AB_REF / (F_ST * RHOV_REF)  # m^2, 42.8: its intake capture area (docs/physics.md)


class VehicleMass(om.ExplicitComponent):
    """Dry mass from S_ref, F_vac and the air-breathing engine's max fuel flow; payload = m_final - m_dry."""

    def initialize(self):
        self.options.declare("k_structure", types=(int, float), default=K_STRUCTURE,
                             desc="structure mass per unit reference area, kg/m**2")
        self.options.declare("tw_rocket", types=(int, float), default=TW_ROCKET,
                             desc="rocket vacuum thrust-to-weight ratio")
        self.options.declare("k_airbreather", types=(int, float), default=K_AIRBREATHER,
                             desc="air-breathing engine mass per unit max fuel flow, kg/(kg/s)")
        self.options.declare("m_systems", types=(int, float), default=M_SYSTEMS, desc="fixed systems mass, kg")
        self.options.declare("payload", types=bool, default=True,
                             desc="also compute payload = m_final - m_dry (False: a sizing model before the "
                                  "trajectory, whose final mass it does not know)")

    def setup(self):
        tw = self.options["tw_rocket"]
        if not np.isfinite(tw) or tw <= 0.0:
            raise InputError(f"tw_rocket must be a finite positive number, found {tw!r}", key="tw_rocket")
        self.add_input("S_ref", val=300.0, shape=(1,), units="m**2", desc="aerodynamic reference area")
        self.add_input("F_vac", val=4.0e6, shape=(1,), units="N", desc="rocket vacuum thrust")
        self.add_input("mdot_ab_max", val=50.0, shape=(1,), units="kg/s",
                       desc="air-breathing engine fuel flow at full throttle (engine scale)")
        pay = self.options["payload"]
        if pay:
            self.add_input("m_final", val=58000.0, shape=(1,), units="kg", desc="mass at the end of the ascent")
        self.add_output("m_dry", val=50000.0, shape=(1,), units="kg", desc="dry mass")
        if pay:
            self.add_output("payload", val=8000.0, shape=(1,), units="kg", desc="payload mass = m_final - m_dry")
        k = self._coefficients()
        for out, sign in (("m_dry", 1.0), ("payload", -1.0))[:2 if pay else 1]:
            for name in ("S_ref", "F_vac", "mdot_ab_max"):
                self.declare_partials(out, name, val=sign * k[name])
        if pay:
            self.declare_partials("payload", "m_final", val=1.0)

    def _coefficients(self) -> dict:
        return {"S_ref": float(self.options["k_structure"]),
                "F_vac": 1.0 / (float(self.options["tw_rocket"]) * G0),
                "mdot_ab_max": float(self.options["k_airbreather"])}

    def compute(self, inputs, outputs):
        k = self._coefficients()
        m_dry = (k["S_ref"] * inputs["S_ref"] + k["F_vac"] * inputs["F_vac"]
                 + k["mdot_ab_max"] * inputs["mdot_ab_max"] + self.options["m_systems"])
        outputs["m_dry"] = m_dry
        if self.options["payload"]:
            outputs["payload"] = inputs["m_final"] - m_dry


class EngineSizing(om.ExplicitComponent):
    """Air-breathing engine of scale s: mdot_max = s mdot_ref, A_c = s capture_ratio A_c,ref and the
    surrogate's capture reference rhov_ref = mdot_max / (f_st A_c) (module docstring)."""

    def initialize(self):
        self.options.declare("mdot_ref", types=(int, float), default=MDOT_AB_REF,
                             desc="fuel flow at full throttle of the engine of scale 1, kg/s")
        self.options.declare("a_capture_ref", types=(int, float), default=A_CAPTURE_REF,
                             desc="capture area of the engine of scale 1, m**2")
        self.options.declare("f_st", types=(int, float), default=F_ST, desc="stoichiometric fuel-to-air ratio")

    def setup(self):
        for key in ("mdot_ref", "a_capture_ref", "f_st"):
            v = self.options[key]
            if not np.isfinite(v) or v <= 0.0:
                raise InputError(f"{key} must be a finite positive number, found {v!r}", key=key)
        self.add_input("ab_scale", val=1.0, shape=(1,), units=None,
                       desc="air-breathing engine scale (1: the paper's 50 kg/s engine)")
        self.add_input("capture_ratio", val=1.0, shape=(1,), units=None,
                       desc="intake capture area over the scaled engine's own (1: scaled with the engine)")
        self.add_output("mdot_max", val=MDOT_AB_REF, shape=(1,), units="kg/s", desc="fuel flow at full throttle")
        self.add_output("A_capture", val=A_CAPTURE_REF, shape=(1,), units="m**2", desc="intake capture area")
        self.add_output("rhov_ref", val=40.0, shape=(1,), units="kg/(m**2*s)",
                        desc="capture reference mass flux of the engine surrogate")
        o = self.options
        self.declare_partials("mdot_max", "ab_scale", val=float(o["mdot_ref"]))
        self.declare_partials("A_capture", ["ab_scale", "capture_ratio"])
        # rhov_ref = mdot_ref / (f_st A_c,ref capture_ratio): the engine scale cancels out
        self.declare_partials("rhov_ref", "capture_ratio")

    def compute(self, inputs, outputs):
        o = self.options
        s, c = inputs["ab_scale"], inputs["capture_ratio"]
        outputs["mdot_max"] = o["mdot_ref"] * s
        outputs["A_capture"] = o["a_capture_ref"] * s * c
        outputs["rhov_ref"] = o["mdot_ref"] / (o["f_st"] * o["a_capture_ref"] * c)

    def compute_partials(self, inputs, partials):
        o = self.options
        s, c = inputs["ab_scale"], inputs["capture_ratio"]
        partials["A_capture", "ab_scale"] = o["a_capture_ref"] * c
        partials["A_capture", "capture_ratio"] = o["a_capture_ref"] * s
        partials["rhov_ref", "capture_ratio"] = -o["mdot_ref"] / (o["f_st"] * o["a_capture_ref"] * c * c)


class RocketSizing(om.ExplicitComponent):
    """Nozzle exit area in proportion to the vacuum thrust, A_e = k_exit F_vac (a rocket scaled as a whole:
    the same expansion ratio and chamber pressure)."""

    def initialize(self):
        self.options.declare("k_exit", types=(int, float), default=K_EXIT_AREA,
                             desc="nozzle exit area per unit vacuum thrust, m**2/N")

    def setup(self):
        self.add_input("F_vac", val=4.0e6, shape=(1,), units="N", desc="rocket vacuum thrust")
        self.add_output("A_e", val=7.0, shape=(1,), units="m**2", desc="total nozzle exit area")
        self.declare_partials("A_e", "F_vac", val=float(self.options["k_exit"]))

    def compute(self, inputs, outputs):
        outputs["A_e"] = self.options["k_exit"] * inputs["F_vac"]


class SpaceplaneVehicle(om.Group):
    """The co-design vehicle: engine sizing, then the dry mass (VehicleMass without its payload, which the
    study computes after the trajectory). Inputs S_ref, F_vac, ab_scale, capture_ratio; outputs m_dry,
    A_e, mdot_max, A_capture, rhov_ref (S_ref and F_vac reach the phases from the inputs' own source)."""

    def initialize(self):
        self.options.declare("mass_options", types=dict, default={}, desc="options of VehicleMass")
        self.options.declare("engine_options", types=dict, default={}, desc="options of EngineSizing")
        self.options.declare("rocket_options", types=dict, default={}, desc="options of RocketSizing")

    def setup(self):
        self.add_subsystem("engine", EngineSizing(**self.options["engine_options"]), promotes=["*"])
        self.add_subsystem("rocket", RocketSizing(**self.options["rocket_options"]), promotes=["*"])
        self.add_subsystem("mass", VehicleMass(payload=False, **self.options["mass_options"]),
                           promotes_inputs=["S_ref", "F_vac", ("mdot_ab_max", "mdot_max")],
                           promotes_outputs=["m_dry"])
        self.set_input_defaults("S_ref", 300.0, units="m**2")
        self.set_input_defaults("F_vac", 4.0e6, units="N")
