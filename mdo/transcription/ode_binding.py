"""A phase's spec bound to its ODE: each state's units and rate source, each control's and
parameter's units and shape, the ODE's time inputs, and every number given in other units converted
to the variables' own. Checked once, when the phase's numerics are built, with errors that name the
variable and what the ODE offers."""
from __future__ import annotations

import numpy as np
from openmdao.utils.units import simplify_unit, unit_conversion

from mdo.errors import InputError
from mdo.transcription.validity import domain_text, impossible

#: dymos's tag of an ODE input that takes one value for every node
STATIC_TAG = "dymos.static_target"

#: ODE inputs that receive the time (dymos's names)
TIME_INPUTS = ("time", "time_phase")


def rate_units(meta):
    """The units of a state whose rate is this ODE output: dymos's state_units tag, else its units times s."""
    for tag in meta["tags"]:
        if tag.startswith("dymos.state_units:"):
            return tag.split(":", 1)[1]
    u = meta["units"]
    if u is None:
        return None
    return simplify_unit(f"({u})*s")


def _convert(item, kind, given, units, values, scales):
    """item's `values` (affine) and `scales` (factor only) from the units `given` to `units`; then
    item.given_units = None, so a second conversion (a rebuilt PhaseNumerics) does nothing."""
    if given is None:
        return
    try:
        fac, off = unit_conversion(given, units)
    except (KeyError, ValueError, TypeError, AttributeError):
        raise InputError(f"{kind} {item.name!r}: units {given!r} cannot be converted to its units {units!r}",
                         key=f"{kind.replace(' ', '_')}s.{item.name}.units") from None
    for a in values:
        v = getattr(item, a)
        if v is not None:
            setattr(item, a, (np.asarray(v, dtype=float) + off) * fac if np.ndim(v) else (float(v) + off) * fac)
    for a in scales:
        v = getattr(item, a)
        if v is not None:
            setattr(item, a, v * abs(fac))
    item.given_units = None


def bind_phase(spec, cache) -> list:
    """Resolve spec against the ODE (cache: its FastODECache), in place; the time inputs the ODE
    declares, [(name, factor, offset)] from s to their units."""
    ev2 = cache.get(2)
    ev3 = cache.get(3)
    ins, outs = ev2.input_meta, ev2.output_meta
    rates = ev2.state_rate_sources()
    if not spec.states:
        raise InputError("a phase needs at least one state", key="states")
    for s in spec.states:
        # A state the ODE does not read (x, y of the brachistochrone) is fine
        # as long as something gives its rate.
        if s.name not in ins and s.rate_source is None and s.name not in rates:
            raise InputError(f"state {s.name!r} is neither an input of {spec.ode_class.__name__} "
                             f"nor has a rate source; its inputs are {sorted(ins)} and its outputs "
                             f"{sorted(outs)}", key=f"states.{s.name}")
        if s.rate_source is None:
            if s.name not in rates:
                raise InputError(f"state {s.name!r} has no rate source: give rate_source= or tag "
                                 f"an output 'dymos.state_rate_source:{s.name}'; outputs are "
                                 f"{sorted(outs)}", key=f"states.{s.name}")
            s.rate_source = rates[s.name]
        elif s.rate_source not in outs:
            raise InputError(f"rate source {s.rate_source!r} of state {s.name!r} is not an output "
                             f"of {spec.ode_class.__name__}; outputs are {sorted(outs)}",
                             key=f"states.{s.name}.rate_source")
        s.units = ins[s.name]["units"] if s.name in ins else rate_units(outs[s.rate_source])
        s.in_ode = s.name in ins
        # the rate source's units times s need not be the state's (the ODE input's): dymos's
        # MinTimeClimbODE reads h in ft and gives h_dot in m/s. The rate is scaled to the state's.
        s.rate_factor = 1.0
        ru = rate_units(outs[s.rate_source])
        if s.in_ode and ru is not None and s.units is not None and ru != s.units:
            s.rate_factor = float(unit_conversion(ru, s.units)[0])
    for c in spec.controls:
        if c.name not in ins:
            raise InputError(f"control {c.name!r} is not an input of {spec.ode_class.__name__}; "
                             f"its inputs are {sorted(ins)}", key=f"controls.{c.name}")
        c.units = ins[c.name]["units"]
    for p in spec.params:
        if p.name not in ins:
            raise InputError(f"parameter {p.name!r} is not an input of {spec.ode_class.__name__}; "
                             f"its inputs are {sorted(ins)}", key=f"parameters.{p.name}")
        sh2, sh3 = ins[p.name]["shape"], ev3.input_meta[p.name]["shape"]
        # one value per node (the shape follows num_nodes) or one value in all; dymos's static_target tag
        # says the latter, and a tag the shapes contradict is the ODE's error, named here
        p.dynamic = sh2[0] == 2 and sh3[0] == 3
        if p.dynamic and STATIC_TAG in ins[p.name].get("tags", ()):
            raise InputError(f"parameter {p.name!r}: {spec.ode_class.__name__} tags its input {STATIC_TAG!r} "
                             f"but gives it one value per node (shape {sh2} at 2 nodes, {sh3} at 3)",
                             key=f"parameters.{p.name}")
        p.shape = (1,) if p.dynamic else tuple(sh2)
        p.val = np.broadcast_to(np.asarray(p.val, dtype=float), p.shape).copy()
        if p.units is None:
            p.units = ins[p.name]["units"]
        # the physical range the ODE class declares for the input (its `input_domain`, in the input's
        # units, as the study validation reads it): an area, a thrust or an Isp below zero is no vehicle
        p.domain = _domain(spec.ode_class, p.name, ins[p.name]["units"], p.units)
        if impossible(p, p.val):
            raise InputError(f"parameter {p.name!r} = {p.val.tolist()} {p.units or ''} is outside "
                             f"{spec.ode_class.__name__}'s physical domain {domain_text(p)}",
                             key=f"parameters.{p.name}")
    # a time-dependent ODE: 'time' (the phase's initial time plus the time since its start) and
    # 'time_phase' (the time since the phase's start), as dymos names them, fed where declared
    time_inputs = []
    for name in TIME_INPUTS:
        if name in ins and name not in spec.control_names and name not in spec.param_names \
                and name not in spec.state_names:
            fac, off = (1.0, 0.0)
            units = ins[name]["units"]
            if units is not None and units != "s":
                fac, off = unit_conversion("s", units)
            time_inputs.append((name, fac, off))
    known = set(spec.state_names) | set(spec.control_names) | set(outs)
    for pc in spec.path_constraints + spec.boundary_constraints:
        if pc.name not in known:
            raise InputError(f"constraint on {pc.name!r}: not a state, control or ODE output; "
                             f"choose from {sorted(known)}", key=f"constraints.{pc.name}")
    _convert_given_units(spec, outs)
    for s in spec.states:
        ev2.output_slot(s.rate_source)
    if spec.duration_lower is not None and spec.duration_lower <= 0:
        raise InputError(f"segment duration lower bound must be positive, got {spec.duration_lower}",
                         key="duration.lower")
    if (spec.duration_lower is not None and spec.duration_upper is not None
            and spec.duration_lower > spec.duration_upper):
        raise InputError(f"segment duration bounds are inconsistent: lower {spec.duration_lower} "
                         f"> upper {spec.duration_upper}", key="duration")
    return time_inputs


