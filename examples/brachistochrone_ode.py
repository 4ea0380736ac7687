"""A user's own ODE: the brachistochrone, as an OpenMDAO group of one component.

A bead slides without friction under gravity from rest; theta is the angle of its path from the
downward vertical. The ODE follows the convention the platform's phases expect (the dymos one):

- the ODE class is an `om.Group` (here wrapping one component) whose inputs and outputs are promoted;
- an option `num_nodes`; every dynamic input and output has shape (num_nodes,);
- each state rate is an output tagged `dymos.state_rate_source:<state>` (and
  `dymos.state_units:<units>` when the state is not an input of the ODE, as x and y here);
- static parameters (g) are inputs of shape (1,);
- analytic partials, declared sparse (one entry per node).

The class attribute `input_domain` tells a study which values are physically impossible for the
model; a study that sets a bound or an initial value outside it is rejected when it is read.
"""
from __future__ import annotations

import numpy as np
import openmdao.api as om


class BrachistochroneRates(om.ExplicitComponent):
    """States x, y [m] (not inputs: only their rates are computed), v [m/s]; control theta [rad];
    parameter g [m/s**2]. Also `check` = v / sin(theta), constant along the optimal arc."""

    def initialize(self):
        self.options.declare("num_nodes", types=int, default=1)

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_input("v", val=np.zeros(nn), units="m/s", desc="speed")
        self.add_input("theta", val=np.ones(nn), units="rad", desc="path angle from the downward vertical")
        self.add_input("g", val=9.80665, shape=(1,), units="m/s**2", desc="gravity")
        self.add_output("xdot", val=np.zeros(nn), units="m/s",
                        tags=["dymos.state_rate_source:x", "dymos.state_units:m"])
        self.add_output("ydot", val=np.zeros(nn), units="m/s",
                        tags=["dymos.state_rate_source:y", "dymos.state_units:m"])
        self.add_output("vdot", val=np.zeros(nn), units="m/s**2", tags=["dymos.state_rate_source:v"])
        self.add_output("check", val=np.zeros(nn), units="m/s", desc="v / sin(theta)")
        ar = np.arange(nn)
        for out in ("xdot", "ydot", "check"):
            self.declare_partials(out, ["v", "theta"], rows=ar, cols=ar)
        self.declare_partials("vdot", "theta", rows=ar, cols=ar)
        self.declare_partials("vdot", "g", rows=ar, cols=np.zeros(nn, dtype=int))

    def compute(self, inputs, outputs):
        v, theta, g = inputs["v"], inputs["theta"], inputs["g"]
        s, c = np.sin(theta), np.cos(theta)
        outputs["xdot"] = v * s
        outputs["ydot"] = -v * c
        outputs["vdot"] = g * c
        outputs["check"] = v / s

    def compute_partials(self, inputs, partials):
        v, theta, g = inputs["v"], inputs["theta"], inputs["g"]
        s, c = np.sin(theta), np.cos(theta)
        partials["xdot", "v"] = s
        partials["xdot", "theta"] = v * c
        partials["ydot", "v"] = -c
        partials["ydot", "theta"] = v * s
        partials["vdot", "theta"] = -g * s
        partials["vdot", "g"] = c
        partials["check", "v"] = 1.0 / s
        partials["check", "theta"] = -v * c / s ** 2


class BrachistochroneODE(om.Group):
    """The ODE a phase names: the rates component, everything promoted."""

    input_domain = {"v": (0.0, None), "g": (0.0, None)}

    def initialize(self):
        self.options.declare("num_nodes", types=int, default=1)

    def setup(self):
        self.add_subsystem("rates", BrachistochroneRates(num_nodes=self.options["num_nodes"]), promotes=["*"])
