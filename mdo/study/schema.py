"""YAML study -> typed `Study`, validated completely before anything runs.

Every key is documented in docs/study-format.md. Quantities carry their units and are converted, with
OpenMDAO's unit library, to the units the ODE declares for the variable they set; the ODE of each phase is
imported and set up once (one node) to learn those units and its variable names. An ODE class may declare
the physical domain of its inputs as a class attribute `input_domain = {name: (low, high)}` (None for an open
end); bounds, initial values, parameters and control-law values outside it are rejected here.
"""
from __future__ import annotations

import hashlib
import json
import os

from mdo.study.describe import describe  # noqa: F401  (mdo check's text lives there; importable from here)
from mdo.study.design_schema import connect_feeds, phase_parameter_names, read_payload_objective, read_vehicle_group
from mdo.study.phase_schema import METHODS, read_phase
from mdo.study.problem_schema import read_initial, read_links, read_objective, read_parameters
from mdo.study.quantities import QuantityError, parse_quantity
from mdo.study.run_schema import (CERT_METHODS, FIGURE_FORMATS, PRESETS, read_aidea, read_certification,
                                  read_heuristic, read_nlp, read_outputs, read_random)
from mdo.study.spec import PhaseStudy, Study
from mdo.study.yamlio import Context, Section, boolean, load_study_yaml, text

__all__ = ["load", "from_data", "describe", "METHODS", "PRESETS", "CERT_METHODS", "FIGURE_FORMATS"]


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
        phases[pn], metas[pn] = read_phase(pn, psec, phase_parameter_names(raw_params, vs))
    if not phases:
        raise root.error("phases", "at least one phase expected")
    parameters = read_parameters(params_sec, raw_params, phases, metas, vs)
    connect_feeds(vs, phases, metas)
    initial = read_initial(root.sub("initial", required=True), phases[next(iter(phases))], metas)
    links = read_links(root, phases)
    bac = root.take("bounds_as_constraints", boolean, True)
    osec = root.sub("objective", required=True)
    if osec.has("payload"):
        objective = read_payload_objective(osec, phases, vs, initial, root.sub("initial"))
    elif osec.data.get("initial_mass") is not None:
        raise osec.error("initial_mass", "a free initial mass is minimised for a required payload: "
                                         "objective.payload {mass, minus, lower or equals} expected with it")
    else:
        objective = read_objective(osec, phases, metas)
    heuristic = read_heuristic(root.sub("heuristic"), phases, metas) if root.has("heuristic") else None
    aidea = read_aidea(root.sub("aidea")) if root.has("aidea") else None
    random = read_random(root.sub("random")) if root.has("random") else None
    if heuristic is None and aidea is None and random is None:
        raise root.error(None, "at least one strategy section expected: heuristic, aidea or random")
    nlp = read_nlp(root.sub("nlp"))
    cert = read_certification(root.sub("certification"), phases, metas)
    outputs = read_outputs(root.sub("outputs"), name, phases, metas)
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
