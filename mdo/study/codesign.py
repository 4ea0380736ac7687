"""Vehicle and trajectory in one model: the Trajectory with a vehicle group in front of its phases.

    VehicleTrajectory
    ├─ vehicle_inputs   IndepVarComp: the vehicle group's inputs the study sets (design variables among them)
    ├─ vehicle          the study's vehicle group (by import path): dry mass, engine sizes, ...
    ├─ <phases>         parameters:<p> connected from vehicle.<p> or vehicle_inputs.<p>, one connection each
    ├─ linkage
    └─ objective        J = scale * value + offset + sum(w * vehicle.<out>); payload = -(scale * value + ...)

A minimum-m0 study (objective.initial_mass) adds the free initial mass, one variable in both transcriptions:

    ├─ initial_state       IndepVarComp: <state> (m0), a design variable in its bounds
    ├─ initial_state_link  multiple shooting: first phase's design.states:<state>[0] - m0 = 0 (linear)
    └─ objective           J = m0; payload = <phase>.x_final:<state> - sum(w * vehicle.<out>), a constraint

In single shooting (AIDEA, the heuristic) m0 feeds the first phase's initial_states:<state> by a connection.

The vehicle's design variables are design variables of the problem in both transcriptions, so the NLP
solves them with the trajectory (exact totals through the vehicle group's partials and the propagation's
parameter derivatives) and AIDEA samples them with the controls and durations. The batch evaluation that
AIDEA and the penalty use evaluates the vehicle group once per distinct design (a small Problem of its own)
and hands the phases the parameters it computes, so the batched propagation is the Trajectory's own.
"""
from __future__ import annotations

import numpy as np
import openmdao.api as om
from openmdao.utils.units import convert_units

from mdo.study.spec import VehicleStudy
from mdo.transcription.batch import BatchEvaluator
from mdo.transcription.trajectory import ObjectiveComp, Trajectory


class VehicleEvaluator:
    """The vehicle group alone, evaluated for many designs: {input: (n,)} -> {output: (n,)} in its units."""

    def __init__(self, vs: VehicleStudy):
        self.vs = vs
        self._prob = None
        self._cache: dict = {}

    def _problem(self):
        if self._prob is None:
            prob = om.Problem(reports=False)
            prob.model.add_subsystem("vehicle", self.vs.group_class(**self.vs.options), promotes=["*"])
            prob.setup()
            self._prob = prob
        return self._prob

    def __call__(self, inputs: dict) -> dict:
        names = list(self.vs.inputs)
        n = max((np.size(v) for v in inputs.values()), default=1)
        rows = np.column_stack([np.broadcast_to(np.asarray(inputs.get(k, self.vs.inputs[k][0]), dtype=float)
                                                .ravel(), (n,)) for k in names]) if names else np.zeros((n, 0))
        out = {k: np.empty(n) for k in self.vs.outputs}
        for i, row in enumerate(rows):
            key = row.tobytes()
            hit = self._cache.get(key)
            if hit is None:
                prob = self._problem()
                for k, v in zip(names, row):
                    prob.set_val(k, v)
                try:
                    prob.run_model()
                    hit = {k: float(np.ravel(prob.get_val(k))[0]) for k in self.vs.outputs}
                except Exception:  # a design the model cannot evaluate: an infeasible candidate
                    hit = {k: np.nan for k in self.vs.outputs}
                if len(self._cache) > 4096:
                    self._cache.clear()
                self._cache[key] = hit
            for k in out:
                out[k][i] = hit[k]
        return out


def feed_values(vs: VehicleStudy, inputs: dict, outputs: dict, units: dict) -> dict:
    """{phase parameter: (n,) value in the parameter's units `units[p]`} of every fed parameter."""
    out = {}
    for p, src in vs.feeds.items():
        kind, var = src.split(".", 1)
        val, u = (inputs[var], vs.inputs[var][1]) if kind == "vehicle_inputs" else (outputs[var], vs.outputs[var])
        val = np.asarray(val, dtype=float)
        out[p] = convert_units(val, u, units.get(p)) if u and units.get(p) and u != units.get(p) else val
    return out


