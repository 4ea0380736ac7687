"""The paper's ascent case (Table I) built from SpaceplaneODE: heuristic start,
exact mapping, batch evaluation, derivatives; the full solve is marked slow."""
import numpy as np
import pytest

from disciplines import ascent as A
from disciplines.constants import WGS84_A
from mdo.transcription.guess import set_guess, single_to_multiple
from mdo.transcription.heuristic import heuristic_guess

DEG = np.pi / 180


@pytest.fixture(scope="module")
def start():
    prob, traj = A.build_problem("multiple", maxiter=8)
    hr = heuristic_guess(traj, A.heuristic_laws(), A.INITIAL)
    return prob, traj, hr


def test_heuristic_phases_stop_at_the_first_event(start):
    prob, traj, hr = start
    ab, rk = hr.phases
    assert ab["event"] == "v > 1000"  # the phase-1 speed bound of Table I fires first
    assert ab["x_end"][3] == pytest.approx(1000.0, abs=1e-6)
    assert rk["event"] is not None
    g = hr.guess
    assert g["phases"]["airbreathing"]["states"]["r"][0] == A.INITIAL["r"]
    np.testing.assert_allclose(g["phases"]["airbreathing"]["controls"]["alpha"], 5 * DEG)
    np.testing.assert_allclose(g["phases"]["rocket"]["controls"]["alpha"], 20 * DEG)
    # Tsiolkovsky-free check of the bookkeeping: mass only falls, and phase 2 starts where phase 1 ended
    m = np.concatenate([g["phases"][p]["states"]["m"] for p in ("airbreathing", "rocket")])
    assert np.all(np.diff(m) < 0)
    assert g["phases"]["rocket"]["states"]["v"][0] == pytest.approx(ab["x_end"][3], rel=1e-9)


def test_mapping_closes_every_defect_and_objective_is_propellant(start):
    prob, traj, hr = start
    set_guess(prob, traj, single_to_multiple(traj, hr.guess))
    prob.run_model()
    for pn in traj.phases:
        for s in ("r", "v", "gamma", "m"):
            d = prob.get_val(f"{pn}.continuity.defects:{s}")
            assert np.max(np.abs(d)) <= 1e-9 * max(1.0, np.abs(prob.get_val(f"{pn}.design.states:{s}")).max())
    for s in ("r", "v", "m"):
        assert abs(prob.get_val(f"linkage.airbreathing__rocket:{s}")[0]) < 1e-6
    m_f = prob.get_val("rocket.propagate.x_final:m")[-1]
    assert prob.get_val("objective.J")[0] == pytest.approx(A.M0 - m_f, rel=1e-14)
    h = prob.get_val("rocket.ode.h")
    r = prob.get_val("rocket.propagate.path:states:r")
    np.testing.assert_allclose(h, r - WGS84_A, rtol=0, atol=50.0)  # near-equatorial: h ~ r - a


def _infeasibility(prob):
    worst = 0.0
    for k, v in prob.driver.get_constraint_values(driver_scaling=False).items():
        m = prob.driver._cons[k]
        if m["equals"] is not None:
            worst = max(worst, np.max(np.abs(v - m["equals"]) * m["total_scaler"]))
    return worst


def test_a_few_slsqp_iterations_reduce_the_infeasibility(start):
    prob, traj, hr = start
    set_guess(prob, traj, single_to_multiple(traj, hr.guess))
    prob.run_model()
    before = _infeasibility(prob)
    prob.run_driver()
    assert np.isfinite(prob.get_val("objective.J")[0])
    assert _infeasibility(prob) < 0.5 * before


def test_a_few_slsqp_iterations_from_a_perturbed_start(start):
    """The fast version of the slow perturbed-start solve: the start and the first iterations."""
    prob, traj, _ = start
    hr = heuristic_guess(traj, A.heuristic_laws(alpha=(4.8 * DEG, 20.5 * DEG)), A.INITIAL)
    np.testing.assert_allclose(hr.guess["phases"]["rocket"]["controls"]["alpha"], 20.5 * DEG)
    set_guess(prob, traj, single_to_multiple(traj, hr.guess))
    prob.run_model()
    # the heuristic stops phase 1 on v = 1000 m/s (adaptive; the RK4 re-propagation lands within
    # 0.1 m/s) with the speed still rising: the last interval's maximum is its end value; and no
    # interval maximum is below its end points
    vmax = prob.get_val("airbreathing.propagate.path_max:v").reshape(2, -1)
    vp = prob.get_val("airbreathing.propagate.path:states:v").reshape(2, -1)
    assert vp[-1, -1] == pytest.approx(1000.0, abs=0.1)
    assert vmax[-1, -1] == pytest.approx(vp[-1, -1], rel=1e-12)
    assert np.all(vmax >= np.maximum(vp[:, :-1], vp[:, 1:]) - 1e-9)
    before = _infeasibility(prob)
    prob.run_driver()
    assert _infeasibility(prob) < 0.5 * before


