"""A trade point of a minimum-m0 study warm-starts from its neighbour's m0, not from the study's initial mass."""
import os

import numpy as np

from mdo.study import results as R
from mdo.study.schema import load
from mdo.study.trade import PointTask, _warm_guesses, point_study

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_warm_start_keeps_the_neighbours_free_initial_mass(tmp_path):
    path = tmp_path / "trade_m0.yaml"
    path.write_text(f"extends: {os.path.join(ROOT, 'studies', 'ssto_codesign_m0.yaml')}\nstudy: trade_m0\n"
                    "trade:\n  grid:\n    Isp: {from: 440 s, to: 460 s, points: 2}\n  strategy: heuristic\n")
    study = load(str(path))
    point = point_study(study, study.trade, (460.0,), "p02")
    first = next(iter(point.phases))
    names = [s.name for s in point.phases[first].states] if isinstance(point.phases[first].states, list) \
        else list(point.phases[first].states)
    nseg = point.phases[first].segments
    guess = {"initial": dict(point.initial), "parameters": {},
             "phases": {pn: {"states": {s: np.full(ph.segments, 1.0) for s in names},
                             "controls": {}, "t_duration": np.ones(ph.segments)}
                        for pn, ph in point.phases.items()}}
    guess["phases"][first]["states"]["m"] = np.full(nseg, 2.0e5)  # the neighbour flew from m0 = 200 t
    d = tmp_path / "out" / "points" / "p01"
    (d / "solutions").mkdir(parents=True)
    R.write_json(str(d / "summary.json"), {"certified": True, "best": {"id": "s1"}})
    R.write_json(str(d / "solutions" / "s1.json"), {"solution": guess})
    task = PointTask(str(path), "p02", 1, (460.0,), 1, ("p01",), 0, str(tmp_path / "out"))
    [(anc, g)] = _warm_guesses(task, point)
    assert anc == "p01"
    assert g["initial"]["m"] == 2.0e5  # the study's initial.m is 247 t
    assert g["phases"][first]["states"]["m"][0] == 2.0e5
    assert g["phases"][first]["states"]["r"][0] == point.initial["r"]  # the fixed initial states are the point's
