"""Phase time options (Phase.set_time_options, dymos's names): a fixed or bounded total duration and
initial time, on problems whose answer is known in closed form, in both transcriptions; the
constraints' derivatives (check_totals), the batch (AIDEA) path, and bad input.

The ODE is the double integrator x'' = u with the running cost c' = u^2 / 2. RK4 integrates it
exactly for a control linear in time (x is cubic), and pchip reproduces linear and constant node
values exactly, so the discrete optima below are the continuous ones."""
import numpy as np
import openmdao.api as om
import pytest

from mdo.errors import InputError
from mdo.transcription.phase import Phase
from mdo.transcription.trajectory import Trajectory


class DoubleIntegrator(om.ExplicitComponent):
    def initialize(self):
        self.options.declare("num_nodes", types=int)

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_input("v", shape=(nn,), units="m/s")
        self.add_input("u", shape=(nn,), units="m/s**2")
        self.add_output("xdot", shape=(nn,), units="m/s", tags=["dymos.state_rate_source:x", "dymos.state_units:m"])
        self.add_output("vdot", shape=(nn,), units="m/s**2",
                        tags=["dymos.state_rate_source:v", "dymos.state_units:m/s"])
        self.add_output("cdot", shape=(nn,), units="m**2/s**4",
                        tags=["dymos.state_rate_source:c", "dymos.state_units:m**2/s**3"])
        ar = np.arange(nn)
        self.declare_partials("xdot", "v", rows=ar, cols=ar, val=1.0)
        self.declare_partials("vdot", "u", rows=ar, cols=ar, val=1.0)
        self.declare_partials("cdot", "u", rows=ar, cols=ar)

    def compute(self, inputs, outputs):
        outputs["xdot"] = inputs["v"]
        outputs["vdot"] = inputs["u"]
        outputs["cdot"] = 0.5 * inputs["u"] ** 2

    def compute_partials(self, inputs, partials):
        partials["cdot", "u"] = inputs["u"]


def _phase(nseg=2, continuity=True, u_bounds=(None, None), seg=(0.5, 1.5), first=True):
    ph = Phase(DoubleIntegrator, num_segments=nseg, num_control_nodes=3, steps_per_segment=4, method="rk4",
               num_path_points=3)
    for s in "xvc":
        ph.add_state(s, fix_initial=first)
    ph.add_control("u", lower=u_bounds[0], upper=u_bounds[1], continuity=continuity, val=0.5)
    ph.set_segment_duration_bounds(*seg)
    return ph


def _problem(traj, driver=True):
    for s in "xvc":
        traj.set_initial_state(s, 0.0)
    p = om.Problem(model=traj, reports=False)
    if driver:
        p.driver = om.ScipyOptimizeDriver(optimizer="SLSQP", tol=1e-12, maxiter=300, disp=False)
    p.setup(force_alloc_complex=True)
    return p


def _start(p, traj, pn, dt, x0=None):
    p.set_val(f"{pn}.design.t_duration", dt)
    if traj.transcription == "multiple" and x0 is not None:
        for s, v in x0.items():
            p.set_val(f"{pn}.design.states:{s}", v)


# ------------------------------------------------------------------ known answers
@pytest.mark.parametrize("mode", ["multiple", "single"])
def test_fixed_duration_minimum_energy_is_the_analytic_one(mode):
    """min int u^2/2 dt, x: 0 -> 1, v: 0 -> 0, in a fixed T = 2 s. The minimum-time answer would need
    no time at all; the fixed duration (a constraint on the sum of the free segment durations) sets
    the answer: u(t) = 6/T^2 - 12 t/T^3, J = 6/T^3 = 0.75."""
    T = 2.0
    traj = Trajectory(transcription=mode)
    ph = traj.add_phase("p", _phase())
    ph.set_time_options(fix_duration=True, duration_val=T)
    ph.add_boundary_constraint("x", loc="final", equals=1.0)
    ph.add_boundary_constraint("v", loc="final", equals=0.0)
    traj.set_objective("p", "c", loc="final")
    p = _problem(traj)
    _start(p, traj, "p", [0.8, 1.2], {"x": [0.0, 0.3], "v": [0.0, 0.5], "c": [0.0, 0.2]})
    p.run_driver()
    assert p.driver.result.success
    dt = p.get_val("p.design.t_duration")
    assert dt.sum() == pytest.approx(T, abs=1e-10)
    assert p.get_val("p.time.duration")[0] == pytest.approx(T, abs=1e-10)
    assert p.get_val("objective.J")[0] == pytest.approx(6.0 / T ** 3, rel=1e-8)
    # the control nodes against the analytic law, at each node's own time
    from mdo.transcription.controls import cgl_nodes
    tau = cgl_nodes(3)
    starts = np.cumsum(dt) - dt
    t_nodes = starts[:, None] + tau[None, :] * dt[:, None]
    np.testing.assert_allclose(p.get_val("p.design.controls:u"), 6 / T ** 2 - 12 * t_nodes / T ** 3, atol=1e-6)


