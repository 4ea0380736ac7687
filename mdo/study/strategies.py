"""Where first guesses come from: the heuristic control laws, an AIDEA run, or a uniform random point.

Each strategy returns `FirstGuesses`: the guesses (the guess dict of mdo.transcription.guess), what each one
is (a label and, for AIDEA, its cluster), and the model evaluations and wall time the strategy spent.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np
import openmdao.api as om

from mdo.propagation.adaptive import Event
from mdo.study.build import build_problem, build_trajectory, set_initial_state
from mdo.study.spec import Study
from mdo.transcription.guess import get_guess
from mdo.transcription.heuristic import PhaseLaw, heuristic_guess

_log = logging.getLogger(__name__)


@dataclass
class FirstGuesses:
    strategy: str
    guesses: list[dict]
    labels: list[str]
    evals: int
    wall_s: float
    info: dict = field(default_factory=dict)


def heuristic_laws(study: Study) -> dict[str, PhaseLaw]:
    laws = {}
    for pn, law in study.heuristic.laws.items():
        events = []
        for var, op, value in law.stop_when:
            sign = 1.0 if op == ">=" else -1.0
            events.append(Event(f"{var} {op} {value:g}", lambda t, x, v, _n=var, _b=value: v[_n] - _b, sign))
        laws[pn] = PhaseLaw(dict(law.controls), max_duration=law.max_duration, events=events)
    return laws


def heuristic(study: Study) -> FirstGuesses:
    t0 = time.perf_counter()
    prob, traj = build_problem(study, "multiple", driver=False)
    params = {p: np.atleast_1d(v) for p, (v, _) in study.parameters.items()}
    hr = heuristic_guess(traj, heuristic_laws(study), dict(study.initial), parameters=params)
    return FirstGuesses("heuristic", [hr.guess], ["heuristic"], int(hr.nfev), time.perf_counter() - t0,
                        {"phases": [{"phase": p["phase"], "duration_s": p["duration"], "event": p["event"]}
                                    for p in hr.phases]})


def _design_vars(prob):
    """[(name, meta, lower, upper)] of the problem's design variables in model units (the bounds of a
    system's get_design_vars are in model units; the driver's own copy is the scaled one)."""
    out = []
    for name, meta in prob.model.get_design_vars(recurse=True, use_prom_ivc=True).items():
        lo, hi = (np.broadcast_to(np.asarray(meta[k], dtype=float), (meta["size"],)) for k in ("lower", "upper"))
        out.append((name, meta, lo, hi))
    return out


def study_initial(study: Study, guess: dict) -> dict:
    """The single-shooting initial state of a guess: the study's, except a free initial mass (a minimum-m0
    objective), which is the guess's own design variable (`free_initial`, recorded at the guess's point)."""
    init = dict(study.initial)
    init.update(guess.get("free_initial") or {})
    return init


def _guess_at(prob, traj, study: Study) -> dict:
    g = get_guess(prob, traj)
    g["initial"] = study_initial(study, g)
    return g


def random_point(study: Study, seed: int) -> FirstGuesses:
    """A uniform random point in the single-shooting design space (controls and segment durations)."""
    t0 = time.perf_counter()
    prob, traj = build_problem(study, "single", driver=False)
    rng = np.random.default_rng(seed)
    for name, meta, lo, hi in _design_vars(prob):
        val = lo + rng.random(lo.shape) * (hi - lo)
        idx = meta.get("indices")
        prob.set_val(name, val, indices=None if idx is None else idx.flat())
    return FirstGuesses("random", [_guess_at(prob, traj, study)], [f"random seed {seed}"], 0,
                        time.perf_counter() - t0, {"seed": seed})


def aidea_problem(study: Study, driver):
    """AIDEA's problem: the study's single-shooting Trajectory with its state bounds as constraints
    (Trajectory.bound_states; why: docs/paper-choices.md, the penalty of eq. 5), `driver` as its driver,
    set up, the study's initial state set. Returns (problem, trajectory)."""
    traj = build_trajectory(study, "single")
    traj.bound_states(study.certification.bounds_at_segment_starts_only)
    prob = om.Problem(model=traj, reports=False)
    prob.driver = driver
    prob.setup()
    set_initial_state(prob, traj, study)
    return prob, traj


def aidea_run(study: Study, seed: int, progress: bool = True) -> FirstGuesses:
    """One AIDEA run on the single-shooting penalty problem; the best point of each of the first N_C clusters."""
    from mdo.optimize.driver import AIDEADriver

    a = study.aidea
    t0 = time.perf_counter()
    drv = AIDEADriver(preset=a.preset, max_evals=a.max_evals, seed=seed, penalty_weight=a.penalty_weight,
                      aidea_options=dict(a.options), progress=progress)
    if a.continuity_weight is not None and "continuity_weight" in drv.options:
        drv.options["continuity_weight"] = a.continuity_weight
    prob, traj = aidea_problem(study, drv)
    prob.run_driver()
    res = drv.aidea_result
    guesses, labels, clusters = [], [], []
    for c, g in drv.cluster_guesses(traj, a.n_c):
        g["initial"] = study_initial(study, g)
        guesses.append(g)
        labels.append(f"cluster {c['rank']}")
        clusters.append({"rank": int(c["rank"]), "fitness": float(c["fun"]), "size": int(c["size"])})
    info = {"seed": seed, "best_fitness": float(res.fun), "clusters": clusters,
            "history": {"nfev": [int(h["nfev"]) for h in res.history],
                        "best": [float(h["best_ever"]) for h in res.history]},
            "n_local_searches": int(res.n_local_searches), "n_global_restarts": int(res.n_global_restarts),
            "message": res.message}
    prob.cleanup()
    return FirstGuesses("aidea", guesses, labels, int(res.nfev), time.perf_counter() - t0, info)
