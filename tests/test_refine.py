"""Refinement: adaptive re-propagation reports defects, final-condition errors and bound violations."""
import numpy as np
import pytest

from mdo.transcription.guess import single_to_multiple
from mdo.transcription.refine import certify, refine
from brachistochrone_ode import brachistochrone, initial_guess


def _guess(traj, seed=21):
    return single_to_multiple(traj, initial_guess(traj, seed, nseg=3))


def test_zero_defect_guess_refines_to_rk_accuracy_and_final_errors_match_the_chain():
    p, traj = brachistochrone("multiple", nseg=3, steps=40, driver=False)
    g = _guess(traj)
    for method in ("DOP853", "RK45"):
        rep = refine(traj, g, method=method)
        assert rep.method == method
        assert len(rep.defects) == 3 * 2
        assert rep.max_scaled_defect < 1e-6  # RK4 with 40 steps vs 1e-9 adaptive
        final_x = rep.final_state["p0"]["x"]
        err = [e for e in rep.final_errors if e[1] == "final:x"][0]
        assert err[4] == pytest.approx(final_x - 10.0, abs=1e-12)


def test_a_known_defect_is_reported():
    p, traj = brachistochrone("multiple", nseg=3, steps=40, driver=False)
    g = _guess(traj)
    g["phases"]["p0"]["states"]["v"][2] += 0.25
    rep = refine(traj, g)
    d = {(seg, s): val for _, seg, s, val, _ in rep.defects}
    assert d[(2, "v")] == pytest.approx(-0.25, abs=1e-6)
    assert abs(d[(1, "v")]) < 1e-6


def test_path_bound_violation_is_reported_with_its_size():
    p, traj = brachistochrone("multiple", nseg=3, steps=40, driver=False)
    g = _guess(traj)
    rep0 = refine(traj, g)
    xmax = max(np.max(g["phases"]["p0"]["states"]["x"]), rep0.final_state["p0"]["x"])
    traj.phases["p0"].spec.states[0].upper = xmax - 0.5  # x bound now cut by the flown path
    rep = refine(traj, g)
    v = [x for x in rep.violations if x[1] == "x" and x[2] == "upper"]
    assert v and v[0][5] >= 0.5 - 1e-6
    assert "violated" in rep.summary()


def test_a_diverging_segment_is_reported_not_raised():
    p, traj = brachistochrone("multiple", nseg=3, steps=40, driver=False)
    g = _guess(traj)
    g["phases"]["p0"]["states"]["v"][1] = np.nan  # an NLP iterate gone wrong
    rep = refine(traj, g)
    assert ("p0", 1, "own") in rep.failed
    assert "propagation failed" in rep.summary()
    # defects into and out of the failed segment are NaN, not numbers that look fine
    d = {(seg, st): val for _, seg, st, val, _ in rep.defects}
    assert np.isnan(d[(1, "v")]) and np.isfinite(d[(1, "x")])
    assert np.isnan([d[(2, st)] for st in "xyv"]).all()
    # the flown path starts segment 1 from segment 0's end and is unaffected
    assert not any(kind == "flown" for _, _, kind in rep.failed)
    assert np.isfinite(rep.final_state["p0"]["x"])


def test_certify_names_what_fails_against_the_tolerances():
    p, traj = brachistochrone("multiple", nseg=3, steps=40, driver=False)
    g = _guess(traj)
    rep = refine(traj, g)
    err_x = abs(rep.final_state["p0"]["x"] - 10.0)  # the chain ends where the random guess flew it
    assert err_x > 1e-3
    assert certify(rep, {"final:x": 1.01 * err_x}, 1e-3) == []
    assert certify(rep, {"p0.final:x": 1.01 * err_x}, 1e-3) == []  # the phase-qualified name
    (reason,) = certify(rep, {"final:x": 0.99 * err_x}, 1e-3)
    assert reason.startswith("p0.final:x")
    # a bound the flown path crosses by 0.5 m: certified only if that much is accepted
    xmax = max(np.max(g["phases"]["p0"]["states"]["x"]), rep.final_state["p0"]["x"])
    traj.phases["p0"].spec.states[0].upper = xmax - 0.5
    rep = refine(traj, g)
    rel = 0.5 / max(abs(xmax - 0.5), traj.phases["p0"].spec.states[0].ref)
    assert certify(rep, {}, 0.99 * rel) and "p0.x upper bound" in certify(rep, {}, 0.99 * rel)[0]
    assert certify(rep, {}, 1.01 * rel) == []
    # a failed propagation is never certified
    g["phases"]["p0"]["states"]["v"][1] = np.nan
    assert any("propagation failed" in r for r in certify(refine(traj, g), {}, np.inf))
