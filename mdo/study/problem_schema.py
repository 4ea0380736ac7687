"""The sections of a study that join its phases into one problem: the vehicle parameters, the initial state,
the links between phases and the objective."""
from __future__ import annotations

from mdo.study.ode_meta import in_domain
from mdo.study.hints import did_you_mean
from mdo.study.phase_schema import no_phase, within
from mdo.study.spec import Objective, PhaseStudy
from mdo.study.yamlio import REQUIRED, Section, number, quantity, text


def read_parameters(sec: Section, raw: dict, phases, metas, vs=None):
    out = {}
    for p, value in raw.items():
        users = [pn for pn, ph in phases.items() if p in ph.parameters]
        if vs is not None and p in vs.inputs:
            out[p] = vs.inputs[p]  # in the group's units: the vehicle's source feeds the phases too
            continue
        if not users:
            inputs = sorted({i for m in metas.values() for i in m.inputs})
            raise sec.error(p, f"vehicle parameter {p!r} is an input of no phase's ODE" + did_you_mean(p, inputs))
        meta = metas[users[0]]
        units = meta.inputs[p]
        v = quantity(units)(sec, p, value)
        in_domain(sec, p, meta, p, v, "value")
        out[p] = (v, units)
    return out


def read_initial(sec: Section, first: PhaseStudy, metas):
    meta = metas[first.name]
    out = {}
    for s in first.states:
        out[s.name] = sec.take(s.name, quantity(s.units))
        in_domain(sec, s.name, meta, s.name, out[s.name], "initial value")
        # the first state is fixed: outside its own bounds no solution can exist
        within(sec, s.name, out[s.name], s, f"the initial value of {s.name!r}", first.name)
    sec.done()
    return out


def read_links(root: Section, phases):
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
                raise root.ctx.error(("links", i, j), no_phase(p, phases))
        out.append(tuple(pair))
    return out


def read_objective(sec: Section, phases, metas):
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
