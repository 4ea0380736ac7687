"""Finite, graded fitness for every point in the bounds: lanes stopped at the edge of the model's
domain (mdo.propagation.rk), the time not flown (t_unflown) as a response in run_model and in batch
evaluation, the ascent's single-shooting box and random multiple-shooting starts."""
from __future__ import annotations

import numpy as np
import openmdao.api as om
import pytest

from brachistochrone_ode import BrachistochroneODE
from mdo.propagation.rk import FixedStepPlan, propagate_fixed
from mdo.transcription.phase import Phase
from mdo.transcription.trajectory import Trajectory

G = 9.80665


def _exp_rhs(x, u, t, out):
    out[...] = x
    return out


# ------------------------------------------------------------------------------ the stopping rule

def test_lanes_inside_the_domain_are_bit_for_bit_unchanged():
    rng = np.random.default_rng(0)
    x0 = rng.uniform(0.5, 1.5, (2, 7))
    dt = rng.uniform(0.5, 1.0, 7)
    for method in ("rk4", "bs3"):
        plan = FixedStepPlan(method, 9, record=[0, 3, 6, 9])
        ref, rec_ref = propagate_fixed(_exp_rhs, x0, dt, plan)
        flown = np.empty(7, dtype=int)
        x, rec = propagate_fixed(_exp_rhs, x0, dt, plan, flown=flown, domain=lambda x: x[0] > 1e9)
        np.testing.assert_array_equal(x, ref)
        np.testing.assert_array_equal(rec, rec_ref)
        assert np.all(flown == 9)


@pytest.mark.parametrize("method", ["rk4", "bs3"])
def test_a_step_ending_outside_the_domain_is_not_taken(method):
    """x' = 1, 10 steps of 0.1 from 0 (exact in RK4 and BS3): x_k = 0.1 k. With the domain x <= 0.47
    the step from 0.4 ends at 0.5, outside (seen at the next step's first stage, or at BS3's last
    stage, which is the same state): the lane keeps x_4 = 0.4 after 4 steps, with zero rates."""
    def rhs(x, u, t, out):
        out[...] = 1.0
        return out
    plan = FixedStepPlan(method, 10)
    flown = np.empty(2, dtype=int)
    rates = np.empty((1, 11, 2))
    x, rec = propagate_fixed(rhs, np.zeros((1, 2)), np.array([1.0, 0.3]), plan, rates=rates, flown=flown,
                             domain=lambda x: x[0] > 0.47)
    assert list(flown) == [4, 10]
    assert x[0, 0] == pytest.approx(0.4, abs=1e-15) and x[0, 1] == pytest.approx(0.3, abs=1e-15)
    np.testing.assert_allclose(rec[0, :, 0], np.minimum(np.arange(11), 4) * 0.1, atol=1e-15)
    np.testing.assert_array_equal(rates[0, :, 0], [1.0] * 5 + [0.0] * 6)   # stopped: zero rates
    np.testing.assert_array_equal(rates[0, :, 1], 1.0)


def test_stop_at_a_step_start_goes_back_one_step():
    """x' = x, RK4, h = 0.1: the first step ends at 1.10517 (> 1.1051, outside the domain), so the
    lane keeps x_0 = 1 and flew 0 steps; with one step, the check of the end state does the same."""
    dom = lambda x: x[0] > 1.1051  # noqa: E731
    for steps, dt in ((5, 0.5), (1, 0.1)):
        flown = np.empty(1, dtype=int)
        x, rec = propagate_fixed(_exp_rhs, np.ones((1, 1)), np.array([dt]), FixedStepPlan("rk4", steps),
                                 flown=flown, domain=dom)
        assert flown[0] == 0 and x[0, 0] == 1.0
        np.testing.assert_array_equal(rec, 1.0)


