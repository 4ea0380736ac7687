"""Study validation: a corpus of broken studies, each made here from a good one (the brachistochrone test
study or the paper's spaceplane study) by one text edit, each with the message it must give.

Every broken study must raise `StudyError` (an `InputError`) from `mdo.study.load` whose message names the
file, the line -- checked against the line the edit is on wherever one line is to blame -- and the key path,
and says what is wrong. A few go through `mdo` itself: exit code 2, one error line, no traceback.
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from mdo.errors import InputError
from mdo.study import StudyError, load

REPO = Path(__file__).resolve().parents[1]
BASES = {"brach": REPO / "tests" / "studies" / "brachistochrone.yaml",
         "ssto": REPO / "studies" / "ssto_ascent.yaml"}


@dataclass(frozen=True)
class Broken:
    """A good study with `edits` (old text -> new text, each old text present in the good study) applied."""
    id: str
    base: str
    edits: tuple
    key: str | None  # the key path the message must name (None: about the file as a whole)
    phrase: str  # what the message must say
    line: str | None = None  # text on the line the message must point at (the first such line ...
    after: str | None = None  # ... after this text)
    files: dict = field(default_factory=dict)  # more files beside the study (extends)
    error_file: str | None = None  # the file the message must name, if not the study

    def __str__(self):
        return self.id


def _edit(base: str, edits) -> str:
    text = BASES[base].read_text() if base else ""
    for old, new in edits:
        assert old in text, f"the good study changed: {old!r} is not in it; update the corpus"
        text = text.replace(old, new, 1)
    return text


def line_of(text: str, marker: str, after: str | None = None) -> int:
    start = text.index(after) if after else 0
    return text.count("\n", 0, text.index(marker, start)) + 1


def _rm(line):  # remove a whole line
    return (line + "\n", "")


B, S = "brach", "ssto"
LAW_P0 = "heuristic:\n  laws:"  # the heuristic section of the brachistochrone study

CASES = [
    # --- the YAML itself ---------------------------------------------------------------------------
    Broken("yaml-duplicate-key", B, [("    segments: 4\n", "    segments: 4\n    segments: 5\n")],
           "phases.p0.segments", "key 'segments' given twice", "segments: 5"),
    Broken("yaml-not-a-mapping", None, [], None, "a mapping of study sections expected, found a list",
           "- study", files={"study.yaml": "- study: x\n- phases: {}\n"}),
    Broken("yaml-empty", None, [], None, "the study is empty", files={"study.yaml": "# nothing yet\n"}),
    Broken("key-not-a-name", B, [("    segments: 4\n", "    segments: 4\n    3: 4\n")],
           "phases.p0", "keys are names, found 3", "    3: 4"),
    # --- unknown keys, at every level, with the key it was probably meant to be -------------------------
    Broken("unknown-top", B, [("nlp: {maxiter", "nlpp: {maxiter")], "nlpp", "did you mean 'nlp'?", "nlpp:"),
    Broken("unknown-top-required", B, [("objective: {", "objectiv: {")], "objectiv",
           "unknown key 'objectiv'; did you mean 'objective'?", "objectiv:"),
    Broken("unknown-phase-key", B, [("    segments: 4", "    segmnts: 4")], "phases.p0.segmnts",
           "did you mean 'segments'?", "segmnts"),
    Broken("unknown-state-key", B, [("x: {upper: 20 m", "x: {uper: 20 m")], "phases.p0.states.x.uper",
           "unknown key 'uper'; did you mean 'upper'?", "x: {uper"),
    Broken("unknown-control-key", B, [("theta: {lower: 0.01 rad", "theta: {lowr: 0.01 rad")],
           "phases.p0.controls.theta.lowr", "did you mean 'lower'?", "theta: {lowr"),
    Broken("unknown-duration-key", B, [("{lower: 0.05 s, upper: 2 s", "{lower: 0.05 s, uper: 2 s")],
           "phases.p0.segment_duration.uper", "did you mean 'upper'?", "segment_duration:"),
    Broken("unknown-path-constraint-key", B, [("check: {upper: 100 m/s", "check: {uper: 100 m/s")],
           "phases.p0.path_constraints.check.uper", "did you mean 'upper'?", "check: {uper"),
    Broken("unknown-law-key-required", B, [("      max_duration: 3 s", "      max_duraton: 3 s")],
           "heuristic.laws.p0.max_duraton", "did you mean 'max_duration'?", "max_duraton"),
    Broken("unknown-law-key", B, [("stop_when: {x:", "stop_whn: {x:")], "heuristic.laws.p0.stop_whn",
           "did you mean 'stop_when'?", "stop_whn"),
    Broken("unknown-aidea-key", B, [("max_evals: 1500", "max_eval: 1500")], "aidea.max_eval",
           "did you mean 'max_evals'?", "max_eval:"),
    Broken("unknown-certification-key", B, [("  max_violation: 0.1 %", "  max_violaton: 0.1 %")],
           "certification.max_violaton", "did you mean 'max_violation'?", "max_violaton"),
    Broken("unknown-outputs-key", B, [("  figures: [png]", "  figure: [png]")], "outputs.figure",
           "did you mean 'figures'?", "figure:"),
    Broken("unknown-plot-key", B, [("plot: {altitude: y", "plot: {altitud: y")], "outputs.plot.altitud",
           "did you mean 'altitude'?", "altitud"),
    Broken("unknown-objective-key", B, [("{time_weight: 1,", "{time_weigth: 1,")], "objective.time_weigth",
           "did you mean 'time_weight'?", "time_weigth"),
    Broken("unknown-vehicle-parameter", B, [("    g: 9.80665", "    gg: 9.80665")], "vehicle.parameters.gg",
           "vehicle parameter 'gg' is an input of no phase's ODE; did you mean 'g'?", "gg:"),
    Broken("unknown-state", B, [("      y: {ref: 10 m}", "      yy: {ref: 10 m}")], "phases.p0.states.yy",
           "state 'yy' is neither an input of the ODE nor has an output tagged 'dymos.state_rate_source:yy'; "
           "its inputs are ['g', 'theta', 'v']; did you mean 'y'?", "yy:"),
    Broken("unknown-control", B, [("theta: {lower", "thetta: {lower")], "phases.p0.controls.thetta",
           "control 'thetta' is not an input of the ODE; its inputs are ['g', 'theta', 'v']; did you mean 'theta'?",
           "thetta:"),
    Broken("unknown-ode-option", B, [("    segments: 4", "    ode_options: {num_nodez: 3}\n    segments: 4")],
           "phases.p0.ode_options.num_nodez", "'num_nodez' cannot be set", "ode_options"),
    Broken("unknown-objective-variable", S, [("  name: m\n", "  name: mass\n")], "objective.name",
           "'mass' is neither a state nor an output of the ODE of phase 'rocket'", "name: mass"),
    Broken("unknown-plot-variable", B, [("plot: {altitude: y", "plot: {altitude: yy")],
           "outputs.plot.altitude", "'yy' is neither a state nor an output", "plot:"),
    # --- missing keys ------------------------------------------------------------------------------
    Broken("missing-study-name", B, [_rm("study: brachistochrone")], "study", "missing key 'study'"),
    Broken("missing-segments", B, [_rm("    segments: 4")], "phases.p0.segments",
           "missing key 'segments' in phases.p0", "  p0:"),
    Broken("missing-ode", B, [_rm("    ode: brachistochrone_ode:BrachistochroneODE")], "phases.p0.ode",
           "missing key 'ode' in phases.p0", "  p0:"),
    Broken("missing-initial", B, [_rm("initial: {x: 0 m, y: 10 m, v: 0 m/s}")], "initial",
           "missing key 'initial'"),
    Broken("missing-initial-value", B, [("initial: {x: 0 m, y: 10 m, v: 0 m/s}", "initial: {x: 0 m, y: 10 m}")],
           "initial.v", "missing key 'v' in initial", "initial:"),
    Broken("missing-segment-duration", B, [_rm("    segment_duration: {lower: 0.05 s, upper: 2 s, ref: 1 s}")],
           "phases.p0.segment_duration", "missing key 'segment_duration' in phases.p0", "  p0:"),
    Broken("missing-duration-upper", B, [("{lower: 0.05 s, upper: 2 s, ref: 1 s}", "{lower: 0.05 s, ref: 1 s}")],
           "phases.p0.segment_duration", "lower and upper segment durations expected", "segment_duration:"),
    Broken("missing-max-duration", B, [_rm("      max_duration: 3 s")], "heuristic.laws.p0.max_duration",
           "missing key 'max_duration'", "    p0:", LAW_P0),
    Broken("missing-law-control", B, [("controls: {theta: 60 deg}", "controls: {}")],
           "heuristic.laws.p0.controls.theta", "missing key 'theta'", "controls: {}"),
    Broken("missing-law-phase", S, [("    rocket:\n      controls: {alpha: 20 deg, throttle: 1}\n"
                                     "      max_duration: 2000 s\n      stop_when: {v: \">= v_f\"}\n", "")],
           "heuristic.laws", "a control law for every phase expected; missing ['rocket']", "  laws:"),
    Broken("missing-constraint-bound", B, [("check: {upper: 100 m/s, ref: 10 m/s}", "check: {ref: 10 m/s}")],
           "phases.p0.path_constraints.check", "lower, upper expected", "check:"),
    # --- units ---------------------------------------------------------------------------------------
    Broken("unit-unknown", B, [("x: {upper: 20 m,", "x: {upper: 20 meterz,")], "phases.p0.states.x.upper",
           "unknown unit 'meterz'", "meterz"),
    Broken("unit-unknown-parameter", S, [("F_vac: 4 MN", "F_vac: 4 Mnewtons")], "vehicle.parameters.F_vac",
           "unknown unit 'Mnewtons'", "F_vac: 4"),
    Broken("unit-unknown-constant-definition", S, [("R_e: 6378.137 km", "R_e: 6378.137 kms")], "constants.R_e",
           "unknown unit 'kms'", "R_e:"),
    Broken("unit-unknown-tolerance", B, [("{x: 1 mm,", "{x: 1 mmx,")], "certification.final_tolerances.x",
           "unknown unit 'mmx'", "final_tolerances"),
    Broken("unit-incompatible", B, [("x: {upper: 20 m,", "x: {upper: 20 s,")], "phases.p0.states.x.upper",
           "units 's' cannot be converted to 'm'", "x: {upper: 20 s"),
    Broken("unit-incompatible-area", S, [("S_ref: 300 m**2", "S_ref: 300 m")], "vehicle.parameters.S_ref",
           "units 'm' cannot be converted to 'm**2'", "S_ref: 300 m"),
    Broken("unit-incompatible-duration", B, [("{lower: 0.05 s,", "{lower: 0.05 m,")],
           "phases.p0.segment_duration.lower", "units 'm' cannot be converted to 's'", "segment_duration"),
    Broken("unit-incompatible-stop", B, [('{x: ">= 10 m"}', '{x: ">= 10 s"}')], "heuristic.laws.p0.stop_when.x",
           "units 's' cannot be converted to 'm'", "stop_when"),
    Broken("unit-on-dimensionless", S, [("throttle: {lower: 0.8, upper: 1}", "throttle: {lower: 0.8, upper: 1 m}")],
           "phases.airbreathing.controls.throttle.upper", "upper: a plain number expected, found a quantity in 'm'",
           "throttle: {lower: 0.8"),
    Broken("unit-added-incompatible", S, [("r:     {lower: R_e + 4 km", "r:     {lower: R_e + 4 s")],
           "phases.airbreathing.states.r.lower", "units 'km' and 's' added", "R_e + 4 s"),
    Broken("unit-incompatible-offset", S, [("  offset: m0", "  offset: 5 s")], "objective.offset",
           "units 's' cannot be converted to 'kg'", "offset:"),
    # --- bounds that contradict each other -------------------------------------------------------------
    Broken("lower-above-upper-control", B, [("{lower: 0.01 rad, upper: 178 deg", "{lower: 179 deg, upper: 178 deg")],
           "phases.p0.controls.theta.lower",
           "lower bound 179 deg exceeds upper bound 178 deg (3.12414 rad > 3.10669 rad)", "theta:"),
    Broken("lower-above-upper-state", S, [("v:     {lower: 200 m/s, upper: 1000 m/s",
                                           "v:     {lower: 1200 m/s, upper: 1000 m/s")],
           "phases.airbreathing.states.v.lower", "lower bound 1200 m/s exceeds upper bound 1000 m/s", "1200 m/s"),
    Broken("lower-above-upper-duration", B, [("{lower: 0.05 s, upper: 2 s", "{lower: 3 s, upper: 2 s")],
           "phases.p0.segment_duration.lower", "lower bound 3 s exceeds upper bound 2 s (3 s > 2 s)",
           "segment_duration"),
    Broken("lower-above-upper-path", B, [("check: {upper: 100 m/s", "check: {lower: 200 m/s, upper: 100 m/s")],
           "phases.p0.path_constraints.check.lower", "exceeds upper bound", "check:"),
    Broken("lower-above-upper-validity", S, [("      m: {lower: 1 kg}", "      m: {lower: 1 kg, upper: 0.5 kg}")],
           "phases.airbreathing.validity.m.lower", "lower bound 1 kg exceeds upper bound 0.5 kg", "upper: 0.5 kg"),
    Broken("initial-outside-state-bounds", S, [("v: 400 m/s", "v: 150 m/s")], "initial.v",
           "the initial value of 'v', 150 m/s, is outside the bounds of state 'v' in phase 'airbreathing': "
           "[200, 1000] m/s", "initial:"),
    Broken("final-equals-outside-state-bounds", B, [("x: {equals: 10 m,", "x: {equals: 25 m,")],
           "phases.p0.final_constraints.x.equals", "the final value required of 'x', 25 m, is outside the bounds "
           "of state 'x' in phase 'p0': [-inf, 20] m", "equals: 25 m"),
    # --- the grid ----------------------------------------------------------------------------------
    Broken("segments-zero", B, [("segments: 4", "segments: 0")], "phases.p0.segments",
           "an integer >= 1 expected, found 0", "segments:"),
    Broken("segments-fraction", B, [("segments: 4", "segments: 2.5")], "phases.p0.segments",
           "an integer expected, found float 2.5", "segments:"),
    Broken("control-nodes-one", B, [("control_nodes: 3", "control_nodes: 1")], "phases.p0.control_nodes",
           "an integer >= 2 expected, found 1", "control_nodes"),
    Broken("steps-zero", B, [("steps_per_segment: 8", "steps_per_segment: 0")], "phases.p0.steps_per_segment",
           "an integer >= 1 expected, found 0", "steps_per_segment"),
    Broken("path-points-one", B, [("path_points: 3", "path_points: 1")], "phases.p0.path_points",
           "an integer >= 2 expected, found 1", "path_points"),
    Broken("path-points-not-dividing", B, [("path_points: 3", "path_points: 4")], "phases.p0.path_points",
           "steps_per_segment (8) a multiple of path_points - 1 (3) expected", "path_points"),
    Broken("method-unknown", B, [("method: rk4", "method: rk5")], "phases.p0.method", "did you mean 'rk4'?",
           "method:"),
    # --- durations and budgets -----------------------------------------------------------------------
    Broken("duration-zero", B, [("{lower: 0.05 s,", "{lower: 0 s,")], "phases.p0.segment_duration.lower",
           "a value > 0 s expected, found 0 s", "segment_duration"),
    Broken("duration-negative", B, [("upper: 2 s,", "upper: -2 s,")], "phases.p0.segment_duration.upper",
           "a value > 0 s expected, found -2 s", "segment_duration"),
    Broken("max-duration-negative", B, [("max_duration: 3 s", "max_duration: -3 s")],
           "heuristic.laws.p0.max_duration", "a value > 0 s expected, found -3 s", "max_duration"),
    Broken("aidea-max-evals-negative", B, [("max_evals: 1500", "max_evals: -1500")], "aidea.max_evals",
           "an integer >= 1 expected, found -1500", "aidea:"),
    Broken("aidea-runs-zero", B, [("aidea: {runs: 1,", "aidea: {runs: 0,")], "aidea.runs",
           "an integer >= 1 expected, found 0", "aidea:"),
    Broken("aidea-n-c-zero", B, [("n_c: 2", "n_c: 0")], "aidea.n_c", "an integer >= 1 expected, found 0", "aidea:"),
    Broken("aidea-seed-negative", B, [("seed: 3", "seed: -3")], "aidea.seed", "an integer >= 0 expected", "aidea:"),
    Broken("random-runs-negative", B, [("random: {runs: 3", "random: {runs: -3")], "random.runs",
           "an integer >= 1 expected, found -3", "random:"),
    Broken("nlp-maxiter-zero", B, [("maxiter: 200", "maxiter: 0")], "nlp.maxiter", "an integer >= 1 expected",
           "nlp:"),
    Broken("nlp-tol-zero", B, [("tol: 1e-8", "tol: 0")], "nlp.tol", "a value > 0 expected, found 0", "nlp:"),
    Broken("nlp-restarts-negative", B, [("tol: 1e-8", "tol: 1e-8, restarts: -1")], "nlp.restarts",
           "an integer >= 0 expected, found -1", "nlp:"),
    Broken("tolerance-negative", B, [("{x: 1 mm,", "{x: -1 mm,")], "certification.final_tolerances.x",
           "a value > 0 m expected", "final_tolerances"),
    # --- the ODE -------------------------------------------------------------------------------------
    Broken("ode-module-missing", B, [("brachistochrone_ode:Brach", "brachistochrone_odex:Brach")], "phases.p0.ode",
           "the ODE module 'brachistochrone_odex' does not import", "ode:"),
    Broken("ode-class-missing", B, [(":BrachistochroneODE", ":NoSuchODE")], "phases.p0.ode",
           "module 'brachistochrone_ode' has no 'NoSuchODE'", "ode:"),
    Broken("ode-not-a-class", B, [(":BrachistochroneODE", ":initial_guess")], "phases.p0.ode",
           "is not an OpenMDAO Group or Component class", "ode:"),
    Broken("ode-path-form", B, [("brachistochrone_ode:Brach", "brachistochrone_ode.Brach")], "phases.p0.ode",
           "an import path 'package.module:Class' expected", "ode:"),
    Broken("ode-module-raises", B, [("brachistochrone_ode:Brach", "broken_ode_module:Brach")], "phases.p0.ode",
           "the ODE module 'broken_ode_module' does not import: RuntimeError: half-written", "ode:",
           files={"broken_ode_module.py": "raise RuntimeError('half-written')\n"}),
    Broken("fmu-missing", S, [("ode_options: {mode: airbreathing}",
                               "ode_options: {mode: airbreathing, engine_options: {fmu: {tmp}/nothere.fmu}}")],
           "phases.airbreathing.ode_options.engine_options.fmu", "nothere.fmu: FMU file not found", "nothere.fmu"),
    Broken("engine-option-impossible", S, [("ode_options: {mode: airbreathing}",
                                            "ode_options: {mode: airbreathing, engine_options: {isp_pk: -3600}}")],
           "phases.airbreathing.ode_options.engine_options.isp_pk",
           "the ODE could not be set up with these options: air-breathing parameter isp_pk must be a finite positive",
           "isp_pk"),
    Broken("ode-mode-unknown", S, [("ode_options: {mode: rocket}", "ode_options: {mode: rockit}")],
           "phases.rocket.ode_options.mode", "rockit", "mode: rockit"),
    # --- values the model cannot take ----------------------------------------------------------------
    Broken("impossible-negative-area", S, [("S_ref: 300 m**2", "S_ref: -300 m**2")], "vehicle.parameters.S_ref",
           "value -300 m**2 of 'S_ref' is physically impossible for the model: its domain is [0, inf]", "S_ref: -300"),
    Broken("impossible-negative-initial-mass", S, [("m: m0}", "m: -m0}")], "initial.m",
           "initial value -247000 kg of 'm' is physically impossible", "initial:"),
    Broken("impossible-negative-mass-bound", S, [("m:     {lower: m_dry,", "m:     {lower: -1 kg,")],
           "phases.airbreathing.states.m.lower", "lower bound -1 kg of 'm' is physically impossible", "-1 kg"),
    Broken("impossible-negative-radius", S, [("r:     {lower: R_e + 4 km", "r:     {lower: -4 km")],
           "phases.airbreathing.states.r.lower", "of 'r' is physically impossible", "-4 km"),
    Broken("impossible-negative-initial-speed", S, [("v: 400 m/s", "v: -400 m/s")], "initial.v",
           "initial value -400 m/s of 'v' is physically impossible", "initial:"),
    Broken("impossible-throttle-upper", S, [("throttle: {lower: 0.8, upper: 1}", "throttle: {lower: 0.8, upper: 1.2}")],
           "phases.airbreathing.controls.throttle.upper", "upper bound 1.2 of 'throttle' is physically impossible "
           "for the model: its domain is [0, 1]", "upper: 1.2"),
    Broken("impossible-throttle-lower", S, [("throttle: {lower: 0.4,", "throttle: {lower: -0.4,")],
           "phases.rocket.controls.throttle.lower", "lower bound -0.4 of 'throttle' is physically impossible",
           "-0.4"),
    Broken("impossible-throttle-law", S, [("{alpha: 5 deg, throttle: 1}", "{alpha: 5 deg, throttle: 1.5}")],
           "heuristic.laws.airbreathing.controls.throttle", "control-law value 1.5 of 'throttle' is physically "
           "impossible", "throttle: 1.5"),
    # 0.9 + 0.001/s * 400 s = 1.3 by the end of the law's longest flight
    Broken("impossible-throttle-law-rate", S, [("{alpha: 5 deg, throttle: 1}",
                                                "{alpha: 5 deg, throttle: {start: 0.9, rate: 0.001}}")],
           "heuristic.laws.airbreathing.controls.throttle",
           "control-law value at max_duration (400 s) 1.3 of 'throttle' is physically impossible", "rate: 0.001"),
    # --- names of phases, constants and variables ------------------------------------------------------
    Broken("link-unknown-phase", S, [("links: [[airbreathing, rocket]]", "links: [[airbreathing, rockt]]")],
           "links.0.1", "no phase 'rockt'; did you mean 'rocket'?", "links:"),
    Broken("link-not-a-pair", S, [("links: [[airbreathing, rocket]]", "links: [airbreathing, rocket]")],
           "links.0", "a pair of phase names", "links:"),
    Broken("objective-unknown-phase", S, [("  phase: rocket", "  phase: rockt")], "objective.phase",
           "found 'rockt'; did you mean 'rocket'?", "phase: rockt"),
    Broken("law-unknown-phase", S, [("    rocket:\n      controls: {alpha: 20 deg",
                                     "    rockt:\n      controls: {alpha: 20 deg")],
           "heuristic.laws.rockt", "no phase 'rockt'; did you mean 'rocket'?", "rockt:"),
    Broken("tolerance-unknown-phase", S, [("final_tolerances: {h: 50 m,", "final_tolerances: {rockt.h: 50 m,")],
           "certification.final_tolerances.rockt.h", "no phase 'rockt'; did you mean 'rocket'?", "rockt.h"),
    Broken("phase-parameter-unknown", B, [("    segments: 4", "    parameters: [gg]\n    segments: 4")],
           "phases.p0.parameters", "a list of vehicle parameters expected (known: ['g'])", "parameters: [gg]"),
    Broken("constant-unknown", S, [("upper: 2 * v_f", "upper: 2 * v_ff")], "phases.rocket.states.v.upper",
           "unknown constant 'v_ff' in quantity '2 * v_ff'; did you mean 'v_f'?", "v_ff"),
    Broken("constant-unknown-in-constant", S, [("m_gtow: 2.6e5 kg", "m_gtow: m00 + 1.3e4 kg")], "constants.m_gtow",
           "unknown constant 'm00' in quantity 'm00 + 1.3e4 kg'; did you mean 'm0'?", "m_gtow"),
    Broken("quantity-malformed", B, [("x: {upper: 20 m,", "x: {upper: 20 m +,")], "phases.p0.states.x.upper",
           "a number, a unit or a constant expected", "x: {upper"),
    # --- stop conditions -----------------------------------------------------------------------------
    Broken("stop-without-operator", B, [('{x: ">= 10 m"}', '{x: "10 m"}')], "heuristic.laws.p0.stop_when.x",
           "a condition '>= value' or '<= value' expected, found '10 m'", "stop_when"),
    Broken("stop-strict-operator", B, [('{x: ">= 10 m"}', '{x: "> 10 m"}')], "heuristic.laws.p0.stop_when.x",
           "a condition '>= value' or '<= value' expected", "stop_when"),
    Broken("stop-unknown-variable", B, [('{x: ">= 10 m"}', '{z: ">= 10 m"}')], "heuristic.laws.p0.stop_when.z",
           "'z' is neither a state nor an output of the ODE of phase 'p0'", "stop_when"),
    # --- extends ---------------------------------------------------------------------------------------
    Broken("extends-missing-file", None, [], "extends", "nothere.yaml, does not exist", "extends:",
           files={"study.yaml": "# a variant\nextends: nothere.yaml\nstudy: variant\n"}),
    Broken("extends-cycle", None, [], "extends", "a cycle of extends", "extends:", error_file="b.yaml",
           files={"study.yaml": "extends: b.yaml\nstudy: a\n", "b.yaml": "study: b\nextends: study.yaml\n"}),
    Broken("extends-itself", None, [], "extends", "a cycle of extends", "extends:",
           files={"study.yaml": "study: a\nextends: study.yaml\n"}),
    Broken("extends-not-a-name", None, [], "extends", "a study file name expected", "extends:",
           files={"study.yaml": "extends: [base.yaml]\nstudy: a\n"}),
    Broken("extends-override-unknown-key", None, [], "aidea.max_eval", "did you mean 'max_evals'?", "max_eval",
           files={"study.yaml": "extends: base.yaml\nstudy: variant\naidea:\n  runs: 2\n  max_eval: 100\n",
                  "base.yaml": BASES[B].read_text()}),
    Broken("extends-override-bad-value", None, [], "phases.p0.segments", "an integer >= 1 expected, found 0",
           "segments", files={"study.yaml": "extends: base.yaml\nphases:\n  p0:\n    segments: 0\n",
                              "base.yaml": BASES[B].read_text()}),
    Broken("extends-removes-required", None, [], "phases.p0.segments", "missing key 'segments' in phases.p0",
           "segments: null", files={"study.yaml": "extends: base.yaml\nphases:\n  p0:\n    segments: null\n",
                                    "base.yaml": BASES[B].read_text()}),
    Broken("extends-base-broken", None, [], "phases.p0.segmnts", "did you mean 'segments'?", "segmnts",
           error_file="base.yaml", files={"study.yaml": "extends: base.yaml\nstudy: variant\n",
                                          "base.yaml": _edit(B, [("segments: 4", "segmnts: 4")])}),
    # --- outputs, strategies -------------------------------------------------------------------------
    Broken("figures-unknown-format", B, [("figures: [png]", "figures: [png, svgg]")], "outputs.figures.1",
           "figure format 'svgg' unknown; did you mean 'svg'? (formats: png, svg, pdf)", "figures:"),
    Broken("figures-not-a-list", B, [("figures: [png]", "figures: png")], "outputs.figures",
           "a list of formats from png, svg, pdf expected", "figures:"),
    Broken("aidea-option-unknown", B, [("n_c: 2}", "n_c: 2, options: {n_popp: 20}}")], "aidea.options.n_popp",
           "unknown AIDEA option 'n_popp'; did you mean 'n_pop'?", "aidea:"),
    Broken("aidea-option-bad-value", B, [("n_c: 2}", "n_c: 2, options: {rho: 2}}")], "aidea.options.rho",
           "expected a contraction ratio in (0, 1), found 2", "aidea:"),
    Broken("aidea-preset-unknown", B, [("n_c: 2}", "n_c: 2, preset: madock2018}")], "aidea.preset",
           "did you mean 'maddock2018'?", "aidea:"),
    Broken("no-strategy", B, [(LAW_P0 + "\n    p0:\n      controls: {theta: 60 deg}\n      max_duration: 3 s\n"
                               '      stop_when: {x: ">= 10 m"}\n', ""), _rm("aidea: {runs: 1, seed: 3, max_evals: "
                                                                             "1500, n_c: 2}"),
                              _rm("random: {runs: 3, seed: 11}")],
           None, "at least one strategy section expected: heuristic, aidea or random"),
    Broken("boolean-expected", B, [("objective:", "bounds_as_constraints: 3\nobjective:")], "bounds_as_constraints",
           "true or false expected, found int 3", "bounds_as_constraints"),
    Broken("state-not-a-mapping", B, [("      y: {ref: 10 m}", "      y: 10 m")], "phases.p0.states.y",
           "a mapping expected, found a string '10 m'", "      y: 10 m"),
]


def _write(case: Broken, tmp: Path) -> Path:
    for name, text in case.files.items():
        (tmp / name).write_text(text.replace("{tmp}", str(tmp)))
    study = tmp / "study.yaml"
    if case.base:
        study.write_text(_edit(case.base, [(o, n.replace("{tmp}", str(tmp))) for o, n in case.edits]))
    return study


@pytest.mark.parametrize("case", CASES, ids=str)
def test_broken_study(case: Broken, tmp_path, monkeypatch):
    study = _write(case, tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))  # a study's own ODE module (ode-module-raises)
    with pytest.raises(StudyError) as info:
        load(study)
    err, msg = info.value, str(info.value)
    assert isinstance(err, InputError)
    err_file = tmp_path / (case.error_file or "study.yaml")
    assert os.path.samefile(err.file, err_file), msg
    assert isinstance(err.line, int) and err.line >= 1, msg
    assert msg.startswith(f"file {err.file}, line {err.line}" + (f", key {case.key}: " if case.key else ": ")), msg
    assert err.key == case.key, msg
    assert case.phrase in msg, msg
    if case.line is not None:
        assert err.line == line_of(err_file.read_text(), case.line, case.after), msg


def test_corpus_size():
    assert len(CASES) >= 40
    assert len({c.id for c in CASES}) == len(CASES)


# --- YAML syntax: the line and the column where the parser stopped ----------------------------------
SYNTAX = [
    # (id, edit, text on the line the parser stops at, the column it stops at, phrase); {line:TEXT} in the
    # phrase stands for the line TEXT is on
    ("tab", ("    segments: 4", "\tsegments: 4"), "\tsegments", 1, "found character '\\t' that cannot start"),
    ("tab-after-colon", ("    segments: 4", "    segments:\t4"), "segments:\t4", 14, "found character '\\t'"),
    ("extra-brace", ("x: {upper: 20 m, ref: 10 m}", "x: {upper: 20 m, ref: 10 m}}"), "}}", 34,
     "but found '}' (while parsing a block mapping that begins at line {line:x: {upper}, column 7)"),
    ("mapping-in-scalar", ("    method: rk4", "    method: rk4: rk5"), "rk4: rk5", 16,
     "mapping values are not allowed here"),
    ("bad-indent", ("    segments: 4", "   segments: 4"), "   segments", 4,
     "expected <block end>, but found '<block mapping start>' (while parsing a block mapping that begins at "
     "line {line:  p0:}, column 3)"),
    # the parser stops on the next line; the message says where the unclosed list began
    ("unclosed-list", ("figures: [png]", "figures: [png"), "plot:", 7,
     "expected ',' or ']', but got ':' (while parsing a flow sequence that begins at line {line:figures:}, "
     "column 12)"),
]


@pytest.mark.parametrize("edit, marker, column, phrase", [s[1:] for s in SYNTAX], ids=[s[0] for s in SYNTAX])
def test_yaml_syntax_error_line_and_column(edit, marker, column, phrase, tmp_path):
    text = _edit(B, [edit])
    study = tmp_path / "study.yaml"
    study.write_text(text)
    with pytest.raises(StudyError) as info:
        load(study)
    err, msg = info.value, str(info.value)
    assert err.line == line_of(text, marker), msg
    assert msg.startswith(f"file {study}, line {err.line}: YAML syntax error, column {column}: "), msg
    phrase = re.sub(r"\{line:(.*?)\}", lambda m: str(line_of(text, m.group(1))), phrase)
    assert phrase in msg, msg
    assert err.key is None


def test_unreadable_study_file(tmp_path):
    with pytest.raises(StudyError, match=r"file .*nothere\.yaml: cannot read the study: No such file"):
        load(tmp_path / "nothere.yaml")


def test_good_studies_load():
    """The corpus's starting points are good: every error above comes from its one edit."""
    for path in (*BASES.values(), REPO / "studies" / "ssto_ascent_quick.yaml",
                 REPO / "studies" / "ssto_ascent_paper.yaml"):
        load(path)


