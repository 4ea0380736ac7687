# Trade study: the co-design ascent's vehicle (ssto_codesign_fixed.yaml: S_ref 300 m^2, F_vac 4 MN) with
# sixteen air-breathing engines, peak specific impulse x engine scale, the trajectory re-optimised for each.
# The engine scale sizes the engine through the vehicle group (fuel flow and intake capture area together,
# and the engine's mass in the dry mass); the peak Isp is the engine FMU's isp_peak, a parameter input of the
# air-breathing phase's ODE. The figure of merit is the payload, final mass minus the dry mass of the point's
# vehicle; a two-parameter grid gives the carpet plot. The scales span the smaller engines: at S_ref 300 m^2 and
# 4 MN the payload falls with the engine's size (2.4 t at scale 0.8, 0.7 t at 1), and engines of scale 1.2 and
# more leave no payload (their points are infeasible with the burnout bound payload >= 0).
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
    isp_peak: {values: [3500 s, 4000 s, 4500 s, 5000 s]}
    ab_scale: {values: [0.6, 0.7, 0.8, 0.9]}
  strategy: heuristic
  warm_start: true
  figure_of_merit: {payload: {mass: rocket.m, minus: m_dry}, label: payload}

outputs:
  dir: results/trade_ab_engine
  recorder: false
