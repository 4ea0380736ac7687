"""YAML study -> typed `Study`, validated completely before anything runs.

Every key is documented in docs/study-format.md. Quantities carry their units and are converted, with
OpenMDAO's unit library, to the units the ODE declares for the variable they set; the ODE of each phase is
imported and set up once (one node) to learn those units and its variable names. An ODE class may declare
the physical domain of its inputs as a class attribute `input_domain = {name: (low, high)}` (None for an open
end); bounds, initial values, parameters and control-law values outside it are rejected here.
"""
from __future__ import annotations

import difflib
import hashlib
import json
import os

from mdo.errors import InputError
from mdo.optimize.options import PRESETS as AIDEA_PRESETS
from mdo.propagation.tableau import TABLEAUX
from mdo.study.describe import describe  # noqa: F401  (mdo check's text lives there; importable from here)
from mdo.study.design_schema import connect_feeds, phase_parameter_names, read_payload_objective, read_vehicle_group
from mdo.study.ode_meta import ODEMeta, import_ode, in_domain, ode_meta
from mdo.study.quantities import QuantityError, parse_quantity
from mdo.study.spec import (AIDEAStudy, CertificationStudy, Constraint, HeuristicStudy, NLPStudy,
                            Objective, OutputsStudy, PhaseDuration, PhaseLawStudy, PhaseStudy, RandomStudy,
                            Study, VarBounds)
from mdo.study.yamlio import (REQUIRED, Context, Section, boolean, integer, load_study_yaml, number, quantity,
                              text)
from mdo.transcription.controls import METHODS as INTERPS

METHODS = tuple(TABLEAUX)
PRESETS = tuple(AIDEA_PRESETS)
CERT_METHODS = ("DOP853", "RK45")
FIGURE_FORMATS = ("png", "svg", "pdf")


def load(path: str | os.PathLike) -> Study:
    """Read and validate a study file; raises StudyError naming the file, line and key."""
    path = str(path)
    data, lines = load_study_yaml(path)
    ctx = Context(path, lines)
    root = Section(ctx, data, (), "a mapping of study sections")
    return _study(root, path)


def from_data(path: str, data: dict, lines: dict) -> Study:
    """A Study from YAML data already read (`lines`: where each key was written), e.g. one trade point's."""
    return _study(Section(Context(path, lines), data, (), "a mapping of study sections"), path)


def _study(root: Section, path: str) -> Study:
    ctx = root.ctx
    name = root.take("study", text())
    description = root.take("description", text(), "")
    for cname, sec_raw in root.sub("constants").data.items():
        try:
            ctx.constants[cname] = parse_quantity(sec_raw, ctx.constants)
        except QuantityError as err:
            raise ctx.error(("constants", cname), str(err)) from None
    root.used.add("constants")
    vehicle = root.sub("vehicle")
    params_sec = vehicle.sub("parameters")
    raw_params = dict(params_sec.data)
    params_sec.used = set(raw_params)
    vs = read_vehicle_group(vehicle, raw_params)
    vehicle.done()

    phases: dict[str, PhaseStudy] = {}
    metas = {}
    for pn, psec in root.items("phases"):
        phases[pn], metas[pn] = _phase(pn, psec, phase_parameter_names(raw_params, vs))
    if not phases:
        raise root.error("phases", "at least one phase expected")
    parameters = _parameters(params_sec, raw_params, phases, metas, vs)
    connect_feeds(vs, phases, metas)
    initial = _initial(root.sub("initial", required=True), phases[next(iter(phases))], metas)
    links = _links(root, phases)
    bac = root.take("bounds_as_constraints", boolean, True)
    osec = root.sub("objective", required=True)
    if osec.has("payload"):
        objective = read_payload_objective(osec, phases, vs, initial, root.sub("initial"))
    elif osec.data.get("initial_mass") is not None:
        raise osec.error("initial_mass", "a free initial mass is minimised for a required payload: "
                                         "objective.payload {mass, minus, lower or equals} expected with it")
    else:
        objective = _objective(osec, phases, metas)
    heuristic = _heuristic(root.sub("heuristic"), phases, metas) if root.has("heuristic") else None
    aidea = _aidea(root.sub("aidea")) if root.has("aidea") else None
    random = _random(root.sub("random")) if root.has("random") else None
    if heuristic is None and aidea is None and random is None:
        raise root.error(None, "at least one strategy section expected: heuristic, aidea or random")
    nlp = _nlp(root.sub("nlp"))
    cert = _certification(root.sub("certification"), phases, metas)
    outputs = _outputs(root.sub("outputs"), name, phases, metas)
    trade = root.sub("trade") if root.has("trade") else None  # read once the rest is (mdo.study.trade_schema)
    root.done()
    # the digest of what the study says, base studies included, not of one file's bytes
    digest = hashlib.sha256(json.dumps(root.data, sort_keys=True, default=str).encode()).hexdigest()
    study = Study(file=path, name=name, description=description, digest=digest, raw=root.data,
                  parameters=parameters, initial=initial, phases=phases, links=links, bounds_as_constraints=bac,
                  objective=objective, heuristic=heuristic, aidea=aidea, random=random, nlp=nlp,
                  certification=cert, outputs=outputs, vehicle=vs)
    if trade is not None:
        from mdo.study.trade_schema import read_trade

        study.trade = read_trade(trade, study)
    return study


