# The paper's case as the paper ran it, in two readings that differ from ssto_ascent.yaml:
# - the phase-1 speed bound v <= 1000 m/s holds at the segment initial states only (their bounds), not along
#   the whole flown path. This lets the vehicle pass 1000 m/s inside a segment, which the paper's 189 t needs.
# - the mass bound: the paper gives no dry mass, but its Table II lists feasible solutions that burn up to
#   242 080 kg of the 247 t, so its bound was at most 4.92 t. This study uses 4.9 t (the optimum, at 188.7 t
#   of propellant, does not touch it); ssto_ascent.yaml uses the vehicle model's 50.1 t, which leaves a
#   feasible band only 0.3 % wide above the optimum's propellant mass.
extends: ssto_ascent.yaml
study: ssto_ascent_paper
description: SSTO ascent as the paper ran it (phase-1 speed bound at segment initial states, dry mass <= 4.92 t)
constants:
  m_dry: 4.9 t
phases:
  airbreathing:
    path_constraints:
      v: null
outputs:
  dir: results/ssto_ascent_paper
certification:
  # the refinement checks every state bound along the flown path; this reading holds the phase-1 speed bound
  # at the segment initial states only, so that one is not checked between them
  bounds_at_segment_starts_only: [airbreathing.v]
