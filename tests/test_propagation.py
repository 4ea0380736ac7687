"""Fixed-step RK order, batching, the fast ODE evaluator against run_model, adaptive propagation with events."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from brachistochrone_ode import BrachistochroneODE
from helpers import run_ode, spaceplane_inputs
from mdo.errors import InputError
from mdo.propagation.adaptive import Event, propagate_adaptive
from mdo.propagation.fast_ode import FastODE
from mdo.propagation.rk import FixedStepPlan, propagate_fixed
from mdo.propagation.tableau import BS3, RK4, get_tableau


def _oscillator(x, u, t, out):
    # x'' = -w^2 x with w = 2 written as a first-order system; solution known in closed form
    out[0] = x[1]
    out[1] = -4.0 * x[0]
    return out


def _forced(x, u, t, out):
    # x' = -x + sin(t): non-autonomous, exercises the stage times
    out[0] = -x[0] + np.sin(t)
    return out


def _forced_exact(x0, t):
    return (x0 + 0.5) * np.exp(-t) + 0.5 * (np.sin(t) - np.cos(t))


@pytest.mark.parametrize("method,order", [("bs3", 3), ("rk4", 4), ("heun", 2), ("euler", 1)])
def test_order_of_accuracy_on_the_oscillator(method, order):
    x0 = np.array([[1.0], [0.0]])
    T = np.array([2.0])
    errs = []
    for n in (20, 40, 80):
        xf, _ = propagate_fixed(_oscillator, x0, T, FixedStepPlan(method, n))
        errs.append(abs(xf[0, 0] - np.cos(2 * T[0])) + abs(xf[1, 0] + 2 * np.sin(2 * T[0])))
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.abs(rates - order) < 0.25), rates


@settings(max_examples=25, deadline=None)
@given(st.floats(-2, 2), st.floats(0.5, 3.0), st.sampled_from([("bs3", 3), ("rk4", 4)]))
def test_order_of_accuracy_non_autonomous(x0v, T, mo):
    method, order = mo
    x0 = np.array([[x0v]])
    errs = []
    for n in (16, 32, 64):
        # the worst error over the 17 common step boundaries: a single end point can
        # sit where the leading error term changes sign
        plan = FixedStepPlan(method, n, record=np.arange(0, n + 1, n // 16))
        _, rec = propagate_fixed(_forced, x0, np.array([T]), plan)
        t = np.linspace(0, T, 17)
        errs.append(np.max(np.abs(rec[0, :, 0] - _forced_exact(x0v, t))))
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.abs(rates - order) < 0.5), rates


def test_fsal_saves_an_evaluation_per_step():
    calls = []

    def rhs(x, u, t, out):
        calls.append(1)
        return _oscillator(x, u, t, out)

    propagate_fixed(rhs, np.array([[1.0], [0.0]]), np.array([1.0]), FixedStepPlan("bs3", 10))
    assert len(calls) == FixedStepPlan("bs3", 10).evaluations == 30
    assert BS3.fsal and not RK4.fsal


def test_tableaux_are_consistent():
    for name in ("bs3", "rk4", "heun", "euler"):
        tab = get_tableau(name)
        assert abs(tab.b.sum() - 1.0) < 1e-15
        np.testing.assert_allclose(tab.a.sum(axis=1), tab.c, atol=1e-15)
    with pytest.raises(InputError, match="unknown Runge-Kutta"):
        get_tableau("rk7")
    with pytest.raises(InputError, match="positive integer"):
        FixedStepPlan("bs3", 0)


def _brach_rhs(ev):
    def rhs(x, u, t, out):
        ev.set_input("v", x[2])
        ev.set_input("theta", u[0])
        ev.evaluate()
        out[0], out[1], out[2] = ev.output("xdot"), ev.output("ydot"), ev.output("vdot")
        return out
    return rhs


@settings(max_examples=15, deadline=None)
@given(st.integers(1, 7), st.integers(0, 2 ** 31))
def test_batched_equals_separate(nb, seed):
    rng = np.random.default_rng(seed)
    plan = FixedStepPlan("bs3", 8)
    x0 = rng.normal(size=(3, nb))
    dt = rng.uniform(0.1, 2.0, nb)
    u = rng.uniform(0.1, 3.0, size=(plan.tau.size, 1, nb))
    xb, rb = propagate_fixed(_brach_rhs(FastODE(BrachistochroneODE, {}, nb)), x0, dt, plan, u)
    ev1 = FastODE(BrachistochroneODE, {}, 1)
    for b in range(nb):
        x1, r1 = propagate_fixed(_brach_rhs(ev1), x0[:, b:b + 1], dt[b:b + 1], plan, u[:, :, b:b + 1])
        np.testing.assert_allclose(xb[:, b], x1[:, 0], rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(rb[:, :, b], r1[:, :, 0], rtol=1e-14, atol=1e-14)


def test_fast_ode_equals_run_model_brachistochrone():
    nn = 6
    rng = np.random.default_rng(0)
    inputs = {"v": rng.uniform(0, 10, nn), "theta": rng.uniform(0, 3, nn), "g": np.array([9.0])}
    p = run_ode(BrachistochroneODE, {}, nn, inputs)
    ev = FastODE(BrachistochroneODE, {}, nn)
    for k, v in inputs.items():
        ev.set_input(k, v)
    ev.evaluate()
    for name in ("xdot", "ydot", "vdot", "check"):
        np.testing.assert_allclose(ev.output(name), p.get_val(name), rtol=1e-15, atol=0)
    assert ev.state_rate_sources() == {"x": "xdot", "y": "ydot", "v": "vdot"}
    with pytest.raises(InputError, match="inputs are"):
        ev.set_input("nope", 1.0)


@pytest.mark.parametrize("mode", ["airbreathing", "rocket"])
def test_fast_ode_equals_run_model_spaceplane(mode):
    from disciplines.ode import SpaceplaneODE
    nn = 12
    inputs = spaceplane_inputs(nn, np.random.default_rng(1), mode)
    p = run_ode(SpaceplaneODE, {"mode": mode}, nn, inputs)
    ev = FastODE(SpaceplaneODE, {"mode": mode}, nn)
    for k, v in inputs.items():
        ev.set_input(k, v)
    ev.evaluate()
    names = [n for n in ev.output_meta if "." not in n]
    assert {"r_dot", "v_dot", "m_dot", "h", "q", "thrust"} <= set(names)
    for name in names:
        np.testing.assert_allclose(ev.output(name), p.get_val(name), rtol=1e-14, atol=1e-300)


def test_fast_ode_converts_units_between_components():
    # Rates.g is declared in km/s**2 while the group promotes m/s**2: vdot = g cos(theta) in m/s**2
    ev = FastODE(BrachistochroneODE, {}, 1)
    ev.set_input("theta", np.array([0.0]))
    ev.set_input("v", np.array([1.0]))
    ev.set_input("g", np.array([9.80665]))
    ev.evaluate()
    assert ev.output("vdot")[0] == pytest.approx(9.80665, rel=1e-15)


def test_adaptive_with_terminal_event_matches_free_fall():
    g, h0 = 9.80665, 100.0

    def rhs(t, x):
        return np.array([x[1], -g])

    res = propagate_adaptive(rhs, [h0, 0.0], (0.0, 100.0), method="DOP853", rtol=1e-9,
                             events=[Event("ground", lambda t, x, v: x[0], -1.0)])
    assert res.event == "ground"
    assert res.t_event == pytest.approx(np.sqrt(2 * h0 / g), rel=1e-9)
    assert res.x_event[1] == pytest.approx(-np.sqrt(2 * g * h0), rel=1e-8)
    res2 = propagate_adaptive(lambda t, x: -x, [1.0], (0.0, 3.0), method="RK45", rtol=1e-9, atol=1e-12)
    assert res2.x[0, -1] == pytest.approx(np.exp(-3.0), rel=1e-7)
    with pytest.raises(InputError, match="adaptive method"):
        propagate_adaptive(rhs, [1.0, 0.0], (0, 1), method="LSODA")


def test_repeated_record_points_are_all_filled():
    # a boundary listed twice (path points when steps < points) must be recorded at both positions
    x0 = np.array([[1.0, 0.5], [0.0, 1.0]])
    dt = np.array([1.0, 2.0])
    _, rec = propagate_fixed(_oscillator, x0, dt, FixedStepPlan("rk4", 4, record=[0, 2, 2, 4, 4]))
    _, ref = propagate_fixed(_oscillator, x0, dt, FixedStepPlan("rk4", 4, record=[0, 2, 4]))
    np.testing.assert_array_equal(rec, ref[:, [0, 1, 1, 2, 2]])
    # and the recorded end state is the oscillator's: x = x0 cos 2t + v0/2 sin 2t, to RK4 accuracy
    t = dt
    np.testing.assert_allclose(rec[0, 4], x0[0] * np.cos(2 * t) + 0.5 * x0[1] * np.sin(2 * t), atol=2e-2)


@pytest.mark.parametrize("method", ["rk4", "bs3"])
def test_rates_at_the_step_ends_are_the_rhs_at_the_recorded_states(method):
    x0 = np.array([[1.0, 0.5], [0.0, 1.0]])
    dt = np.array([1.0, 2.0])
    plan = FixedStepPlan(method, 5)
    rates = np.full((2, 6, 2), np.nan)
    _, rec = propagate_fixed(_oscillator, x0, dt, plan, rates=rates)
    np.testing.assert_array_equal(rates[0], rec[1])       # x' = v
    np.testing.assert_array_equal(rates[1], -4.0 * rec[0])  # v' = -4 x
    with pytest.raises(InputError, match="segment end"):
        propagate_fixed(_oscillator, x0, dt, FixedStepPlan("euler", 5), rates=np.empty((2, 6, 2)))
