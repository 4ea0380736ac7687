# The paper's case (ssto_ascent.yaml) with small budgets: every stage of the study in a few minutes.
# `make run` runs this one (on two local processes). At this AIDEA budget the search has not yet found
# the feasible region on most seeds; the paper's budget (ssto_ascent.yaml, 1.2e5 evaluations) does.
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
