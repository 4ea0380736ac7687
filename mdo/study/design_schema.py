"""The co-design keys of a study: `vehicle: group / options / design_variables` and the payload objective
(docs/study-format.md, "Co-design").

    vehicle:
      group: disciplines.vehicle:SpaceplaneVehicle   # an OpenMDAO Group or Component, by import path
      options: {}                                     # its keyword arguments
      parameters:                                     # constants: ODE inputs and/or inputs of the group
        S_ref: 300 m**2
        ab_scale: 1
      design_variables:                               # inputs of the group, each also in parameters (start)
        S_ref: {lower: 250 m**2, upper: 400 m**2, ref: 100 m**2}
    objective:
      payload: {mass: rocket.m, minus: m_dry, lower: 0 kg}

The group is set up once here to learn its inputs and outputs (promoted names and units). Every phase
parameter (an input of the phase's ODE) that the group computes, or that is an input of the group given in
`parameters`, is fed from the vehicle by one connection; the others stay constants.
"""
from __future__ import annotations

from mdo.study.ode_meta import import_ode
from mdo.study.hints import did_you_mean as _near
from mdo.study.spec import DesignVariable, InitialMass, Objective, VehicleStudy
from mdo.study.yamlio import Section, quantity, text

_META: dict = {}


def group_io(cls, options: dict) -> tuple[dict, dict]:
    """({free input: units}, {output: units}) of the vehicle group, promoted names; set up once per process."""
    key = (cls, repr(sorted(options.items())))
    if key not in _META:
        import openmdao.api as om

        prob = om.Problem(reports=False)
        prob.model.add_subsystem("vehicle", cls(**options), promotes=["*"])
        prob.setup()
        ins, outs = {}, {}
        for abs_name, m in prob.model.get_io_metadata(iotypes="output", metadata_keys=["units"]).items():
            if not abs_name.startswith("_auto_ivc."):  # the sources of the group's free inputs
                outs[m["prom_name"]] = m["units"]
        for _, m in prob.model.get_io_metadata(iotypes="input", metadata_keys=["units"]).items():
            if m["prom_name"] not in outs:  # an input connected inside the group is no input of it
                ins.setdefault(m["prom_name"], m["units"])
        _META[key] = (ins, outs)
    ins, outs = _META[key]
    return dict(ins), dict(outs)


def read_vehicle_group(vehicle: Section, raw_params: dict) -> VehicleStudy | None:
    """The vehicle group of `vehicle` (None without `group`), its inputs in `raw_params` read with its units;
    `feeds` is filled by `connect_feeds` once the phases are read."""
    if not vehicle.has("group"):
        if vehicle.has("design_variables"):
            raise vehicle.error("design_variables", "design variables are inputs of a vehicle group: a "
                                                    "vehicle.group ('package.module:Class') expected with them")
        if vehicle.has("options"):
            raise vehicle.error("options", "options of a vehicle group: vehicle.group expected with them")
        return None
    cls = vehicle.take("group", lambda s, k, raw: import_ode(s, k, raw, what="vehicle group"))
    osec = vehicle.sub("options")
    options = dict(osec.data)
    osec.used = set(options)
    try:
        ins, outs = group_io(cls, options)
    except Exception as err:  # the group's own message: a bad option, a missing file
        raise vehicle.error("options" if options else "group",
                            f"the vehicle group could not be set up: {type(err).__name__}: {err}") from None
    psec = Section(vehicle.ctx, raw_params, vehicle.path + ("parameters",))
    inputs = {}
    for p, raw in raw_params.items():
        if p in outs:
            raise psec.error(p, f"{p!r} is an output of the vehicle group ({vehicle.data['group']}), which "
                                f"computes it: a parameter cannot set it")
        if p in ins:
            inputs[p] = (quantity(ins[p])(psec, p, raw), ins[p])
    dvs = []
    for name, dsec in vehicle.items("design_variables"):
        if name not in ins:
            raise dsec.error(None, f"design variable {name!r} is not an input of the vehicle group; its inputs "
                                   f"are {sorted(ins)}" + _near(name, ins))
        if name not in inputs:
            raise dsec.error(None, f"design variable {name!r} has no start value: vehicle.parameters.{name} "
                                   f"expected (the design the search starts from, and the fixed value when the "
                                   f"variable is not designed)")
        units = ins[name]
        for k in ("lower", "upper"):
            if not dsec.has(k):
                raise dsec.error(k, f"a design variable needs bounds: {k} ({units or 'no units'}) expected")
        lo = dsec.take("lower", quantity(units))
        hi = dsec.take("upper", quantity(units))
        u = f" {units}" if units else ""
        if not lo < hi:
            raise dsec.error("upper", f"lower < upper expected, found lower {lo:g}{u}, upper {hi:g}{u}")
        ref = dsec.take("ref", quantity(units, 0.0, strict_lower=True), hi - lo)
        dsec.done()
        start = inputs[name][0]
        if not lo <= start <= hi:
            raise psec.error(name, f"the start value of design variable {name!r}, {start:g}{u}, is outside its "
                                   f"bounds [{lo:g}, {hi:g}]{u}")
        dvs.append(DesignVariable(name, units, lo, hi, ref, start))
    return VehicleStudy(vehicle.data["group"], cls, options, inputs, outs, dvs, {})


