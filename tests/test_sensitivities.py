"""Exact derivatives of the discrete propagation (forward sensitivities of the RK map with the
ODE's own partials) against a fourth-order (Richardson) central difference of the same
computation, on every test ODE and both RK tableaux the studies use; check_totals of a whole
multiple-shooting problem against the same oracle; the pchip node tangents, one-sided at a kink."""
import numpy as np
from mdo.transcription import MultipleShooting

MS = MultipleShooting()  # the lanes of multiple shooting: one per segment
import pytest

from brachistochrone_ode import BrachistochroneODE, brachistochrone, initial_guess
from mdo.errors import InputError
from mdo.propagation.fast_ode import FastODECache
from mdo.propagation.ode_jacobian import ODEJacobian
from mdo.propagation.rk import FixedStepPlan, propagate_fixed
from mdo.propagation.sensitivity import propagate_tangent
from mdo.transcription.control_tangents import node_tangents
from mdo.transcription.controls import Interpolant, cgl_nodes
from mdo.transcription.guess import set_guess, single_to_multiple
from mdo.transcription.phase import Phase

STATES = ("r", "lon", "lat", "v", "gamma", "chi", "m")


def richardson(f, x, h):
    """d f / d x (columns) by the fourth-order central difference; h per column."""
    x = np.asarray(x, dtype=float)
    cols = []
    for k in range(x.size):
        e = np.zeros_like(x)
        e.flat[k] = h[k]
        cols.append((8 * (f(x + e) - f(x - e)) - (f(x + 2 * e) - f(x - 2 * e))) / (12 * h[k]))
    return np.stack(cols, axis=-1)


def _rel(a, b):
    return np.abs(a - b).max() / max(np.abs(b).max(), 1e-300)


# ------------------------------------------------------------ the ODE Jacobian
def _spaceplane_point(mode, nn):
    from disciplines.ode import SpaceplaneODE
    cache = FastODECache(SpaceplaneODE, {"mode": mode})
    rng = np.random.default_rng(3)
    vals = {"r": 6378137.0 + rng.uniform(6e3, 3e4, nn), "lon": rng.uniform(0, 0.1, nn),
            "lat": rng.uniform(-0.01, 0.01, nn), "v": rng.uniform(500, 990, nn),
            "gamma": rng.uniform(0.0, 0.2, nn), "chi": rng.uniform(1.4, 1.7, nn),
            "m": rng.uniform(1.5e5, 2.4e5, nn), "alpha": rng.uniform(0.05, 0.3, nn),
            "throttle": rng.uniform(0.85, 0.95, nn)}
    return cache, vals


@pytest.mark.parametrize("mode", ["rocket", "airbreathing"])
def test_ode_jacobian_of_the_spaceplane_matches_differences_of_its_evaluation(mode):
    nn = 3
    cache, vals = _spaceplane_point(mode, nn)
    ev = cache.get(nn)
    rates = [ev.state_rate_sources()[s] for s in STATES]
    wrt = list(STATES) + ["alpha", "throttle", "S_ref", "m_dry"]
    jac = ODEJacobian(ev, cache.get(2), wrt, rates)
    for k, v in vals.items():
        ev.set_input(k, v)
    F = jac.evaluate()  # (7, ncol, nn)
    # steps on each variable's own scale (the atmosphere is a C2 spline in h: a step of metres)
    steps = {"v": 1e-2, "gamma": 1e-5, "m": 1.0, "r": 1.0, "alpha": 1e-5, "throttle": 1e-5}
    for name, step in steps.items():
        col = jac.columns[name].start
        for node in range(nn):
            def f(x, name=name, node=node):
                w = vals[name].copy()
                w[node] = x[0]
                ev.set_input(name, w)
                ev.evaluate()
                out = np.array([ev.output(r)[node] for r in rates])
                ev.set_input(name, vals[name])
                return out
            want = richardson(f, [vals[name][node]], [step])[:, 0]
            assert _rel(F[:, col, node], want) < 1e-8, (name, node)
    # a static parameter: one column, every node
    s_ref = ev.input_meta["S_ref"]["default"]
    def g(x):
        ev.set_input("S_ref", x)
        ev.evaluate()
        out = np.stack([ev.output(r) for r in rates])
        ev.set_input("S_ref", s_ref)
        return out
    want = richardson(g, s_ref, [1e-3])[..., 0]
    assert _rel(F[:, jac.columns["S_ref"].start, :], want) < 1e-8


