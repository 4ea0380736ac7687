"""The study's NLP polish (`nlp.polish: ipopt`, mdo.study.pipeline): a solution SLSQP converged is solved again by
IPOPT, from it, at `nlp.polish_tol`. SLSQP's test is on the change of the objective between steps, so it can
stop where the constraints are met only to its tol and the point is not yet stationary; IPOPT's tests are on
the optimality conditions themselves."""
from __future__ import annotations

import pytest

from mdo.study import pipeline, strategies
from test_nlp_fallback import CYCLOID_TIME, _study, _with_nlp, needs_ipopt


def test_the_polish_keys_read_and_default_to_none(tmp_path):
    st = _study(tmp_path)
    assert (st.nlp.polish, st.nlp.polish_tol) == ("none", 1e-6)
    st = _study(tmp_path, "nlp: {polish: ipopt, polish_tol: 1e-8}\n")
    assert (st.nlp.polish, st.nlp.polish_tol) == ("ipopt", 1e-8)


@needs_ipopt
def test_a_converged_slsqp_solution_is_polished_by_ipopt(tmp_path):
    study = _study(tmp_path)
    guess = strategies.heuristic(study).guesses[0]
    plain = pipeline.solve_guess(study, guess, label="plain")
    polished = pipeline.solve_guess(_with_nlp(study, polish="ipopt", polish_tol=1e-10), guess, label="polished")
    assert plain["certified"] and polished["certified"]
    assert polished["driver"] == "ipopt polish"
    drivers = [(r["driver"], r["nlp_success"]) for r in polished["rounds"]]
    assert drivers[:2] == [("SLSQP", True), ("ipopt polish", True)]
    # the SLSQP solve is the same as without the polish, and the polish's evaluations are counted too
    assert polished["rounds"][0]["model_evals"] == plain["rounds"][0]["model_evals"]
    assert polished["model_evals"] == sum(r["model_evals"] for r in polished["rounds"]) > plain["model_evals"]
    # the cycloid's minimum time, to the grid's accuracy, and at least as close as SLSQP's
    assert polished["objective_refined"] == pytest.approx(CYCLOID_TIME, abs=1e-4)
    assert abs(polished["objective_nlp"] - CYCLOID_TIME) <= abs(plain["objective_nlp"] - CYCLOID_TIME) + 1e-9


def _unconverged_polish(tmp_path, iterations):
    """SLSQP's solve of the brachistochrone alone, and with a polish at an unreachable tolerance capped at this many
    IPOPT iterations (so it does not converge)."""
    study = _study(tmp_path)
    guess = strategies.heuristic(study).guesses[0]
    plain = pipeline.solve_guess(study, guess, label="plain")
    short = _with_nlp(study, polish="ipopt", polish_tol=1e-14, fallback_maxiter=iterations)
    out = pipeline.solve_guess(short, guess, label="short")
    assert [(r["driver"], r["nlp_success"]) for r in out["rounds"]][:2] == [("SLSQP", True), ("ipopt polish", False)]
    return plain, out


@needs_ipopt
def test_a_polish_that_fails_leaves_slsqps_solution(tmp_path):
    # one IPOPT iteration: the polish does not converge, and its point is no better
    plain, out = _unconverged_polish(tmp_path, 1)
    assert out["driver"] == "SLSQP" and out["certified"]
    assert out["objective_nlp"] == plain["objective_nlp"]


@needs_ipopt
def test_a_polish_stopped_short_at_a_better_certified_point_is_kept(tmp_path):
    """IPOPT's tolerance is far tighter than SLSQP's: a polish can improve the solution and still stop short of
    it. The certification decides, with the refined objective."""
    plain, out = _unconverged_polish(tmp_path, 100)  # IPOPT runs to its iteration limit
    assert out["driver"] == "ipopt polish" and out["certified"]
    assert "Maximum number of iterations" in out["polish_stopped"]
    assert out["objective_refined"] < plain["objective_refined"]
    assert out["objective_refined"] == pytest.approx(CYCLOID_TIME, abs=1e-4)