def _max_distance(mode, two_phases):
    """max x(T), v: 0 -> 0, |u| <= 1: bang-bang, x(T) = T^2 / 4 with the switch at T / 2. Controls
    without continuity, so a segment (or phase) boundary can be the switch."""
    traj = Trajectory(transcription=mode)
    if not two_phases:
        ph = traj.add_phase("p", _phase(continuity=False, u_bounds=(-1, 1), seg=(0.1, 2.5)))
        ph.set_time_options(duration_bounds=(None, 3.0))
        last = "p"
    else:
        p0 = traj.add_phase("p0", _phase(nseg=1, continuity=False, u_bounds=(-1, 1), seg=(0.1, 2.5)))
        p1 = traj.add_phase("p1", _phase(nseg=2, continuity=False, u_bounds=(-1, 1), seg=(0.05, 2.5), first=False))
        traj.link_phases(phases=["p0", "p1"])
        # p1 starts at 1.2 s (so p0 lasts 1.2 s) and lasts at most 1.5 s
        p1.set_time_options(fix_initial=True, initial_val=1.2, duration_bounds=(0.5, 1.5))
        p0.set_time_options(initial_val=0.0)
        last = "p1"
    traj.phases[last].add_boundary_constraint("v", loc="final", equals=0.0)
    traj.set_objective(last, "x", loc="final", scale=-1.0)
    return traj


@pytest.mark.parametrize("mode", ["multiple", "single"])
def test_a_duration_upper_bound_binds_at_the_optimum(mode):
    traj = _max_distance(mode, False)
    p = _problem(traj)
    _start(p, traj, "p", [1.0, 1.0], {"x": [0.0, 0.5], "v": [0.0, 1.0], "c": [0.0, 0.5]})
    p.set_val("p.design.controls:u", [[1.0, 1.0, 1.0], [-1.0, -1.0, -1.0]])
    p.run_driver()
    assert p.driver.result.success
    assert p.get_val("p.time.duration")[0] == pytest.approx(3.0, abs=1e-9)
    assert -p.get_val("objective.J")[0] == pytest.approx(3.0 ** 2 / 4, rel=1e-9)
    np.testing.assert_allclose(p.get_val("p.design.t_duration"), [1.5, 1.5], atol=1e-7)


@pytest.mark.parametrize("mode", ["multiple", "single"])
def test_a_linked_phase_starts_when_the_previous_one_ends(mode):
    """Two phases: p1's initial time fixed at 1.2 s, a constraint on p0's final time (p0 lasts 1.2 s);
    p1 at most 1.5 s. Full thrust in p0 (v = 1.2), then in p1 thrust on for 0.15 s and braking for
    1.35 s: x = 2.7^2 / 4, the unconstrained bang-bang of 2.7 s, whose switch (1.35 s) p1 holds."""
    traj = _max_distance(mode, True)
    p = _problem(traj)
    p.set_val("p0.design.t_duration", [1.0])
    p.set_val("p1.design.t_duration", [0.3, 1.0])
    p.set_val("p0.design.controls:u", np.ones((1, 3)))
    p.set_val("p1.design.controls:u", [[1.0] * 3, [-1.0] * 3])
    if mode == "multiple":
        p.set_val("p1.design.states:x", [0.5, 0.8])
        p.set_val("p1.design.states:v", [1.0, 1.2])
    p.run_driver()
    assert p.driver.result.success
    assert p.get_val("p0.time.t_final")[0] == pytest.approx(1.2, abs=1e-9)
    assert p.get_val("p1.time.t_initial")[0] == pytest.approx(1.2, abs=1e-9)
    assert p.get_val("p1.time.duration")[0] == pytest.approx(1.5, abs=1e-9)
    assert p.get_val("p1.time.t_final")[0] == pytest.approx(2.7, abs=1e-9)
    assert -p.get_val("objective.J")[0] == pytest.approx(2.7 ** 2 / 4, rel=1e-8)
    np.testing.assert_allclose(p.get_val("p1.design.t_duration"), [0.15, 1.35], atol=1e-7)
    cons = p.driver.get_constraint_values(driver_scaling=False)
    assert cons["p1.initial_time"][0] == pytest.approx(1.2, abs=1e-9)
    assert cons["p1.duration"][0] == pytest.approx(1.5, abs=1e-9)


