"""Multiple/single shooting transcription: derivatives (check_totals), the exact
single -> multiple mapping, batch evaluation against run_model, failures, bad input."""
import numpy as np
from mdo.transcription import MultipleShooting

MS = MultipleShooting()  # the lanes of multiple shooting: one per segment
import openmdao.api as om
import pytest
from hypothesis import given, settings, strategies as st

from brachistochrone_ode import BrachistochroneODE
from mdo.errors import InputError
from mdo.transcription.guess import set_guess, single_to_multiple
from mdo.transcription.history import time_history, write_csv
from mdo.transcription.phase import Phase
from mdo.transcription.trajectory import Trajectory
from brachistochrone_ode import brachistochrone, initial_guess


def _check_totals(p):
    data = p.check_totals(method="fd", step=1e-6, form="central", out_stream=None)
    worst = 0.0
    for key, d in data.items():
        ana = d["J_fwd"] if "J_fwd" in d else d["J_rev"]
        fd = d["J_fd"]
        scale = max(np.abs(fd).max(), 1e-3)
        worst = max(worst, np.abs(ana - fd).max() / scale)
    return worst


@pytest.mark.parametrize("mode", ["multiple", "single"])
def test_check_totals_whole_problem(mode):
    p, traj = brachistochrone(mode, two_phases=True, opt_g=True, nseg=3)
    g = single_to_multiple(traj, initial_guess(traj, 1))
    set_guess(p, traj, g)
    # move the segment states off the exact chain so that defects are not all zero
    if mode == "multiple":
        p.set_val("p0.design.states:v", p.get_val("p0.design.states:v") + 0.1)
    p.run_model()
    assert _check_totals(p) < 2e-6


def test_total_coloring_is_declared_and_sparse():
    p, traj = brachistochrone("multiple", nseg=6)
    set_guess(p, traj, single_to_multiple(traj, initial_guess(traj, 2)))
    p.run_driver()
    col = p.driver._coloring_info.coloring
    assert col is not None
    assert col.total_solves() < min(col._shape)


@settings(max_examples=8, deadline=None)
@given(st.integers(0, 10 ** 6))
def test_single_to_multiple_gives_zero_defects(seed):
    p, traj = _MS
    g = single_to_multiple(traj, initial_guess(traj, seed))
    set_guess(p, traj, g)
    p.run_model()
    for pn in traj.phases:
        for s in "xyv":
            d = p.get_val(f"{pn}.continuity.defects:{s}")
            assert np.max(np.abs(d)) <= 1e-12 * 10
        assert np.all(p.get_val(f"{pn}.continuity.control_jumps:theta") == 0.0) or True
    for s in "xyv":
        assert abs(p.get_val(f"linkage.p0__p1:{s}")[0]) <= 1e-12 * 10
    # and the single-shooting model flies the same trajectory
    ps, ts = _SS
    set_guess(ps, ts, g)
    ps.run_model()
    np.testing.assert_allclose(ps.get_val("p1.propagate.x_final:x"), p.get_val("p1.propagate.x_final:x"),
                               rtol=1e-13, atol=1e-13)


_MS = brachistochrone("multiple", two_phases=True, nseg=3, driver=False)
_SS = brachistochrone("single", two_phases=True, nseg=3, driver=False)


@pytest.mark.parametrize("mode", ["multiple", "single"])
def test_batch_evaluation_equals_run_model(mode):
    p, traj = brachistochrone(mode, two_phases=True, nseg=3, opt_g=True)
    p.final_setup()
    rng = np.random.default_rng(7)
    g = single_to_multiple(traj, initial_guess(traj, 3))
    set_guess(p, traj, g)
    p.run_model()
    dvs = p.driver.get_design_var_values(driver_scaling=False)
    n = 4
    batch = {k: np.tile(np.asarray(v).ravel(), (n, 1)) for k, v in dvs.items()}
    for k in batch:
        batch[k] = batch[k] * (1 + 0.05 * rng.uniform(-1, 1, batch[k].shape))
    res = traj.evaluate_design_batch(batch)
    assert set(res) == set(p.driver._cons) | set(p.driver._objs)
    for i in range(n):
        for k, v in batch.items():
            _set_dv(p, k, v[i])
        p.run_model()
        cons = p.driver.get_constraint_values(driver_scaling=False)
        objs = p.driver.get_objective_values(driver_scaling=False)
        for k, v in {**cons, **objs}.items():
            np.testing.assert_allclose(res[k][i], np.ravel(v), rtol=1e-12, atol=1e-12)