def test_non_finite_rates_stop_a_lane_and_the_others_go_on():
    def rhs(x, u, t, out):
        out[0] = 1.0 / (0.55 - x[0])   # blows up past x = 0.55 (singular, then of the wrong sign)
        return out
    flown = np.empty(3, dtype=int)
    x, _ = propagate_fixed(rhs, np.array([[0.0, 0.54, -5.0]]), np.full(3, 1.0), FixedStepPlan("rk4", 20),
                           flown=flown, domain=lambda x: ~(x[0] < 0.55))
    assert np.all(np.isfinite(x))
    assert flown[2] == 20 and flown[0] < 20 and flown[1] < 20
    assert np.all(x[0, :2] < 0.55)
    # x' = 1/(0.55 - x) from 0.54 is x(t) = 0.55 - sqrt(1e-4 - 2 t), singular at t = 5e-5, inside
    # step 0: that step jumps past the singularity, out of the domain, so the lane keeps its start
    assert flown[1] == 0 and x[0, 1] == 0.54


# ------------------------------------------------------------- t_unflown in both evaluation paths

def _falling_bead(mode, vmax=3.0, steps=8):
    """A brachistochrone bead with a speed limit as its model's domain: v = g cos(theta) t exactly
    under RK4, so the stop is known by hand."""
    ph = Phase(BrachistochroneODE, {}, num_segments=2, num_control_nodes=3, steps_per_segment=steps,
               method="rk4", num_path_points=3)
    ph.add_state("x", fix_initial=True, ref=10)
    ph.add_state("y", fix_initial=True, ref=10)
    ph.add_state("v", fix_initial=True, ref=10)
    ph.add_control("theta", lower=0.01, upper=np.pi * 0.99, ref=1)
    ph.set_duration_bounds(0.05, 2.0, ref=1)
    ph.add_parameter("g", G, units="m/s**2")
    ph.add_validity_check("v", upper=vmax)
    traj = Trajectory(transcription=mode)
    traj.add_phase("p0", ph)
    traj.set_objective(time_weight=1.0)
    p = om.Problem(model=traj, reports=False)
    p.driver = om.ScipyOptimizeDriver(optimizer="SLSQP")
    p.setup()
    for s, v in {"x": 0.0, "y": 10.0, "v": 0.0}.items():
        key = "p0.initial_states:" if mode == "single" else "p0.design.states:"
        p.set_val(key + s, v if mode == "single" else [v, v])
    p.final_setup()
    return p, traj


def _hand_unflown(theta, dt, vmax=3.0, steps=8):
    """Segment 1 from v = 0: the last stage of step k is at v_{k+1} = g cos(theta) h (k + 1), so the
    first step to leave v <= vmax is k = floor(vmax / (g cos(theta) h)), stopped after k steps at v_k.
    Segment 2 (single shooting) starts there, so its first step is out and it flies nothing."""
    h = dt / steps
    k = min(int(np.floor(vmax / (G * np.cos(theta) * h))), steps)
    return dt - k * h, k


def test_t_unflown_by_hand_and_batch_equals_run_model():
    p, traj = _falling_bead("single")
    thetas = np.array([0.3, 0.6, 0.9, 1.2, 1.5])
    dt = 0.5
    batch = {"p0.design.controls:theta": np.repeat(thetas, 6).reshape(-1, 6),
             "p0.design.t_duration": np.full((thetas.size, 2), dt)}
    res = traj.evaluate_design_batch(batch)
    src, bad = traj.batch.evaluate_sources(batch)
    t_un = res["p0.propagate.t_unflown"]
    assert np.all(np.isfinite(t_un)) and not bad.any()
    for i, th in enumerate(thetas):
        un1, k = _hand_unflown(th, dt)
        assert t_un[i, 0] == pytest.approx(un1, abs=1e-12)
        if k < 8:  # stopped in segment 1: segment 2 starts at the edge and flies nothing
            assert t_un[i, 1] == pytest.approx(dt, abs=1e-12)
        # the same numbers through run_model
        p.set_val("p0.design.controls:theta", np.full((2, 3), th))
        p.set_val("p0.design.t_duration", [dt, dt])
        p.run_model()
        np.testing.assert_allclose(p.get_val("p0.propagate.t_unflown"), t_un[i], rtol=0, atol=1e-12)
        np.testing.assert_allclose(p.get_val("p0.propagate.x_final:v"), src["p0.propagate.x_final:v"][i],
                                   rtol=1e-13)
        assert np.all(p.get_val("p0.propagate.path:states:v") <= 3.0)
    # the earlier the stop (larger cos theta: faster), the more time not flown
    assert np.all(np.diff(t_un.sum(axis=1)) <= 0.0) and t_un[0].sum() > t_un[-1].sum()
    assert "p0.propagate.t_unflown" in traj.batch.responses()


