# The paper's case (ssto_ascent.yaml) with small budgets: every stage of the study in a few minutes.
# `make run` runs this one (on two local processes). At this AIDEA budget (a quarter of the paper's) a run
# may end away from the feasible band; with seed 1 its cluster certifies, as the random start of seed 1000
# does, through the NLP and its IPOPT fallback. About 2 minutes on two cores.
extends: ssto_ascent.yaml
study: ssto_ascent_quick
description: SSTO ascent, small budgets (heuristic, one AIDEA run, one random start)
aidea:
  runs: 1
  max_evals: 30000
  n_c: 1
random:
  runs: 1
outputs:
  dir: results/ssto_ascent_quick
