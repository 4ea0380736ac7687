# Trade study: the paper's ascent (ssto_ascent.yaml) re-optimised for seven wing reference areas.
# Each point is a full re-optimisation (NLP, refinement, certification) warm-started from the nearest solved
# point, starting at the base design's 300 m^2 (solved from the heuristic start) and moving outwards.
# The figure of merit is the study's objective, the propellant m_p. The dry mass is a fixed vehicle parameter
# here (no vehicle sizing is coupled to the ascent yet), so a payload figure of merit,
#   figure_of_merit: {payload: {mass: rocket.m, minus: m_dry}}
# would be m0 - m_p - m_dry: the same curve, shifted and mirrored.
extends: ssto_ascent.yaml
study: trade_sref
description: SSTO ascent, minimum propellant against the wing reference area S_ref

trade:
  grid:
    S_ref: {from: 250 m**2, to: 400 m**2, points: 7}
  strategy: heuristic
  warm_start: true

outputs:
  dir: results/trade_sref
  recorder: false
