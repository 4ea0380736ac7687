"""Any OpenMDAO ODE in a phase: a bare component (not a Group), a phase without parameters, and a
time-dependent ODE (dymos's `time` and `time_phase` inputs) with known solutions, in both
transcriptions and with both kinds of propagation derivatives."""
import numpy as np
from mdo.transcription import MultipleShooting

MS = MultipleShooting()  # the lanes of multiple shooting: one per segment
import openmdao.api as om
import pytest

from mdo.transcription.guess import get_guess, set_guess, single_to_multiple
from mdo.transcription.history import time_history
from mdo.transcription.phase import Phase
from mdo.transcription.refine import refine
from mdo.transcription.trajectory import Trajectory
from test_sensitivities import _rel, _richardson_totals


class Push(om.ExplicitComponent):
    """x' = u: a bare component, no parameters."""

    def initialize(self):
        self.options.declare("num_nodes", types=int)

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_input("u", shape=(nn,), units="m/s")
        self.add_output("xdot", shape=(nn,), units="m/s", tags=["dymos.state_rate_source:x",
                                                                "dymos.state_units:m"])
        ar = np.arange(nn)
        self.declare_partials("xdot", "u", rows=ar, cols=ar, val=1.0)

    def compute(self, inputs, outputs):
        outputs["xdot"] = inputs["u"]


def _min_time_push(ode, transcription, u_bounds, segment_bounds, target, derivatives="fd", val=0.0, num_segments=2):
    """Minimum time for x' = u from x = 0 to x = target with u in u_bounds: the problem, set up."""
    traj = Trajectory(transcription=transcription)
    ph = Phase(ode, num_segments=num_segments, num_control_nodes=3, steps_per_segment=4, derivatives=derivatives)
    ph.add_state("x", fix_initial=True)
    ph.add_control("u", lower=u_bounds[0], upper=u_bounds[1], val=val)
    ph.set_segment_duration_bounds(*segment_bounds)
    ph.add_boundary_constraint("x", loc="final", equals=target)
    traj.add_phase("p", ph)
    traj.set_objective(time_weight=1.0)
    p = om.Problem(model=traj, reports=False)
    p.driver = om.ScipyOptimizeDriver(optimizer="SLSQP", tol=1e-10, disp=False)
    p.setup()
    return p, traj


@pytest.mark.parametrize("derivatives", ["exact", "fd"])
def test_a_bare_component_without_parameters_is_an_ode(derivatives):
    """Minimum time to x = 1 at |u| <= 1 from rest: T = 1."""
    p, traj = _min_time_push(Push, "multiple", derivatives=derivatives, u_bounds=(-1.0, 1.0), val=0.5,
                             segment_bounds=(0.05, 2.0), target=1.0)
    p.set_val("p.design.t_duration", [0.5, 0.5])
    p.set_val("p.design.states:x", [0.0, 0.25])
    p.run_driver()
    assert p.driver.result.success
    assert p.get_val("p.design.t_duration").sum() == pytest.approx(1.0, abs=1e-8)


class Drift(om.ExplicitComponent):
    """x' = u + time (or time_phase), c' = u^2 / 2: the time enters the dynamics."""

    def initialize(self):
        self.options.declare("num_nodes", types=int)
        self.options.declare("clock", default="time")
        self.options.declare("units", default="s")

    def setup(self):
        nn = self.options["num_nodes"]
        clock = self.options["clock"]
        self.add_input("u", shape=(nn,))
        self.add_input(clock, shape=(nn,), units=self.options["units"])
        self.add_output("xdot", shape=(nn,), tags=["dymos.state_rate_source:x"])
        self.add_output("cdot", shape=(nn,), tags=["dymos.state_rate_source:c"])
        ar = np.arange(nn)
        self.declare_partials("xdot", "u", rows=ar, cols=ar, val=1.0)
        # the clock in minutes: d xdot / d clock = 60 so that xdot = u + t in seconds
        self._k = 60.0 if self.options["units"] == "min" else 1.0
        self.declare_partials("xdot", clock, rows=ar, cols=ar, val=self._k)
        self.declare_partials("cdot", "u", rows=ar, cols=ar)

    def compute(self, inputs, outputs):
        outputs["xdot"] = inputs["u"] + self._k * inputs[self.options["clock"]]
        outputs["cdot"] = 0.5 * inputs["u"] ** 2

    def compute_partials(self, inputs, partials):
        partials["cdot", "u"] = inputs["u"]


