"""First-guess strategies on the paper's ascent study: where their points lie."""
from pathlib import Path

import numpy as np

from mdo.study.schema import load
from mdo.study.strategies import random_point

REPO = Path(__file__).resolve().parents[1]


def test_random_points_fill_the_studys_box_in_model_units():
    """A random start is uniform in the bounds the study writes (Table I: alpha in [0, 40] deg and durations
    in [10, 200] s in phase 1, [0, 60] deg and [50, 500] s in phase 2), not in the driver's scaled ones."""
    study = load(REPO / "studies" / "ssto_ascent.yaml")
    box = {"airbreathing": (np.radians(40.0), (0.8, 1.0), (10.0, 200.0)),
           "rocket": (np.radians(60.0), (0.4, 1.0), (50.0, 500.0))}
    seen = {pn: {"alpha": [], "throttle": [], "t": []} for pn in box}
    for seed in range(12):
        g = random_point(study, seed).guesses[0]
        for pn, ph in g["phases"].items():
            seen[pn]["alpha"].append(np.ravel(ph["controls"]["alpha"]))
            seen[pn]["throttle"].append(np.ravel(ph["controls"]["throttle"]))
            seen[pn]["t"].append(np.ravel(ph["t_duration"]))
    for pn, (a_max, (tau_lo, tau_hi), (t_lo, t_hi)) in box.items():
        a, tau, t = (np.concatenate(seen[pn][k]) for k in ("alpha", "throttle", "t"))
        assert a.min() >= 0.0 and a.max() <= a_max and a.max() > 0.8 * a_max, pn
        assert tau.min() >= tau_lo and tau.max() <= tau_hi, pn
        assert t.min() >= t_lo and t.max() <= t_hi and t.max() - t.min() > 0.6 * (t_hi - t_lo), pn
