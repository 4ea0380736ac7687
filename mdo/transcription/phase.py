"""Phase: one propulsion mode (one ODE) over n segments, as an OpenMDAO Group.

Subsystems: `design` (the NLP variables: segment initial states in multiple
shooting, control nodes, segment durations), `propagate` (fixed-step RK of
all segments in one batch), `ode` (the phase's ODE group at the propagated
path points, so the disciplines show in the N2 and path constraints use their
analytic partials) and `continuity` (defects and control continuity).
"""
from __future__ import annotations

import numpy as np
import openmdao.api as om

from mdo.errors import InputError
from mdo.propagation.table_kernels import batch_tables
from mdo.transcription.components import ContinuityComp, PropagationComp
from mdo.transcription.deprecated import positional_state_args, warn_fix_final, warn_set_duration_bounds
from mdo.transcription.numerics import PhaseNumerics
from mdo.transcription.ode_binding import unfed_defaults
from mdo.transcription.peaks import peak_output
from mdo.transcription.spec import (BoundaryConstraint, ControlSpec, ParamSpec, PathConstraint,
                                    PhaseSpec, StateSpec)
from mdo.transcription.timing import PhaseTimeComp, SegmentSpacingComp, segment_fractions, time_options
from mdo.transcription.transcriptions import MultipleShooting, as_transcription

_GRID_DEFAULTS = dict(num_segments=4, num_control_nodes=3, steps_per_segment=10, method="bs3")


def _grid(transcription, **given):
    """The phase's grid: each option as given to the Phase or by its transcription (not both,
    unless they agree), else the default; num_path_points defaults to steps_per_segment + 1."""
    own = {} if transcription is None else transcription.grid
    grid = {}
    for k, v in given.items():
        if v is not None and k in own and own[k] != v:
            raise InputError(f"Phase: {k}={v!r} and its transcription's {k}={own[k]!r} disagree; give it once",
                             key=k)
        grid[k] = v if v is not None else own.get(k, _GRID_DEFAULTS.get(k))
    if grid["num_path_points"] is None:
        grid["num_path_points"] = grid["steps_per_segment"] + 1
    return grid

