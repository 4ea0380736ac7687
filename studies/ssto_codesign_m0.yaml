# Co-design the other way round: the vehicle of ssto_codesign.yaml (wing area, rocket thrust, air-breathing
# engine scale as design variables) and the ascent, with the initial mass m0 free and minimised for a required
# payload. The payload, final mass minus the design's dry mass, is a constraint; m0 is a design variable of the
# problem in both transcriptions (the first segment's initial mass in multiple shooting, the first phase's
# initial state in single shooting), starting at the study's initial m (247 t).
# Its dual is ssto_codesign.yaml: maximising the payload at m0 fixed to this study's optimum gives back the
# required payload.
extends: ssto_codesign.yaml
study: ssto_codesign_m0
description: SSTO ascent and vehicle sizing together, minimum m0 for a 1 t payload

objective:
  label: m0
  payload: {mass: rocket.m, minus: m_dry, lower: null, equals: 1 t, ref: 1 t}
  initial_mass: {state: m, lower: 150 t, upper: 260 t, ref: 10 t}
  ref: 10 t

outputs:
  dir: results/ssto_codesign_m0