def test_an_ode_whose_partials_openmdao_approximates_is_refused_by_name():
    import openmdao.api as om

    class Approx(om.ExplicitComponent):
        def initialize(self):
            self.options.declare("num_nodes", types=int)

        def setup(self):
            nn = self.options["num_nodes"]
            self.add_input("x", shape=(nn,))
            self.add_output("xdot", shape=(nn,), tags=["dymos.state_rate_source:x"])
            self.declare_partials("xdot", "x", method="cs")

        def compute(self, inputs, outputs):
            outputs["xdot"] = -inputs["x"]

    class G(om.Group):
        def initialize(self):
            self.options.declare("num_nodes", types=int)

        def setup(self):
            self.add_subsystem("c", Approx(num_nodes=self.options["num_nodes"]), promotes=["*"])

    cache = FastODECache(G)
    with pytest.raises(InputError, match="approximated"):
        ODEJacobian(cache.get(2), cache.get(3), ["x"], ["xdot"])


# ------------------------------------------------------------ the RK map
def _brach_rhs_parts(nb):
    cache = FastODECache(BrachistochroneODE)
    ev = cache.get(nb)
    jac = ODEJacobian(ev, cache.get(nb + 1), ["v", "theta", "g"], ["xdot", "ydot", "vdot"])
    rhs = ev.kernel([None, None, "v"], ["theta"], ["xdot", "ydot", "vdot"])

    def fj(X, u, t):
        ev.set_input("v", X[2])
        ev.set_input("theta", u[0])
        F = jac.evaluate().transpose(2, 0, 1)  # (B, 3, 3 columns: v, theta, g)
        k = np.stack([ev.output(n) for n in ("xdot", "ydot", "vdot")])
        Fx = np.zeros((X.shape[1], 3, 3))
        Fx[:, :, 2] = F[:, :, 0]
        return k, Fx, F[:, :, 1:2], F[:, :, 2:3]
    return ev, rhs, fj


@pytest.mark.parametrize("method", ["rk4", "bs3"])
def test_rk_sensitivities_of_the_brachistochrone_match_differences_of_the_propagation(method):
    """x0, a control value per stage time (a direction of its own), the duration and g."""
    nb, steps = 2, 6
    plan = FixedStepPlan(method, steps)
    ev, rhs, fj = _brach_rhs_parts(nb)
    rng = np.random.default_rng(0)
    x0 = np.vstack([rng.uniform(0, 2, nb), rng.uniform(5, 10, nb), rng.uniform(0.5, 3, nb)])
    dt = rng.uniform(0.3, 0.6, nb)
    nodes = cgl_nodes(3)
    interp = Interpolant(nodes, plan.tau, "pchip")
    U = rng.uniform(0.4, 2.0, (nb, 3))
    ust = interp(U).T[:, None, :]  # (ntau, 1, B)
    T = node_tangents(interp, U)   # (B, ntau, 3)
    nd = 3 + 3 + 1 + 1
    S0 = np.zeros((nb, 3, nd))
    S0[:, np.arange(3), np.arange(3)] = 1.0
    du = np.zeros((plan.tau.size, nb, 1, nd))
    du[:, :, 0, 3:6] = T.transpose(1, 0, 2)
    ddt = np.zeros(nd)
    ddt[6] = 1.0
    g0 = 9.80665
    ev.set_input("g", g0)
    xf, S, rec, S_rec = propagate_tangent(fj, x0, S0, dt, plan, ust, du, ddt, slice(7, 8))

    def lane(z, b):
        xx0 = np.array(x0)
        xx0[:, b] = z[:3]
        UU = U.copy()
        UU[b] = z[3:6]
        dd = dt.copy()
        dd[b] = z[6]
        ev.set_input("g", z[7])
        out = propagate_fixed(rhs, xx0, dd, plan, interp(UU).T[:, None, :])
        ev.set_input("g", g0)
        return np.concatenate([out[0][:, b], out[1][:, :, b].ravel()])

    for b in range(nb):
        z = np.concatenate([x0[:, b], U[b], [dt[b], g0]])
        want = richardson(lambda zz: lane(zz, b), z, 1e-3 * np.maximum(np.abs(z), 1.0))
        got = np.concatenate([S[b], S_rec[:, b].transpose(1, 0, 2).reshape(-1, nd)])
        assert _rel(got, want) < 1e-8
        np.testing.assert_allclose(xf[:, b], lane(z, b)[:3], rtol=1e-13)