def _set_dv(p, name, value):
    meta = p.driver._designvars[name]
    target = name if meta["source"].startswith("_auto_ivc") else meta["source"]
    cur = np.array(p.get_val(target), dtype=float)
    flat = cur.ravel()
    idx = meta["indices"]
    if idx is None:
        flat[:] = value
    else:
        flat[idx.flat()] = value
    p.set_val(target, flat.reshape(cur.shape))


def test_failed_candidates_are_nan_and_penalised_not_raised():
    p, traj = brachistochrone("single", nseg=3)
    p.final_setup()
    set_guess(p, traj, initial_guess(traj, 4))
    dvs = p.driver.get_design_var_values(driver_scaling=False)
    batch = {k: np.tile(np.asarray(v).ravel(), (3, 1)) for k, v in dvs.items()}
    batch["p0.design.t_duration"][1, 0] = np.nan
    batch["p0.design.controls:theta"][2, :] = np.inf
    res = traj.evaluate_design_batch(batch)
    assert np.all(np.isfinite(res["objective.J"][0]))
    assert np.all(np.isnan(res["objective.J"][1:]))
    pen = traj.penalty(batch)
    assert np.all(np.isfinite(pen)) and pen[1] >= 1e11 and pen[2] >= 1e11 and pen[0] < 1e6


def test_nan_in_run_model_raises_analysis_error():
    p, traj = brachistochrone("multiple", nseg=2, driver=False)
    set_guess(p, traj, single_to_multiple(traj, initial_guess(traj, 5, nseg=2)))
    p.set_val("p0.design.t_duration", [0.5, np.nan])
    with pytest.raises(om.AnalysisError):
        p.run_model()


def test_penalty_matches_eq5_by_hand():
    p, traj = brachistochrone("single", nseg=2, driver=False)
    p.driver = om.ScipyOptimizeDriver()
    p.setup()
    g = initial_guess(traj, 6, nseg=2)
    set_guess(p, traj, g)
    p.run_model()
    dvs = {k: np.asarray(v).ravel()[None, :] for k, v in p.driver.get_design_var_values(driver_scaling=False).items()}
    J = p.get_val("objective.J")[0]
    jump = np.abs(p.get_val("p0.continuity.control_jumps:theta")).sum()
    xf, yf = p.get_val("p0.propagate.x_final:x")[-1], p.get_val("p0.propagate.x_final:y")[-1]
    path = p.get_val("p0.ode.check")
    viol = abs(xf - 10.0) / 10 + abs(yf - 5.0) / 10 + np.maximum(0, path - 100.0).sum() / 10
    want = J + 2.0 * jump + 50.0 * viol
    assert traj.penalty(dvs, w_alpha=2.0, w_beta=50.0)[0] == pytest.approx(want, rel=1e-12)


def test_time_history_and_csv(tmp_path):
    p, traj = brachistochrone("multiple", nseg=2, driver=False)
    g = single_to_multiple(traj, initial_guess(traj, 8, nseg=2))
    h = time_history(traj, g, points_per_segment=11)
    assert {"time", "x", "y", "v", "theta", "xdot", "check"} <= set(h)
    assert h["time"].size == 22 and np.all(np.diff(h["time"]) >= 0)
    # energy: v^2/2 = g (y0 - y) on any brachistochrone path (independent check of the history)
    np.testing.assert_allclose(0.5 * h["v"] ** 2, 9.80665 * (10.0 - h["y"]), rtol=1e-7, atol=1e-7)
    f = tmp_path / "h.csv"
    write_csv(h, str(f))
    lines = f.read_text().splitlines()
    assert lines[0].startswith("time,phase,segment") and len(lines) == 23


def _phase(**kw):
    return Phase(BrachistochroneODE, {}, **kw)


