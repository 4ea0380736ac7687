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
"""
from __future__ import annotations

import numpy as np
import openmdao.api as om

from disciplines.environment import G0
from mdo.errors import InputError

K_STRUCTURE = 88.0     # kg/m^2 of S_ref
TW_ROCKET = 60.0       # installed vacuum thrust-to-weight of the rocket engines
K_AIRBREATHER = 257.0  # kg of air-breathing engine per kg/s of max fuel flow (SABRE: 3600 s / T/W 14)
M_SYSTEMS = 4000.0     # kg, fixed systems mass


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

    def setup(self):
        tw = self.options["tw_rocket"]
        if not np.isfinite(tw) or tw <= 0.0:
            raise InputError(f"tw_rocket must be a finite positive number, found {tw!r}", key="tw_rocket")
        self.add_input("S_ref", val=300.0, shape=(1,), units="m**2", desc="aerodynamic reference area")
        self.add_input("F_vac", val=4.0e6, shape=(1,), units="N", desc="rocket vacuum thrust")
        self.add_input("mdot_ab_max", val=50.0, shape=(1,), units="kg/s",
                       desc="air-breathing engine fuel flow at full throttle (engine scale)")
        self.add_input("m_final", val=58000.0, shape=(1,), units="kg", desc="mass at the end of the ascent")
        self.add_output("m_dry", val=50000.0, shape=(1,), units="kg", desc="dry mass")
        self.add_output("payload", val=8000.0, shape=(1,), units="kg", desc="payload mass = m_final - m_dry")
        k = self._coefficients()
        for out, sign in (("m_dry", 1.0), ("payload", -1.0)):
            for name in ("S_ref", "F_vac", "mdot_ab_max"):
                self.declare_partials(out, name, val=sign * k[name])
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
        outputs["payload"] = inputs["m_final"] - m_dry