def _ordered(sec: Section, lo, hi, units):
    if lo is not None and hi is not None and lo > hi:
        u = f" {units}" if units else ""
        raise sec.error("lower", f"lower bound {sec.data['lower']} exceeds upper bound {sec.data['upper']} "
                                 f"({lo:g}{u} > {hi:g}{u})")


def _bounds(sec: Section, name: str, units, meta, *, ref_default=1.0, defect_ref=False, positive=False):
    lo = sec.take("lower", quantity(units, 0.0 if positive else None, strict_lower=positive), None)
    hi = sec.take("upper", quantity(units, 0.0 if positive else None, strict_lower=positive), None)
    ref = sec.take("ref", quantity(units, 0.0, strict_lower=True), ref_default)
    dref = sec.take("defect_ref", quantity(units, 0.0, strict_lower=True), None) if defect_ref else None
    sec.done()
    _ordered(sec, lo, hi, units)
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
    _ordered(sec, lo, hi, "s")
    return PhaseDuration(lo, hi, eq, ref)


def _phase(pn: str, sec: Section, raw_params: dict):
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
                          + _near(name, sorted(set(meta.inputs) | set(meta.rates))))
        meta.states[name] = meta.state_units(name)
        states.append(_bounds(s, name, meta.states[name], meta, defect_ref=True))
    if not states:
        raise sec.error("states", "at least one state expected")
    controls = []
    for name, c in sec.items("controls"):
        if name not in meta.inputs:
            raise c.error(None, f"control {name!r} is not an input of the ODE; its inputs are {sorted(meta.inputs)}"
                          + _near(name, sorted(meta.inputs)))
        controls.append(_bounds(c, name, meta.inputs[name], meta))
    duration = _bounds(sec.sub("segment_duration", required=True), "duration", "s", None, positive=True)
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
                _within(c, "equals", boundary[-1].equals, sb, f"the {loc} value required of {name!r}", pn)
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
    _ordered(sec, lo, hi, units)
    return Constraint(name, units, lo, hi, eq, ref, how, loc)


def _parameters(sec: Section, raw: dict, phases, metas, vs=None):
    out = {}
    for p, value in raw.items():
        users = [pn for pn, ph in phases.items() if p in ph.parameters]
        if vs is not None and p in vs.inputs:
            out[p] = vs.inputs[p]  # in the group's units: the vehicle's source feeds the phases too
            continue
        if not users:
            inputs = sorted({i for m in metas.values() for i in m.inputs})
            raise sec.error(p, f"vehicle parameter {p!r} is an input of no phase's ODE" + _near(p, inputs))
        meta = metas[users[0]]
        units = meta.inputs[p]
        v = quantity(units)(sec, p, value)
        in_domain(sec, p, meta, p, v, "value")
        out[p] = (v, units)
    return out


def _initial(sec: Section, first: PhaseStudy, metas):
    meta = metas[first.name]
    out = {}
    for s in first.states:
        out[s.name] = sec.take(s.name, quantity(s.units))
        in_domain(sec, s.name, meta, s.name, out[s.name], "initial value")
        # the first state is fixed: outside its own bounds no solution can exist
        _within(sec, s.name, out[s.name], s, f"the initial value of {s.name!r}", first.name)
    sec.done()
    return out


def _within(sec: Section, key, value, b: VarBounds, what, pn):
    if (b.lower is not None and value < b.lower) or (b.upper is not None and value > b.upper):
        u = f" {b.units}" if b.units else ""
        lo, hi = ("-inf" if b.lower is None else f"{b.lower:g}"), ("inf" if b.upper is None else f"{b.upper:g}")
        raise sec.error(key, f"{what}, {value:g}{u}, is outside the bounds of state {b.name!r} in phase {pn!r}: "
                             f"[{lo}, {hi}]{u}; no solution can meet it")