class VehicleObjectiveComp(ObjectiveComp):
    """ObjectiveComp plus weighted vehicle outputs; `payload` = -(scale * value + vehicle terms)."""

    def initialize(self):
        super().initialize()
        self.options.declare("terms", types=list, default=[])  # [(output name, weight, units)]
        self.options.declare("payload", types=bool, default=False)
        # the payload from its own input `payload_mass` (a minimum-m0 objective): payload = payload_mass -
        # sum(w * vehicle terms), and J has no vehicle terms
        self.options.declare("payload_mass", types=bool, default=False)

    def setup(self):
        super().setup()
        o = self.options
        for name, w, units in o["terms"]:
            self.add_input(f"vehicle:{name}", shape=(1,), units=units)
            if not o["payload_mass"]:
                self.declare_partials("J", f"vehicle:{name}", val=w)
        if o["payload"]:
            self.add_output("payload", shape=(1,), units=o["units"])
            if o["payload_mass"]:
                self.add_input("payload_mass", shape=(1,), units=o["units"])
                self.declare_partials("payload", "payload_mass", val=1.0)
            else:
                self.declare_partials("payload", "value", val=-o["scale"])
            for name, w, _ in o["terms"]:
                self.declare_partials("payload", f"vehicle:{name}", val=-w)

    def compute(self, inputs, outputs):
        super().compute(inputs, outputs)
        o = self.options
        terms = sum(w * inputs[f"vehicle:{name}"][0] for name, w, _ in o["terms"])
        if o["payload_mass"]:
            if o["payload"]:
                outputs["payload"] = inputs["payload_mass"][0] - terms
            return
        outputs["J"] = outputs["J"] + terms
        if o["payload"]:
            outputs["payload"] = -(o["scale"] * inputs["value"][0] + terms)


class VehicleBatch(BatchEvaluator):
    """The Trajectory's batch evaluation with the vehicle in front: design variables of the vehicle become the
    parameters it feeds; the objective gets its vehicle terms."""

    def evaluate_sources(self, dv: dict, n: int | None = None):
        if n is None:
            n = next(iter(dv.values())).shape[0] if dv else 1
        t = self.traj
        vs = t.vehicle_spec
        vin, rest = {}, {}
        im = t.initial_mass
        m0 = None
        for name, v in dv.items():
            rel = self._rel(name)
            if im is not None and rel == f"initial_state.{im.state}":
                m0 = np.asarray(v, dtype=float).reshape(n, 1)
            elif rel.startswith("vehicle_inputs."):
                vin[rel.split(".", 1)[1]] = np.asarray(v, dtype=float).reshape(n)
            else:
                rest[name] = v
        full = {k: np.broadcast_to(np.asarray(t.get_val(f"vehicle_inputs.{k}"), dtype=float).ravel()[0], (n,))
                for k in vs.inputs}
        full.update(vin)
        vout = t.vehicle_evaluator(full)
        for p, v in feed_values(vs, full, vout, t.parameter_units()).items():
            rest[f"parameters:{p}"] = v.reshape(n, 1)
        if im is not None:
            if m0 is None:
                m0 = np.full((n, 1), float(np.ravel(t.get_val(f"initial_state.{im.state}"))[0]))
            t.phases[im.phase].transcription.batch_feed_initial_state(rest, im.phase, im.state, m0)
        out, bad = super().evaluate_sources(rest, n)
        if im is not None:
            out[f"initial_state.{im.state}"] = m0
            t.phases[im.phase].transcription.batch_initial_state_tie(out, "initial_state_link", im.phase, im.state,
                                                                     m0)
        for k, v in vout.items():
            out[f"vehicle.{k}"] = v.reshape(n, 1)
        for k, v in full.items():
            out[f"vehicle_inputs.{k}"] = np.asarray(v).reshape(n, 1)
        o = t.objective_spec
        if o is not None and "objective.J" in out and im is not None:
            pp, ps = o["payload_mass"]
            terms = sum(w * vout[k].reshape(n, 1) for k, w in o["payload_terms"].items())
            out["objective.payload"] = out[f"{pp}.propagate.x_final:{ps}"][:, -1:] - terms
            out["objective.J"] = m0 * o["scale"] + o["offset"]
            bad |= ~np.isfinite(out["objective.J"][:, 0]) | ~np.isfinite(out["objective.payload"][:, 0])
        elif o is not None and "objective.J" in out:
            terms = sum(w * vout[k].reshape(n, 1) for k, w in o.get("vehicle_terms", {}).items())
            if o.get("payload"):
                src, idx = t.phases[o["phase"]].source_of(o["name"], o["loc"])
                out["objective.payload"] = -(o["scale"] * out[f"{o['phase']}.{src}"][:, [idx]] + terms)
            out["objective.J"] = out["objective.J"] + terms
            bad |= ~np.isfinite(out["objective.J"][:, 0])
        return out, bad