@pytest.mark.parametrize("method", ["rk4", "bs3"])
def test_rate_tangents_at_every_step_end_including_the_segment_end(method):
    """The rates at the step ends (the interval peaks' knot slopes) and their tangents, with the
    lanes' steps flown given (all of them): the rate at the segment end belongs to a lane that
    flew every step."""
    nb, steps = 2, 5
    plan = FixedStepPlan(method, steps)
    ev, rhs, fj = _brach_rhs_parts(nb)
    ev.set_input("g", 9.80665)
    rng = np.random.default_rng(4)
    x0 = np.vstack([rng.uniform(0, 2, nb), rng.uniform(5, 10, nb), rng.uniform(0.5, 3, nb)])
    dt = rng.uniform(0.3, 0.6, nb)
    theta = rng.uniform(0.4, 2.0, nb)
    ust = np.broadcast_to(theta, (plan.tau.size, 1, nb)).copy()
    nd = 4  # x0 and the duration
    S0 = np.zeros((nb, 3, nd))
    S0[:, np.arange(3), np.arange(3)] = 1.0
    ddt = np.array([0.0, 0.0, 0.0, 1.0])
    du = np.zeros((plan.tau.size, nb, 1, nd))
    *_, R, dR = propagate_tangent(fj, x0, S0, dt, plan, ust, du, ddt, flown=np.full(nb, steps), rates=True)

    def rates(z, b):
        xx0 = np.array(x0)
        xx0[:, b] = z[:3]
        dd = dt.copy()
        dd[b] = z[3]
        r = np.empty((3, steps + 1, nb))
        propagate_fixed(rhs, xx0, dd, plan, ust, rates=r)
        return r[:, :, b].ravel()

    for b in range(nb):
        z = np.concatenate([x0[:, b], [dt[b]]])
        np.testing.assert_allclose(R[:, :, b].ravel(), rates(z, b), rtol=1e-13, atol=1e-13)
        want = richardson(lambda zz: rates(zz, b), z, 1e-3 * np.maximum(np.abs(z), 1.0))
        got = dR[:, b].transpose(1, 0, 2).reshape(-1, nd)
        assert _rel(got, want) < 1e-8


def _phase_numerics(ode_options, method, steps, npath, intervals=False, nseg=2):
    from disciplines.ode import SpaceplaneODE
    ph = Phase(SpaceplaneODE, ode_options, num_segments=nseg, num_control_nodes=4, steps_per_segment=steps,
               method=method, num_path_points=npath)
    for s, ref in zip(STATES, (1e4, 0.1, 0.01, 1000.0, 0.1, 0.1, 1e4)):
        ph.add_state(s, ref=ref)
    ph.add_control("alpha", lower=0.0, upper=0.7, ref=0.1)
    ph.add_control("throttle", lower=0.4, upper=1.0)
    ph.add_parameter("S_ref", 300.0, units="m**2", opt=True)
    ph.add_parameter("m_dry", 5.01e4, units="kg", opt=True)
    if intervals:
        ph.add_path_constraint("v", upper=1000.0, ref=100.0, enforce="intervals")
        ph.add_path_constraint("mach", upper=4.0, enforce="intervals")  # an ODE output: dense samples
    return ph.numerics


