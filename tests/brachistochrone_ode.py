"""The brachistochrone ODE, split over two components so that the fast
evaluator's connection and unit-conversion bookkeeping is exercised.

States x, y [m], v [m/s]; control theta [rad] (from the downward vertical);
static parameter g [m/s**2]. `brachistochrone()` builds the transcription tests'
problem on it and `initial_guess()` gives a seeded single-shooting guess.
"""
from __future__ import annotations

import numpy as np
import openmdao.api as om


class Trig(om.ExplicitComponent):
    def initialize(self):
        self.options.declare("num_nodes", types=int)

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_input("theta", shape=(nn,), units="rad")
        self.add_output("sin_theta", shape=(nn,), units=None)
        self.add_output("cos_theta", shape=(nn,), units=None)
        ar = np.arange(nn)
        self.declare_partials("sin_theta", "theta", rows=ar, cols=ar)
        self.declare_partials("cos_theta", "theta", rows=ar, cols=ar)

    def compute(self, inputs, outputs):
        outputs["sin_theta"] = np.sin(inputs["theta"])
        outputs["cos_theta"] = np.cos(inputs["theta"])

    def compute_partials(self, inputs, partials):
        partials["sin_theta", "theta"] = np.cos(inputs["theta"])
        partials["cos_theta", "theta"] = -np.sin(inputs["theta"])


class Rates(om.ExplicitComponent):
    def initialize(self):
        self.options.declare("num_nodes", types=int)

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_input("v", shape=(nn,), units="m/s")
        self.add_input("sin_theta", shape=(nn,), units=None)
        self.add_input("cos_theta", shape=(nn,), units=None)
        # km/s**2 on purpose: the group promotes g in m/s**2 and the fast
        # evaluator must convert.
        self.add_input("g", val=9.80665e-3, shape=(1,), units="km/s**2")
        self.add_output("xdot", shape=(nn,), units="m/s", tags=["dymos.state_rate_source:x",
                                                                "dymos.state_units:m"])
        self.add_output("ydot", shape=(nn,), units="m/s", tags=["dymos.state_rate_source:y",
                                                                "dymos.state_units:m"])
        self.add_output("vdot", shape=(nn,), units="m/s**2", tags=["dymos.state_rate_source:v",
                                                                   "dymos.state_units:m/s"])
        self.add_output("check", shape=(nn,), units="m/s")
        ar = np.arange(nn)
        for out in ("xdot", "ydot", "check"):
            self.declare_partials(out, ["v", "sin_theta", "cos_theta"], rows=ar, cols=ar)
        self.declare_partials("vdot", "cos_theta", rows=ar, cols=ar)
        self.declare_partials("vdot", "g", rows=ar, cols=np.zeros(nn, dtype=int))

    def compute(self, inputs, outputs):
        v, s, c = inputs["v"], inputs["sin_theta"], inputs["cos_theta"]
        g = inputs["g"] * 1e3
        outputs["xdot"] = v * s
        outputs["ydot"] = -v * c
        outputs["vdot"] = g * c
        # v / sin(theta) is constant on the optimal arc: a known-solution check.
        outputs["check"] = v / np.where(np.abs(s) < 1e-12, 1e-12, s)

    def compute_partials(self, inputs, partials):
        v, s, c = inputs["v"], inputs["sin_theta"], inputs["cos_theta"]
        nn = v.size
        partials["xdot", "v"] = s
        partials["xdot", "sin_theta"] = v
        partials["xdot", "cos_theta"] = 0.0
        partials["ydot", "v"] = -c
        partials["ydot", "sin_theta"] = 0.0
        partials["ydot", "cos_theta"] = -v
        partials["vdot", "cos_theta"] = inputs["g"] * 1e3 * np.ones(nn)
        partials["vdot", "g"] = 1e3 * c
        ss = np.where(np.abs(s) < 1e-12, 1e-12, s)
        partials["check", "v"] = 1.0 / ss
        partials["check", "sin_theta"] = -v / ss ** 2
        partials["check", "cos_theta"] = 0.0


class BrachistochroneODE(om.Group):
    def initialize(self):
        self.options.declare("num_nodes", types=int)

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_subsystem("trig", Trig(num_nodes=nn), promotes_inputs=["theta"])
        self.add_subsystem("rates", Rates(num_nodes=nn), promotes_inputs=["v", "g"],
                           promotes_outputs=["xdot", "ydot", "vdot", "check"])
        self.connect("trig.sin_theta", "rates.sin_theta")
        self.connect("trig.cos_theta", "rates.cos_theta")
        self.set_input_defaults("g", 9.80665, units="m/s**2")


# ------------------------------------------------------------------ problem builders
def brachistochrone(mode="multiple", nseg=4, nc=3, steps=8, method="rk4", npath=3, opt_g=False,
                    interp="pchip", two_phases=False, driver=True, bounds_as_constraints=False, derivatives="fd"):
    from mdo.transcription.phase import Phase
    from mdo.transcription.trajectory import Trajectory
    p = om.Problem(reports=False)
    traj = Trajectory(transcription=mode, bounds_as_constraints=bounds_as_constraints)

    def phase(first):
        ph = Phase(BrachistochroneODE, {}, num_segments=nseg, num_control_nodes=nc, steps_per_segment=steps,
                   method=method, num_path_points=npath, control_interp=interp, derivatives=derivatives)
        ph.add_state("x", fix_initial=first, ref=10, upper=20.0)
        ph.add_state("y", fix_initial=first, ref=10)
        ph.add_state("v", fix_initial=first, ref=10)
        ph.add_control("theta", lower=0.01, upper=np.pi * 0.99, ref=1)
        ph.set_duration_bounds(0.05, 2.0, ref=1)
        ph.add_parameter("g", 9.80665, units="m/s**2", opt=opt_g, lower=5.0, upper=15.0)
        return ph

    traj.add_phase("p0", phase(True))
    last = "p0"
    if two_phases:
        traj.add_phase("p1", phase(False))
        traj.link_phases("p0", "p1")
        last = "p1"
    ph = traj.phases[last]
    ph.add_boundary_constraint("x", loc="final", equals=10.0, ref=10)
    ph.add_boundary_constraint("y", loc="final", equals=5.0, ref=10)
    ph.add_path_constraint("check", upper=100.0, ref=10.0)
    traj.set_objective(time_weight=1.0)
    p.model = traj
    if driver:
        p.driver = om.ScipyOptimizeDriver(optimizer="SLSQP", tol=1e-10, maxiter=200, disp=False)
        p.driver.declare_coloring()
    p.setup(force_alloc_complex=False)
    return p, traj


def initial_guess(traj, seed=0, nseg=4, nc=3):
    rng = np.random.default_rng(seed)
    g = {"initial": {"x": 0.0, "y": 10.0, "v": 0.0}, "parameters": {}, "phases": {}}
    for pn, ph in traj.phases.items():
        n = ph.spec.num_segments
        g["phases"][pn] = {"controls": {"theta": rng.uniform(0.4, 2.0, (n, ph.spec.num_control_nodes))},
                           "t_duration": rng.uniform(0.2, 0.6, n)}
    return g