# --- the results directory: --resume into another study's results, an output folder that cannot be made --
def _brach_variant(tmp_path: Path, name="variant.yaml") -> Path:
    p = tmp_path / name
    p.write_text(_edit(B, [("steps_per_segment: 8", "steps_per_segment: 6")]))
    return p


def test_resume_with_another_studys_results(tmp_path):
    from mdo.study.results import ResultsDir

    out = tmp_path / "out"
    ResultsDir(str(out)).prepare(load(BASES[B]), resume=False)
    other = load(_brach_variant(tmp_path))
    with pytest.raises(InputError) as info:
        ResultsDir(str(out)).prepare(other, resume=True)
    msg = str(info.value)
    assert info.value.key == "--resume" and info.value.file == other.file
    assert "holds the results of another study" in msg and str(BASES[B]) in msg
    ResultsDir(str(out)).prepare(load(BASES[B]), resume=True)  # the same study resumes


def test_output_directory_not_writable(tmp_path):
    from mdo.study.results import ResultsDir

    blocker = tmp_path / "a-file"
    blocker.write_text("")
    # a folder under a regular file cannot be made, even by root (permissions would not stop root)
    with pytest.raises(InputError) as info:
        ResultsDir(str(blocker / "sub")).prepare(load(BASES[B]), resume=False)
    assert info.value.key == "outputs.dir"
    assert f"the output directory {blocker / 'sub'} is not writable: Not a directory" in str(info.value)