def _links(root: Section, phases):
    raw = root.take("links", None, None)
    names = list(phases)
    if raw is None:
        return list(zip(names[:-1], names[1:]))
    if not isinstance(raw, list):
        raise root.error("links", f"a list of [phase, next phase] pairs expected, found {raw!r}")
    out = []
    for i, pair in enumerate(raw):
        if not (isinstance(pair, list) and len(pair) == 2):
            raise root.ctx.error(("links", i), f"a pair of phase names from {names} expected, found {pair!r}")
        for j, p in enumerate(pair):
            if p not in phases:
                raise root.ctx.error(("links", i, j), _no_phase(p, phases))
        out.append(tuple(pair))
    return out


def _near(name, choices) -> str:
    near = difflib.get_close_matches(str(name), list(choices), n=1)
    return f"; did you mean {near[0]!r}?" if near else ""


def _no_phase(name, phases) -> str:
    near = difflib.get_close_matches(str(name), list(phases), n=1)
    return f"no phase {name!r}" + (f"; did you mean {near[0]!r}?" if near else "") + f" (phases: {', '.join(phases)})"


def _objective(sec: Section, phases, metas):
    tw = sec.take("time_weight", number(), 0.0)
    pn = sec.take("phase", text(tuple(phases)), None if tw else REQUIRED)
    name = sec.take("name", text(), None if tw else REQUIRED)
    if (pn is None) != (name is None):
        raise sec.error("name" if name is None else "phase", "phase and name go together (the variable whose "
                                                             "value is the objective)")
    units = "s"
    if name is not None:
        meta = metas[pn]
        if not meta.knows(name):
            raise sec.error("name", f"{name!r} is neither a state nor an output of the ODE of phase {pn!r}")
        units = meta.units(name)
    loc = sec.take("loc", text(("initial", "final")), "final")
    scale = sec.take("scale", number(), 1.0)
    offset = sec.take("offset", quantity(units), 0.0)
    ref = sec.take("ref", quantity(units, 0.0, strict_lower=True), 1.0)
    label = sec.take("label", text(), f"{pn}.{loc}.{name}" if name else "time")
    sec.done()
    return Objective(pn, name, loc, scale, offset, ref, label, units, tw)


def _heuristic(sec: Section, phases, metas):
    laws = {}
    for pn, law in sec.items("laws"):
        if pn not in phases:
            raise law.error(None, _no_phase(pn, phases))
        ph, meta = phases[pn], metas[pn]
        ctl = {}
        csec = law.sub("controls", required=True)
        for c in ph.controls:
            raw = csec.take(c.name)
            if isinstance(raw, dict):
                lsec = Section(csec.ctx, raw, csec.path + (c.name,))
                v0 = lsec.take("start", quantity(c.units))
                rate = lsec.take("rate", quantity(f"{c.units}/s" if c.units else "1/s"))
                lsec.done()
                ctl[c.name] = (v0, rate)
                in_domain(csec, c.name, meta, c.name, v0, "control-law value")
            else:
                ctl[c.name] = quantity(c.units)(csec, c.name, raw)
                in_domain(csec, c.name, meta, c.name, ctl[c.name], "control-law value")
        csec.done()
        maxd = law.take("max_duration", quantity("s", 0.0, strict_lower=True))
        for c, v in ctl.items():
            if isinstance(v, tuple):
                in_domain(csec, c, meta, c, v[0] + v[1] * maxd, f"control-law value at max_duration ({maxd:g} s)")
        stops = []
        ssec = law.sub("stop_when")
        for var, cond in ssec.data.items():
            ssec.used.add(var)
            if not meta.knows(var):
                raise ssec.error(var, f"{var!r} is neither a state nor an output of the ODE of phase {pn!r}")
            if not isinstance(cond, str) or cond.strip()[:2] not in (">=", "<="):
                raise ssec.error(var, f"a condition '>= value' or '<= value' expected, found {cond!r}")
            op = cond.strip()[:2]
            stops.append((var, op, quantity(meta.units(var))(ssec, var, cond.strip()[2:].strip())))
        law.done()
        laws[pn] = PhaseLawStudy(ctl, maxd, stops)
    missing = [pn for pn in phases if pn not in laws]
    if missing:
        raise sec.error("laws", f"a control law for every phase expected; missing {missing}")
    sec.done()
    return HeuristicStudy(laws)


