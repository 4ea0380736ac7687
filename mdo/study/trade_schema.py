"""The `trade:` section of a study: which vehicle parameters a trade study sweeps, how each point starts, and
what the trade compares (docs/study-format.md, "Trade studies").

    trade:
      grid:                                   # one or two parameters; every combination is a point
        S_ref: {from: 250 m**2, to: 400 m**2, points: 7}
        F_vac: {values: [3.5 MN, 4 MN, 4.5 MN]}
      latin_hypercube:                        # or, instead of grid: samples over several parameters
        samples: 10
        seed: 1
        parameters: {S_ref: {from: 250 m**2, to: 400 m**2}, F_vac: {from: 3.5 MN, to: 4.5 MN}}
      strategy: heuristic                     # first guess of a point nothing warm-starts: heuristic | aidea
      warm_start: true                        # start from the solution of the nearest solved point
      seed: 1                                 # AIDEA seed of point i: seed + i (default: the aidea section's)
      figure_of_merit: objective              # or {payload: {mass: rocket.m, minus: m_dry}, label: payload}

Every point is the study itself with the swept values put in; each point's study is read and validated here,
so a value the model cannot take is reported against the trade key that produces it. A parameter that the
study writes as a named constant (`m_dry: m_dry`) is swept by setting the constant, so every bound written
with it (the mass bounds, the burnout constraint) moves with the parameter.
"""
from __future__ import annotations

import copy
import inspect
import itertools
import re
from dataclasses import dataclass, field

import numpy as np

from mdo.study.hints import did_you_mean
from mdo.study.yamlio import Section, StudyError, boolean, integer, quantity, text

STRATEGIES = ("heuristic", "aidea")
_PLAIN_UNITS = re.compile(r"^[A-Za-z_][A-Za-z_0-9]*(\s*(\*\*\s*-?[0-9]+|[*/]\s*[A-Za-z_][A-Za-z_0-9]*(\*\*-?[0-9]+)?))*$")


@dataclass
class SweptParameter:
    name: str
    units: str | None
    values: tuple[float, ...]  # grid: the axis values; latin hypercube: ()
    lower: float  # the span the points are normalised by (distances, warm starts)
    upper: float


@dataclass
class FigureOfMerit:
    kind: str  # "objective" | "payload"
    label: str
    units: str | None
    maximise: bool
    phase: str | None = None  # payload: the final value of phase.state minus a vehicle parameter
    state: str | None = None
    minus: str | None = None


@dataclass
class TradeStudy:
    design: str  # "grid" | "latin_hypercube"
    parameters: list[SweptParameter]
    points: list[tuple[float, ...]]  # the values of every point, in plan order (one per swept parameter)
    strategy: str
    warm_start: bool
    seed: int
    figure_of_merit: FigureOfMerit
    samples_seed: int | None = None
    # what the point studies are made from: the study's resolved YAML and where its keys were written
    _lines: dict = field(default_factory=dict, repr=False)

    @property
    def names(self) -> list[str]:
        return [p.name for p in self.parameters]