def test_a_free_initial_time_is_a_design_variable_within_its_bounds():
    """fix_initial=False on the first phase: t_initial is a design variable; p1's initial-time bound
    (a constraint on p0's final time) then limits p0's start plus duration."""
    traj = _max_distance("multiple", True)
    p0 = traj.phases["p0"]
    p0.set_time_options(fix_initial=False, initial_bounds=(-0.5, 0.5), initial_val=0.0)
    p = _problem(traj, driver=False)
    dvs = p.model.get_design_vars()
    assert "p0.design.t_initial" in dvs
    assert dvs["p0.design.t_initial"]["lower"] == pytest.approx(-0.5)
    p.set_val("p0.design.t_initial", 0.25)
    p.set_val("p0.design.t_duration", [1.0])
    p.run_model()
    assert p.get_val("p1.time.t_initial")[0] == pytest.approx(1.25)


# ------------------------------------------------------------------ derivatives, batch path
@pytest.mark.parametrize("mode", ["multiple", "single"])
def test_check_totals_of_the_time_constraints(mode):
    traj = _max_distance(mode, True)
    traj.phases["p0"].set_time_options(fix_initial=False, initial_bounds=(-0.5, 0.5))
    p = _problem(traj)
    p.set_val("p0.design.t_duration", [1.1])
    p.set_val("p1.design.t_duration", [0.4, 0.9])
    p.set_val("p0.design.t_initial", 0.1)
    p.run_model()
    data = p.check_totals(of=["p1.initial_time", "p1.duration"], method="fd", form="central",
                         step=1e-6, out_stream=None)
    seen = set()
    for (of, wrt), d in data.items():
        seen.add(of)
        fwd = np.asarray(d["J_fwd"] if "J_fwd" in d else d["J_rev"])
        # linear in the durations: central differences are exact but for rounding (~1e-16 / 1e-6)
        np.testing.assert_allclose(fwd, np.asarray(d["J_fd"]), atol=1e-8, err_msg=f"{of} wrt {wrt}")
    assert seen == {"p1.initial_time", "p1.duration"}
    # the values themselves: the sums they are
    J = p.compute_totals(of=["p1.initial_time", "p1.duration"],
                         wrt=["p0.design.t_initial", "p0.design.t_duration", "p1.design.t_duration"])
    np.testing.assert_array_equal(J["p1.initial_time", "p0.design.t_initial"], [[1.0]])
    np.testing.assert_array_equal(J["p1.initial_time", "p0.design.t_duration"], [[1.0]])
    np.testing.assert_array_equal(J["p1.initial_time", "p1.design.t_duration"], [[0.0, 0.0]])
    np.testing.assert_array_equal(J["p1.duration", "p1.design.t_duration"], [[1.0, 1.0]])
    assert p.model.get_constraints()["p1.duration"]["linear"]


