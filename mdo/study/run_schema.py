"""The sections of a study that say how it runs and what it writes: the first-guess strategies (heuristic,
aidea, random), the NLP, the certification and the outputs."""
from __future__ import annotations

import os

from mdo.errors import InputError
from mdo.optimize.options import PRESETS as AIDEA_PRESETS
from mdo.study.hints import did_you_mean
from mdo.study.ode_meta import in_domain
from mdo.study.phase_schema import no_phase
from mdo.study.spec import (AIDEAStudy, CertificationStudy, HeuristicStudy, NLPStudy, OutputsStudy, PhaseLawStudy,
                            RandomStudy)
from mdo.study.yamlio import Section, boolean, integer, number, quantity, text

PRESETS = tuple(AIDEA_PRESETS)
CERT_METHODS = ("DOP853", "RK45")
NLP_FALLBACKS = ("none", "ipopt")
FIGURE_FORMATS = ("png", "svg", "pdf")


def read_heuristic(sec: Section, phases, metas):
    laws = {}
    for pn, law in sec.items("laws"):
        if pn not in phases:
            raise law.error(None, no_phase(pn, phases))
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


def read_aidea(sec: Section):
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
                raise osec.error(k, f"unknown AIDEA option {k!r}" + (did_you_mean(k, known) or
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


def read_random(sec: Section):
    r = RandomStudy(runs=sec.take("runs", integer(1), 20), seed=sec.take("seed", integer(0), 1000))
    sec.done()
    return r


def read_nlp(sec: Section):
    n = NLPStudy(optimizer=sec.take("optimizer", text(("SLSQP",)), "SLSQP"),
                 maxiter=sec.take("maxiter", integer(1), 300),
                 tol=sec.take("tol", number(0.0, strict_lower=True), 1e-3),
                 restarts=sec.take("restarts", integer(0), 0),
                 polish=sec.take("polish", text(NLP_FALLBACKS), "none"),
                 polish_tol=sec.take("polish_tol", number(0.0, strict_lower=True), 1e-6),
                 fallback=sec.take("fallback", text(NLP_FALLBACKS), "none"),
                 fallback_maxiter=sec.take("fallback_maxiter", integer(1), 1000),
                 fallback_tol=sec.take("fallback_tol", number(0.0, strict_lower=True), 1e-6))
    sec.done()
    return n


def read_certification(sec: Section, phases, metas):
    tols = {}
    tsec = sec.sub("final_tolerances")
    last = list(phases)[-1]
    for name, raw in tsec.data.items():
        tsec.used.add(name)
        pn, _, var = name.rpartition(".")
        pn = pn or last
        if pn not in phases:
            raise tsec.error(name, no_phase(pn, phases))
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


def read_outputs(sec: Section, name: str, phases, metas):
    figs = sec.take("figures", None, ["png", "svg"])
    if not isinstance(figs, list):
        raise sec.error("figures", f"a list of formats from {', '.join(FIGURE_FORMATS)} expected, found {figs!r}")
    for i, f in enumerate(figs):
        if f not in FIGURE_FORMATS:
            raise sec.ctx.error(sec.path + ("figures", i), f"figure format {f!r} unknown"
                                + did_you_mean(f, FIGURE_FORMATS) + f" (formats: {', '.join(FIGURE_FORMATS)})")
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