def read_trade(sec: Section, study) -> TradeStudy:
    """Validate the `trade` section of `study` (a Study read without it); every point's study is read too."""
    has_grid, has_lhs = sec.has("grid"), sec.has("latin_hypercube")
    if has_grid == has_lhs:
        raise sec.error(None, "one of grid (one or two parameters) or latin_hypercube expected"
                        + (", not both" if has_grid else ""))
    if has_grid:
        params = _grid(sec.sub("grid"), study)
        points = list(itertools.product(*[p.values for p in params]))
        lhs_seed = None
    else:
        params, points, lhs_seed = _latin_hypercube(sec.sub("latin_hypercube"), study)
    strategy = sec.take("strategy", text(STRATEGIES), "heuristic")
    if getattr(study, strategy) is None:
        raise sec.error("strategy", f"the study has no {strategy!r} section to make first guesses with; it has "
                                    f"{', '.join(study.strategies)}")
    warm = sec.take("warm_start", boolean, True)
    default_seed = study.aidea.seed if study.aidea is not None else 1
    seed = sec.take("seed", integer(0), default_seed)
    fom = _figure_of_merit(sec, study)
    sec.done()
    trade = TradeStudy("grid" if has_grid else "latin_hypercube", params, points, strategy, warm, seed, fom,
                       lhs_seed, dict(sec.ctx.lines))
    key = "grid" if has_grid else "latin_hypercube"
    for i, values in enumerate(points):
        try:
            point_study(study, trade, values, f"p{i}")
        except StudyError as err:
            shown = ", ".join(f"{p.name} = {v:g} {p.units or ''}".rstrip() for p, v in zip(params, values))
            raise sec.error(key, f"point {i} ({shown}) makes a study that cannot be used: {err}") from None
    return trade


def _param(sec: Section, name: str, study) -> tuple[str | None, float]:
    if name not in study.parameters:
        raise sec.error(name, f"{name!r} is not a vehicle parameter of the study"
                        + did_you_mean(name, study.parameters)
                        + f" (its parameters: {', '.join(study.parameters) or 'none'})")
    value, units = study.parameters[name]
    return units, value


def _span(sec: Section, units, what: str) -> tuple[float, float]:
    lo = sec.take("from", quantity(units))
    hi = sec.take("to", quantity(units))
    u = f" {units}" if units else ""
    if hi < lo:
        raise sec.error("to", f"a reversed range: 'to' ({hi:g}{u}) is below 'from' ({lo:g}{u}); "
                              f"from <= to expected")
    if hi == lo and what == "span":
        raise sec.error("to", f"an empty range: from = to = {lo:g}{u}; a range with from < to expected")
    return lo, hi


def _grid(gsec: Section, study) -> list[SweptParameter]:
    names = list(gsec.data)
    if not 1 <= len(names) <= 2:
        raise gsec.error(None, f"one or two swept parameters expected, found {len(names)}"
                         + (" (a latin_hypercube samples more)" if names else ""))
    out = []
    for name in names:
        gsec.used.add(name)
        psec = Section(gsec.ctx, gsec.data[name], gsec.path + (name,))
        units, _ = _param(gsec, name, study)
        if psec.has("values") and any(psec.has(k) for k in ("from", "to", "points")):
            raise psec.error("values", "values, or from, to and points, expected, not both (a study that "
                                       "extends another merges this mapping with the base's: set the base's "
                                       "keys to null)")
        if psec.has("values"):
            raw = psec.take("values", None)
            if not isinstance(raw, list) or not raw:
                raise psec.error("values", f"a non-empty list of values expected, found {raw!r}")
            conv = quantity(units)
            vals = tuple(conv(Section(psec.ctx, {i: r for i, r in enumerate(raw)}, psec.path + ("values",)),
                              i, r) for i, r in enumerate(raw))
            if len(set(vals)) != len(vals):
                raise psec.error("values", f"every value once expected, found repeats in {raw!r}")
            psec.done()
            out.append(SweptParameter(name, units, vals, min(vals), max(vals)))
            continue
        n = psec.take("points", integer(1))
        lo, hi = _span(psec, units, "span" if n > 1 else "point")
        if n == 1 and hi != lo:
            raise psec.error("points", f"points: 1 sweeps nothing between from ({lo:g}) and to ({hi:g}); "
                                       f"points >= 2 expected, or values: [...]")
        psec.done()
        vals = tuple(float(v) for v in np.linspace(lo, hi, n))
        out.append(SweptParameter(name, units, vals, lo, hi))
    return out