# --- through the command ------------------------------------------------------------------------------
def _cli(capsys, *argv):
    from mdo.cli import main

    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def _one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("mdo: error: "), err
    return lines[0]


@pytest.mark.parametrize("case_id", ["unknown-state-key", "impossible-throttle-law", "extends-cycle"])
def test_cli_check_broken_study(case_id, tmp_path, capsys):
    case = next(c for c in CASES if c.id == case_id)
    study = _write(case, tmp_path)
    rc, out, err = _cli(capsys, "check", str(study))
    line = _one_error_line(err)
    err_file = tmp_path / (case.error_file or "study.yaml")
    expected_line = line_of(err_file.read_text(), case.line, case.after)
    assert rc == 2 and out == ""
    assert line.startswith(f"mdo: error: file {err_file}, line {expected_line}, key {case.key}: "), line
    assert case.phrase in line


def test_cli_check_prints_the_nlp_fallback(capsys):
    # the paper's study asks for the IPOPT fallback; the brachistochrone test study does not
    rc, out, _ = _cli(capsys, "check", str(REPO / "studies" / "ssto_ascent.yaml"))
    assert rc == 0
    assert "  nlp: SLSQP, maxiter 300, tol 0.001; fallback IPOPT (maxiter 1000, tol 0.001)" in out.splitlines()
    rc, out, _ = _cli(capsys, "check", str(BASES["brach"]))
    assert rc == 0 and "fallback" not in out


