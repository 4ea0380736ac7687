"""Trajectory: phases in sequence, their linkage (eq. 3) and the objective of eq. 4.

MultipleShooting() (or 'multiple') is the NLP of eq. 4 for gradient drivers;
SingleShooting() (or 'single') propagates the states through all segments and
phases, leaving controls, durations and parameters as the only variables
(eq. 5, for AIDEA and the heuristic). The Trajectory's transcription holds for
every phase without its own (Phase(transcription=...)). Both build the same
outputs, so constraint and objective names do not depend on the transcription
(except that the defects exist only in multiple shooting).
"""
from __future__ import annotations

import openmdao.api as om

from mdo.errors import InputError
from mdo.transcription.formulas import link_residual, objective
from mdo.transcription.phase import Phase
from mdo.transcription.transcriptions import as_transcription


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
            outputs[name] = link_residual(inputs[f"{name}:a"], inputs[f"{name}:b"])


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
        outputs["J"] = objective(inputs["value"][0] if o["has_value"] else None,
                                 [inputs[f"{name}:t_duration"] for name, _ in o["phases"]],
                                 o["scale"], o["offset"], o["time_weight"])


class Trajectory(om.Group):
    def __init__(self, transcription="multiple", direct_solver=True, bounds_as_constraints=False, **kwargs):
        super().__init__(**kwargs)
        #: the transcription of every phase without its own (Phase(transcription=...))
        self.transcription = as_transcription(transcription)
        if self.transcription.grid:
            raise InputError(f"Trajectory(transcription={self.transcription!r}): a grid belongs to a phase; give "
                             f"it to Phase(transcription=...) or as Phase keywords", key="transcription")
        # the segment-state, control and duration bounds as linear inequality constraints rather than
        # design-variable bounds, where the transcription offers it (much faster SLSQP iterations; the
        # optimiser may then step slightly outside them in a line search)
        self.bounds_as_constraints = bool(bounds_as_constraints) and self.transcription.bounds_as_constraints
        # The model is feed-forward; one sparse LU of the assembled Jacobian makes
        # each colored total-derivative solve a cheap back-substitution.
        self._direct = direct_solver
        self.phases: dict[str, Phase] = {}
        self.links: list[tuple[str, str]] = []
        self.link_vars: dict[tuple[str, str], set | None] = {}  # None: every shared state and control
        self.uses_time = False
        self.objective_spec = None
        self.objective_in_use = None  # set_objective's or a phase's add_objective, at setup
        self.initial_values: dict[str, float] = {}

    # ------------------------------------------------------------ user API
    def add_phase(self, name, phase: Phase) -> Phase:
        if name in self.phases:
            raise InputError(f"phase {name!r} added twice", key=f"phases.{name}")
        self.phases[name] = phase
        return phase

    def link_phases(self, *args, phases=None, vars=None, locs=("final", "initial"), connected=False):
        """Link consecutive phases: the state of each at the end of one equals it at the start of the
        next, and so do the controls with continuity (dymos's keyword form).

        phases: the phases in order (two or more, each directly after the one before); vars: the
        states and controls to link, None or ['*'] for every state and continuity control they
        share ('time' is accepted: a linked phase always starts when the previous one ends). Only
        locs=('final', 'initial') and connected=False exist here. link_phases(a, b) is deprecated.
        """
        if args:
            import warnings
            if phases is not None or len(args) != 2:
                raise InputError("link_phases: give phases=[...] (the positional form takes exactly two "
                                 "phase names)", key="links")
            warnings.warn("Trajectory.link_phases(a, b) is deprecated; call "
                          f"link_phases(phases=[{args[0]!r}, {args[1]!r}])", DeprecationWarning, stacklevel=2)
            phases = list(args)
        if phases is None or isinstance(phases, str) or len(phases) < 2:
            raise InputError(f"link_phases: phases must list two or more phase names, got {phases!r}",
                             key="links.phases")
        if tuple(locs) != ("final", "initial"):
            raise InputError(f"link_phases: locs {tuple(locs)!r} is not supported; a phase's end is linked to "
                             f"the next one's start, locs=('final', 'initial')", key="links.locs")
        if connected:
            raise InputError("link_phases: connected=True is not supported; states are linked by equality "
                             "constraints (multiple shooting) or propagated through (single shooting)",
                             key="links.connected")
        if isinstance(vars, str):
            vars = [vars]
        if vars is not None:
            vars = [v for v in vars if v != "time"]
            if "*" in vars:
                vars = None
        names = list(self.phases)
        for n in phases:
            if n not in self.phases:
                raise InputError(f"link_phases: unknown phase {n!r}; phases are {names}", key="links.phases")
        for a, b in zip(phases[:-1], phases[1:]):
            if names.index(b) != names.index(a) + 1:
                raise InputError(f"link_phases: {b!r} must directly follow {a!r}", key="links.phases")
            if vars is not None:
                shared = (set(self.phases[a].spec.state_names) | set(self.phases[a].spec.control_names)) & \
                    (set(self.phases[b].spec.state_names) | set(self.phases[b].spec.control_names))
                for v in vars:
                    if v not in shared:
                        raise InputError(f"link_phases: {v!r} is not a state or control of both {a!r} and "
                                         f"{b!r}; they share {sorted(shared)}", key="links.vars")
            if any(l[:2] == (a, b) for l in self.links):
                raise InputError(f"link_phases: {a!r} and {b!r} are linked twice", key="links.phases")
            self.links.append((a, b))
            self.link_vars[(a, b)] = None if vars is None else set(vars)

    def set_initial_state(self, name, value):
        """Value of an initial state of the first phase: the default of its design variable (multiple
        shooting: the first segment's initial state) or input (single shooting)."""
        self.initial_values[name] = float(value)

    def set_objective(self, phase=None, name=None, loc="final", scale=1.0, offset=0.0, time_weight=0.0,
                      ref=1.0):
        """J = scale * <name at loc of phase> + offset + time_weight * total time."""
        self.objective_spec = dict(phase=phase, name=name, loc=loc, scale=scale, offset=offset,
                                   time_weight=time_weight, ref=ref)

    def add_objective(self, name, *args, **kwargs):
        """Not OpenMDAO's: the Trajectory's objective is its objective component's J, set with
        set_objective (or a phase's add_objective, dymos's form). An objective added on any other
        output of the trajectory would bypass it, so that is an error; 'objective.J' itself passes
        (a subclass adding the component's output)."""
        if name != "objective.J":
            raise InputError(f"Trajectory.add_objective({name!r}): the trajectory's objective is set with "
                             f"Trajectory.set_objective(phase, name, loc=..., ...) or "
                             f"Phase.add_objective(name, loc=...); OpenMDAO's add_objective on another output "
                             f"would bypass its objective component", key="objective")
        return super().add_objective(name, *args, **kwargs)

    def bound_states(self, starts_only=()) -> list:
        """Each phase's state bounds as constraints where its transcription's design variables do not hold
        them (single shooting; before setup); starts_only: "<phase>.<state>" bounded at the segment initial
        states only. Returns the constraint aliases."""
        names = list(self.phases)
        return [alias for pn in names for alias in self.phase_transcription(pn).bound_states(
            self, pn, pn == names[0], {k.split(".", 1)[1] for k in starts_only if k.split(".", 1)[0] == pn})]

    def phase_transcription(self, name):
        """The transcription of phase `name`: its own, else the Trajectory's."""
        return self.phases[name].own_transcription or self.transcription

    # ------------------------------------------------------------ build
    def _link_items(self):
        items = []
        for a, b in self.links:
            pa, pb = self.phases[a], self.phases[b]
            only = self.link_vars.get((a, b))
            for s in pb.spec.states:
                if s.name in pa.spec.state_names and (only is None or s.name in only):
                    items.append(("state", a, b, s.name, s))
            for c in pb.spec.controls:
                if c.name in pa.spec.control_names and c.continuity and (only is None or c.name in only):
                    items.append(("control", a, b, c.name, c))
        return items

    def setup(self):
        if not self.phases:
            raise InputError("a trajectory needs at least one phase", key="phases")
        if self._direct:
            self.linear_solver = om.DirectSolver(assemble_jac=True)
        for ph in self.phases.values():
            ph.numerics  # each phase's spec resolved against its ODE (a copy: the user's stays as given)
        names = list(self.phases)
        linked_b = {b for _, b in self.links}
        items = self._link_items()
        for name, ph in self.phases.items():
            ph.transcription = self.phase_transcription(name)
        for (a, b), only in self.link_vars.items():
            self.phases[b].transcription.check_link(self, a, b, only)
        for ph in self.phases.values():
            ph.linked_initial_controls = set()
            ph.next_phase_control_bounds = {}
        for kind, a, b, var, sp in items:
            if kind == "control":
                self.phases[b].linked_initial_controls.add(var)
                self.phases[a].next_phase_control_bounds[var] = (sp.lower, sp.upper)
        # set_time_options on any phase: every phase gets its `time` subsystem, and a linked phase's
        # initial time is the previous phase's final time
        # (and so does a linked phase whose ODE reads 'time': it starts when the previous one ends)
        self.uses_time = any(ph.spec.time_options is not None for ph in self.phases.values()) or any(
            "time" in [t[0] for t in self.phases[b].numerics.time_inputs] for b in linked_b)
        for i, (name, ph) in enumerate(self.phases.items()):
            ph.is_first = name not in linked_b
            ph.time_comp = self.uses_time
            # the ODE reads 'time': the phase's initial time (its own, or the previous phase's final time)
            # is fed to it as an input
            ph.feeds_time = self.uses_time and "time" in [t[0] for t in ph.numerics.time_inputs]
            ph.bounds_as_constraints = self.bounds_as_constraints and ph.transcription.bounds_as_constraints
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
            lname = f"{a}__{b}:{var}"
            if kind == "state" and self.phases[b].transcription.link_state_by_connection(self, a, b, var):
                continue
            links.append((lname, sp.units, sp, a, b, var, kind))
        if links:
            self.add_subsystem("linkage", LinkageComp(links=[(l[0], l[1]) for l in links]))
            for lname, units, sp, a, b, var, kind in links:
                if kind == "state":
                    na = self.phases[a].spec.num_segments
                    self.connect(f"{a}.propagate.x_final:{var}", f"linkage.{lname}:a", src_indices=[na - 1])
                    start, _ = self.phases[b].transcription.initial_state_variable(b, var)
                    self.connect(start, f"linkage.{lname}:b", src_indices=[0])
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
        if self.uses_time:
            self._link_times()
        first = self.phases[names[0]]
        first.transcription.add_trajectory_terms(self, names[0], first)
        self._add_objective()

    def _link_times(self):
        """A linked phase starts when the previous one ends (the ODE's 'time' too); its initial-time
        options constrain that end."""
        pre = self.pathname + "." if self.pathname else ""
        prev = {b: a for a, b in self.links}
        for name, ph in self.phases.items():
            o = ph.spec.time_options
            if name not in prev:
                continue
            a = prev[name]
            self.connect(f"{a}.time.t_final", f"{name}.time.t_initial")
            if ph.feeds_time:
                self.connect(f"{a}.time.t_final", f"{name}.propagate.t_initial")
            if o is not None and o.initial_val is not None and not o.fix_initial:
                raise InputError(f"phase {name!r} follows {a!r}: its initial time is {a!r}'s final time; "
                                 f"initial_val needs fix_initial=True (a constraint on that final time)",
                                 key=f"phases.{name}.time_options.initial_val")
            if o is not None and o.constrains_initial:
                lo, hi = o.initial_bounds or (None, None)
                self.add_constraint(f"{a}.time.t_final", lower=lo, upper=hi,
                                    equals=o.initial_val if o.fix_initial else None, ref=o.initial_ref,
                                    linear=True, alias=f"{pre}{name}.initial_time")

    def _add_objective(self):
        asked = [(n, ph.objective_request) for n, ph in self.phases.items() if ph.objective_request is not None]
        if len(asked) > 1 or (asked and self.objective_spec is not None):
            raise InputError("more than one objective: " + ", ".join(
                [f"Phase {n!r}.add_objective({r['name']!r})" for n, r in asked]
                + (["Trajectory.set_objective"] if self.objective_spec is not None else [])), key="objective")
        o = self.objective_spec
        if asked:
            n, r = asked[0]
            o = dict(phase=None, name=None, loc="final", scale=1.0, offset=0.0, time_weight=0.0, ref=r["ref"])
            if r["name"] == "time":
                o["time_weight"] = 1.0
            else:
                o.update(phase=n, name=r["name"], loc=r["loc"])
        self.objective_in_use = o  # what the batch path evaluates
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