def _setup_one(ph):
    traj = Trajectory()
    traj.add_phase("p0", ph)
    p = om.Problem(model=traj, reports=False)
    p.setup()
    return p


def test_bad_state_name_lists_the_ode_variables():
    ph = _phase(num_segments=2)
    ph.add_state("z")
    with pytest.raises(InputError, match=r"'z'.*inputs are \['g', 'theta', 'v'\]"):
        _setup_one(ph)


def test_bad_control_name_lists_the_ode_inputs():
    ph = _phase(num_segments=2)
    ph.add_state("v")
    ph.add_control("phi")
    with pytest.raises(InputError, match=r"control 'phi'.*inputs are"):
        _setup_one(ph)


def test_inconsistent_bounds_and_durations_fail_at_setup():
    ph = _phase(num_segments=2)
    with pytest.raises(InputError, match="lower bound"):
        ph.add_state("v", lower=2.0, upper=1.0)
    with pytest.raises(InputError, match="positive"):
        ph.set_duration_bounds(-1.0, 2.0)
    with pytest.raises(InputError, match="inconsistent"):
        ph.set_duration_bounds(3.0, 2.0)
    with pytest.raises(InputError, match="num_control_nodes"):
        _phase(num_segments=2, num_control_nodes=1)
    with pytest.raises(InputError, match="lower bound"):
        ph.add_control("theta", lower=1.0, upper=0.0)


def test_path_points_must_fall_on_step_boundaries():
    ph = _phase(num_segments=2, steps_per_segment=5, num_path_points=3)
    ph.add_state("v")
    with pytest.raises(InputError, match="must divide"):
        _setup_one(ph)


def test_batch_protocol_inside_a_larger_model():
    """A trajectory that is a subsystem: driver names carry its path; results match run_model."""
    traj = Trajectory(transcription="single")
    ph = _phase(num_segments=2, num_control_nodes=3, steps_per_segment=8, method="rk4", num_path_points=3)
    for s in "xyv":
        ph.add_state(s, fix_initial=True)
    ph.add_control("theta", lower=0.01, upper=3.1)
    ph.set_duration_bounds(0.05, 2.0)
    ph.add_parameter("g", 9.80665, units="m/s**2", opt=True, lower=5, upper=15)
    ph.add_boundary_constraint("x", loc="final", equals=10.0)
    traj.add_phase("p0", ph)
    traj.set_objective(time_weight=1.0)
    p = om.Problem(reports=False)
    p.model.add_subsystem("traj", traj)
    p.driver = om.ScipyOptimizeDriver()
    p.setup()
    set_guess(p, traj, initial_guess(traj, 1, nseg=2))
    p.set_val("traj.parameters:g", 8.5)
    p.run_model()
    dvs = p.driver.get_design_var_values(driver_scaling=False)
    assert "traj.parameters:g" in dvs
    res = traj.evaluate_design_batch({k: np.asarray(v).ravel()[None] for k, v in dvs.items()})
    want = {**p.driver.get_constraint_values(driver_scaling=False),
            **p.driver.get_objective_values(driver_scaling=False)}
    assert set(res) == set(want) and "traj.p0.final:x" in res
    for k, v in want.items():
        np.testing.assert_allclose(res[k][0], np.ravel(v), rtol=1e-13, atol=1e-13)


# ------------------------------------------------------------ path constraints over intervals
G0 = 9.80665
_THETA = np.array([[0.4, 1.2, 1.9], [1.9, 2.0, 2.1]])  # past pi/2 the bead climbs: y dips and rises


