"""A study as text, every quantity in the units of the variable it sets (`mdo check`)."""
from __future__ import annotations

import numpy as np

from mdo.study.spec import Study


def describe(study: Study) -> str:
    """The resolved study as text (`mdo check`)."""
    lines = [f"study {study.name}: {study.description}".rstrip(": "), f"  file {study.file} (sha256 {study.digest[:12]})"]
    for p, (v, u) in study.parameters.items():
        lines.append(f"  parameter {p} = {v:g} {u or ''}")
    vs = study.vehicle
    if vs is not None:
        lines.append(f"  vehicle group {vs.group} {vs.options or ''}".rstrip())
        for d in vs.design_variables:
            lines.append(f"    design variable {d.name}: [{d.lower:g}, {d.upper:g}] {d.units or ''} from {d.start:g} "
                         f"(ref {d.ref:g})")
        for p, src in vs.feeds.items():
            lines.append(f"    feeds parameter {p} from {src}")
    lines.append("  initial: " + ", ".join(f"{k}={v:g}" for k, v in study.initial.items()))
    for ph in study.phases.values():
        lines.append(f"  phase {ph.name}: {ph.ode} {ph.ode_options}, {ph.segments} segments x {ph.control_nodes} "
                     f"nodes, {ph.steps_per_segment} {ph.method} steps, {ph.path_points} path points")
        for v in ph.states + ph.controls:
            lines.append(f"    {v.name}: [{_fmt(v.lower)}, {_fmt(v.upper)}] {v.units or ''} (ref {v.ref:g})")
        lines.append(f"    segment duration: [{ph.duration.lower:g}, {ph.duration.upper:g}] s")
        for c in ph.path_constraints + ph.boundary_constraints:
            where = c.loc or f"path ({c.enforce})"
            lines.append(f"    constraint {c.name} {where}: lower {_fmt(c.lower)} upper {_fmt(c.upper)} "
                         f"equals {_fmt(c.equals)} {c.units or ''}")
    o = study.objective
    what = f"{o.scale:g} * {o.phase}.{o.loc}.{o.name}" if o.name else f"{o.time_weight:g} * total time"
    what += "".join(f" + {w:g} * vehicle.{k}" for k, w in o.vehicle_terms.items())
    lines.append(f"  objective {o.label}: {what} + {o.offset:g} {o.units or ''}")
    if o.initial_mass is not None:  # a minimum-m0 objective: m0 free, the payload a constraint
        im, (pp, ps) = o.initial_mass, o.payload_mass
        req = f"== {o.payload_equals:g}" if o.payload_equals is not None else f">= {o.payload_lower:g}"
        minus = "".join(f" - {w:g} * vehicle.{k}" for k, w in o.payload_terms.items())
        lines.append(f"    {im.phase}.initial.{im.state} free in [{im.lower:g}, {im.upper:g}] {im.units or ''}; "
                     f"payload {pp}.final.{ps}{minus} {req} {o.units or ''}")
    lines.append(f"  strategies: {', '.join(study.strategies)}")
    if study.aidea:
        a = study.aidea
        lines.append(f"    aidea: {a.runs} runs from seed {a.seed}, {a.max_evals} evaluations, preset {a.preset}, "
                     f"N_C {a.n_c}")
    if study.random:
        lines.append(f"    random: {study.random.runs} runs from seed {study.random.seed}")
    n = study.nlp
    fallback = (f"; fallback IPOPT (maxiter {n.fallback_maxiter}, tol {n.fallback_tol:g})" if n.fallback == "ipopt"
                else "")
    restarts = f", {n.restarts} restart(s) from its solution" if n.restarts else ""
    polish = f"; polish IPOPT (tol {n.polish_tol:g})" if n.polish == "ipopt" else ""
    lines.append(f"  nlp: {n.optimizer}, maxiter {n.maxiter}, tol {n.tol:g}{restarts}{fallback}{polish}")
    lines.append(f"  outputs: {study.outputs.dir}")
    return "\n".join(lines)


def _fmt(v):
    return "-" if v is None else (f"{v:g}" if np.isscalar(v) else str(v))
