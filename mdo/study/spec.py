"""The typed study: what `mdo.study.schema.load` makes of a YAML file. Every value is in the units of the
variable it sets (the ODE's own units), so nothing downstream converts units again."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class VarBounds:
    name: str
    units: str | None
    lower: float | None = None
    upper: float | None = None
    ref: float = 1.0
    defect_ref: float | None = None


@dataclass
class Constraint:
    name: str
    units: str | None
    lower: float | None = None
    upper: float | None = None
    equals: float | None = None
    ref: float = 1.0
    enforce: str = "points"
    loc: str | None = None  # boundary constraints: 'initial' | 'final'


@dataclass
class PhaseStudy:
    name: str
    ode: str  # "module:Class"
    ode_class: type
    ode_options: dict
    segments: int
    control_nodes: int
    steps_per_segment: int
    path_points: int
    method: str
    control_interp: str
    states: list[VarBounds]
    controls: list[VarBounds]
    duration: VarBounds
    parameters: list[str]
    path_constraints: list[Constraint]
    boundary_constraints: list[Constraint]
    validity: list[Constraint]
    phase_duration: "PhaseDuration | None" = None  # the phase's total duration (set_time_options)


@dataclass
class PhaseDuration:
    """Bounds on (or the value of) a phase's total duration, s: the sum of its segment durations."""
    lower: float | None = None
    upper: float | None = None
    equals: float | None = None
    ref: float | None = None


@dataclass
class PhaseLawStudy:
    controls: dict[str, float | tuple[float, float]]  # value, or (value at phase start, rate per s)
    max_duration: float
    stop_when: list[tuple[str, str, float]]  # (variable, '>=' | '<=', value)


@dataclass
class HeuristicStudy:
    laws: dict[str, PhaseLawStudy]


@dataclass
class AIDEAStudy:
    runs: int = 10
    seed: int = 1
    max_evals: int = 120_000
    preset: str = "maddock2018"
    n_c: int = 3
    penalty_weight: float = 1000.0
    continuity_weight: float | None = None
    options: dict = field(default_factory=dict)


@dataclass
class RandomStudy:
    runs: int = 20
    seed: int = 1000


@dataclass
class NLPStudy:
    optimizer: str = "SLSQP"
    maxiter: int = 300
    tol: float = 1e-3
    restarts: int = 0  # SLSQP solved again from its solution while that still gains more than tol
    polish: str = "none"  # "ipopt": a converged SLSQP solution is solved again by IPOPT at polish_tol
    polish_tol: float = 1e-6
    fallback: str = "none"  # "ipopt": an NLP the optimizer does not converge is solved again by IPOPT
    fallback_maxiter: int = 1000
    fallback_tol: float = 1e-6


@dataclass
class CertificationStudy:
    final_tolerances: dict[str, float]
    max_violation: float = 1e-3
    max_rounds: int = 3
    growth: float = 1.5
    method: str = "DOP853"
    rtol: float = 1e-9
    # 'phase.state' whose bounds the study holds at the segment initial states only (NLP variable bounds),
    # not along the flown path: the refinement does not check them between segment starts
    bounds_at_segment_starts_only: list[str] = field(default_factory=list)


@dataclass
class OutputsStudy:
    dir: str
    figures: tuple[str, ...] = ("png", "svg")
    n2: bool = True
    recorder: bool = True
    history_points: int = 20
    # which variables the figures show as altitude, speed, flight-path angle and mass; downrange_radius (m)
    plot: dict = field(default_factory=lambda: {"altitude": "h", "speed": "v", "flight_path_angle": "gamma",
                                                "mass": "m", "downrange_radius": None})


@dataclass
class DesignVariable:
    """A vehicle design variable: an input of the vehicle group, in its units, starting at `start`."""
    name: str
    units: str | None
    lower: float
    upper: float
    ref: float
    start: float


@dataclass
class InitialMass:
    """The free initial mass of a minimum-m0 objective: the first phase's initial `state`, a design variable
    in [lower, upper] (the state's units) starting at the study's initial value `start`."""
    phase: str
    state: str
    units: str | None
    lower: float
    upper: float
    ref: float
    start: float