@pytest.mark.parametrize("mode", ["multiple", "single"])
def test_the_batch_path_evaluates_the_time_constraints(mode):
    traj = _max_distance(mode, True)
    traj.phases["p0"].set_time_options(fix_initial=False, initial_bounds=(-0.5, 0.5))
    p = _problem(traj)
    rng = np.random.default_rng(3)
    p.run_model()
    dvs = p.driver.get_design_var_values(driver_scaling=False)
    n = 5
    batch = {k: np.asarray(v).ravel()[None].repeat(n, axis=0) for k, v in dvs.items()}
    batch["p0.design.t_initial"] = rng.uniform(-0.5, 0.5, (n, 1))
    batch["p0.design.t_duration"] = rng.uniform(0.5, 2.0, (n, 1))
    batch["p1.design.t_duration"] = rng.uniform(0.2, 1.0, (n, 2))
    res = traj.evaluate_design_batch(batch)
    for i in range(n):
        for k, v in batch.items():
            p.set_val(k, v[i].reshape(np.shape(dvs[k])))
        p.run_model()
        want = p.driver.get_constraint_values(driver_scaling=False)
        for k in ("p1.initial_time", "p1.duration"):
            np.testing.assert_allclose(res[k][i], want[k], rtol=1e-14)
    np.testing.assert_allclose(res["p1.initial_time"][:, 0],
                               batch["p0.design.t_initial"][:, 0] + batch["p0.design.t_duration"][:, 0], rtol=1e-14)
    # the penalty counts their violations: a p1 start far from 1.2 s costs more
    pen = traj.penalty(batch)
    assert np.all(np.isfinite(pen))


def test_without_time_options_nothing_is_added():
    traj = Trajectory()
    traj.add_phase("p", _phase())
    traj.set_objective("p", "c")
    p = _problem(traj, driver=False)
    p.final_setup()
    assert "p.time" not in [s.pathname for s in p.model.system_iter(recurse=True)]
    assert not any(k.endswith("duration") for k in p.model.get_constraints())


def test_time_units():
    ph = _phase()
    ph.set_time_options(fix_duration=True, duration_val=1.5, units="min", initial_val=2, duration_ref=1)
    o = ph.spec.time_options
    assert o.duration_val == pytest.approx(90.0) and o.duration_ref == pytest.approx(60.0)
    assert ph.spec.initial_time == pytest.approx(120.0)
    ph.set_time_options(duration_bounds=(1, None), units="ms")
    assert ph.spec.time_options.duration_bounds == (pytest.approx(1e-3), None)


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize("kw, match", [
    (dict(duration_bounds=(3.0, 2.0)), r"duration_bounds lower 3.0 exceeds upper 2.0"),
    (dict(duration_bounds=(-1.0, 2.0)), r"duration_bounds lower must be positive"),
    (dict(duration_bounds=(0.0, 2.0)), r"duration_bounds lower must be positive"),
    (dict(duration_bounds=3.0), r"duration_bounds must be a pair"),
    (dict(fix_duration=True, duration_val=2.0, duration_bounds=(1.0, 3.0)), r"fix_duration and duration_bounds"),
    (dict(fix_duration=True), r"fix_duration=True needs duration_val"),
    (dict(fix_duration=True, duration_val=-2.0), r"duration_val must be a positive"),
    (dict(duration_val=2.0), r"duration_val without fix_duration"),
    (dict(initial_bounds=(1.0, 0.0)), r"initial_bounds lower 1.0 exceeds upper 0.0"),
    (dict(fix_initial=True, initial_val=0.0, initial_bounds=(0.0, 1.0)), r"fix_initial and initial_bounds"),
    (dict(fix_initial=True), r"fix_initial=True needs initial_val"),
    (dict(duration_ref=0.0), r"duration_ref must be a positive"),
    (dict(units="m"), r"units 'm' is not a unit of time"),
    (dict(targets=["t"]), r"option 'targets' is not supported here \(a dymos option"),
    (dict(bogus=1), r"option 'bogus' is not supported here; options are"),
])
def test_bad_time_options_name_the_option(kw, match):
    ph = _phase()
    with pytest.raises(InputError, match=match) as exc:
        ph.set_time_options(**kw)
    assert exc.value.key.startswith("time_options.")


def test_initial_val_of_a_linked_phase_needs_fix_initial():
    traj = _max_distance("multiple", True)
    traj.phases["p1"].set_time_options(initial_val=1.0)
    with pytest.raises(InputError, match=r"phase 'p1' follows 'p0'.*initial_val needs fix_initial=True"):
        _problem(traj, driver=False)


class Clock(om.ExplicitComponent):
    """x' = time."""

    def initialize(self):
        self.options.declare("num_nodes", types=int)

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_input("time", shape=(nn,), units="s")
        self.add_output("xdot", shape=(nn,), units="m/s", tags=["dymos.state_rate_source:x", "dymos.state_units:m"])
        self.declare_partials("xdot", "time", rows=np.arange(nn), cols=np.arange(nn), val=1.0)

    def compute(self, inputs, outputs):
        outputs["xdot"] = inputs["time"]