class VehicleTrajectory(Trajectory):
    """A Trajectory whose phase parameters come from a vehicle group (module docstring)."""

    def __init__(self, vehicle: VehicleStudy, **kwargs):
        super().__init__(**kwargs)
        self.vehicle_spec = vehicle
        self.vehicle_evaluator = VehicleEvaluator(vehicle)

    initial_mass = None  # the free initial mass (spec.InitialMass) of a minimum-m0 objective, or None

    def set_objective(self, *args, vehicle_terms=None, payload_lower=None, study_objective=None, **kwargs):
        """study_objective: the study's Objective (default: the vehicle study's minimum-m0 objective, if any);
        with `initial_mass`, J = the free m0 and the payload (its `payload_mass` minus `payload_terms`) a
        constraint, >= payload_lower or == payload_equals; the other arguments are then not used."""
        super().set_objective(*args, **kwargs)
        o = self.objective_spec
        o["vehicle_terms"] = dict(vehicle_terms or {})
        o["payload"] = bool(vehicle_terms)
        o["payload_lower"] = payload_lower
        if study_objective is None:
            study_objective = self.vehicle_spec.m0_objective
        self.initial_mass = getattr(study_objective, "initial_mass", None)
        if self.initial_mass is not None:
            so = study_objective
            o.update(vehicle_terms={}, payload=True, payload_mass=so.payload_mass,
                     payload_terms=dict(so.payload_terms), payload_lower=so.payload_lower,
                     payload_equals=so.payload_equals, payload_ref=so.payload_ref)

    def parameter_units(self) -> dict:
        return self.vehicle_spec.feed_units

    def setup(self):
        vs = self.vehicle_spec
        ivc = self.add_subsystem("vehicle_inputs", om.IndepVarComp())
        for name, (val, units) in vs.inputs.items():
            ivc.add_output(name, val=val, units=units)
        self.add_subsystem("vehicle", vs.group_class(**vs.options))
        for name in vs.inputs:
            self.connect(f"vehicle_inputs.{name}", f"vehicle.{name}")
        for d in vs.design_variables:
            name = f"vehicle_inputs.{d.name}"
            if self.bounds_as_constraints:  # as the phases' (Phase._dv): SLSQP is faster with bound rows
                self.add_design_var(name, ref=d.ref)
                self.add_constraint(name, lower=d.lower, upper=d.upper, ref=d.ref, linear=True,
                                    alias=f"bounds:vehicle:{d.name}")
            else:
                self.add_design_var(name, lower=d.lower, upper=d.upper, ref=d.ref)
        im = self.initial_mass
        if im is not None:
            self._setup_initial_mass(im)
        super().setup()
        for p, src in vs.feeds.items():
            self.connect(src, f"parameters:{p}")
        if im is not None:
            self._connect_initial_mass(im)

    def _setup_initial_mass(self, im):
        """The free m0: a design variable of its own (before the phases), the first segment's state free."""
        ivc = self.add_subsystem("initial_state", om.IndepVarComp())
        ivc.add_output(im.state, val=im.start, units=im.units)
        name = f"initial_state.{im.state}"
        if self.bounds_as_constraints:
            self.add_design_var(name, ref=im.ref)
            self.add_constraint(name, lower=im.lower, upper=im.upper, ref=im.ref, linear=True,
                                alias=f"bounds:initial_state:{im.state}")
        else:
            self.add_design_var(name, lower=im.lower, upper=im.upper, ref=im.ref)
        st = next(s for s in self.phases[im.phase].numerics.spec.states if s.name == im.state)  # the resolved spec
        self.phase_transcription(im.phase).prepare_fed_initial_state(st)

    def _connect_initial_mass(self, im):
        st = next(s for s in self.phases[im.phase].spec.states if s.name == im.state)
        self.phases[im.phase].transcription.feed_initial_state(self, "initial_state_link", im.phase, st,
                                                               f"initial_state.{im.state}")

    def _add_objective(self):
        o = self.objective_spec
        if self.initial_mass is not None:
            return self._add_m0_objective()
        if o is None or not o.get("vehicle_terms"):
            return super()._add_objective()
        ph = self.phases[o["phase"]]
        units = next(s.units for s in ph.spec.states if s.name == o["name"])
        vs = self.vehicle_spec
        terms = [(k, float(w), vs.outputs[k]) for k, w in o["vehicle_terms"].items()]
        self.add_subsystem("objective", VehicleObjectiveComp(
            phases=[(n, p.spec.num_segments) for n, p in self.phases.items()], scale=o["scale"],
            offset=o["offset"], time_weight=o["time_weight"], units=units, has_value=True, terms=terms,
            payload=o["payload"]))
        for n in self.phases:
            self.connect(f"{n}.design.t_duration", f"objective.{n}:t_duration")
        src, idx = ph.source_of(o["name"], o["loc"])
        self.connect(f"{o['phase']}.{src}", "objective.value", src_indices=[idx % ph.spec.num_segments])
        for k, _, _ in terms:
            self.connect(f"vehicle.{k}", f"objective.vehicle:{k}")
        self.add_objective("objective.J", ref=o["ref"])
        if o["payload"] and o.get("payload_lower") is not None:
            self.add_constraint("objective.payload", lower=o["payload_lower"], ref=o["ref"])

    def _add_m0_objective(self):
        """J = m0 (scale * m0 + offset); payload = final mass - the vehicle terms, a constraint."""
        o, im, vs = self.objective_spec, self.initial_mass, self.vehicle_spec
        terms = [(k, float(w), vs.outputs[k]) for k, w in o["payload_terms"].items()]
        self.add_subsystem("objective", VehicleObjectiveComp(
            phases=[(n, p.spec.num_segments) for n, p in self.phases.items()], scale=o["scale"],
            offset=o["offset"], time_weight=o["time_weight"], units=im.units, has_value=True, terms=terms,
            payload=True, payload_mass=True))
        for n in self.phases:
            self.connect(f"{n}.design.t_duration", f"objective.{n}:t_duration")
        self.connect(f"initial_state.{im.state}", "objective.value")
        pp, ps = o["payload_mass"]
        self.connect(f"{pp}.propagate.x_final:{ps}", "objective.payload_mass",
                     src_indices=[self.phases[pp].spec.num_segments - 1])
        for k, _, _ in terms:
            self.connect(f"vehicle.{k}", f"objective.vehicle:{k}")
        self.add_objective("objective.J", ref=o["ref"])
        self.add_constraint("objective.payload", lower=o["payload_lower"], equals=o["payload_equals"],
                            ref=o["payload_ref"])

    @property
    def batch(self):
        if getattr(self, "_batch", None) is None or self._batch_setup_id != id(self._problem_meta):
            self._batch = VehicleBatch(self)
            self._batch_setup_id = id(self._problem_meta)
        return self._batch

    # ------------------------------------------------------------ guesses (mdo.transcription.guess hooks)
    def guess_extra(self, prob, pre: str) -> dict:
        """The design variables and the vehicle's outputs at the problem's point, for a guess dict."""
        vs = self.vehicle_spec
        out = {"design": {d.name: np.array(prob.get_val(f"{pre}vehicle_inputs.{d.name}"))
                          for d in vs.design_variables},
               "vehicle": {k: np.array(prob.get_val(f"{pre}vehicle.{k}")) for k in vs.outputs}}
        im = self.initial_mass
        if im is not None:  # the free m0 at this point (the strategies make it the guess's initial state)
            out["free_initial"] = {im.state: float(np.ravel(prob.get_val(f"{pre}initial_state.{im.state}"))[0])}
        return out

    def set_guess_extra(self, prob, guess: dict, pre: str) -> None:
        for name, v in (guess.get("design") or {}).items():
            if name in self.vehicle_spec.inputs:
                prob.set_val(f"{pre}vehicle_inputs.{name}", v)
        im = self.initial_mass
        if im is not None:  # the free m0 is the guess's initial state (its first segment's, in multiple shooting)
            init = guess.get("initial") or {}
            if im.state in init:
                m0 = init[im.state]
            else:
                m0 = np.ravel(guess["phases"][im.phase]["states"][im.state])[0]
            prob.set_val(f"{pre}initial_state.{im.state}", float(m0))

    def guess_parameters(self, guess: dict) -> dict:
        """The guess's parameters with the fed ones computed from its design (the study's inputs elsewhere)."""
        vs = self.vehicle_spec
        full = {k: np.atleast_1d(float(v)) for k, (v, _) in vs.inputs.items()}
        for k, v in (guess.get("design") or {}).items():
            if k in full:
                full[k] = np.atleast_1d(np.asarray(v, dtype=float).ravel()[0])
        vout = self.vehicle_evaluator(full)
        params = dict(guess.get("parameters") or {})
        params.update({p: np.atleast_1d(v) for p, v in feed_values(vs, full, vout, self.parameter_units()).items()})
        return params


def start_parameters(vs: VehicleStudy) -> dict:
    """{fed phase parameter: (value, units)} at the study's start design (the phases' default values)."""
    full = {k: np.atleast_1d(v) for k, (v, _) in vs.inputs.items()}
    vout = VehicleEvaluator(vs)(full)
    return {p: (float(np.ravel(v)[0]), vs.feed_units.get(p))
            for p, v in feed_values(vs, full, vout, vs.feed_units).items()}