def _drift_problem(transcription, derivatives, clock="time", t_initial=1.0, units="s", driver=True,
                   interp="pchip"):
    """x(0) = 0 to x(1) = 1 + int of the clock over the phase, minimum int u^2 / 2: u = 1/2, J = 1/8
    (ignoring the clock would give J = 1/2 - (the clock's integral)... not 1/8)."""
    traj = Trajectory(transcription=transcription)
    ph = Phase(Drift, {"clock": clock, "units": units}, num_segments=3, num_control_nodes=3,
               steps_per_segment=4, method="rk4", derivatives=derivatives, initial_time=t_initial,
               control_interp=interp)
    ph.add_state("x", fix_initial=True)
    ph.add_state("c", fix_initial=True)
    ph.add_control("u", val=0.2)
    ph.set_duration_bounds(1.0 / 3.0, 1.0 / 3.0)
    # the clock's integral over [t0, t0 + 1]: t0 + 1/2 for time, 1/2 for time_phase
    clock_int = (t_initial if clock == "time" else 0.0) + 0.5
    ph.add_boundary_constraint("x", loc="final", equals=0.5 + clock_int)
    traj.add_phase("p", ph)
    traj.set_objective("p", "c", loc="final")
    p = om.Problem(model=traj, reports=False)
    if driver:
        # finite-difference propagation derivatives: SLSQP cycles on their noise below ~1e-8
        p.driver = om.ScipyOptimizeDriver(optimizer="SLSQP", tol=1e-12 if derivatives == "exact" else 1e-8,
                                          disp=False)
        p.driver.declare_coloring()
    p.setup()
    return p, traj


def _drift_guess(u=0.2):
    return {"initial": {"x": 0.0, "c": 0.0}, "parameters": {},
            "phases": {"p": {"controls": {"u": np.array([[u, u + 0.1, u + 0.3]] * 3)},
                             "t_duration": np.full(3, 1.0 / 3.0)}}}


@pytest.mark.parametrize("clock,t_initial,units", [("time", 1.0, "s"), ("time", 2.5, "min"),
                                                    ("time_phase", 3.0, "s")])
def test_a_time_dependent_ode_propagates_its_known_solution(clock, t_initial, units):
    """u fixed: x(t) = int u + int clock, exact for RK4 (Simpson's rule on a quadrature: the
    integrand is piecewise linear with its knots on step ends)."""
    p, traj = _drift_problem("multiple", "exact", clock, t_initial, units, driver=False, interp="linear")
    set_guess(p, traj, single_to_multiple(traj, _drift_guess()))
    p.run_model()
    np.testing.assert_allclose(p.get_val("p.continuity.defects:x"), 0.0, atol=1e-13)
    t = p.get_val("p.propagate.path:time_phase")
    start = t_initial if clock == "time" else 0.0
    nodes = np.array([0.0, 0.5, 1.0])
    u = np.array([0.2, 0.3, 0.5])
    from scipy.integrate import quad

    def f(s):
        return np.interp(s, nodes, u)
    seg_t = np.linspace(0, 1, 4)
    want = []
    for tt in t:
        k = min(int(tt * 3 + 1e-9), 2)
        a = seg_t[k]
        # the control restarts on every segment (3 nodes on each)
        integral_u = sum(quad(lambda s: f(s), 0, 1)[0] / 3 for _ in range(k))
        integral_u += quad(lambda s: f((s - a) * 3), a, tt)[0]
        want.append(integral_u + (start * tt + tt ** 2 / 2))
    np.testing.assert_allclose(p.get_val("p.propagate.path:states:x"), want, rtol=0, atol=1e-12)
    # the path ODE reads the same clock: xdot - u is the clock (s)
    xdot = p.get_val("p.ode.xdot")
    np.testing.assert_allclose(xdot - p.get_val("p.propagate.path:controls:u"), t + start, rtol=1e-12)


