# A fast trade study for the tests: the brachistochrone of brachistochrone.yaml re-optimised at three values of
# gravity. The minimum time scales as 1/sqrt(g): t*(g) = 1.8016 s * sqrt(9.80665 m/s**2 / g).
extends: brachistochrone.yaml
study: trade_brachistochrone
description: brachistochrone minimum time against gravity
trade:
  grid:
    g: {from: 6 m/s**2, to: 14 m/s**2, points: 3}
  strategy: heuristic
  warm_start: true
outputs:
  dir: results/trade_brachistochrone
  recorder: false
