"""The study's NLP fallback (`nlp.fallback: ipopt`, mdo.study.pipeline): an NLP SLSQP does not converge is
solved again by IPOPT from the same start.

The far start is built like the ascent's far-from-feasible first guesses: the small brachistochrone study with a
validity check (y >= 0) and a start that leaves the model's domain in its first segment, so that the later
segments are stopped at their first step (their end states do not move with their controls). SLSQP stalls
there; with the fallback the same start is certified. A start SLSQP converges gives the same bits with or
without the fallback.
"""
from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from mdo.study import StudyError, load, pipeline, strategies
from mdo.study.build import build_problem
from mdo.transcription.guess import set_guess, single_to_multiple

BRACH = Path(__file__).resolve().parent / "studies" / "brachistochrone.yaml"
CYCLOID_TIME = 1.8016  # the minimum time (tests/test_brachistochrone.py root-finds the cycloid)

needs_ipopt = pytest.mark.skipif(importlib.util.find_spec("cyipopt") is None,
                                 reason="the ipopt extra (cyipopt) is not installed")


def _study(tmp_path, nlp: str = ""):
    path = tmp_path / "study.yaml"
    path.write_text(f"extends: {BRACH}\nphases:\n  p0:\n    validity:\n      y: {{lower: 0 m}}\n" + nlp)
    return load(path)


def _with_nlp(study, **nlp):
    """The study with these nlp keys replaced."""
    return dataclasses.replace(study, nlp=dataclasses.replace(study.nlp, **nlp))


def _far_start(study):
    """Every control node at 3.1 rad (the bead thrown upwards), every segment 2 s long: the first segment leaves
    the domain (y < 0) part-way, the other three at their first step."""
    g = strategies.random_point(study, 0).guesses[0]
    d = g["phases"]["p0"]
    d["controls"]["theta"] = np.full(np.shape(d["controls"]["theta"]), 3.1)
    d["t_duration"] = np.full(np.shape(d["t_duration"]), 2.0)
    return g


def _flown(study, guess):
    prob, traj = build_problem(study, "multiple", driver=False)
    set_guess(prob, traj, single_to_multiple(traj, guess))
    prob.run_model()
    return 1.0 - prob.get_val("p0.propagate.t_unflown") / prob.get_val("p0.design.t_duration")


def test_the_fallback_key_reads_and_defaults_to_none(tmp_path):
    assert _study(tmp_path).nlp.fallback == "none"
    st = _study(tmp_path, "nlp: {fallback: ipopt, fallback_maxiter: 50, fallback_tol: 1e-4}\n")
    assert (st.nlp.fallback, st.nlp.fallback_maxiter, st.nlp.fallback_tol) == ("ipopt", 50, 1e-4)
    assert pipeline.fallback_available(st) == (importlib.util.find_spec("cyipopt") is not None)
    if pipeline.fallback_available(st):
        drv = pipeline.fallback_driver(st, mu_strategy="monotone")
        assert (drv.options["max_iter"], drv.options["tol"], drv.options["mu_strategy"]) == (50, 1e-4, "monotone")
    assert pipeline.fallback_driver(_study(tmp_path)) is None


@pytest.mark.parametrize("nlp, key, phrase", [
    ("nlp: {fallback: ipot}\n", "nlp.fallback", "did you mean 'ipopt'?"),
    ("nlp: {fallback: SLSQP}\n", "nlp.fallback", "one of none, ipopt expected"),
    ("nlp: {fallback_maxiter: 0}\n", "nlp.fallback_maxiter", "an integer >= 1 expected"),
    ("nlp: {fallback_tol: 0}\n", "nlp.fallback_tol", "> 0"),
    ("nlp: {polish: ipot}\n", "nlp.polish", "did you mean 'ipopt'?"),
    ("nlp: {polish_tol: 0}\n", "nlp.polish_tol", "> 0"),
])
def test_bad_fallback_and_polish_keys_name_the_key(tmp_path, nlp, key, phrase):
    with pytest.raises(StudyError) as info:
        _study(tmp_path, nlp)
    assert info.value.key == key, str(info.value)
    assert phrase in str(info.value)


@needs_ipopt
def test_a_far_start_slsqp_does_not_converge_is_certified_by_the_fallback(tmp_path):
    study = _study(tmp_path)
    guess = _far_start(study)
    flown = _flown(study, guess)
    assert 0.0 < flown[0] < 1.0 and np.all(flown[1:] == 0.0), flown  # the start is the mechanism described

    before = pipeline.solve_guess(_with_nlp(study, fallback="none"), guess, label="far")
    assert not before["certified"]
    assert [(r["driver"], r["nlp_success"]) for r in before["rounds"]] == [("SLSQP", False)]

    after = pipeline.solve_guess(_with_nlp(study, fallback="ipopt"), guess, label="far")
    assert after["certified"], after["reasons"]
    assert after["driver"] == "ipopt"
    drivers = [(r["driver"], r["nlp_success"]) for r in after["rounds"]]
    assert drivers[0] == ("SLSQP", False) and ("ipopt", True) in drivers[1:]
    # the first solve is the same SLSQP solve as without the fallback, and its evaluations are counted too
    assert after["rounds"][0]["model_evals"] == before["rounds"][0]["model_evals"]
    assert after["model_evals"] == sum(r["model_evals"] for r in after["rounds"])
    # certified: the re-propagated end point within the study's 1 mm, and no time below the cycloid's minimum
    assert abs(after["final_errors"]["p0.final:x"]) <= 1e-3 and abs(after["final_errors"]["p0.final:y"]) <= 1e-3
    assert after["objective_refined"] >= CYCLOID_TIME - 1e-4


@needs_ipopt
def test_a_start_slsqp_converges_gives_the_same_bits_with_the_fallback(tmp_path):
    study = _study(tmp_path)
    guess = strategies.heuristic(study).guesses[0]
    a = pipeline.solve_guess(_with_nlp(study, fallback="none"), guess, label="near")
    b = pipeline.solve_guess(_with_nlp(study, fallback="ipopt"), guess, label="near")
    assert a["certified"] and b["certified"]
    assert a["objective_refined"] == pytest.approx(CYCLOID_TIME, abs=1e-4)
    assert b["objective_refined"] == a["objective_refined"] and b["model_evals"] == a["model_evals"]
    assert {r["driver"] for r in b["rounds"]} == {"SLSQP"}


@needs_ipopt
@pytest.mark.slow
def test_a_far_aidea_cluster_of_the_ascent_is_certified_by_the_fallback():
    """An AIDEA cluster's best point of studies/ssto_ascent.yaml (a full run, strict reading: penalised fitness far
    above the near-feasible ones) on which SLSQP ends at its iteration limit with a final-mass violation of 4.7 t
    (the mass sits at the propellant-depletion floor): the fallback certifies it, near the heuristic's 196.26 t."""
    import json

    repo = Path(__file__).resolve().parents[1]
    study = load(repo / "studies" / "ssto_ascent.yaml")
    assert study.nlp.fallback == "ipopt"
    guess = json.loads((Path(__file__).resolve().parent / "studies" / "ssto_ascent_far_guess.json").read_text())
    r = pipeline.solve_guess(study, guess, label="far")
    assert r["rounds"][0]["driver"] == "SLSQP" and not r["rounds"][0]["nlp_success"]
    assert r["certified"], r["reasons"]
    assert r["objective_refined"] == pytest.approx(196264.4, rel=5e-3)