def test_penalty_is_finite_and_grows_with_the_time_not_flown():
    p, traj = _falling_bead("single")
    dts = np.linspace(0.1, 2.0, 12)          # one theta, longer and longer segments: more left unflown
    batch = {"p0.design.controls:theta": np.full((dts.size, 6), 0.2),
             "p0.design.t_duration": np.column_stack([dts, dts])}
    res = traj.evaluate_design_batch(batch)
    pen = traj.penalty(batch)
    assert np.all(np.isfinite(pen))
    t_un = res["p0.propagate.t_unflown"].sum(axis=1)
    assert t_un[0] == 0.0 and t_un[-1] > 1.5
    # eq. 5 here: J (total time) + w_beta * t_unflown / ref; J grows with dt as well
    assert np.all(np.diff(pen) > 0.0)
    np.testing.assert_allclose(pen - dts * 2, 1000.0 * t_un, rtol=1e-12)


def test_nan_inputs_stay_nan():
    p, traj = _falling_bead("single")
    batch = {"p0.design.controls:theta": np.full((2, 6), 0.2), "p0.design.t_duration": np.full((2, 2), 0.4)}
    batch["p0.design.t_duration"][1, 0] = np.nan
    res = traj.evaluate_design_batch(batch)
    assert np.isfinite(res["objective.J"][0, 0]) and np.isnan(res["objective.J"][1, 0])


# ------------------------------------------------------------------------------- the paper's ascent

def _box_sample(prob, rng, n):
    """Uniform samples in the design-variable bounds (model units)."""
    dv = {}
    for name, meta in prob.model.get_design_vars().items():
        size = meta["size"]
        lo = np.broadcast_to(meta["lower"], (size,))
        hi = np.broadcast_to(meta["upper"], (size,))
        dv[name] = lo + (hi - lo) * rng.random((n, size))
    return dv


def test_ascent_single_shooting_box_is_finite_everywhere():
    from disciplines import ascent as A
    prob, traj = A.build_problem("single", driver=False)
    for s, v in A.INITIAL.items():
        prob.set_val(f"airbreathing.initial_states:{s}", v)
    prob.final_setup()
    dv = _box_sample(prob, np.random.default_rng(2026), 300)
    res = traj.evaluate_design_batch(dv)
    finite = np.ones(300, dtype=bool)
    for v in res.values():
        finite &= np.all(np.isfinite(v), axis=1)
    assert finite.mean() >= 0.99
    pen = traj.penalty(dv)
    assert np.all(np.isfinite(pen))
    # most of the box leaves the domain somewhere: the grading term is in use, not idle
    t_un = sum(res[f"{pn}.propagate.t_unflown"].sum(axis=1) for pn in traj.phases)
    assert 0.05 < np.mean(t_un > 0) < 1.0
    # and the burnout mass never falls far below the dry mass (depletion)
    assert res["rocket.final:m"].min() > 0.5 * A.M_DRY


def test_ascent_multiple_shooting_random_starts_evaluate():
    """Random points in the NLP's box (segment states, controls, durations): the first iterate --
    the model and its total derivatives -- is finite."""
    from disciplines import ascent as A
    prob, traj = A.build_problem("multiple")
    rng = np.random.default_rng(11)
    for k in range(3):
        for pn, ph in traj.phases.items():
            spec = ph.spec
            n = spec.num_segments
            for s in spec.states:
                val = rng.uniform(s.lower, s.upper, n)
                if pn == "airbreathing":
                    val[0] = A.INITIAL[s.name]
                prob.set_val(f"{pn}.design.states:{s.name}", val)
            for c in spec.controls:
                prob.set_val(f"{pn}.design.controls:{c.name}",
                             rng.uniform(c.lower, c.upper, (n, spec.num_control_nodes)))
            prob.set_val(f"{pn}.design.t_duration", rng.uniform(spec.duration_lower, spec.duration_upper, n))
        prob.run_model()
        for name, val in prob.driver.get_constraint_values().items():
            assert np.all(np.isfinite(val)), name
        totals = prob.compute_totals()
        for key, jac in totals.items():
            assert np.all(np.isfinite(jac)), key
