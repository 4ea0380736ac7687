"""Trajectory: phases in sequence, their linkage (eq. 3) and the objective of eq. 4.

transcription='multiple' is the NLP of eq. 4 for gradient drivers;
transcription='single' propagates the states through all segments and
phases, leaving controls, durations and parameters as the only variables
(eq. 5, for AIDEA and the heuristic). Both build the same outputs, so
constraint and objective names do not depend on the mode (except that the
defects exist only in multiple shooting).
"""
from __future__ import annotations

import numpy as np
import openmdao.api as om

from mdo.errors import InputError
from mdo.transcription.phase import Phase


class LinkageComp(om.ExplicitComponent):
    """Differences b - a of linked quantities (state at the switch, control at the switch)."""

    def initialize(self):
        self.options.declare("links", types=list)  # [(name, units)]

    def setup(self):
        for name, units in self.options["links"]:
            self.add_input(f"{name}:a", shape=(1,), units=units)
            self.add_input(f"{name}:b", shape=(1,), units=units)
            self.add_output(name, shape=(1,), units=units)
            self.declare_partials(name, f"{name}:a", val=-1.0)
            self.declare_partials(name, f"{name}:b", val=1.0)

    def compute(self, inputs, outputs):
        for name, _ in self.options["links"]:
            outputs[name] = inputs[f"{name}:b"] - inputs[f"{name}:a"]


class ObjectiveComp(om.ExplicitComponent):
    """J = scale * value + offset + time_weight * sum of all segment durations (eq. 4 with f0 const)."""

    def initialize(self):
        self.options.declare("phases", types=list)  # [(name, nseg)]
        self.options.declare("scale", default=1.0)
        self.options.declare("offset", default=0.0)
        self.options.declare("time_weight", default=0.0)
        self.options.declare("units", default=None, allow_none=True)
        self.options.declare("has_value", default=True)

    def setup(self):
        units = self.options["units"]
        if self.options["has_value"]:
            self.add_input("value", shape=(1,), units=units)
            self.declare_partials("J", "value", val=self.options["scale"])
        self.add_output("J", shape=(1,))
        for name, nseg in self.options["phases"]:
            self.add_input(f"{name}:t_duration", shape=(nseg,), units="s")
            if self.options["time_weight"] != 0.0:
                self.declare_partials("J", f"{name}:t_duration", val=self.options["time_weight"])

    def compute(self, inputs, outputs):
        o = self.options
        j = o["offset"]
        if o["has_value"]:
            j = j + o["scale"] * inputs["value"][0]
        for name, _ in o["phases"]:
            j = j + o["time_weight"] * np.sum(inputs[f"{name}:t_duration"])
        outputs["J"] = j