def _aidea(sec: Section):
    a = AIDEAStudy(
        runs=sec.take("runs", integer(1), 10), seed=sec.take("seed", integer(0), 1),
        max_evals=sec.take("max_evals", integer(1), 120_000), preset=sec.take("preset", text(PRESETS), "maddock2018"),
        n_c=sec.take("n_c", integer(1), 3), penalty_weight=sec.take("penalty_weight", number(0.0), 1000.0),
        continuity_weight=sec.take("continuity_weight", number(0.0), None))
    osec = sec.sub("options")
    opts = dict(osec.data)
    osec.used = set(opts)
    if opts:
        import dataclasses

        from mdo.optimize.options import AIDEAOptions

        known = sorted(f.name for f in dataclasses.fields(AIDEAOptions)) + ["preset"]
        for k in opts:
            if k not in known:
                near = difflib.get_close_matches(k, known, n=1)
                raise osec.error(k, f"unknown AIDEA option {k!r}" + (f"; did you mean {near[0]!r}?" if near else
                                                                     f"; known options: {', '.join(known)}"))
        try:
            AIDEAOptions.from_any(dict(opts, max_evals=a.max_evals), a.preset).resolved(10)
        except InputError as err:
            raise sec.error(f"options.{err.key}" if err.key else "options", str(err).split(": ", 1)[-1]) from None
        except TypeError as err:
            raise sec.error("options", str(err)) from None
    a.options = opts
    sec.done()
    return a


def _random(sec: Section):
    r = RandomStudy(runs=sec.take("runs", integer(1), 20), seed=sec.take("seed", integer(0), 1000))
    sec.done()
    return r


def _nlp(sec: Section):
    n = NLPStudy(optimizer=sec.take("optimizer", text(("SLSQP",)), "SLSQP"),
                 maxiter=sec.take("maxiter", integer(1), 300),
                 tol=sec.take("tol", number(0.0, strict_lower=True), 1e-3))
    sec.done()
    return n


def _certification(sec: Section, phases, metas):
    tols = {}
    tsec = sec.sub("final_tolerances")
    last = list(phases)[-1]
    for name, raw in tsec.data.items():
        tsec.used.add(name)
        pn, _, var = name.rpartition(".")
        pn = pn or last
        if pn not in phases:
            raise tsec.error(name, _no_phase(pn, phases))
        if not metas[pn].knows(var):
            raise tsec.error(name, f"{var!r} is neither a state nor an output of the ODE of phase {pn!r}")
        tols[f"{pn}.final:{var}"] = quantity(metas[pn].units(var), 0.0, strict_lower=True)(tsec, name, raw)
    c = CertificationStudy(
        final_tolerances=tols, max_violation=sec.take("max_violation", number(0.0), 1e-3),
        max_rounds=sec.take("max_rounds", integer(1), 3),
        growth=sec.take("growth", number(1.0, strict_lower=True), 1.5),
        method=sec.take("method", text(CERT_METHODS), "DOP853"),
        rtol=sec.take("rtol", number(0.0, strict_lower=True), 1e-9))
    raw = sec.take("bounds_at_segment_starts_only", None, [])
    if not isinstance(raw, list):
        raise sec.error("bounds_at_segment_starts_only", f"a list of 'phase.state' names expected, found {raw!r}")
    for i, name in enumerate(raw):
        pn, _, var = str(name).partition(".")
        if pn not in phases or var not in {s.name for s in phases[pn].states}:
            raise sec.ctx.error(sec.path + ("bounds_at_segment_starts_only", i),
                                f"a 'phase.state' name expected (a state of one of the phases {list(phases)}), "
                                f"found {name!r}")
    c.bounds_at_segment_starts_only = [str(n) for n in raw]
    sec.done()
    return c


def _outputs(sec: Section, name: str, phases, metas):
    figs = sec.take("figures", None, ["png", "svg"])
    if not isinstance(figs, list):
        raise sec.error("figures", f"a list of formats from {', '.join(FIGURE_FORMATS)} expected, found {figs!r}")
    for i, f in enumerate(figs):
        if f not in FIGURE_FORMATS:
            near = difflib.get_close_matches(str(f), FIGURE_FORMATS, n=1)
            raise sec.ctx.error(sec.path + ("figures", i), f"figure format {f!r} unknown; formats are "
                                f"{', '.join(FIGURE_FORMATS)}" + (f" (did you mean {near[0]!r}?)" if near else ""))
    o = OutputsStudy(dir=sec.take("dir", text(), os.path.join("results", name)), figures=tuple(figs),
                     n2=sec.take("n2", boolean, True), recorder=sec.take("recorder", boolean, True),
                     history_points=sec.take("history_points", integer(2), 20))
    psec = sec.sub("plot")
    for key in ("altitude", "speed", "flight_path_angle", "mass"):
        var = psec.take(key, text(), o.plot[key])
        if not any(metas[pn].knows(var) for pn in phases):
            if psec.has(key):
                raise psec.error(key, f"{var!r} is neither a state nor an output of any phase's ODE")
        o.plot[key] = var
    o.plot["downrange_radius"] = psec.take("downrange_radius", quantity("m", 0.0, strict_lower=True), None)
    psec.done()
    sec.done()
    return o
