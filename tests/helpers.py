"""Helpers shared by the test modules: running one component or one ODE group, random
spaceplane ODE inputs, and the relative error of analytic Jacobians against check_partials /
check_totals references."""
from __future__ import annotations

import numpy as np
import openmdao.api as om


def run_component(comp, values: dict, complex_step: bool = True, name: str = "comp") -> om.Problem:
    """A problem holding only `comp` (promoted), set up (complex-step ready) and run at `values`."""
    prob = om.Problem(reports=False)
    prob.model.add_subsystem(name, comp, promotes=["*"])
    prob.setup(force_alloc_complex=complex_step)
    for key, val in values.items():
        prob.set_val(key, val)
    prob.run_model()
    return prob


def run_ode(ode_class, opts: dict, nn: int, inputs: dict) -> om.Problem:
    """An ODE group as the model of a problem, run at `inputs` (promoted names)."""
    prob = om.Problem(reports=False)
    prob.model = ode_class(num_nodes=nn, **opts)
    prob.setup()
    for key, val in inputs.items():
        prob.set_val(key, val)
    prob.run_model()
    return prob


def spaceplane_inputs(nn: int, rng: np.random.Generator, mode: str) -> dict:
    """Random SpaceplaneODE inputs across the ascent corridor (and the rocket parameters)."""
    from disciplines.constants import WGS84_A
    inputs = {"r": WGS84_A + rng.uniform(4e3, 110e3, nn), "lon": rng.uniform(-0.5, 0.5, nn),
              "lat": rng.uniform(-0.2, 0.2, nn), "v": rng.uniform(300, 7500, nn),
              "gamma": rng.uniform(-0.3, 0.5, nn), "chi": rng.uniform(1.0, 2.0, nn),
              "m": rng.uniform(6e4, 2.4e5, nn), "alpha": rng.uniform(0, 0.6, nn),
              "throttle": rng.uniform(0.4, 1.0, nn), "bank": rng.uniform(-0.1, 0.1, nn),
              "S_ref": np.array([310.0])}
    if mode == "rocket":
        inputs.update({"F_vac": np.array([3.9e6]), "Isp": np.array([445.0]), "A_e": np.array([6.5])})
    return inputs


def jacobian_error(pairs: dict) -> float:
    """Largest relative error over the (of, wrt) pairs of one check: |J_analytic - J_ref| / |J_ref|
    in max norms (absolute where the reference is zero).

    A pair without an analytic Jacobian (undeclared) must have an all-zero reference.
    """
    worst = 0.0
    for key, pair in pairs.items():
        ref = np.asarray(pair["J_fd"])
        fwd = pair.get("J_fwd")
        if fwd is None:
            assert not np.any(ref), f"{key} depends on its input but declares no partial"
            continue
        scale = np.max(np.abs(ref))
        err = np.max(np.abs(np.asarray(fwd) - ref))
        worst = max(worst, err / scale if scale > 0 else err)
    return worst


def partials_error(data: dict) -> float:
    """jacobian_error over every component of a check_partials result."""
    return max((jacobian_error(pairs) for pairs in data.values()), default=0.0)


class Bowl(om.ExplicitComponent):
    """f = (x - 3)^2 + (y + 1)^2 and g = x + y, undefined (AnalysisError) for x > `edge`: a model whose
    domain a gradient driver's trial steps cross."""

    edge = 4.0

    def setup(self):
        self.add_input("x", 0.0)
        self.add_input("y", 0.0)
        self.add_output("f")
        self.add_output("g")
        self.declare_partials("f", ["x", "y"])
        self.declare_partials("g", ["x", "y"], val=1.0)
        self.trials = []

    def compute(self, inputs, outputs):
        x, y = inputs["x"][0], inputs["y"][0]
        self.trials.append(x)
        if x > self.edge:
            raise om.AnalysisError(f"x = {x} is outside the model's domain")
        outputs["f"] = (x - 3.0) ** 2 + (y + 1.0) ** 2
        outputs["g"] = x + y

    def compute_partials(self, inputs, J):
        J["f", "x"] = 2.0 * (inputs["x"][0] - 3.0)
        J["f", "y"] = 2.0 * (inputs["y"][0] + 1.0)
