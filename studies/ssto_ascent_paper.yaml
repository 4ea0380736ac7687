# The paper's case with the paper's reading of the phase-1 speed bound: v <= 1000 m/s at the segment
# initial states only (their bounds), not along the whole flown path. This reading lets the vehicle
# pass 1000 m/s inside a segment, which is what the paper's 189 t needs.
extends: ssto_ascent.yaml
study: ssto_ascent_paper
description: SSTO ascent, the paper's reading of the phase-1 speed bound (segment initial states only)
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