def phase_parameter_names(raw_params: dict, vs: VehicleStudy | None) -> dict:
    """The names a phase may take as parameters: the constants, and what the vehicle group computes."""
    names = dict(raw_params)
    if vs is not None:
        for out in vs.outputs:
            names.setdefault(out, None)
    return names


def connect_feeds(vs: VehicleStudy | None, phases, metas) -> None:
    """Fill vs.feeds: each phase parameter the vehicle computes (`vehicle.<out>`) or takes as an input given in
    the parameters (`vehicle_inputs.<in>`, the group's own source)."""
    if vs is None:
        return
    for pn, ph in phases.items():
        for p in ph.parameters:
            if p in vs.outputs:
                vs.feeds[p] = f"vehicle.{p}"
            elif p in vs.inputs:
                vs.feeds[p] = f"vehicle_inputs.{p}"
            if p in vs.feeds:
                vs.feed_units[p] = metas[pn].inputs[p]


def read_payload_objective(sec: Section, phases, vs: VehicleStudy | None, initial: dict | None = None,
                           initial_sec: Section | None = None) -> Objective:
    """objective: {payload: {mass: phase.state, minus: vehicle output, lower: q}, label, ref}: maximise the
    final mass minus the dry mass of the design, J = -(mass - minus). With `initial_mass: {state, lower, upper,
    ref}` instead: minimise the first phase's initial mass, free in its bounds, for a required payload
    (payload.lower or payload.equals), J = m0."""
    psec = sec.sub("payload")
    for k in ("phase", "name", "scale", "offset", "time_weight", "loc"):
        if sec.has(k):
            raise sec.error(k, f"{k!r} and payload exclude each other (a payload objective is the final "
                               f"mass minus the dry mass)")
    if vs is None:
        raise sec.error("payload", "a payload objective subtracts the design's dry mass: a vehicle.group "
                                   "expected (with constant parameters only, the payload is the propellant "
                                   "objective shifted by a constant)")
    mass = psec.take("mass", text())
    pn, _, state = mass.rpartition(".")
    pn = pn or list(phases)[-1]
    if pn not in phases:
        raise psec.error("mass", f"no phase {pn!r} (phases: {', '.join(phases)})" + _near(pn, phases))
    st = next((s for s in phases[pn].states if s.name == state), None)
    if st is None:
        names = [s.name for s in phases[pn].states]
        raise psec.error("mass", f"{state!r} is not a state of phase {pn!r} (its states: {', '.join(names)})"
                         + _near(state, names))
    minus = psec.take("minus", text(), "m_dry")
    if minus not in vs.outputs:
        raise psec.error("minus", f"{minus!r} is not an output of the vehicle group (its outputs: "
                                  f"{', '.join(sorted(vs.outputs))})" + _near(minus, vs.outputs))
    if vs.outputs[minus] != st.units:
        raise psec.error("minus", f"the payload is {pn}.{state} ({st.units}) minus {minus} "
                                  f"({vs.outputs[minus]}): the same units expected")
    lower = psec.take("lower", quantity(st.units), None)
    equals = psec.take("equals", quantity(st.units), None)
    if lower is not None and equals is not None:
        raise psec.error("lower", "lower and equals exclude each other (a payload of at least `lower`, or "
                                   "exactly `equals`)")
    free = sec.has("initial_mass") and sec.data["initial_mass"] is not None
    if equals is not None and not free:
        raise psec.error("equals", "a fixed payload is the constraint of a minimum-m0 objective, and the initial "
                                   "mass is fixed here: objective.initial_mass {state, lower, upper} (m0 free, "
                                   "with its bounds) expected with it; at a fixed m0 the payload is maximised "
                                   "(lower: 0 kg is the burnout bound)")
    if free:
        if lower is None and equals is None:
            raise psec.error(None, "minimising the initial mass needs the payload it must carry: "
                                   "objective.payload.lower (at least) or .equals (exactly) expected")
        preq = psec.take("ref", quantity(st.units, 0.0, strict_lower=True), None)
        psec.done()
        im = _initial_mass(sec.sub("initial_mass"), phases, initial or {}, initial_sec)
        ref = sec.take("ref", quantity(im.units, 0.0, strict_lower=True), 1.0)
        label = sec.take("label", text(), "initial mass")
        sec.done()
        obj = Objective(im.phase, im.state, "initial", 1.0, 0.0, ref, label, im.units, 0.0,
                        payload_lower=lower, report_sign=1.0, initial_mass=im, payload_mass=(pn, state),
                        payload_terms={minus: 1.0}, payload_equals=equals,
                        payload_ref=preq if preq is not None else ref)
        vs.m0_objective = obj  # what the vehicle's Trajectory builds (mdo.study.codesign)
        return obj
    psec.done()
    ref = sec.take("ref", quantity(st.units, 0.0, strict_lower=True), 1.0)
    label = sec.take("label", text(), "payload")
    sec.done()
    return Objective(pn, state, "final", -1.0, 0.0, ref, label, st.units, 0.0, vehicle_terms={minus: 1.0},
                     payload_lower=lower, report_sign=-1.0)