@pytest.mark.parametrize("method", ["rk4", "bs3"])
@pytest.mark.parametrize("mode", ["rocket", "airbreathing"])
def test_segment_jacobian_of_the_ascent_ode_matches_differences(mode, method):
    """Every output of the multiple-shooting lanes (end and path states, path controls, interval
    peaks of a state and of an ODE output), w.r.t. the segment inputs and two parameters."""
    N = _phase_numerics({"mode": mode}, method, 8, 5, intervals=True)
    rng = np.random.default_rng(7)
    nseg = N.nseg
    X0 = np.column_stack([6378137.0 + rng.uniform(1e4, 2e4, nseg), rng.uniform(0, 0.1, nseg),
                          np.zeros(nseg), rng.uniform(700, 900, nseg), rng.uniform(0.02, 0.1, nseg),
                          np.full(nseg, np.pi / 2), rng.uniform(2.0e5, 2.4e5, nseg)])
    # monotone node values: pchip's slope rules do not switch within the differences' steps
    ramp = np.linspace(0.0, 1.0, N.nc)[None, :] * rng.uniform(0.5, 1.0, (nseg, 1))
    U = np.stack([0.05 + 0.2 * ramp, 0.95 - 0.1 * ramp], axis=1)
    z = MS.segment_inputs(N, X0, U, rng.uniform(20, 40, nseg))
    pv = N.param_values()
    y, J, Jp = MS.exact_jacobian(N, z, pv, ["S_ref", "m_dry"])
    np.testing.assert_array_equal(y, MS.evaluate(N, z, pv))
    # the oracle's own error: truncation (large steps) against round-off (small ones), per column
    rel = np.full(MS.scale(N).size, 1e-3)
    rel[N.nx:N.nx + N.nu * N.nc] = 2e-4
    h = rel * MS.scale(N)
    for s in range(nseg):
        want = richardson(lambda zz: MS.evaluate(N, np.vstack([zz if i == s else z[i] for i in range(nseg)]),
                                                     pv)[s], z[s], h)
        assert _rel(J[s], want) < 1e-8
    for name, step in (("S_ref", 0.1), ("m_dry", 10.0)):
        base = pv[name]
        want = richardson(lambda p: MS.evaluate(N, z, {**pv, name: p}), base, [step])
        assert _rel(Jp[name], want) < 1e-8


@pytest.mark.parametrize("mode, method", [("rocket", "rk4"), ("rocket", "bs3"), ("airbreathing", "rk4")])
def test_single_shooting_chain_of_the_ascent_ode_matches_differences(mode, method):
    """Single shooting's exact Jacobian (the segments' sensitivities chained through the segment starts)
    against fourth-order differences of the single-shooting lane itself: every output, w.r.t. the initial
    states, every segment's control nodes and duration, and two parameters. (Not the air-breathing ODE
    with BS3: there the differences of the three-segment chain do not settle below 1.3e-8 at any step
    from 3e-4 to 3e-3, so they are no oracle at 1e-8; its segments are checked one by one above.)"""
    from mdo.transcription import SingleShooting
    SS = SingleShooting()
    N = _phase_numerics({"mode": mode}, method, 8, 5, intervals=True, nseg=3)
    rng = np.random.default_rng(11)
    L = N.layout(SS)
    z = np.empty(L.nz)
    z[L.z_states] = [6378137.0 + 1.5e4, 0.05, 0.0, 800.0, 0.05, np.pi / 2, 2.2e5]
    ramp = np.linspace(0.0, 1.0, N.nc)[None, :] * rng.uniform(0.5, 1.0, (N.nseg, 1))
    z[L.z["controls:alpha"][0]] = (0.05 + 0.2 * ramp).ravel()
    z[L.z["controls:throttle"][0]] = (0.95 - 0.1 * ramp).ravel()
    z[L.z["t_duration"][0]] = rng.uniform(20, 40, N.nseg)
    pv = N.param_values()
    y, J, Jp = SS.exact_jacobian(N, z[None], pv, ["S_ref", "m_dry"])
    np.testing.assert_array_equal(y, SS.evaluate(N, z[None], pv))
    # the oracle's steps: three segments chained carry the round-off of three, so steps 3x the
    # single segment's balance it against the truncation (the oracle's own error, ~4e-9 here)
    rel = np.full(L.nz, 3e-3)
    for c in ("alpha", "throttle"):
        rel[L.z[f"controls:{c}"][0]] = 6e-4
    want = richardson(lambda zz: SS.evaluate(N, zz[None], pv)[0], z, rel * SS.scale(N))
    assert _rel(J[0], want) < 1e-8
    for name, step in (("S_ref", 0.1), ("m_dry", 10.0)):
        want = richardson(lambda q: SS.evaluate(N, z[None], {**pv, name: q})[0], pv[name], [step])
        assert _rel(Jp[name][0], want) < 1e-8