@pytest.mark.parametrize("transcription,derivatives", [("multiple", "exact"), ("multiple", "fd"),
                                                      ("single", "exact")])
@pytest.mark.parametrize("clock", ["time", "time_phase"])
def test_check_totals_of_a_time_dependent_ode(transcription, derivatives, clock):
    p, traj = _drift_problem(transcription, derivatives, clock)
    g = _drift_guess()
    set_guess(p, traj, single_to_multiple(traj, g) if transcription == "multiple" else g)
    if transcription == "multiple":
        p.set_val("p.design.states:x", p.get_val("p.design.states:x") + 0.05)
    p.run_model()
    got, want = _richardson_totals(p)
    assert _rel(got, want) < (1e-8 if derivatives == "exact" else 1e-6)


# (multiple shooting with finite-difference propagation derivatives stalls short of tol 1e-8 on
# their noise; the exact ones converge to 1e-12)
@pytest.mark.parametrize("transcription,derivatives", [("multiple", "exact"), ("single", "fd")])
@pytest.mark.parametrize("clock", ["time", "time_phase"])
def test_the_time_dependent_problem_solves_to_its_known_optimum(transcription, derivatives, clock):
    p, traj = _drift_problem(transcription, derivatives, clock)
    g = _drift_guess()
    set_guess(p, traj, single_to_multiple(traj, g) if transcription == "multiple" else g)
    p.run_driver()
    assert p.driver.result.success
    exact = derivatives == "exact"
    assert p.get_val("p.propagate.x_final:c")[-1] == pytest.approx(0.125, abs=1e-9 if exact else 1e-6)
    # J is quadratic about its minimum: u is found to about the square root of J's accuracy
    np.testing.assert_allclose(p.get_val("p.design.controls:u"), 0.5, atol=1e-4 if exact else 1e-2)


def test_single_shooting_with_exact_derivatives_converges_where_differences_stall():
    """Linear control interpolation (smooth in the node values; pchip has kinks where neighbouring
    nodes are equal, as they are at this optimum, u = 1/2 everywhere): the exact chain reaches J = 1/8
    to 1e-12 (central differences stop about 1e-8 short, measured)."""
    got = {}
    for derivatives in ("exact", "fd"):
        p, traj = _drift_problem("single", derivatives, "time", interp="linear")
        set_guess(p, traj, _drift_guess())
        p.run_driver()
        assert p.driver.result.success
        got[derivatives] = abs(p.get_val("p.propagate.x_final:c")[-1] - 0.125)
    assert got["exact"] < 1e-12 and got["fd"] > got["exact"]


@pytest.mark.parametrize("transcription", ["multiple", "single"])
def test_batch_evaluation_and_refinement_of_a_time_dependent_ode(transcription):
    p, traj = _drift_problem(transcription, "fd", "time", t_initial=1.0)
    g = _drift_guess()
    set_guess(p, traj, single_to_multiple(traj, g) if transcription == "multiple" else g)
    p.run_model()
    dvs = p.driver.get_design_var_values(driver_scaling=False)
    res = traj.evaluate_design_batch({k: np.asarray(v).ravel()[None] for k, v in dvs.items()})
    want = {**p.driver.get_constraint_values(driver_scaling=False),
            **p.driver.get_objective_values(driver_scaling=False)}
    for k, v in want.items():
        np.testing.assert_allclose(res[k][0], np.ravel(v), rtol=1e-12, atol=1e-12)
    # the adaptive re-propagation feeds the same clock: its end state equals RK4's (Simpson's rule,
    # exact for the pchip cubics whose knots fall on step ends)
    from mdo.transcription.guess import get_guess
    sol = get_guess(p, traj)
    rep = refine(traj, sol)
    assert not rep.failed
    # (to the adaptive integration's own accuracy, rtol 1e-9 across the controls' kinks; without
    # the clock the end state would be off by 1.5)
    assert rep.final_state["p"]["x"] == pytest.approx(p.get_val("p.propagate.x_final:x")[-1], abs=1e-7)
    hist = time_history(traj, sol)
    np.testing.assert_allclose(hist["xdot"] - hist["u"], hist["time"] + 1.0, rtol=1e-12)


