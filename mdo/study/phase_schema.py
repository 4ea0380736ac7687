"""The `phases` section of a study: each phase's ODE, states, controls, segments, durations and constraints,
and the checks of names and bounds that the other sections share."""
from __future__ import annotations


from mdo.errors import InputError
from mdo.propagation.tableau import TABLEAUX
from mdo.study.ode_meta import ODEMeta, import_ode, in_domain, ode_meta
from mdo.study.hints import did_you_mean
from mdo.study.spec import Constraint, PhaseDuration, PhaseStudy, VarBounds
from mdo.study.yamlio import Section, integer, quantity, text
from mdo.transcription.controls import METHODS as INTERPS

METHODS = tuple(TABLEAUX)


def read_phase(pn: str, sec: Section, raw_params: dict):
    cls = sec.take("ode", import_ode)
    opts_sec = sec.sub("ode_options")
    options = dict(opts_sec.data)
    opts_sec.used = set(options)
    try:
        meta = ode_meta(cls, options)
    except InputError as err:
        msg = str(err)
        if err.key and msg.startswith(f"key {err.key}: "):
            msg = msg[len(f"key {err.key}: "):]
        raise sec.ctx.error(_culprit(sec.path, options, err), f"the ODE could not be set up with these "
                                                              f"options: {msg}") from None
    except Exception as err:  # a missing FMU, a bad option: the model's own message
        raise sec.ctx.error(_culprit(sec.path, options, err), f"the ODE could not be set up: "
                                                              f"{type(err).__name__}: {err}") from None
    nseg = sec.take("segments", integer(1))
    nc = sec.take("control_nodes", integer(2), 3)
    steps = sec.take("steps_per_segment", integer(1), 10)
    npath = sec.take("path_points", integer(2), steps + 1)
    if steps % (npath - 1):
        raise sec.error("path_points", f"path points must sit on step boundaries: steps_per_segment ({steps}) "
                                       f"a multiple of path_points - 1 ({npath - 1}) expected")
    method = sec.take("method", text(METHODS), "rk4")
    interp = sec.take("control_interp", text(INTERPS), "pchip")
    states = []
    for name, s in sec.items("states"):
        if name not in meta.inputs and name not in meta.rates:
            raise s.error(None, f"state {name!r} is neither an input of the ODE nor has an output tagged "
                                f"'dymos.state_rate_source:{name}'; its inputs are {sorted(meta.inputs)}"
                          + did_you_mean(name, sorted(set(meta.inputs) | set(meta.rates))))
        meta.states[name] = meta.state_units(name)
        states.append(read_bounds(s, name, meta.states[name], meta, defect_ref=True))
    if not states:
        raise sec.error("states", "at least one state expected")
    controls = []
    for name, c in sec.items("controls"):
        if name not in meta.inputs:
            raise c.error(None, f"control {name!r} is not an input of the ODE; its inputs are {sorted(meta.inputs)}"
                          + did_you_mean(name, sorted(meta.inputs)))
        controls.append(read_bounds(c, name, meta.inputs[name], meta))
    duration = read_bounds(sec.sub("segment_duration", required=True), "duration", "s", None, positive=True)
    if duration.lower is None or duration.upper is None:
        raise sec.error("segment_duration", "lower and upper segment durations expected")
    phase_duration = _phase_duration(sec.sub("duration"))
    plist = sec.take("parameters", None, None)
    if plist is None:
        plist = [p for p in raw_params if p in meta.inputs]
    elif not isinstance(plist, list) or any(p not in raw_params for p in plist):
        raise sec.error("parameters", f"a list of vehicle parameters expected (known: {sorted(raw_params)}), "
                                      f"found {plist!r}")
    for p in plist:
        if p not in meta.inputs:
            raise sec.error("parameters", f"parameter {p!r} is not an input of the ODE")
    path_cons = [_constraint(c, name, meta, enforce=True) for name, c in sec.items("path_constraints")]
    validity = [_constraint(c, name, meta) for name, c in sec.items("validity")]
    boundary = []
    for loc in ("initial", "final"):
        for name, c in sec.items(f"{loc}_constraints"):
            boundary.append(_constraint(c, name, meta, loc=loc, equals=True))
            sb = next((b for b in states if b.name == name), None)
            if sb is not None and boundary[-1].equals is not None:
                within(c, "equals", boundary[-1].equals, sb, f"the {loc} value required of {name!r}", pn)
    sec.done()
    ph = PhaseStudy(pn, sec.data["ode"], cls, options, nseg, nc, steps, npath, method, interp, states, controls,
                    duration, plist, path_cons, boundary, validity, phase_duration)
    return ph, meta


