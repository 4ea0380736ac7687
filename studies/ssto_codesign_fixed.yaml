# The co-design study (ssto_codesign.yaml) with the vehicle held at its start design (S_ref 300 m^2,
# F_vac 4 MN, engine scale 1): the same model, objective and constraints, the trajectory alone optimised.
# Its optimum is the reference the co-design optimum's payload is compared with.
extends: ssto_codesign.yaml
study: ssto_codesign_fixed
description: SSTO ascent at the co-design study's start vehicle, maximum payload at m0 = 247 t

vehicle:
  design_variables: null

outputs:
  dir: results/ssto_codesign_fixed