class Phase(om.Group):
    """fd_step: the propagation's central-difference step as a fraction of each variable's ref
    (state, control and duration refs; differences.fd_steps). dense_samples_per_step: samples per
    RK step of the dense output on which path constraints with enforce='intervals' are taken.
    derivatives: the propagation's partials, 'exact' (forward sensitivities of the RK map with the
    ODE's own partials; in single shooting chained through the segment starts) or 'fd' (central
    differences). transcription: MultipleShooting(...) or SingleShooting(...) (or
    their names) for this phase, optionally carrying its grid (num_segments, num_control_nodes,
    steps_per_segment, method, num_path_points, also accepted here; defaults 4, 3, 10, 'bs3', steps + 1);
    None: the Trajectory's. initial_time (s): the phase's start time. An ODE input named
    'time' receives initial_time plus the time since the phase's start, one named 'time_phase'
    the time since the phase's start (dymos's names), at every stage and path point."""

    def __init__(self, ode_class, ode_options=None, num_segments=None, num_control_nodes=None,
                 steps_per_segment=None, method=None, control_interp="pchip", num_path_points=None,
                 fd_step=1e-5, fd_in_compute=False, dense_samples_per_step=4, derivatives="fd",
                 initial_time=0.0, transcription=None, **kwargs):
        super().__init__(**kwargs)
        self.fd_in_compute = fd_in_compute
        if derivatives not in ("fd", "exact"):
            raise InputError(f"derivatives must be 'exact' or 'fd', got {derivatives!r}", key="derivatives")
        self.derivatives = derivatives
        #: the phase's own transcription (None: the Trajectory's); `transcription` is the one in use
        self.own_transcription = None if transcription is None else as_transcription(transcription)
        grid = _grid(self.own_transcription, num_segments=num_segments, num_control_nodes=num_control_nodes,
                     steps_per_segment=steps_per_segment, method=method, num_path_points=num_path_points)
        if int(grid["num_control_nodes"]) != grid["num_control_nodes"] or grid["num_control_nodes"] < 2:
            raise InputError(f"num_control_nodes must be an integer >= 2, got {grid['num_control_nodes']!r}",
                             key="num_control_nodes")
        #: the phase as the user gives it (the add_* calls); `spec` is it resolved, once the numerics are built
        self.user_spec = PhaseSpec(ode_class=ode_class, ode_options=dict(ode_options or {}), **grid,
                              control_interp=control_interp, fd_step=fd_step,
                              dense_samples_per_step=dense_samples_per_step, initial_time=float(initial_time))
        self.transcription = self.own_transcription or MultipleShooting()  # the Trajectory's, at its setup
        self.is_first = True
        self.bounds_as_constraints = False  # the Trajectory sets this before setup
        # control continuity across a phase link, set by the Trajectory before setup: controls whose
        # first node equals the previous phase's last node, and the next phase's bounds of controls
        # whose last node is the next phase's first node
        self.linked_initial_controls: set[str] = set()
        self.next_phase_control_bounds: dict[str, tuple] = {}
        self._numerics: PhaseNumerics | None = None
        self.initial_values: dict[str, float] = {}  # the Trajectory's set_initial_state, first phase
        self.validity: list[tuple[str, float | None, float | None]] = []
        self.objective_request = None  # Phase.add_objective, read by the Trajectory
        self.time_comp = False  # the Trajectory sets this before setup: a `time` subsystem (set_time_options)
        self.feeds_time = False  # the Trajectory sets this: the initial time is an input of the propagation

    # -------------------------------------------------------------- user API
    def add_state(self, name, *args, units=None, rate_source=None, lower=None, upper=None, ref=1.0,
                  defect_ref=None, fix_initial=False, fix_final=False, final_value=None):
        """A state, dymos's keyword form: add_state(name, units=..., rate_source=..., lower=..., ...).

        units: the units of lower, upper, ref, defect_ref (and final_value) as given here; they are
        converted to the state's own units, the ODE's (the variables are in those). rate_source: the
        ODE output that is its rate (default: the output tagged 'dymos.state_rate_source:<name>').
        fix_initial: the first phase's initial value is not a design variable. fix_final with
        final_value is deprecated: it is an equality constraint here, not dymos's fixed design
        variable; call add_boundary_constraint(name, loc='final', equals=...). Positional
        arguments after the name are deprecated (the old order: rate_source, lower, upper, ref,
        defect_ref, fix_initial, fix_final, final_value)."""
        if args:
            given = dict(rate_source=rate_source, lower=lower, upper=upper, ref=ref, defect_ref=defect_ref,
                         fix_initial=fix_initial, fix_final=fix_final, final_value=final_value)
            rate_source, lower, upper, ref, defect_ref, fix_initial, fix_final, final_value = \
                positional_state_args(name, args, given).values()
        if name in self.user_spec.state_names:
            raise InputError(f"state {name!r} added twice", key=f"states.{name}")
        if fix_final and final_value is None:
            raise InputError(f"state {name!r}: fix_final needs final_value", key=f"states.{name}")
        if fix_final:
            warn_fix_final(name)
        self.user_spec.states.append(StateSpec(name, rate_source, lower, upper, ref, defect_ref, fix_initial,
                                          fix_final, final_value, given_units=units))
        self._numerics = None

    def add_control(self, name, lower=None, upper=None, ref=1.0, opt=True, val=0.0, continuity=True, units=None):
        """A control on the segments' Chebyshev nodes. units: of lower, upper, ref and val as given here
        (converted to the ODE input's units, in which the control is)."""
        if name in self.user_spec.control_names:
            raise InputError(f"control {name!r} added twice", key=f"controls.{name}")
        self.user_spec.controls.append(ControlSpec(name, lower, upper, ref, opt, val, continuity, given_units=units))
        self._numerics = None

    def set_segment_duration_bounds(self, lower=None, upper=None, ref=1.0):
        """Bounds of **each segment's** duration (s), the transcription's time design variables; ref
        scales them. The phase's total duration: set_time_options."""
        if lower is not None and lower <= 0:
            raise InputError(f"segment duration lower bound must be positive, got {lower}",
                             key="duration.lower")
        if upper is not None and upper <= 0:
            raise InputError(f"segment duration upper bound must be positive, got {upper}",
                             key="duration.upper")
        if lower is not None and upper is not None and lower > upper:
            raise InputError(f"segment duration bounds inconsistent: {lower} > {upper}", key="duration")
        u = self.user_spec
        u.duration_lower, u.duration_upper, u.duration_ref = lower, upper, ref
        self._numerics = None

    def set_segment_spacing(self, fractions="equal"):
        """Segments as fixed shares of the phase, as dymos's segment_ends fix them: 'equal', or one positive
        number per segment (normalised); None: every segment's duration free (the default). A linear
        equality on the segment durations, which stay the design variables. Free durations leave n - 1
        nearly flat directions (moving the segment boundaries changes the objective only through the
        discretisation error), along which quasi-Newton solvers can stall (docs/dymos-examples.md)."""
        self.user_spec.segment_fractions = None if fractions is None else tuple(
            segment_fractions(fractions, self.user_spec.num_segments))
        self._numerics = None

    def set_duration_bounds(self, lower=None, upper=None, ref=1.0):
        """Deprecated: set_segment_duration_bounds (it bounds each segment, not the phase)."""
        warn_set_duration_bounds()
        self.set_segment_duration_bounds(lower, upper, ref)

    def set_time_options(self, fix_initial=None, initial_val=None, initial_bounds=None, initial_ref=None,
                         fix_duration=False, duration_val=None, duration_bounds=None, duration_ref=None,
                         units="s", **unsupported):
        """The phase's initial time and total duration, with dymos's names (spec.TimeOptions).

        fix_duration=True with duration_val: the sum of the segment durations equals it;
        duration_bounds=(lower, upper): it lies within them (either side None); duration_ref scales
        that constraint (default: the segment durations' ref times the number of segments). Both are
        linear constraints on the segment durations, which stay the design variables (their own
        bounds: set_segment_duration_bounds).

        The initial time: of the first phase (no link leads to it), fixed at initial_val (default
        Phase(initial_time=...), 0 s), or with fix_initial=False a design variable within
        initial_bounds; of a linked phase, the previous phase's final time, which fix_initial=True
        (with initial_val) or initial_bounds constrain. units: of every time value given here.
        Unlike dymos, the initial time is fixed unless fix_initial=False is given.
        """
        opts = time_options(fix_initial, initial_val, initial_bounds, initial_ref, fix_duration, duration_val,
                            duration_bounds, duration_ref, units, unsupported)
        if opts.initial_val is not None:
            self.user_spec.initial_time = opts.initial_val
        self.user_spec.time_options = opts
        self._numerics = None

    def add_parameter(self, name, val=0.0, units=None, opt=False, lower=None, upper=None, ref=1.0,
                      derivs=None):
        p = ParamSpec(name, np.atleast_1d(np.asarray(val, dtype=float)), units)
        p.opt, p.lower, p.upper, p.ref = opt, lower, upper, ref
        p.derivs = opt if derivs is None else derivs
        self.user_spec.params.append(p)
        self._numerics = None

    def add_path_constraint(self, name, lower=None, upper=None, equals=None, ref=1.0, enforce="points",
                            units=None, indices=None):
        """lower <= name <= upper (or name = equals) along the phase (name: a state, control or ODE output).

        enforce='points' constrains the value at each path point. enforce='intervals'
        constrains, for each interval between consecutive path points, the maximum (for an
        upper bound) or minimum (lower bound) over the whole interval of a C1 dense output of
        the value (peaks.py), so that the bound holds between the path points too: one
        constraint per interval instead of one per point (no equals there). units: of the
        bounds and ref as given (converted to the variable's). indices: for an ODE output with
        several values per node (shape (num_nodes, k)), which of the k to constrain, as in dymos.
        """
        self.user_spec.path_constraints.append(PathConstraint(name, lower, upper, ref, enforce, equals=equals,
                                                         indices=indices, given_units=units))
        self._numerics = None

    def add_boundary_constraint(self, name, loc="final", lower=None, upper=None, equals=None, ref=1.0, units=None):
        """lower <= name <= upper (or name = equals) at the phase's initial or final point (loc). units:
        of the bounds and ref as given (converted to the variable's)."""
        self.user_spec.boundary_constraints.append(BoundaryConstraint(name, loc, lower, upper, equals, ref,
                                                                 given_units=units))
        self._numerics = None

    def add_objective(self, name, loc="final", ref=1.0, scaler=None, index=None, **kwargs):
        """dymos's Phase.add_objective: the Trajectory's objective (Trajectory.set_objective) is this
        phase's `name` at `loc`; name 'time' is the total time (every segment's duration). OpenMDAO's
        own add_objective on a phase would bypass the Trajectory's objective component: it is not
        offered (a response on one of the phase's outputs still goes through Trajectory.set_objective)."""
        if kwargs or index is not None:
            raise InputError(f"Phase.add_objective: {sorted(kwargs) + (['index'] if index is not None else [])} "
                             f"not supported; name, loc, ref and scaler are", key="objective")
        if loc not in ("initial", "final"):
            raise InputError(f"Phase.add_objective: loc must be 'initial' or 'final', got {loc!r}",
                             key="objective.loc")
        if scaler is not None:
            if not scaler > 0:
                raise InputError(f"Phase.add_objective: scaler must be positive, got {scaler}", key="objective.scaler")
            ref = 1.0 / scaler
        self.objective_request = dict(name=name, loc=loc, ref=ref)

    def add_validity_check(self, name, lower=None, upper=None):
        """The model's domain: lower <= name <= upper (a state or ODE output; for example altitude
        above the ground and within the atmosphere model's range). A trajectory that leaves it is
        stopped there, in every mode: it keeps its last state inside the domain to the end of the
        segment, and the time not flown is the output propagate.t_unflown (mdo.transcription.validity)."""
        self.validity.append((name, lower, upper))

    @property
    def spec(self) -> PhaseSpec:
        """The phase's spec: resolved against its ODE (units, rate sources, converted bounds) once the
        numerics are built (at the Trajectory's setup, or by `numerics`), until the next add_* call;
        before, the user's spec as given."""
        return self.user_spec if self._numerics is None else self._numerics.spec

    @property
    def numerics(self) -> PhaseNumerics:
        if self._numerics is None:
            self._numerics = PhaseNumerics(self.user_spec)
            self._numerics.domain_checks = self.validity  # shared: later checks apply too
        return self._numerics

    # -------------------------------------------------------------- naming
    def source_of(self, name, loc=None):
        """(relative output path, index) of a state, control or ODE output; loc picks an end."""
        spec = self.spec
        if name in spec.state_names:
            if loc == "final":
                return f"propagate.x_final:{name}", -1
            return f"propagate.path:states:{name}", (0 if loc == "initial" else None)
        if name in spec.control_names:
            idx = {"initial": 0, "final": -1}.get(loc)
            return f"propagate.path:controls:{name}", idx
        idx = {"initial": 0, "final": -1}.get(loc)
        return f"ode.{name}", idx

    # -------------------------------------------------------------- build
    def setup(self):
        N = self.numerics
        tr = self.transcription
        spec = self.spec
        nseg, nc, P = N.nseg, N.nc, N.npath
        nn = nseg * P
        ivc = self.add_subsystem("design", om.IndepVarComp())
        tr.add_state_design(self, ivc)
        for c in spec.controls:
            ivc.add_output(f"controls:{c.name}", val=np.full((nseg, nc), c.val), units=c.units)
        d0 = spec.duration_lower if spec.duration_lower is not None else 1.0
        ivc.add_output("t_duration", val=np.full(nseg, d0), units="s")
        if self.time_comp:
            if self.is_first:
                ivc.add_output("t_initial", val=spec.initial_time, units="s")
            self.add_subsystem("time", PhaseTimeComp(num_segments=nseg))
            self.connect("design.t_duration", "time.t_duration")
            if self.is_first:
                self.connect("design.t_initial", "time.t_initial")
                if self.feeds_time:
                    self.connect("design.t_initial", "propagate.t_initial")

        prop_promotes = [f"parameters:{p.name}" for p in spec.params] + tr.propagation_promotes(spec)
        self.add_subsystem("propagate", PropagationComp(numerics=N, transcription=tr,
                                                       fd_in_compute=self.fd_in_compute,
                                                       derivatives=self.derivatives,
                                                       t_initial_input=self.feeds_time),
                           promotes_inputs=prop_promotes)
        self.add_subsystem("ode", spec.ode_class(num_nodes=nn, **spec.ode_options))
        self.add_subsystem("continuity", ContinuityComp(numerics=N, **tr.continuity_options()))

        for c in spec.controls:
            self.connect(f"design.controls:{c.name}", f"propagate.controls:{c.name}")
            self.connect(f"propagate.path:controls:{c.name}", f"ode.{c.name}")
            if nseg > 1 and c.continuity:
                self.connect(f"design.controls:{c.name}", f"continuity.controls:{c.name}")
        self.connect("design.t_duration", "propagate.t_duration")
        for name, _, _ in N.time_inputs:
            self.connect(f"propagate.path:{name}", f"ode.{name}")
        for prom, val, units in unfed_defaults(N, nn):
            self.set_input_defaults(f"ode.{prom}", val=val, units=units)
        for s in spec.states:
            if s.in_ode:
                self.connect(f"propagate.path:states:{s.name}", f"ode.{s.name}")
        tr.connect_states(self)
        for p in spec.params:
            if p.dynamic:
                self.promotes("ode", inputs=[(p.name, f"parameters:{p.name}")],
                              src_indices=np.zeros(nn, dtype=int), src_shape=(1,))
            else:
                self.promotes("ode", inputs=[(p.name, f"parameters:{p.name}")])
            self.set_input_defaults(f"parameters:{p.name}", val=p.val, units=p.units)
        self._add_problem_terms()

    def configure(self):  # the path ODE's structured tables: all path points at once (mdo.propagation.table_kernels)
        batch_tables(self.ode)

    def _dv(self, name, lower, upper, ref, indices, label):
        """A design variable; with bounds_as_constraints its bounds become linear inequality
        constraints instead (scipy 1.17's SLSQP handles explicit bounds about ten times more
        slowly than the same rows given as inequalities)."""
        if self.bounds_as_constraints and (lower is not None or upper is not None):
            self.add_design_var(name, ref=ref, indices=indices)
            self.add_constraint(name, lower=lower, upper=upper, ref=ref, indices=indices, linear=True,
                                alias=f"{self.pathname}.bounds:{label}")
        else:
            self.add_design_var(name, lower=lower, upper=upper, ref=ref, indices=indices)

    def _add_time_terms(self):
        """set_segment_spacing's equality; set_time_options: the duration constraint, a first phase's free
        initial time. (A linked phase's initial time is the previous phase's final time: the Trajectory
        constrains that.)"""
        spec = self.spec
        if spec.segment_fractions is not None and spec.num_segments > 1:
            self.add_subsystem("segment_spacing", SegmentSpacingComp(num_segments=spec.num_segments,
                                                                     fractions=spec.segment_fractions))
            self.connect("design.t_duration", "segment_spacing.t_duration")
            self.add_constraint("segment_spacing.spacing", equals=0.0, ref=spec.duration_ref, linear=True,
                                alias=f"{self.pathname}.segment_spacing")
        o = spec.time_options
        if o is None:
            return
        if o.constrains_duration:
            lo, hi = o.duration_bounds or (None, None)
            ref = o.duration_ref or self.spec.duration_ref * self.spec.num_segments
            self.add_constraint("time.duration", lower=lo, upper=hi,
                                equals=o.duration_val if o.fix_duration else None, ref=ref, linear=True,
                                alias=f"{self.pathname}.duration")
        if self.is_first and o.free_initial:
            lo, hi = o.initial_bounds or (None, None)
            self._dv("design.t_initial", lo, hi, o.initial_ref, None, "t_initial")

    def _add_problem_terms(self):
        tr = self.transcription
        spec = self.spec
        nseg = spec.num_segments
        tr.add_state_terms(self)
        for c in spec.controls:
            if c.opt:
                tr.add_control_design_var(self, c)
                if nseg > 1 and c.continuity:
                    self.add_constraint(f"continuity.control_jumps:{c.name}", equals=0.0, ref=c.ref)
        self._dv("design.t_duration", spec.duration_lower, spec.duration_upper, spec.duration_ref, None,
                 "t_duration")
        self._add_time_terms()
        tr.add_domain_terms(self)
        for s in spec.states:
            if s.fix_final:
                spec.boundary_constraints.append(
                    BoundaryConstraint(s.name, "final", equals=s.final_value, ref=s.ref))
                s.fix_final = False  # converted once
        npts = nseg * spec.num_path_points
        for pc in spec.path_constraints:
            if pc.enforce == "intervals":
                for kind, bound in (("max", pc.upper), ("min", pc.lower)):
                    if bound is not None:
                        self.add_constraint(f"propagate.{peak_output(kind, pc.name)}", ref=pc.ref,
                                            upper=bound if kind == "max" else None,
                                            lower=bound if kind == "min" else None,
                                            alias=f"{self.pathname}.path_{kind}:{pc.name}")
                continue
            src, _ = self.source_of(pc.name)
            # A boundary constraint on the same variable takes the end point, as in dymos: OpenMDAO forbids two
            # constraints on one entry, and a state's final value (x_final) is its last path point, where a
            # second row of the same gradient made SLSQP's active set degenerate (docs/dymos-examples.md).
            taken = {(npts - 1) if (bc.loc == "final" and bc.name in spec.state_names) else
                     self.source_of(bc.name, bc.loc)[1] % npts for bc in spec.boundary_constraints
                     if self.source_of(bc.name)[0] == src}
            idx = [i for i in range(npts) if i not in taken]
            if pc.indices is not None:  # values per node of a vector output (numerics checked them)
                k = getattr(pc, "node_size", 1)
                idx = [i * k + j for i in idx for j in pc.indices]
            self.add_constraint(src, lower=pc.lower, upper=pc.upper, equals=pc.equals, ref=pc.ref,
                                indices=None if not taken and pc.indices is None else idx,
                                alias=f"{self.pathname}.path:{pc.name}")
        for bc in spec.boundary_constraints:
            src, idx = self.source_of(bc.name, bc.loc)
            self.add_constraint(src, lower=bc.lower, upper=bc.upper, equals=bc.equals, ref=bc.ref,
                                indices=[idx], alias=f"{self.pathname}.{bc.loc}:{bc.name}")