class Trajectory(om.Group):
    def __init__(self, transcription="multiple", direct_solver=True, bounds_as_constraints=False, **kwargs):
        super().__init__(**kwargs)
        # Multiple shooting only: the segment-state, control and duration bounds as linear
        # inequality constraints rather than design-variable bounds (much faster SLSQP
        # iterations; the optimiser may then step slightly outside them in a line search).
        self.bounds_as_constraints = bool(bounds_as_constraints) and transcription == "multiple"
        # The model is feed-forward; one sparse LU of the assembled Jacobian makes
        # each colored total-derivative solve a cheap back-substitution.
        self._direct = direct_solver
        if transcription not in ("multiple", "single"):
            raise InputError(f"transcription must be 'multiple' or 'single', got {transcription!r}",
                             key="transcription")
        self.transcription = transcription
        self.phases: dict[str, Phase] = {}
        self.links: list[tuple[str, str]] = []
        self.objective_spec = None
        self.initial_values: dict[str, float] = {}

    # ------------------------------------------------------------ user API
    def add_phase(self, name, phase: Phase) -> Phase:
        if name in self.phases:
            raise InputError(f"phase {name!r} added twice", key=f"phases.{name}")
        self.phases[name] = phase
        return phase

    def link_phases(self, a, b):
        for n in (a, b):
            if n not in self.phases:
                raise InputError(f"link_phases: unknown phase {n!r}; phases are {list(self.phases)}",
                                 key="links")
        names = list(self.phases)
        if names.index(b) != names.index(a) + 1:
            raise InputError(f"link_phases: {b!r} must directly follow {a!r}", key="links")
        self.links.append((a, b))

    def set_initial_state(self, name, value):
        """Value of an initial state of the first phase: the default of its design variable (multiple
        shooting: the first segment's initial state) or input (single shooting)."""
        self.initial_values[name] = float(value)

    def set_objective(self, phase=None, name=None, loc="final", scale=1.0, offset=0.0, time_weight=0.0,
                      ref=1.0):
        """J = scale * <name at loc of phase> + offset + time_weight * total time."""
        self.objective_spec = dict(phase=phase, name=name, loc=loc, scale=scale, offset=offset,
                                   time_weight=time_weight, ref=ref)

    # ------------------------------------------------------------ build
    def _link_items(self):
        items = []
        for a, b in self.links:
            pa, pb = self.phases[a], self.phases[b]
            for s in pb.spec.states:
                if s.name in pa.spec.state_names:
                    items.append(("state", a, b, s.name, s))
            for c in pb.spec.controls:
                if c.name in pa.spec.control_names and c.continuity:
                    items.append(("control", a, b, c.name, c))
        return items

    def setup(self):
        if not self.phases:
            raise InputError("a trajectory needs at least one phase", key="phases")
        if self._direct:
            self.linear_solver = om.DirectSolver(assemble_jac=True)
        single = self.transcription == "single"
        names = list(self.phases)
        linked_b = {b for _, b in self.links}
        items = self._link_items()
        for ph in self.phases.values():
            ph.linked_initial_controls = set()
            ph.next_phase_control_bounds = {}
        for kind, a, b, var, sp in items:
            if kind == "control":
                self.phases[b].linked_initial_controls.add(var)
                self.phases[a].next_phase_control_bounds[var] = (sp.lower, sp.upper)
        for i, (name, ph) in enumerate(self.phases.items()):
            ph.mode = self.transcription
            ph.is_first = name not in linked_b
            ph.bounds_as_constraints = self.bounds_as_constraints
            ph.initial_values = dict(self.initial_values) if i == 0 else {}
            # a phase without parameters has nothing to promote (OpenMDAO rejects a pattern that
            # matches nothing)
            self.add_subsystem(name, ph, promotes_inputs=["parameters:*"] if ph.spec.params else [])
        params = {}
        for ph in self.phases.values():
            for p in ph.numerics.spec.params:
                params.setdefault(p.name, []).append(p)
        for pname, plist in params.items():
            p = plist[0]
            if len(plist) > 1:
                self.set_input_defaults(f"parameters:{pname}", val=p.val, units=p.units)
            if any(getattr(q, "opt", False) for q in plist):
                self.add_design_var(f"parameters:{pname}", lower=p.lower, upper=p.upper, ref=p.ref)

        links = []
        for kind, a, b, var, sp in items:
            nseg_a = self.phases[a].spec.num_segments
            lname = f"{a}__{b}:{var}"
            if kind == "state":
                if single:
                    self.connect(f"{a}.propagate.x_final:{var}", f"{b}.initial_states:{var}",
                                 src_indices=[nseg_a - 1])
                    continue
                links.append((lname, sp.units, sp, a, b, var, kind))
            else:
                links.append((lname, sp.units, sp, a, b, var, kind))
        if links:
            self.add_subsystem("linkage", LinkageComp(links=[(l[0], l[1]) for l in links]))
            for lname, units, sp, a, b, var, kind in links:
                if kind == "state":
                    na = self.phases[a].spec.num_segments
                    self.connect(f"{a}.propagate.x_final:{var}", f"linkage.{lname}:a", src_indices=[na - 1])
                    self.connect(f"{b}.design.states:{var}", f"linkage.{lname}:b", src_indices=[0])
                    self.add_constraint(f"linkage.{lname}", equals=0.0, ref=sp.defect_ref or sp.ref)
                else:
                    na = self.phases[a].spec.num_segments
                    nca = self.phases[a].spec.num_control_nodes
                    self.connect(f"{a}.design.controls:{var}", f"linkage.{lname}:a",
                                 src_indices=om.slicer[na - 1, nca - 1], flat_src_indices=False)
                    self.connect(f"{b}.design.controls:{var}", f"linkage.{lname}:b",
                                 src_indices=om.slicer[0, 0], flat_src_indices=False)
                    if sp.opt:
                        self.add_constraint(f"linkage.{lname}", equals=0.0, ref=sp.ref)
        self._links = links
        # single shooting: free initial states of the first phase are design variables
        first = self.phases[names[0]]
        if single:
            for s in first.spec.states:
                if not s.fix_initial:
                    self.add_design_var(f"{names[0]}.initial_states:{s.name}", lower=s.lower,
                                        upper=s.upper, ref=s.ref)
        self._add_objective()

    def _add_objective(self):
        o = self.objective_spec
        if o is None:
            return
        has_value = o["name"] is not None
        units = None
        if has_value:
            if o["phase"] not in self.phases:
                raise InputError(f"objective: unknown phase {o['phase']!r}", key="objective.phase")
            ph = self.phases[o["phase"]]
            N = ph.numerics
            ev = N.cache.get(2)
            if o["name"] in ph.spec.state_names:
                units = next(s.units for s in ph.spec.states if s.name == o["name"])
            elif o["name"] in ev.output_meta:
                units = ev.output_meta[o["name"]]["units"]
            else:
                raise InputError(f"objective: {o['name']!r} is not a state or ODE output of phase "
                                 f"{o['phase']!r}", key="objective.name")
        self.add_subsystem("objective", ObjectiveComp(
            phases=[(n, p.spec.num_segments) for n, p in self.phases.items()], scale=o["scale"],
            offset=o["offset"], time_weight=o["time_weight"], units=units, has_value=has_value))
        for n in self.phases:
            self.connect(f"{n}.design.t_duration", f"objective.{n}:t_duration")
        if has_value:
            ph = self.phases[o["phase"]]
            src, idx = ph.source_of(o["name"], o["loc"])
            size = ph.spec.num_segments * (1 if "x_final" in src else ph.spec.num_path_points)
            self.connect(f"{o['phase']}.{src}", "objective.value", src_indices=[idx % size])
        super().add_objective("objective.J", ref=o["ref"])

    # ------------------------------------------------------------ batch protocol
    @property
    def batch(self):
        from mdo.transcription.batch import BatchEvaluator
        if getattr(self, "_batch", None) is None or self._batch_setup_id != id(self._problem_meta):
            self._batch = BatchEvaluator(self)
            self._batch_setup_id = id(self._problem_meta)
        return self._batch

    def evaluate_design_batch(self, dv: dict) -> dict:
        """The AIDEA driver's batch protocol: {design var: (n, size)} -> {objective/constraint: (n, size)},
        model units, NaN for failed candidates. Never raises for numerical trouble."""
        return self.batch.evaluate_design_batch(dv)

    def penalty(self, dv: dict, w_alpha=1.0, w_beta=1000.0):
        """Eq. 5 for a batch of candidates (driver-scaled units), finite for failed ones: w_alpha weighs the
        control jumps and control linkages, w_beta every other constraint (mdo.optimize.penalty, the AIDEA
        driver's own function)."""
        return self.batch.penalty(dv, w_alpha, w_beta)