def test_single_shooting_batch_equals_run_model_and_never_raises():
    prob, traj = A.build_problem("single", steps=(4, 3), num_path_points=(3, 4), method="bs3")
    hr = heuristic_guess(traj, A.heuristic_laws(), A.INITIAL)
    set_guess(prob, traj, hr.guess)
    prob.run_model()
    dv = {k: np.tile(np.asarray(v).ravel(), (3, 1))
          for k, v in prob.driver.get_design_var_values(driver_scaling=False).items()}
    dv["rocket.design.controls:alpha"][1] = 1.0  # a wild pitch
    dv["rocket.design.t_duration"][2] = [5e3, 5e3, 5e3, 5e3]  # flies far beyond the model's range
    res = traj.evaluate_design_batch(dv)
    cons = prob.driver.get_constraint_values(driver_scaling=False)
    for k, v in cons.items():
        np.testing.assert_allclose(res[k][0], np.ravel(v), rtol=1e-11, atol=1e-9)
    assert np.isclose(res["objective.J"][0, 0], prob.get_val("objective.J")[0], rtol=1e-13)
    pen = traj.penalty(dv)
    assert np.all(np.isfinite(pen))


def _fd_totals(prob, rel):
    """OpenMDAO central differences of the whole model, each design variable stepped by rel times
    its ref (its natural scale: a step relative to |value| would be 64 m for the radius)."""
    by_ref = {}
    for name, meta in prob.driver._designvars.items():
        ref = float(np.max(1.0 / np.atleast_1d(meta["total_scaler"])))
        by_ref.setdefault(ref, []).append(name)
    ana, fd = {}, {}
    for ref, wrt in by_ref.items():
        data = prob.check_totals(wrt=wrt, method="fd", form="central", step=rel * ref, step_calc="abs",
                                 out_stream=None, driver_scaling=True)
        for key, d in data.items():
            ana[key] = d["J_fwd"] if "J_fwd" in d else d["J_rev"]
            fd[key] = d["J_fd"]
    return ana, fd


def _worst(a, b):
    return max(np.abs(a[k] - b[k]).max() / max(np.abs(b[k]).max(), 1.0) for k in b)


def test_check_totals_on_a_coarse_ascent():
    prob, traj = A.build_problem("multiple", steps=(4, 3), num_path_points=(3, 4), method="bs3")
    hr = heuristic_guess(traj, A.heuristic_laws(), A.INITIAL)
    g = single_to_multiple(traj, hr.guess)
    set_guess(prob, traj, g)
    prob.run_model()
    # the reference: steps ten times below the propagation's own (1e-5 x ref), checked against a
    # second step so that it is known to be accurate to well within the tolerance tested below.
    # Smaller steps are worse, not better: at 3e-7 x ref the model's evaluation noise (largest in
    # the phase-link gamma wrt latitude, magnified by its defect ref) reaches 1.5e-5
    ana, fd = _fd_totals(prob, 1e-6)
    _, fd_check = _fd_totals(prob, 3e-6)
    assert _worst(fd_check, fd) < 5e-6
    assert _worst(ana, fd) < 1e-5


def _assert_accepted(res):
    """The acceptance of the refined solution: final conditions and every bound along the flown path."""
    assert res["success"]
    rep = res["report"]
    errs = {name: err for _, name, _, _, err in rep.final_errors}
    assert abs(errs["final:h"]) < 50.0
    assert abs(errs["final:v"]) < 0.5
    assert abs(np.degrees(errs["final:gamma"])) < 0.01
    state_names = {"r", "lon", "lat", "v", "gamma", "chi", "m"}
    worst_state = max((v[6] for v in rep.violations if v[1] in state_names), default=0.0)
    assert worst_state < 1e-3
    # the path constraints (phase-1 altitude, speed) and the final mass bound as well
    assert rep.max_relative_violation < 1e-3
    # docs/physics.md: with v <= 1000 m/s in phase 1, m_p is 196-198 t with credible models
    assert 185e3 < res["m_p_refined"] < 205e3