def test_a_stopped_lane_has_the_derivative_of_its_stop_state():
    """A lane that leaves the model's domain keeps its last state inside; the tangent is that
    state's (the number of steps flown does not change under a small perturbation)."""
    N = _phase_numerics({"mode": "rocket"}, "rk4", 10, 3, nseg=1)
    N.domain_checks.append(("h", 0.0, None))
    z = np.array([[6378137.0 + 800.0, 0.0, 0.0, 600.0, -0.1, np.pi / 2, 2.2e5,
                   0.0, 0.01, 0.02, 0.03, 0.5, 0.5, 0.5, 0.5, 20.0]])  # into the ground after 4 of 10 steps
    pv = N.param_values()
    y, J, _ = MS.exact_jacobian(N, z, pv)
    flown = y[0, N.nx + (N.nx + N.nu) * N.npath]
    assert flown == pytest.approx(0.4)
    cols = [0, 3, 4, 6, 8, 15]  # r, v, gamma, m, a control node and the duration
    h = 1e-3 * MS.scale(N)
    h[N.nx:N.nx + N.nu * N.nc] *= 0.2
    f = lambda zz: MS.evaluate(N, zz[None, :], pv)[0]  # noqa: E731
    want = richardson(f, z[0], h)
    assert _rel(J[0][:, cols], want[:, cols]) < 1e-8


# ------------------------------------------------------------ pchip tangents
def test_pchip_node_tangents_match_differences_and_are_one_sided_at_a_kink():
    nodes = cgl_nodes(5)
    interp = Interpolant(nodes, np.linspace(0, 1, 23), "pchip")
    rng = np.random.default_rng(2)
    y = rng.uniform(0, 1, (3, 5))
    T = node_tangents(interp, y)
    for b in range(3):
        want = richardson(lambda yy: interp(yy), y[b], np.full(5, 1e-4))
        assert _rel(T[b], want) < 1e-8
    # two nodes on the upper bound, one below: the derivative w.r.t. the middle node is the
    # one-sided derivative downwards (into the bounds), which differs from the upward one
    top = 1.0
    yk = np.array([[0.2, top, top, 0.5, 0.3]])
    T = node_tangents(interp, yk, upper=top)[0]
    d = 1e-7
    e = np.zeros(5)
    e[2] = d
    down = (interp(yk[0]) - interp(yk[0] - e)) / d
    up = (interp(yk[0] + e) - interp(yk[0])) / d
    assert np.abs(up - down).max() > 1e-2 * np.abs(down).max()
    np.testing.assert_allclose(T[:, 2], down, rtol=0, atol=1e-6 * np.abs(down).max())
    # an optimiser's iterate holds them on the bound to round-off, in either order: the same rule
    off = np.array([[0.2, top - 1.2e-15, top - 5.5e-16, 0.5, 0.3]])
    np.testing.assert_allclose(node_tangents(interp, off, upper=top)[0], T, rtol=0, atol=1e-12)


# ------------------------------------------------------------ whole problems
def _richardson_totals(p, rel=1e-4, steps=None):
    """Totals of the driver's responses w.r.t. its design variables by fourth-order differences of
    run_model (unscaled), and the analytic ones from compute_totals, as two (n_resp, n_dv) arrays
    (linear constraints, whose totals OpenMDAO keeps apart, left out). steps: a function of
    (design variable name, its values, its ref) giving the steps, else rel * max(|x|, 1)."""
    drv = p.driver
    dvs = drv.get_design_var_values(driver_scaling=False)
    names = list(dvs)
    x0 = np.concatenate([np.ravel(dvs[n]) for n in names])
    sizes = [np.size(dvs[n]) for n in names]
    if steps is None:
        h = rel * np.maximum(np.abs(x0), 1.0)
    else:
        h = np.concatenate([np.broadcast_to(steps(n, np.ravel(dvs[n]), 1.0 / (drv._designvars[n]["scaler"] or 1.0)),
                                            (np.size(dvs[n]),)) for n in names])
    linear = {k for k, m in drv._cons.items() if m.get("linear")}

    def setx(x):
        off = 0
        for n, k in zip(names, sizes):
            meta = drv._designvars[n]
            val = np.array(p.get_val(meta["source"]), dtype=float)
            idx = meta["indices"]
            flat = val.reshape(-1)
            if idx is None:
                flat[:] = x[off:off + k]
            else:
                flat[idx.as_array(flat=True)] = x[off:off + k]
            p.set_val(meta["source"], val)
            off += k

    def responses(x):
        setx(x)
        p.run_model()
        r = {**drv.get_constraint_values(driver_scaling=False), **drv.get_objective_values(driver_scaling=False)}
        return np.concatenate([np.ravel(r[k]) for k in sorted(r) if k not in linear])

    want = richardson(responses, x0, h)
    setx(x0)
    p.run_model()
    tot = p.compute_totals(driver_scaling=False, return_format="flat_dict")
    keys = sorted(k for k in {**drv.get_constraint_values(), **drv.get_objective_values()} if k not in linear)
    rows = []
    for k in keys:
        blocks = [np.atleast_2d(tot[(k, n)]) if (k, n) in tot else None for n in names]
        nrow = next(b.shape[0] for b in blocks if b is not None)
        rows.append(np.hstack([b if b is not None else np.zeros((nrow, s)) for b, s in zip(blocks, sizes)]))
    return np.vstack(rows), want


