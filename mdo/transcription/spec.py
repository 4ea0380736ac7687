"""Plain descriptions of a phase's states, controls, parameters and constraints.

The Phase group collects these from its add_* calls; the numerics, the
OpenMDAO components and the single-shooting evaluator all read the same spec.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mdo.errors import InputError


def _check_bounds(kind, name, lower, upper):
    if lower is not None and upper is not None and np.any(np.asarray(lower) > np.asarray(upper)):
        raise InputError(f"{kind} {name!r}: lower bound {lower} exceeds upper bound {upper}",
                         key=f"{kind}s.{name}")


@dataclass
class StateSpec:
    name: str
    rate_source: str | None = None
    lower: float | None = None
    upper: float | None = None
    ref: float = 1.0
    defect_ref: float | None = None
    fix_initial: bool = False
    fix_final: bool = False
    final_value: float | None = None
    units: str | None = None

    def __post_init__(self):
        _check_bounds("state", self.name, self.lower, self.upper)
        if self.ref <= 0:
            raise InputError(f"state {self.name!r}: ref must be positive, got {self.ref}",
                             key=f"states.{self.name}.ref")


@dataclass
class ControlSpec:
    name: str
    lower: float | None = None
    upper: float | None = None
    ref: float = 1.0
    opt: bool = True
    val: float = 0.0
    continuity: bool = True
    units: str | None = None

    def __post_init__(self):
        _check_bounds("control", self.name, self.lower, self.upper)


@dataclass
class ParamSpec:
    name: str
    val: np.ndarray
    units: str | None = None
    dynamic: bool = False
    shape: tuple = (1,)


ENFORCE = ("points", "intervals")


@dataclass
class PathConstraint:
    """A bound on a state, control or ODE output along a phase.

    enforce='points': one constraint at each path point (num_path_points per segment).
    enforce='intervals': one constraint per interval between consecutive path points on the
    maximum (upper bound) or minimum (lower bound) over the interval, end points included, of
    a C1 dense-output interpolant of the value (see peaks.py).
    """
    name: str  # state, control, or promoted ODE output
    lower: float | None = None
    upper: float | None = None
    ref: float = 1.0
    enforce: str = "points"

    def __post_init__(self):
        _check_bounds("path constraint", self.name, self.lower, self.upper)
        if self.lower is None and self.upper is None:
            raise InputError(f"path constraint {self.name!r} needs a lower or an upper bound",
                             key=f"path_constraints.{self.name}")
        if self.enforce not in ENFORCE:
            raise InputError(f"path constraint {self.name!r}: enforce must be one of {ENFORCE}, "
                             f"got {self.enforce!r}", key=f"path_constraints.{self.name}.enforce")
        if self.ref <= 0:
            raise InputError(f"path constraint {self.name!r}: ref must be positive, got {self.ref}",
                             key=f"path_constraints.{self.name}.ref")


@dataclass
class BoundaryConstraint:
    name: str
    loc: str  # 'initial' | 'final'
    lower: float | None = None
    upper: float | None = None
    equals: float | None = None
    ref: float = 1.0

    def __post_init__(self):
        if self.loc not in ("initial", "final"):
            raise InputError(f"boundary constraint {self.name!r}: loc must be 'initial' or 'final', "
                             f"got {self.loc!r}", key=f"boundary_constraints.{self.name}.loc")
        _check_bounds("boundary constraint", self.name, self.lower, self.upper)
        if self.lower is None and self.upper is None and self.equals is None:
            raise InputError(f"boundary constraint {self.name!r} needs lower, upper or equals",
                             key=f"boundary_constraints.{self.name}")


@dataclass
class PhaseSpec:
    ode_class: type
    ode_options: dict
    num_segments: int
    num_control_nodes: int
    steps_per_segment: int
    method: str
    control_interp: str
    num_path_points: int
    duration_lower: float | None = None
    duration_upper: float | None = None
    duration_ref: float = 1.0
    fd_step: float = 1e-6
    dense_samples_per_step: int = 4
    initial_time: float = 0.0  # s: the ODE's 'time' input is this plus 'time_phase'
    states: list[StateSpec] = field(default_factory=list)
    controls: list[ControlSpec] = field(default_factory=list)
    params: list[ParamSpec] = field(default_factory=list)
    path_constraints: list[PathConstraint] = field(default_factory=list)
    boundary_constraints: list[BoundaryConstraint] = field(default_factory=list)

    @property
    def state_names(self):
        return [s.name for s in self.states]

    @property
    def control_names(self):
        return [c.name for c in self.controls]

    @property
    def param_names(self):
        return [p.name for p in self.params]