def _culprit(phase_path: tuple, options: dict, err: Exception) -> tuple:
    """The key path of the ODE option the set-up error is about (the option its key names, or the one whose
    text value, a file name, the message quotes); the phase's `ode` when none can be told."""
    key, msg = getattr(err, "key", None), str(err)

    def walk(d, path):
        for k, v in d.items():
            if isinstance(v, dict):
                yield from walk(v, path + (k,))
            else:
                yield path + (k,), k, v

    leaves = list(walk(options, phase_path + ("ode_options",)))
    for path, k, v in leaves:
        if key is not None and k == key:
            return path
    for path, k, v in leaves:
        if isinstance(v, str) and len(v) > 2 and v in msg or f"'{k}'" in msg:
            return path
    return phase_path + ("ode",)


def ordered(sec: Section, lo, hi, units):
    if lo is not None and hi is not None and lo > hi:
        u = f" {units}" if units else ""
        raise sec.error("lower", f"lower bound {sec.data['lower']} exceeds upper bound {sec.data['upper']} "
                                 f"({lo:g}{u} > {hi:g}{u})")


def read_bounds(sec: Section, name: str, units, meta, *, ref_default=1.0, defect_ref=False, positive=False):
    lo = sec.take("lower", quantity(units, 0.0 if positive else None, strict_lower=positive), None)
    hi = sec.take("upper", quantity(units, 0.0 if positive else None, strict_lower=positive), None)
    ref = sec.take("ref", quantity(units, 0.0, strict_lower=True), ref_default)
    dref = sec.take("defect_ref", quantity(units, 0.0, strict_lower=True), None) if defect_ref else None
    sec.done()
    ordered(sec, lo, hi, units)
    if meta is not None:
        in_domain(sec, "lower", meta, name, lo, "lower bound")
        in_domain(sec, "upper", meta, name, hi, "upper bound")
    return VarBounds(name, units, lo, hi, ref, dref)


def _phase_duration(sec: Section):
    """The phase's total duration: {lower, upper, ref} or {equals, ref} (s), or None."""
    if not sec.data:
        sec.done()
        return None
    q = quantity("s", 0.0, strict_lower=True)
    lo, hi, eq = (sec.take(k, q, None) for k in ("lower", "upper", "equals"))
    ref = sec.take("ref", q, None)
    sec.done()
    if eq is not None and (lo is not None or hi is not None):
        raise sec.error("equals", "equals or lower/upper expected, not both")
    if eq is None and lo is None and hi is None:
        raise sec.error(None, "lower, upper or equals expected")
    ordered(sec, lo, hi, "s")
    return PhaseDuration(lo, hi, eq, ref)


def _constraint(sec: Section, name, meta: ODEMeta, enforce=False, loc=None, equals=False):
    if not meta.knows(name):
        raise sec.error(None, f"{name!r} is neither an input nor an output of the ODE; outputs are "
                              f"{sorted(meta.outputs)}")
    units = meta.units(name)
    lo = sec.take("lower", quantity(units), None)
    hi = sec.take("upper", quantity(units), None)
    eq = sec.take("equals", quantity(units), None) if equals else None
    ref = sec.take("ref", quantity(units, 0.0, strict_lower=True), 1.0)
    how = sec.take("enforce", text(("points", "intervals")), "points") if enforce else "points"
    sec.done()
    if lo is None and hi is None and eq is None:
        raise sec.error(None, "lower, upper" + (" or equals" if equals else "") + " expected")
    ordered(sec, lo, hi, units)
    return Constraint(name, units, lo, hi, eq, ref, how, loc)


def within(sec: Section, key, value, b: VarBounds, what, pn):
    if (b.lower is not None and value < b.lower) or (b.upper is not None and value > b.upper):
        u = f" {b.units}" if b.units else ""
        lo, hi = ("-inf" if b.lower is None else f"{b.lower:g}"), ("inf" if b.upper is None else f"{b.upper:g}")
        raise sec.error(key, f"{what}, {value:g}{u}, is outside the bounds of state {b.name!r} in phase {pn!r}: "
                             f"[{lo}, {hi}]{u}; no solution can meet it")


def no_phase(name, phases) -> str:
    return f"no phase {name!r}" + did_you_mean(name, phases) + f" (phases: {', '.join(phases)})"