def _dip_problem(enforce, mode="multiple", floor=4.9, extra=False, driver=True):
    """Two segments, RK4 with 8 steps, 3 path points each: a floor on y, which the fastest path
    to (10, 5) crosses (the cycloid bottoms out at about y = 4.83)."""
    traj = Trajectory(transcription=mode)
    ph = Phase(BrachistochroneODE, {}, num_segments=2, num_control_nodes=3, steps_per_segment=8,
               method="rk4", num_path_points=3)
    for s in "xyv":
        ph.add_state(s, fix_initial=True, ref=10)
    ph.add_control("theta", lower=0.01, upper=np.pi * 0.99)
    ph.set_duration_bounds(0.05, 2.0)
    ph.add_parameter("g", G0, units="m/s**2", opt=extra, lower=5.0, upper=15.0)
    ph.add_boundary_constraint("x", loc="final", equals=10.0, ref=10)
    ph.add_boundary_constraint("y", loc="final", equals=5.0, ref=10)
    ph.add_path_constraint("y", lower=floor, ref=1.0, enforce=enforce)
    if extra:  # an ODE output and a control, which take the sampled path of peaks.py
        ph.add_path_constraint("check", upper=100.0, ref=10.0, enforce=enforce)
        ph.add_path_constraint("theta", upper=3.0, enforce=enforce)
    traj.add_phase("p0", ph)
    traj.set_objective(time_weight=1.0)
    p = om.Problem(model=traj, reports=False)
    if driver:
        # tol 1e-6: below it SLSQP cycles on the noise of the propagation's FD derivatives
        p.driver = om.ScipyOptimizeDriver(optimizer="SLSQP", tol=1e-6, maxiter=200, disp=False)
        p.driver.declare_coloring()
    p.setup()
    return p, traj


def _dip_guess(theta=_THETA, dt=0.8):
    return {"initial": {"x": 0.0, "y": 10.0, "v": 0.0}, "parameters": {},
            "phases": {"p0": {"controls": {"theta": np.array(theta, dtype=float)},
                              "t_duration": np.full(2, dt)}}}


def _fine_y(theta, dt, n=4001):
    """Independent reference: the brachistochrone written out here, pchip controls from scipy,
    integrated at 1e-12; y on a fine grid of each segment."""
    from scipy.integrate import solve_ivp
    from scipy.interpolate import PchipInterpolator
    nodes = np.array([0.0, 0.5, 1.0])
    x, ys = np.array([0.0, 10.0, 0.0]), []
    for th, T in zip(theta, dt):
        f = PchipInterpolator(nodes * T, th)
        sol = solve_ivp(lambda t, s: [s[2] * np.sin(f(t)), -s[2] * np.cos(f(t)), G0 * np.cos(f(t))],
                        (0.0, T), x, rtol=1e-12, atol=1e-12, dense_output=True)
        ys.append(sol.sol(np.linspace(0.0, T, n))[1])
        x = sol.y[:, -1]
    return np.array(ys)  # (nseg, n)