def test_dymos_min_time_climb_ode_drops_in_unchanged_with_exact_derivatives():
    """dymos's own ODE (ambiguous promoted inputs 'h' and 'alpha', diagonal partial declarations,
    rate sources given by path, a state the ODE does not read): the phase builds, and the exact
    segment Jacobian matches fourth-order differences of the propagation."""
    pytest.importorskip("dymos")
    from dymos.examples.min_time_climb.min_time_climb_ode import MinTimeClimbODE
    from test_sensitivities import richardson
    traj = Trajectory(transcription="multiple")
    ph = Phase(MinTimeClimbODE, num_segments=1, num_control_nodes=3, steps_per_segment=6, method="rk4",
               num_path_points=3, derivatives="exact")
    for name, src, ref in (("r", "flight_dynamics.r_dot", 1e5), ("h", "flight_dynamics.h_dot", 1e4),
                           ("v", "flight_dynamics.v_dot", 1e2), ("gam", "flight_dynamics.gam_dot", 1.0),
                           ("m", "prop.m_dot", 1e4)):
        ph.add_state(name, rate_source=src, fix_initial=True, ref=ref)
    ph.add_control("alpha", lower=-0.14, upper=0.14, ref=0.1, val=0.02)
    ph.add_parameter("S", 49.2386, units="m**2")
    ph.add_parameter("Isp", 1600.0, units="s")
    ph.add_parameter("throttle", 1.0)
    ph.set_duration_bounds(10, 100, ref=100)
    traj.add_phase("p", ph)
    traj.set_objective(time_weight=1.0)
    p = om.Problem(model=traj, reports=False)
    p.setup()
    p.run_model()
    N = ph.numerics
    assert set(N.cache.get(2).ambiguous) == {"h", "alpha"}
    z = np.array([[0.0, 1000.0, 200.0, 0.1, 19000.0, 0.02, 0.04, 0.03, 20.0]])
    pv = N.param_values()
    _, J, _ = MS.exact_jacobian(N, z, pv)
    want = richardson(lambda zz: MS.evaluate(N, zz[None, :], pv)[0], z[0], 1e-3 * MS.scale(N))
    assert _rel(J[0], want) < 1e-8


class _Decay(om.ExplicitComponent):
    def initialize(self):
        self.options.declare("num_nodes", types=int)

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_input("x", shape=(nn,))
        self.add_input("k", val=2.0 * np.ones(nn), units="1/s")
        self.add_output("xdot", shape=(nn,), tags=["dymos.state_rate_source:x"])
        ar = np.arange(nn)
        self.declare_partials("xdot", ["x", "k"], rows=ar, cols=ar)

    def compute(self, inputs, outputs):
        outputs["xdot"] = -inputs["k"] * inputs["x"]

    def compute_partials(self, inputs, partials):
        partials["xdot", "x"] = -inputs["k"]
        partials["xdot", "k"] = -inputs["x"]


class _Echo(om.ExplicitComponent):
    def initialize(self):
        self.options.declare("num_nodes", types=int)

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_input("k", val=3.0 * np.ones(nn), units="1/min")
        self.add_output("kk", shape=(nn,), units="1/min")
        ar = np.arange(nn)
        self.declare_partials("kk", "k", rows=ar, cols=ar, val=1.0)

    def compute(self, inputs, outputs):
        outputs["kk"] = inputs["k"]