def test_cli_check_syntax_error(tmp_path, capsys):
    study = tmp_path / "study.yaml"
    study.write_text(_edit(B, [("    segments: 4", "\tsegments: 4")]))
    rc, out, err = _cli(capsys, "check", str(study))
    assert rc == 2
    assert _one_error_line(err) == (f"mdo: error: file {study}, line 12: YAML syntax error, column 1: "
                                    "found character '\\t' that cannot start any token")


def test_cli_run_resume_with_another_study(tmp_path, capsys):
    from mdo.study.results import ResultsDir

    out = tmp_path / "out"
    ResultsDir(str(out)).prepare(load(BASES[B]), resume=False)
    variant = _brach_variant(tmp_path)
    rc, stdout, err = _cli(capsys, "run", str(variant), "--strategy", "heuristic", "--out", str(out), "--resume")
    line = _one_error_line(err)
    assert rc == 2
    assert line.startswith(f"mdo: error: file {variant}, key --resume: {out} holds the results of another study")
    assert not (out / "runs").exists() or not os.listdir(out / "runs")


@pytest.mark.parametrize("via", ["--out", "outputs.dir"])
def test_cli_run_unwritable_output(via, tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    target = blocker / "sub"
    if via == "--out":
        study, extra = BASES[B], ["--out", str(target)]
    else:
        study, extra = tmp_path / "study.yaml", []
        study.write_text(_edit(B, [("dir: results/brachistochrone", f"dir: {target}")]))
    rc, stdout, err = _cli(capsys, "run", str(study), "--strategy", "heuristic", *extra)
    line = _one_error_line(err)
    assert rc == 2
    assert line == (f"mdo: error: file {study}, key outputs.dir: the output directory {target} is not writable: "
                    "Not a directory")


def test_cli_subprocess_broken_study(tmp_path):
    """The installed command as a user runs it: exit code 2, one line on stderr, no traceback."""
    case = next(c for c in CASES if c.id == "missing-segments")
    study = _write(case, tmp_path)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO / "tests"), str(REPO)]))
    proc = subprocess.run([sys.executable, "-m", "mdo.cli", "check", str(study)], capture_output=True, text=True,
                          env=env, cwd=tmp_path, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == ""
    line = _one_error_line(proc.stderr)
    assert line == (f"mdo: error: file {study}, line {line_of(study.read_text(), '  p0:')}, key phases.p0.segments: "
                    "missing key 'segments' in phases.p0")


def test_nlp_restarts_reach_the_driver_and_the_check(tmp_path, capsys):
    from mdo.study.build import build_problem

    p = tmp_path / "restarts.yaml"
    p.write_text(_edit(B, [("tol: 1e-8", "tol: 1e-8, restarts: 2")]))
    study = load(p)
    assert study.nlp.restarts == 2
    prob, _ = build_problem(study)
    assert prob.driver.options["restarts"] == 2
    rc, out, _ = _cli(capsys, "check", str(p))
    assert rc == 0 and ", 2 restart(s) from its solution" in out
    assert load(BASES["brach"]).nlp.restarts == 0  # the default: one solve
