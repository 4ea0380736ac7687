# The paper's case (ssto_ascent.yaml) with small budgets: every stage of the study in a few minutes.
# `make run` runs this one.
extends: ssto_ascent.yaml
study: ssto_ascent_quick
description: SSTO ascent, small budgets (heuristic, 2 AIDEA runs, 3 random starts)
aidea:
  runs: 2
  max_evals: 20000
  n_c: 2
random:
  runs: 3
outputs:
  dir: results/ssto_ascent_quick