@pytest.mark.parametrize("method", ["rk4", "bs3"])
def test_check_totals_of_a_two_phase_problem_with_exact_propagation_derivatives(method):
    p, traj = brachistochrone("multiple", nseg=3, method=method, two_phases=True, opt_g=True,
                              derivatives="exact")
    set_guess(p, traj, single_to_multiple(traj, initial_guess(traj, 1)))
    p.set_val("p0.design.states:v", p.get_val("p0.design.states:v") + 0.1)
    p.run_model()
    got, want = _richardson_totals(p)
    assert _rel(got, want) < 1e-8


def test_exact_and_fd_solve_the_brachistochrone_to_the_same_time():
    times = {}
    for deriv in ("exact", "fd"):
        p, traj = brachistochrone("multiple", derivatives=deriv)
        set_guess(p, traj, single_to_multiple(traj, initial_guess(traj, 0)))
        p.run_driver()
        assert p.driver.result.success
        times[deriv] = p.get_val("p0.design.t_duration").sum()
    assert abs(times["exact"] - times["fd"]) < 1e-6
    assert abs(times["exact"] - 1.8016) < 5e-3  # the cycloid to (10, 5) from rest at g0


def test_bad_derivatives_option_is_an_input_error():
    with pytest.raises(InputError, match="derivatives"):
        Phase(BrachistochroneODE, {}, derivatives="ad")


def test_check_totals_with_interval_constraints_on_a_state_a_control_and_an_ode_output():
    """The peaks' knot data: step-end states and rates, dense control samples, and an ODE output at
    the dense states (the ODE Jacobian at the dense points)."""
    from test_transcription import _dip_guess, _dip_problem
    p, traj = _dip_problem("intervals", extra=True, driver=True)
    traj.phases["p0"].derivatives = "exact"
    p.setup()
    assert traj.phases["p0"]._get_subsystem("propagate").options["derivatives"] == "exact"
    set_guess(p, traj, single_to_multiple(traj, _dip_guess()))
    p.run_model()
    got, want = _richardson_totals(p)
    assert _rel(got, want) < 1e-8


def test_check_totals_of_the_ascent_with_exact_propagation_derivatives():
    """The ascent's multiple-shooting NLP (2 + 4 segments, the FMU engine, interval peaks on v) at
    a perturbed heuristic start with every control off its bounds and off pchip's switches."""
    from disciplines import ascent
    from mdo.study import build as B
    st = ascent.study()
    st.extra["phase_options"] = {"derivatives": "exact"}
    p, traj = B.build_problem(st, "multiple", driver=True)
    laws = ascent.heuristic_laws(alpha=np.radians((5.3, 20.3)))
    g = single_to_multiple(traj, ascent._heuristic_start(st, traj, laws))
    rng = np.random.default_rng(0)
    for ph in g["phases"].values():
        c = ph["controls"]
        c["throttle"] = np.clip(c["throttle"] - rng.uniform(0.02, 0.08, c["throttle"].shape), 0.41, 0.99)
        c["alpha"] = c["alpha"] * rng.uniform(0.9, 1.1, c["alpha"].shape)
    set_guess(p, traj, g)
    p.run_model()
    # on each variable's scale; the controls' finer (the oracle's truncation error is larger there)
    got, want = _richardson_totals(p, steps=lambda name, x, ref: (1e-5 if "controls" in name else 1e-4) * ref)
    ref = np.concatenate([np.broadcast_to(1.0 / (m["scaler"] or 1.0), (m["size"],))
                          for m in p.driver._designvars.values()])
    assert _rel(got * ref, want * ref) < 1e-8
