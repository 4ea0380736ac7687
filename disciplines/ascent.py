"""The paper's ascent case (Table I) for Python scripts, tests and benchmarks: a thin layer over
studies/ssto_ascent.yaml (the strict reading of the phase-1 speed bound) and studies/ssto_ascent_paper.yaml
(the paper's reading), which describe the case once.

`study()` gives the typed study, with the grid or driver settings a script wants changed; `build_problem`
the set-up Problem and Trajectory; `solve` one NLP solve from the heuristic start (or a guess) with its
refinement; `solve_certified` the study pipeline's solve-refine-certify rounds.
"""
from __future__ import annotations

import copy
import functools
import time
from pathlib import Path

import numpy as np

from mdo.study import build as B
from mdo.study import pipeline, strategies
from mdo.study.schema import load
from mdo.study.spec import Study
from mdo.transcription.heuristic import heuristic_guess

DEG = np.pi / 180.0
STUDIES = Path(__file__).resolve().parents[1] / "studies"
#: The certification of the transcription's acceptance: final-condition errors and the largest relative
#: bound violation along the flown path.
FINAL_TOLERANCES = {"final:h": 50.0, "final:v": 0.5, "final:gamma": 0.01 * DEG}
MAX_VIOLATION = 1e-3


@functools.lru_cache(maxsize=2)
def _loaded(strict: bool) -> Study:
    return load(str(STUDIES / ("ssto_ascent.yaml" if strict else "ssto_ascent_paper.yaml")))


def __getattr__(name):
    # the case's numbers, read from the study (not written twice)
    st = _loaded(True)
    if name == "INITIAL":
        return dict(st.initial)
    if name == "M0":
        return st.initial["m"]
    if name == "M_DRY":
        return st.parameters["m_dry"][0]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def study(strict_phase1_speed=True, steps=None, num_path_points=None, method=None, control_interp=None,
          speed_enforce=None, altitude_enforce=None, bounds_as_constraints=None, maxiter=None, tol=None,
          fd_in_compute=False, fallback=None) -> Study:
    """The ascent study (a copy), with these settings changed where given: per phase steps and path points,
    the RK method and control interpolation of both phases, how the phase-1 speed and altitude path
    constraints are enforced ('points' | 'intervals'), bounds_as_constraints, the NLP's maxiter, tol and
    fallback ('none' | 'ipopt'), and the phases' fd_in_compute option."""
    st = copy.deepcopy(_loaded(bool(strict_phase1_speed)))
    for i, ph in enumerate(st.phases.values()):
        if steps is not None:
            ph.steps_per_segment = int(steps[i])
        if num_path_points is not None:
            ph.path_points = int(num_path_points[i])
        ph.method = method or ph.method
        ph.control_interp = control_interp or ph.control_interp
    for pc in st.phases["airbreathing"].path_constraints:
        enforce = {"v": speed_enforce, "h": altitude_enforce}.get(pc.name)
        pc.enforce = enforce or pc.enforce
    if bounds_as_constraints is not None:
        st.bounds_as_constraints = bool(bounds_as_constraints)
    st.nlp.maxiter = st.nlp.maxiter if maxiter is None else int(maxiter)
    st.nlp.tol = st.nlp.tol if tol is None else float(tol)
    st.nlp.fallback = st.nlp.fallback if fallback is None else str(fallback)
    if fd_in_compute:
        st.extra["phase_options"] = {"fd_in_compute": True}
    return st


def build_problem(transcription="multiple", driver=True, **kw):
    """(Problem, Trajectory) of the ascent, set up; the study's SLSQP driver in multiple shooting."""
    st = study(**kw)
    prob, traj = B.build_problem(st, transcription, driver=driver)
    traj.study = st  # what solve() refines and certifies against
    return prob, traj


def heuristic_laws(alpha=None, study_=None):
    """The study's heuristic control laws (phase 1 alpha 5 deg, throttle 1; phase 2 alpha 20 deg, throttle 1,
    until v = v_f); alpha: the two phases' angles of attack (rad) instead."""
    laws = strategies.heuristic_laws(study_ or _loaded(True))
    if alpha is not None:
        for law, a in zip(laws.values(), alpha):
            law.controls["alpha"] = float(a)
    return laws


def _heuristic_start(st, traj, laws):
    params = {p: np.atleast_1d(v) for p, (v, _) in st.parameters.items()}
    return heuristic_guess(traj, laws or heuristic_laws(study_=st), dict(st.initial), parameters=params).guess


def solve(prob, traj, guess=None, refine_method="DOP853", laws=None):
    """One NLP solve from the heuristic start (from `laws`, default heuristic_laws(), unless a guess is
    given), then the refinement. Returns a dict of the figures."""
    st = getattr(traj, "study", None) or study()
    st.certification.method = refine_method
    t0 = time.perf_counter()
    if guess is None:
        guess = _heuristic_start(st, traj, laws)
    guess = traj.transcription.complete_guess(traj, guess)
    t_h = time.perf_counter() - t0
    r = pipeline.solve_round(st, prob, traj, guess)
    return {"m_p_nlp": r["objective_nlp"], "m_p_refined": r["objective_refined"], "success": r["success"],
            "model_evals": r["model_evals"], "deriv_evals": r["deriv_evals"], "wall_s": t_h + r["nlp_s"],
            "heuristic_s": t_h, "report": r["_report"], "solution": r["solution"]}


def solve_certified(laws=None, steps=(20, 15), max_rounds=3, growth=1.5, final_tolerances=None,
                    max_violation=MAX_VIOLATION, **build_kw):
    """The study pipeline's rounds (NLP, refinement, certification; the grid grown by `growth` until
    certified, a non-converged NLP ending them) from the heuristic start. Returns the last round's figures
    with 'rounds': [(steps, reasons not certified)], 'round_evals' (model evaluations of each round),
    'certified' and 'model_evals' (all rounds)."""
    st = study(steps=steps, **build_kw)
    c = st.certification
    c.final_tolerances = dict(FINAL_TOLERANCES if final_tolerances is None else final_tolerances)
    c.max_violation, c.max_rounds, c.growth = max_violation, max_rounds, growth
    traj = B.build_trajectory(st, "multiple")
    r = pipeline.solve_guess(st, _heuristic_start(st, traj, laws))
    return dict(r, rounds=[(tuple(x["steps"]), x["reasons"]) for x in r["rounds"]],
                round_evals=[x["model_evals"] for x in r["rounds"]], m_p_nlp=r["objective_nlp"],
                m_p_refined=r["objective_refined"], report=r["_report"])