@dataclass
class VehicleStudy:
    """The `vehicle: group:` of a study: the group (imported from `group`), its options and design variables,
    and where its variables go. `inputs`: {vehicle-group input: (value, units)} (design variables at their
    start); `outputs`: {output: units}; `feeds`: {phase parameter: vehicle variable} (an input of the group,
    fed from the same source, or an output), one connection each."""
    group: str  # "module:Class"
    group_class: type
    options: dict
    inputs: dict[str, tuple[float, str | None]]
    outputs: dict[str, str | None]
    design_variables: list[DesignVariable]
    feeds: dict[str, str]
    feed_units: dict[str, str | None] = field(default_factory=dict)  # each fed parameter's (the ODE's) units
    # the study's minimum-m0 objective (an Objective with initial_mass), which the vehicle's Trajectory builds
    # (mdo.study.codesign: the free m0 and the payload constraint), or None
    m0_objective: Any = None


@dataclass
class Objective:
    phase: str | None  # None with name None: the objective is time_weight * total time plus the offset
    name: str | None
    loc: str = "final"
    scale: float = 1.0
    offset: float = 0.0
    ref: float = 1.0
    label: str = "objective"
    units: str | None = None
    time_weight: float = 0.0
    # J += sum(weight * vehicle output): a payload objective is -(final mass - dry mass(design))
    vehicle_terms: dict[str, float] = field(default_factory=dict)
    payload_lower: float | None = None  # a payload objective's lower bound on the payload (a constraint)
    # the sign turning J into what tables and figures report under `label`: -1 for a maximised quantity (the
    # payload, J = -payload), so that 7.8 t of payload reads 7817.5 kg, not -7817.5 kg
    report_sign: float = 1.0
    # minimise m0 for a required payload (docs/study-format.md, "Minimum m0 for a fixed payload"): J is the free
    # initial mass, and the payload (`payload_mass` at the end of its phase minus the weighted vehicle outputs
    # `payload_terms`) is a constraint, >= payload_lower or == payload_equals, with the driver scale payload_ref
    initial_mass: InitialMass | None = None
    payload_mass: tuple[str, str] | None = None  # (phase, state)
    payload_terms: dict[str, float] = field(default_factory=dict)
    payload_equals: float | None = None
    payload_ref: float | None = None

    @property
    def has_payload(self) -> bool:
        """Is there a payload output (objective or constraint)?"""
        return bool(self.vehicle_terms) or self.payload_mass is not None

    def payload_of(self, final_state: dict, vehicle: dict) -> float | None:
        """The payload of a flown solution: {phase: {state: final value}} and the vehicle's outputs."""
        pm = self.payload_mass or ((self.phase, self.name) if self.vehicle_terms else None)
        if pm is None:
            return None
        terms = self.payload_terms if self.payload_mass is not None else self.vehicle_terms
        m = final_state.get(pm[0], {}).get(pm[1])
        if m is None:
            return None
        return float(m - sum(w * float(np.ravel(vehicle[k])[0]) for k, w in terms.items()))

    def reported(self, j):
        return None if j is None else self.report_sign * j


@dataclass
class Study:
    file: str
    name: str
    description: str
    digest: str  # sha256 of the study as read (base studies merged)
    raw: dict  # the YAML as read
    parameters: dict[str, tuple[float, str | None]]
    initial: dict[str, float]
    phases: dict[str, PhaseStudy]
    links: list[tuple[str, str]]
    bounds_as_constraints: bool
    objective: Objective
    heuristic: HeuristicStudy | None
    aidea: AIDEAStudy | None
    random: RandomStudy | None
    nlp: NLPStudy
    certification: CertificationStudy
    outputs: OutputsStudy
    # what a script sets that a YAML file does not say: "phase_options" (keywords of every Phase)
    extra: dict[str, Any] = field(default_factory=dict)
    trade: Any = None  # the `trade:` section (mdo.study.trade_schema.TradeStudy), or None
    vehicle: VehicleStudy | None = None  # the vehicle group (co-design), or None: constant parameters only

    @property
    def strategies(self) -> list[str]:
        return [s for s in ("heuristic", "aidea", "random") if getattr(self, s) is not None]

    def build(self, mode: str = "multiple", steps: tuple[int, ...] | None = None, driver: bool = True):
        """(om.Problem set up, Trajectory) in "multiple" or "single" shooting; see mdo.study.build."""
        from mdo.study.build import build_problem

        return build_problem(self, mode, steps=steps, driver=driver)