def _initial_mass(isec: Section, phases, initial: dict, initial_sec: Section | None) -> InitialMass:
    """objective.initial_mass: {state (default m), lower, upper, ref}: the first phase's initial state, free."""
    first = next(iter(phases))
    state = isec.take("state", text(), "m")
    st = next((s for s in phases[first].states if s.name == state), None)
    if st is None:
        names = [s.name for s in phases[first].states]
        raise isec.error("state", f"{state!r} is not a state of the first phase {first!r} (its states: "
                                  f"{', '.join(names)})" + _near(state, names))
    units = st.units
    u = f" {units}" if units else ""
    for k in ("lower", "upper"):
        if not isec.has(k) or isec.data[k] is None:
            raise isec.error(k, f"the free initial mass needs bounds: {k} ({units or 'no units'}) expected")
    lo = isec.take("lower", quantity(units))
    hi = isec.take("upper", quantity(units))
    if not lo < hi:
        raise isec.error("upper", f"lower < upper expected, found lower {lo:g}{u}, upper {hi:g}{u}")
    for k, v in (("lower", lo), ("upper", hi)):
        if (st.lower is not None and v < st.lower) or (st.upper is not None and v > st.upper):
            raise isec.error(k, f"the bounds of the initial mass lie within the bounds of state {state!r} of "
                                f"phase {first!r}, [{st.lower:g}, {st.upper:g}]{u}; found {k} {v:g}{u}")
    ref = isec.take("ref", quantity(units, 0.0, strict_lower=True), hi - lo)
    isec.done()
    start = initial.get(state)
    if start is not None and not lo <= start <= hi:
        err = (initial_sec or isec).error(state if initial_sec is not None else None,
                                          f"the initial value of {state!r}, {start:g}{u}, is the free initial "
                                          f"mass's start and lies outside its bounds [{lo:g}, {hi:g}]{u} "
                                          f"(objective.initial_mass)")
        raise err
    return InitialMass(first, state, units, lo, hi, ref, float(start if start is not None else 0.5 * (lo + hi)))