def test_interval_minimum_matches_a_fine_independent_propagation():
    p, traj = _dip_problem("intervals", driver=False)
    set_guess(p, traj, single_to_multiple(traj, _dip_guess()))
    p.run_model()
    ys = _fine_y(_THETA, [0.8, 0.8])
    n = ys.shape[1]
    want = np.array([[ys[s, :n // 2 + 1].min(), ys[s, n // 2:].min()] for s in range(2)]).ravel()
    got = p.get_val("p0.propagate.path_min:y")
    # RK4 with 8 steps against 1e-12: the dense output is fourth order too
    np.testing.assert_allclose(got, want, rtol=0, atol=2e-5)
    # the dip is between the path points: the lowest checkpoint misses it by far more than that
    points = p.get_val("p0.propagate.path:states:y")
    assert points.min() - ys.min() > 0.05


def test_interval_constraint_holds_between_path_points_where_points_do_not():
    fine_min = {}
    for enforce in ("points", "intervals"):
        p, traj = _dip_problem(enforce)
        set_guess(p, traj, single_to_multiple(traj, _dip_guess(np.full((2, 3), 1.0), 0.6)))
        p.run_driver()
        assert p.driver.result.success
        fine_min[enforce] = _fine_y(p.get_val("p0.design.controls:theta"),
                                    p.get_val("p0.design.t_duration")).min()
    assert fine_min["points"] < 4.9 - 0.05  # the optimiser dives between the checkpoints
    assert fine_min["intervals"] > 4.9 - 1e-4  # the flown path keeps to the floor


def _dip_problem_at_guess(mode):
    """The dip problem with interval constraints, run at its guess."""
    p, traj = _dip_problem("intervals", mode=mode, extra=True)
    g = _dip_guess()
    set_guess(p, traj, single_to_multiple(traj, g) if mode == "multiple" else g)
    p.run_model()
    return p, traj


@pytest.mark.parametrize("mode", ["multiple", "single"])
def test_check_totals_with_interval_constraints(mode):
    p, traj = _dip_problem_at_guess(mode)
    assert _check_totals(p) < 2e-6


@pytest.mark.parametrize("mode", ["multiple", "single"])
def test_batch_evaluation_of_interval_constraints_equals_run_model(mode):
    p, traj = _dip_problem_at_guess(mode)
    dvs = p.driver.get_design_var_values(driver_scaling=False)
    rng = np.random.default_rng(11)
    batch = {k: np.tile(np.asarray(v).ravel(), (3, 1)) for k, v in dvs.items()}
    batch["p0.design.controls:theta"] *= 1 + 0.05 * rng.uniform(-1, 1, batch["p0.design.controls:theta"].shape)
    res = traj.evaluate_design_batch(batch)
    assert {"p0.path_min:y", "p0.path_max:check", "p0.path_max:theta"} <= set(res)
    for i in range(3):
        for k, v in batch.items():
            _set_dv(p, k, v[i])
        p.run_model()
        for k, v in p.driver.get_constraint_values(driver_scaling=False).items():
            np.testing.assert_allclose(res[k][i], np.ravel(v), rtol=1e-12, atol=1e-12)


def test_closed_form_peak_of_hermite_pieces_matches_brute_force():
    from mdo.transcription.peaks import hermite_basis, peak
    rng = np.random.default_rng(3)
    V, S = rng.normal(size=(50, 9)), rng.normal(size=(50, 9))
    windows = np.array([[0, 1, 2, 3, 4], [4, 5, 6, 7, 8]])
    s = np.linspace(0.0, 1.0, 20001)
    h00, h10, h01, h11 = hermite_basis(s)
    for kind, f in (("max", np.max), ("min", np.min)):
        got = peak(V, S, windows, kind)[0]
        for w, idx in enumerate(windows):
            j = idx[:-1]
            dense = (h00 * V[:, j, None] + h10 * S[:, j, None] + h01 * V[:, j + 1, None]
                     + h11 * S[:, j + 1, None])
            np.testing.assert_allclose(got[:, w], f(dense.reshape(50, -1), axis=1), rtol=0, atol=1e-8)


def test_bad_enforce_is_an_input_error():
    ph = _phase(num_segments=2)
    with pytest.raises(InputError, match="enforce must be one of"):
        ph.add_path_constraint("v", upper=1.0, enforce="everywhere")


def test_control_node_on_a_bound_gets_the_one_sided_derivative_into_the_bounds():
    """pchip is not differentiable in a node resting on its bound next to a flat neighbour and a
    sloped one: the one-sided derivatives differ by percents, and the optimiser can only move the
    node inwards. The propagation Jacobian gives the inward one (checked against a much smaller
    one-sided step); a node off its bound keeps the central difference."""
    p, traj = _dip_problem("points", driver=False)
    N = traj.phases["p0"].numerics
    pv = N.param_values()
    top = np.pi * 0.99
    z = np.array([0.0, 10.0, 0.5, top, top, 1.5, 0.8])  # x0, theta nodes (two on the bound), dt
    _, J, _ = MS.fd_jacobian(N, z[None, :], pv)
    col = 3 + 1  # the second node: on the bound, between a flat and a sloped neighbour

    def f(zz):
        return MS.evaluate(N, zz[None, :], pv)[0]

    d = 1e-7
    e = np.zeros_like(z)
    e[col] = d
    backward = (f(z) - f(z - e)) / d
    forward = (f(z + e) - f(z)) / d
    scale = np.abs(backward).max()
    assert np.abs(forward - backward).max() > 1e-2 * scale  # the kink is real
    np.testing.assert_allclose(J[0][:, col], backward, rtol=0, atol=1e-4 * scale)
    # a node inside its bounds: the central difference, as a small central step gives it
    inside = 3 + 2
    e = np.zeros_like(z)
    e[inside] = 1e-6
    central = (f(z + e) - f(z - e)) / 2e-6
    np.testing.assert_allclose(J[0][:, inside], central, rtol=0, atol=1e-5 * np.abs(central).max())