class _TwoTargets(om.Group):
    """'k' promoted from two components with different units and defaults: OpenMDAO wants
    set_input_defaults, which neither the group nor the user gave."""

    def initialize(self):
        self.options.declare("num_nodes", types=int)

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_subsystem("a", _Decay(num_nodes=nn), promotes=["*"])
        self.add_subsystem("b", _Echo(num_nodes=nn), promotes=["*"])


@pytest.mark.parametrize("derivatives", ["exact", "fd"])
def test_an_ambiguous_input_nothing_feeds_takes_its_first_targets_default(derivatives):
    traj = Trajectory()
    ph = Phase(_TwoTargets, num_segments=1, num_control_nodes=2, steps_per_segment=40, method="rk4",
               derivatives=derivatives)
    ph.add_state("x")
    ph.set_duration_bounds(1.0, 1.0)
    traj.add_phase("p", ph)
    traj.set_objective("p", "x")
    p = om.Problem(model=traj, reports=False)
    p.setup()
    p.set_val("p.design.states:x", [1.0])
    p.set_val("p.design.t_duration", [1.0])
    p.run_model()
    # k = 2 /s (the first target's default and units): x(1) = exp(-2), and the second target reads
    # the same value in its own units
    assert p.get_val("p.propagate.x_final:x")[0] == pytest.approx(np.exp(-2.0), rel=1e-6)  # RK4, 40 steps: 1e-7
    np.testing.assert_allclose(p.get_val("p.ode.kk"), 120.0)


class _Edge(om.ExplicitComponent):
    """x' = x - 1 - u, defined for x <= 1 only (raises past it, as a strict FMU does): from x0 = 1
    with u >= 0 the flown path stays inside, a difference step past x0 does not."""

    def initialize(self):
        self.options.declare("num_nodes", types=int)

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_input("x", shape=(nn,))
        self.add_input("u", shape=(nn,))
        self.add_output("xdot", shape=(nn,), tags=["dymos.state_rate_source:x"])
        ar = np.arange(nn)
        self.declare_partials("xdot", "x", rows=ar, cols=ar, val=1.0)
        self.declare_partials("xdot", "u", rows=ar, cols=ar, val=-1.0)

    def compute(self, inputs, outputs):
        if np.any(inputs["x"] > 1.0):
            raise om.AnalysisError("x past 1")
        outputs["xdot"] = inputs["x"] - 1.0 - inputs["u"]


@pytest.mark.parametrize("fd_in_compute", [False, True])
def test_differences_that_leave_the_models_domain_fall_back_on_the_exact_sensitivities(fd_in_compute):
    """(fd_in_compute: the perturbed copies are propagated with the point; their failure is not the
    point's.)"""
    traj = Trajectory()
    ph = Phase(_Edge, num_segments=1, num_control_nodes=2, steps_per_segment=40, method="rk4",
               fd_in_compute=fd_in_compute)
    ph.add_state("x")
    ph.add_control("u", lower=0.0, val=0.5)
    ph.set_duration_bounds(1.0, 1.0)
    traj.add_phase("p", ph)
    traj.set_objective("p", "x")
    p = om.Problem(model=traj, reports=False)
    p.setup()
    p.set_val("p.design.states:x", [1.0])
    p.set_val("p.design.t_duration", [1.0])
    p.run_model()
    tot = p.compute_totals(of=["p.propagate.x_final:x"], wrt=["p.design.states:x"], return_format="array")
    # x(1) = 1 + (x0 - 1) e - u (e - 1): d x(1) / d x0 = e (RK4's own map to ~1e-7)
    assert tot[0, 0] == pytest.approx(np.e, rel=1e-6)