@pytest.mark.slow
def test_ascent_from_the_heuristic_start_converges_and_refines():
    prob, traj = A.build_problem("multiple", maxiter=1000)
    _assert_accepted(A.solve(prob, traj))


@pytest.mark.slow
@pytest.mark.parametrize("alphas", [(4.8, 20.5), (5.0, 19.0)])
def test_nearby_heuristic_starts_reach_the_same_optimum(alphas):
    """With the speed bound at the path points only and SLSQP at tol 1e-5, the solve hit the
    iteration limit from both starts, the phase-1 speed peaking at 1003.6 m/s between the path
    points from (4.8, 20.5) deg; from (5, 19) it stopped at 196.5 t. The reference is the
    default start's optimum, 196 250 kg (the slow test above): within 0.5 %."""
    prob, traj = A.build_problem("multiple", maxiter=1000)
    res = A.solve(prob, traj, laws=A.heuristic_laws(alpha=(alphas[0] * DEG, alphas[1] * DEG)))
    _assert_accepted(res)
    assert res["m_p_refined"] == pytest.approx(196.25e3, rel=5e-3)


def test_certification_rounds_grow_the_grid_and_stop_at_a_failed_nlp():
    """The small version of the next test. A final-altitude tolerance no grid meets (1 mm):
    the converged solution is refused and re-solved, warm-started, on the grown grid (steps a
    multiple of the path intervals). Two SLSQP iterations never converge: no further round."""
    res = A.solve_certified(max_rounds=2, final_tolerances={"final:h": 1e-3}, maxiter=1000)
    assert [steps for steps, _ in res["rounds"]] == [(20, 15), (30, 25)]
    assert all(len(why) == 1 and why[0].startswith("rocket.final:h") for _, why in res["rounds"])
    assert not res["certified"]
    # the warm start: the second round needs far fewer evaluations than the first solve (166)
    assert res["round_evals"][1] < 60
    res = A.solve_certified(max_rounds=3, maxiter=2, fallback="none")
    assert [steps for steps, _ in res["rounds"]] == [(20, 15)] and not res["certified"]
    assert res["rounds"][0][1][0].startswith("the NLP did not converge")


@pytest.mark.slow
@pytest.mark.parametrize("alphas", [(5.3, 20.3), (5.4, 20.7)])
def test_harder_starts_are_certified(alphas):
    """With central differences across pchip's kink at control nodes on their bounds, (5.4, 20.7)
    deg diverged in the first SLSQP iterations and (5.3, 20.3) converged to long segments whose
    RK4 error needed a second, finer round (62.6 m in final altitude at 20/15 steps)."""
    res = A.solve_certified(laws=A.heuristic_laws(alpha=(alphas[0] * DEG, alphas[1] * DEG)), maxiter=1000)
    assert res["certified"], res["rounds"]
    _assert_accepted(res)
    assert res["m_p_refined"] == pytest.approx(196.25e3, rel=5e-3)


def test_time_history_spans_both_phases(start, tmp_path):
    from mdo.transcription.history import time_history, write_csv
    prob, traj, hr = start
    g = single_to_multiple(traj, hr.guess)
    h = time_history(traj, g, points_per_segment=5)
    n = h["time"].size
    assert n == 6 * 5 and all(v.size == n for v in h.values())
    ab = h["phase"] == "airbreathing"
    assert np.all(np.isfinite(h["isp"][ab])) and np.all(np.isnan(h["isp"][~ab]))  # isp: air-breather only
    assert np.all(np.diff(h["time"]) >= 0) and np.all(np.diff(h["m"]) <= 0)
    # segment starts of the history are the guess's segment states (the chain flies through them)
    first = h["segment"] == 0
    assert h["v"][np.argmax(first & ab)] == pytest.approx(A.INITIAL["v"], rel=1e-12)
    write_csv(h, str(tmp_path / "ascent.csv"))
    assert (tmp_path / "ascent.csv").read_text().count("\n") == n + 1
