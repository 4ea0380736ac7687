# The tutorial's study with one more constraint: the bead never slides backwards (v >= 0 along the path).
# Without it, some starts converge to a slower, certified trajectory that climbs, stops and falls back.
extends: brachistochrone.yaml
study: brachistochrone_forward
description: brachistochrone, minimum time, v >= 0 along the path
phases:
  descent:
    path_constraints:
      v: {lower: 0 m/s, ref: 10 m/s}
outputs:
  dir: results/brachistochrone_forward