@pytest.mark.parametrize("transcription", ["multiple", "single"])
def test_set_initial_state_is_the_first_phases_initial_state(transcription):
    traj = Trajectory(transcription=transcription)
    ph = Phase(Push, num_segments=2, num_control_nodes=2, steps_per_segment=2, method="rk4")
    ph.add_state("x", fix_initial=True)
    ph.add_control("u", val=1.0)
    ph.set_duration_bounds(0.5, 0.5)
    traj.add_phase("p", ph)
    traj.set_objective("p", "x")
    traj.set_initial_state("x", 3.0)
    p = om.Problem(model=traj, reports=False)
    p.setup()
    p.set_val("p.design.t_duration", [0.5, 0.5])
    if transcription == "multiple":
        p.set_val("p.design.states:x", 3.5, indices=[1])  # the second segment's: the first is the default
    p.run_model()
    # x' = u = 1 from x(0) = 3
    np.testing.assert_allclose(p.get_val("p.propagate.x_final:x"), [3.5, 4.0], rtol=1e-14)


class FeetAndMetres(om.ExplicitComponent):
    """x' = u with x read in ft and its rate given in m/s (as dymos's MinTimeClimbODE reads h in ft and gives
    h_dot in m/s): the rate must be converted to the state's units."""

    def initialize(self):
        self.options.declare("num_nodes", types=int)

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_input("x", shape=(nn,), units="ft")
        self.add_input("u", shape=(nn,), units="m/s")
        self.add_output("xdot", shape=(nn,), units="m/s", tags=["dymos.state_rate_source:x"])
        ar = np.arange(nn)
        self.declare_partials("xdot", "u", rows=ar, cols=ar, val=1.0)

    def compute(self, inputs, outputs):
        outputs["xdot"] = inputs["u"]


@pytest.mark.parametrize("transcription,derivatives", [("multiple", "exact"), ("multiple", "fd"),
                                                       ("single", "fd")])
def test_a_rate_in_other_units_than_its_state_is_converted(transcription, derivatives):
    """Minimum time to x = 1000 ft at u <= 1 m/s: T = 304.8 s (1000 s if the m/s were taken as ft/s)."""
    p, traj = _min_time_push(FeetAndMetres, transcription, derivatives=derivatives, u_bounds=(0.1, 1.0), val=0.5,
                             segment_bounds=(10.0, 1000.0), target=1000.0)
    p.set_val("p.design.t_duration", [200.0, 200.0])
    if transcription == "multiple":
        p.set_val("p.design.states:x", [0.0, 500.0])
    else:
        p.set_val("p.initial_states:x", 0.0)
    p.run_driver()
    assert p.driver.result.success
    assert p.get_val("p.design.t_duration").sum() == pytest.approx(304.8, rel=1e-8)
    # the adaptive re-propagation converts the rate too
    assert refine(traj, get_guess(p, traj)).final_state["p"]["x"] == pytest.approx(1000.0, rel=1e-6)


@pytest.mark.parametrize("transcription", ["multiple", "single"])
def test_a_linear_guess_solves_the_minimum_time_push(transcription):
    """dymos's set_state_val(name, [v0, v1]) form of a start, then the NLP: T = 1 (x = 1 from rest, |u| <= 1)."""
    from mdo.errors import InputError
    from mdo.transcription.guess import set_linear_guess
    p, traj = _min_time_push(Push, transcription, num_segments=3, u_bounds=(-1.0, 1.0), segment_bounds=(0.05, 2.0),
                             target=1.0)
    set_linear_guess(p, traj, "p", 3.0, states={"x": ((0.0, 100.0), "cm")}, controls={"u": ((0.2, 0.6), None)})
    np.testing.assert_allclose(p.get_val("p.design.t_duration"), [1.0, 1.0, 1.0])
    if transcription == "multiple":
        np.testing.assert_allclose(p.get_val("p.design.states:x"), [0.0, 1 / 3, 2 / 3], rtol=1e-12)
    u = p.get_val("p.design.controls:u")
    assert u[0, 0] == pytest.approx(0.2) and u[-1, -1] == pytest.approx(0.6) and u[1, 0] == pytest.approx(0.2 + 0.4 / 3)
    with pytest.raises(InputError, match="no state or control 'y'"):
        set_linear_guess(p, traj, "p", 3.0, states={"y": ((0.0, 1.0), None)})
    p.run_driver()
    assert p.driver.result.success
    assert p.get_val("p.design.t_duration").sum() == pytest.approx(1.0, abs=1e-8)