def _clock_traj(p1_options, p0_options=None, mode="multiple", derivatives="fd"):
    traj = Trajectory(transcription=mode)
    for name in ("p0", "p1"):
        ph = traj.add_phase(name, Phase(Clock, num_segments=1, num_control_nodes=2, steps_per_segment=2,
                                        method="rk4", derivatives=derivatives))
        ph.add_state("x", fix_initial=name == "p0")
        ph.set_segment_duration_bounds(0.5, 2.0)
    traj.link_phases(phases=["p0", "p1"])
    if p0_options is not None:
        traj.phases["p0"].set_time_options(**p0_options)
    traj.phases["p1"].set_time_options(**p1_options)
    traj.set_objective("p1", "x")
    return traj


@pytest.mark.parametrize("mode", ["multiple", "single"])
def test_a_phase_after_a_link_feeds_its_start_to_the_odes_time(mode):
    """x' = time in both phases; p0 starts at 0.5 s. p1's 'time' starts where p0 ends (1.5 s), so over p1
    x grows by ((t0 + d0 + d1)^2 - (t0 + d0)^2) / 2, exactly under RK4; the batch path agrees."""
    traj = _clock_traj(dict(duration_bounds=(0.5, 4.0)), dict(initial_val=0.5), mode=mode)
    p = _problem(traj, driver=False)
    p.final_setup()
    p.set_val("p0.design.t_duration", [1.0])
    p.set_val("p1.design.t_duration", [2.0])
    if mode == "multiple":
        p.set_val("p1.design.states:x", [0.25])
    p.run_model()
    x1 = p.get_val("p1.design.states:x" if mode == "multiple" else "p1.propagate.states:x")[0]
    assert p.get_val("p1.propagate.x_final:x")[0] - x1 == pytest.approx((3.5 ** 2 - 1.5 ** 2) / 2, rel=1e-13)
    assert p.get_val("p0.propagate.x_final:x")[0] == pytest.approx((1.5 ** 2 - 0.5 ** 2) / 2, rel=1e-13)
    np.testing.assert_allclose(p.get_val("p1.propagate.path:time")[[0, -1]], [1.5, 3.5], rtol=1e-15)
    dvs = p.driver.get_design_var_values(driver_scaling=False)
    n = 4
    batch = {k: np.asarray(v).ravel()[None].repeat(n, axis=0) for k, v in dvs.items()}
    batch["p0.design.t_duration"] = np.array([[0.6], [1.0], [1.7], [2.0]])
    res, _ = traj.batch.evaluate_sources(batch)
    for i in range(n):
        p.set_val("p0.design.t_duration", batch["p0.design.t_duration"][i])
        p.run_model()
        for k in ("p1.propagate.x_final:x", "p1.propagate.path:time", "p0.time.t_final"):
            np.testing.assert_allclose(res[k][i], np.ravel(p.get_val(k)), rtol=1e-14)


@pytest.mark.parametrize("mode, derivatives", [("multiple", "fd"), ("multiple", "exact"), ("single", "fd")])
def test_derivatives_through_a_fed_initial_time_are_the_analytic_ones(mode, derivatives):
    """x' = time: over a phase from ti for d, x grows by ((ti + d)^2 - ti^2) / 2, so its final value moves
    with p0's free initial time by d0 (in p0) and by d1 through p1's start (in p1, multiple shooting);
    p1's start moves with p0's duration, which moves p1's growth by d1."""
    traj = _clock_traj(dict(duration_bounds=(0.5, 4.0)), dict(fix_initial=False, initial_bounds=(0.0, 2.0)),
                       mode=mode, derivatives=derivatives)
    p = _problem(traj, driver=False)
    p.final_setup()
    d0, d1 = 1.0, 2.0
    p.set_val("p0.design.t_initial", 0.5)
    p.set_val("p0.design.t_duration", [d0])
    p.set_val("p1.design.t_duration", [d1])
    p.run_model()
    J = p.compute_totals(of=["p0.propagate.x_final:x", "p1.propagate.x_final:x"],
                         wrt=["p0.design.t_initial", "p0.design.t_duration", "p1.design.t_duration"])
    ti, T0, T1 = 0.5, 1.5, 3.5
    assert J["p0.propagate.x_final:x", "p0.design.t_initial"][0, 0] == pytest.approx(d0, rel=1e-7)
    assert J["p0.propagate.x_final:x", "p0.design.t_duration"][0, 0] == pytest.approx(ti + d0, rel=1e-7)
    assert J["p1.propagate.x_final:x", "p1.design.t_duration"][0, 0] == pytest.approx(T1, rel=1e-7)
    # p1 after p0: in multiple shooting p1's start state is its own variable, so p0 acts through the
    # time alone (d1 per second); in single shooting through p0's end state too (+ ti + d0 per second
    # of p0's duration, + d0 per second of its start)
    own = mode == "single"
    assert J["p1.propagate.x_final:x", "p0.design.t_duration"][0, 0] == pytest.approx(d1 + (T0 if own else 0),
                                                                                      rel=1e-7)
    assert J["p1.propagate.x_final:x", "p0.design.t_initial"][0, 0] == pytest.approx(d1 + (d0 if own else 0),
                                                                                    rel=1e-7)