def _convert_given_units(spec, outs):
    """Numbers given in other units (add_state(..., units=...), add_control, the constraints') to
    the variables' own units, once; and the indices of path constraints checked."""
    units = {s.name: s.units for s in spec.states}
    units.update({c.name: c.units for c in spec.controls})
    for s in spec.states:
        _convert(s, "state", s.given_units, s.units, ("lower", "upper", "final_value"), ("ref", "defect_ref"))
    for c in spec.controls:
        _convert(c, "control", c.given_units, c.units, ("lower", "upper", "val"), ("ref",))
    for kind, cons in (("path constraint", spec.path_constraints),
                       ("boundary constraint", spec.boundary_constraints)):
        for pc in cons:
            u = units[pc.name] if pc.name in units else outs[pc.name]["units"]
            _convert(pc, kind, pc.given_units, u, ("lower", "upper", "equals"), ("ref",))
    for pc in spec.path_constraints:
        shape = outs[pc.name]["shape"] if pc.name in outs and pc.name not in units else (2,)
        k = int(np.prod(shape[1:]))
        pc.node_size = k
        if pc.indices is not None and (max(pc.indices) >= k or (pc.enforce == "intervals" and k > 1)):
            raise InputError(f"path constraint {pc.name!r}: indices {pc.indices} "
                             + ("with enforce='intervals' (one value per node only)" if k > 1 else
                                f"out of range: it has {k} value{'s' if k > 1 else ''} per node"),
                             key=f"path_constraints.{pc.name}.indices")


def _domain(ode_class, name, ode_units, units):
    """(lower, upper) of an ODE input in `units`, from the class's input_domain (in the input's own
    units, ode_units); None if it declares none."""
    lo, hi = (dict(getattr(ode_class, "input_domain", {}) or {})).get(name, (None, None))
    if lo is None and hi is None:
        return None
    fac, off = (1.0, 0.0)
    if units is not None and ode_units is not None and units != ode_units:
        fac, off = unit_conversion(ode_units, units)

    def conv(v):
        return None if v is None else (v + off) * fac
    return conv(lo), conv(hi)


def unfed_defaults(N, nn):
    """[(promoted input, default, units)] of the ODE's inputs with several targets that OpenMDAO cannot
    default by itself (FastODE.ambiguous) and that the phase does not feed, sized for nn nodes (a value
    per node where the input has one)."""
    spec = N.spec
    fed = set(spec.state_names) | set(spec.control_names) | set(spec.param_names) | set(TIME_INPUTS)
    amb3 = N.cache.get(3).ambiguous
    out = []
    for prom, (val, units) in N.cache.get(2).ambiguous.items():
        if prom not in fed:
            val = np.asarray(val)
            if val.shape[:1] == (2,) and np.shape(amb3[prom][0])[:1] == (3,):  # one value per node
                val = np.broadcast_to(val[0], (nn,) + val.shape[1:]).copy()
            out.append((prom, val, units))
    return out
