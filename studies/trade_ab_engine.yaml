# Trade study: the co-design ascent's vehicle (ssto_codesign_fixed.yaml: S_ref 300 m^2, F_vac 4 MN) with
# sixteen air-breathing engines, peak specific impulse x engine scale, the trajectory re-optimised for each.
# The engine scale sizes the engine through the vehicle group (fuel flow and intake capture area together,
# and the engine's mass in the dry mass); the peak Isp is the engine FMU's isp_peak, a parameter input of the
# air-breathing phase's ODE. The figure of merit is the payload, final mass minus the dry mass of the point's
# vehicle; a two-parameter grid gives the carpet plot.
extends: ssto_codesign_fixed.yaml
study: trade_ab_engine
description: SSTO ascent, payload against the air-breathing engine's peak Isp and scale

vehicle:
  parameters:
    isp_peak: 4000 s        # the sabre preset's peak Isp

phases:
  airbreathing:
    ode_options: {mode: airbreathing, engine_options: {parameter_inputs: [mdot_max, rhov_ref, isp_peak]}}

trade:
  grid:
    isp_peak: {values: [3000 s, 3500 s, 4000 s, 4500 s]}
    ab_scale: {values: [0.8, 1.0, 1.2, 1.4]}
  strategy: heuristic
  warm_start: true
  figure_of_merit: {payload: {mass: rocket.m, minus: m_dry}, label: payload}

outputs:
  dir: results/trade_ab_engine
  recorder: false