def _latin_hypercube(lsec: Section, study):
    from scipy.stats import qmc

    n = lsec.take("samples", integer(1))
    seed = lsec.take("seed", integer(0), 1)
    params = []
    for name, psec in lsec.items("parameters"):
        units, _ = _param(lsec.sub("parameters"), name, study)
        lo, hi = _span(psec, units, "span")
        psec.done()
        params.append(SweptParameter(name, units, (), lo, hi))
    if not params:
        raise lsec.error("parameters", "at least one parameter {name: {from: ..., to: ...}} expected")
    lsec.done()
    kw = {"rng": seed} if "rng" in inspect.signature(qmc.LatinHypercube).parameters else {"seed": seed}
    u = qmc.LatinHypercube(d=len(params), **kw).random(n)
    lo = np.array([p.lower for p in params])
    hi = np.array([p.upper for p in params])
    pts = [tuple(float(v) for v in row) for row in lo + u * (hi - lo)]
    return params, pts, seed


def _figure_of_merit(sec: Section, study) -> FigureOfMerit:
    o = study.objective
    raw = sec.take("figure_of_merit", None, "objective")
    if raw == "objective":
        return FigureOfMerit("objective", o.label, o.units, maximise=False)
    if not isinstance(raw, dict):
        raise sec.error("figure_of_merit", f"'objective' or {{payload: {{mass: phase.state, minus: parameter}}}} "
                                           f"expected, found {raw!r}")
    fsec = sec.sub("figure_of_merit")
    psec = fsec.sub("payload", required=True)
    mass = psec.take("mass", text())
    phase, _, state = mass.rpartition(".")
    phase = phase or list(study.phases)[-1]
    if phase not in study.phases:
        raise psec.error("mass", f"no phase {phase!r} (phases: {', '.join(study.phases)})")
    st = next((s for s in study.phases[phase].states if s.name == state), None)
    if st is None:
        raise psec.error("mass", f"{state!r} is not a state of phase {phase!r} (its states: "
                                 f"{', '.join(s.name for s in study.phases[phase].states)})")
    minus = psec.take("minus", text())
    # a constant parameter, or an output of the vehicle group (the dry mass of a sized vehicle)
    outs = study.vehicle.outputs if study.vehicle is not None else {}
    if minus not in study.parameters and minus not in outs:
        raise psec.error("minus", f"{minus!r} is not a vehicle parameter of the study (its parameters: "
                                  f"{', '.join(study.parameters)}" + (f"; vehicle outputs: {', '.join(outs)}"
                                                                      if outs else "") + ")")
    m_units = study.parameters[minus][1] if minus in study.parameters else outs[minus]
    if m_units != st.units:
        raise psec.error("minus", f"the payload is {phase}.{state} ({st.units}) minus {minus} "
                                  f"({m_units}): the same units expected")
    psec.done()
    label = fsec.take("label", text(), "payload")
    fsec.done()
    return FigureOfMerit("payload", label, st.units, maximise=True, phase=phase, state=state, minus=minus)


# --- the study of one point --------------------------------------------------------------------------
def point_data(study, trade: TradeStudy, values, point_id: str) -> dict:
    """The YAML data of one point's study: the trade study without `trade`, the swept values put in."""
    data = copy.deepcopy(study.raw)
    data.pop("trade", None)
    data["study"] = f"{study.name}-{point_id}"
    consts = data.setdefault("constants", {}) or {}
    data["constants"] = consts
    params = data["vehicle"]["parameters"]
    for p, v in zip(trade.parameters, values):
        raw = params[p.name]
        # in the variable's own units: every use of a swept constant converts from them
        q = f"{float(v)!r} {p.units}" if p.units and _PLAIN_UNITS.match(p.units) else float(v)
        if isinstance(raw, str) and raw.strip() in consts:
            consts[raw.strip()] = q
        else:
            params[p.name] = q
    return data


def point_study(study, trade: TradeStudy, values, point_id: str):
    """The Study of one point (StudyError if the values make it unusable)."""
    from mdo.study.schema import from_data

    return from_data(study.file, point_data(study, trade, values, point_id), trade._lines)