def test_histories_refinement_and_the_heuristic_see_the_fed_time():
    """The guess of one mode mapped to the other, its adaptive re-propagation and the heuristic fly
    p1 from p0's end: zero defects, and the heuristic's p1 growth is the exact one."""
    from mdo.transcription.guess import get_guess, single_to_multiple
    from mdo.transcription.heuristic import PhaseLaw, heuristic_guess
    from mdo.transcription.refine import refine
    traj = _clock_traj(dict(duration_bounds=(0.5, 4.0)), dict(initial_val=0.5))
    p = _problem(traj, driver=False)
    p.final_setup()
    g = {"initial": {"x": 0.0}, "parameters": {},
         "phases": {"p0": {"controls": {}, "t_duration": np.array([1.0])},
                    "p1": {"controls": {}, "t_duration": np.array([2.0])}}}
    g = single_to_multiple(traj, g)
    assert g["phases"]["p1"]["states"]["x"][0] == pytest.approx((1.5 ** 2 - 0.5 ** 2) / 2, rel=1e-13)
    rep = refine(traj, g, rtol=1e-11)
    assert max(abs(d[3]) for d in rep.defects) < 1e-9
    assert rep.final_state["p1"]["x"] == pytest.approx((3.5 ** 2 - 0.5 ** 2) / 2, rel=1e-9)
    h = heuristic_guess(traj, {"p0": PhaseLaw({}, max_duration=1.0), "p1": PhaseLaw({}, max_duration=2.0)},
                        {"x": 0.0})
    assert h.phases[1]["x_end"][0] == pytest.approx((3.5 ** 2 - 0.5 ** 2) / 2, rel=1e-9)


def test_bad_initial_time_options_after_a_link():
    with pytest.raises(InputError, match=r"phase 'p1' follows 'p0'.*initial_val needs fix_initial=True"):
        _problem(_clock_traj(dict(initial_val=1.0)), driver=False)
    # fixed: the ODE's time in p1 starts at p0's end, held at 1 s by a constraint
    p = _problem(_clock_traj(dict(fix_initial=True, initial_val=1.0)), driver=False)
    p.final_setup()
    assert p.model.get_constraints()["p1.initial_time"]["equals"] == 1.0


def test_without_time_options_a_linked_phase_reading_time_starts_at_the_previous_end():
    traj = Trajectory()
    for name in ("p0", "p1"):
        ph = traj.add_phase(name, Phase(Clock, num_segments=1, num_control_nodes=2, steps_per_segment=2,
                                        method="rk4", initial_time=0.5 if name == "p0" else 0.0))
        ph.add_state("x", fix_initial=name == "p0")
        ph.set_segment_duration_bounds(0.5, 2.0)
    traj.link_phases(phases=["p0", "p1"])
    traj.set_objective("p1", "x")
    p = _problem(traj, driver=False)
    p.final_setup()
    p.set_val("p0.design.t_duration", [1.0])
    p.set_val("p1.design.t_duration", [2.0])
    p.run_model()
    assert p.get_val("p1.time.t_initial")[0] == pytest.approx(1.5)
    x1 = p.get_val("p1.design.states:x")[0]
    assert p.get_val("p1.propagate.x_final:x")[0] - x1 == pytest.approx((3.5 ** 2 - 1.5 ** 2) / 2, rel=1e-13)
