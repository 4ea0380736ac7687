# Co-design: the paper's ascent (ssto_ascent.yaml) with the vehicle sized by the optimiser. The wing area,
# the rocket's vacuum thrust (its nozzle exit area in proportion) and the air-breathing engine's scale (fuel
# flow and intake capture area together, the engine FMU's mdot_max and rhov_ref as parameter inputs) are
# design variables of the problem; the vehicle group (disciplines/vehicle.py, SpaceplaneVehicle) turns them
# into the dry mass and the engine sizes, which every phase takes as parameters. The objective is the payload
# at the fixed start mass m0: final mass minus the design's dry mass.
# studies/ssto_codesign_fixed.yaml is the same problem with the design held at its start values.
extends: ssto_ascent.yaml
study: ssto_codesign
description: SSTO ascent and vehicle sizing together, maximum payload at m0 = 247 t

constants:
  m_dry: 30 t               # the mass states' lower bound only: the dry mass is the vehicle group's

vehicle:
  group: disciplines.vehicle:SpaceplaneVehicle
  parameters:
    S_ref: 300 m**2
    F_vac: 4 MN
    ab_scale: 1             # 1: the paper's engine, 50 kg/s of fuel at full throttle, 42.8 m^2 of capture area
    A_e: null               # computed: 1.75 m^2 per MN of vacuum thrust
    m_dry: null             # computed by the vehicle group
  design_variables:
    S_ref:    {lower: 250 m**2, upper: 400 m**2, ref: 100 m**2}
    F_vac:    {lower: 3 MN, upper: 6 MN, ref: 1 MN}
    ab_scale: {lower: 0.6, upper: 1.6, ref: 1}

phases:
  airbreathing:
    ode_options: {mode: airbreathing, engine_options: {parameter_inputs: [mdot_max, rhov_ref]}}
  rocket:
    final_constraints:
      m: null               # the burnout bound is the payload's: final mass - dry mass(design) >= 0

objective:
  label: payload
  phase: null
  name: null
  loc: null
  scale: null
  offset: null
  payload: {mass: rocket.m, minus: m_dry, lower: 0 kg}
  ref: 1 t

aidea:
  runs: 2
  max_evals: 30000
  n_c: 2

random: null

outputs:
  dir: results/ssto_codesign
