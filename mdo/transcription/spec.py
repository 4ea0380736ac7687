"""Plain descriptions of a phase's states, controls, parameters and constraints.

The Phase group collects these from its add_* calls; the numerics, the
OpenMDAO components and the single-shooting evaluator all read the same spec.
"""
from __future__ import annotations

import copy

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
    given_units: str | None = None  # units of the numbers above as the user gave them (numerics converts)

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
    given_units: str | None = None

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
    equals: float | None = None
    indices: list | None = None  # of the values per node of a vector output
    given_units: str | None = None

    def __post_init__(self):
        _check_bounds("path constraint", self.name, self.lower, self.upper)
        if self.equals is not None and (self.lower is not None or self.upper is not None):
            raise InputError(f"path constraint {self.name!r}: equals or lower/upper, not both",
                             key=f"path_constraints.{self.name}.equals")
        if self.lower is None and self.upper is None and self.equals is None:
            raise InputError(f"path constraint {self.name!r} needs a lower or an upper bound, or equals",
                             key=f"path_constraints.{self.name}")
        if self.equals is not None and self.enforce == "intervals":
            raise InputError(f"path constraint {self.name!r}: equals with enforce='intervals' (a bound on "
                             f"the maximum or minimum over each interval) has no meaning; use "
                             f"enforce='points'", key=f"path_constraints.{self.name}.equals")
        if self.indices is not None:
            idx = np.atleast_1d(np.asarray(self.indices))
            if idx.ndim != 1 or idx.size == 0 or idx.dtype.kind not in "iu" or np.any(idx < 0):
                raise InputError(f"path constraint {self.name!r}: indices must be a list of non-negative "
                                 f"integers, got {self.indices!r}", key=f"path_constraints.{self.name}.indices")
            self.indices = [int(i) for i in idx]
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
    given_units: str | None = None

    def __post_init__(self):
        if self.loc not in ("initial", "final"):
            raise InputError(f"boundary constraint {self.name!r}: loc must be 'initial' or 'final', "
                             f"got {self.loc!r}", key=f"boundary_constraints.{self.name}.loc")
        _check_bounds("boundary constraint", self.name, self.lower, self.upper)
        if self.lower is None and self.upper is None and self.equals is None:
            raise InputError(f"boundary constraint {self.name!r} needs lower, upper or equals",
                             key=f"boundary_constraints.{self.name}")


def _positive(option, value):
    if value is not None and not (np.isfinite(value) and value > 0):
        raise InputError(f"set_time_options: {option} must be a positive number of seconds, got {value}",
                         key=f"time_options.{option}")


def _pair(option, value):
    """(lower, upper) of a bounds option, either side None; None for no bounds."""
    if value is None:
        return None
    try:
        lo, hi = value
    except (TypeError, ValueError):
        raise InputError(f"set_time_options: {option} must be a pair (lower, upper), either of them None, "
                         f"got {value!r}", key=f"time_options.{option}") from None
    lo = None if lo is None else float(lo)
    hi = None if hi is None else float(hi)
    if lo is not None and hi is not None and lo > hi:
        raise InputError(f"set_time_options: {option} lower {lo} exceeds upper {hi}",
                         key=f"time_options.{option}")
    if lo is None and hi is None:
        return None
    return lo, hi


@dataclass
class TimeOptions:
    """A phase's initial time and total duration (dymos's set_time_options), in seconds.

    The transcription's time variables are the segment durations; the phase's duration is their
    sum and its final time its initial time plus that sum. fix_duration (duration_val) and
    duration_bounds are linear constraints on the sum (ref duration_ref). The initial time of the
    first phase (of a phase no link leads to) is fixed at initial_val unless fix_initial is False,
    when it is a design variable within initial_bounds; the initial time of a linked phase is the
    previous phase's final time, and fix_initial / initial_bounds on it are linear constraints on
    that final time. fix_initial=None: fixed for a first phase, linked otherwise.
    """
    fix_initial: bool | None = None
    initial_val: float | None = None
    initial_bounds: tuple | None = None
    initial_ref: float = 1.0
    fix_duration: bool = False
    duration_val: float | None = None
    duration_bounds: tuple | None = None
    duration_ref: float | None = None

    def __post_init__(self):
        self.initial_bounds = _pair("initial_bounds", self.initial_bounds)
        self.duration_bounds = _pair("duration_bounds", self.duration_bounds)
        if self.fix_duration and self.duration_bounds is not None:
            raise InputError("set_time_options: fix_duration and duration_bounds together; give one "
                             "(fix_duration=True with duration_val, or duration_bounds)",
                             key="time_options.duration_bounds")
        if self.fix_duration and self.duration_val is None:
            raise InputError("set_time_options: fix_duration=True needs duration_val (s)",
                             key="time_options.duration_val")
        if self.duration_val is not None and not self.fix_duration:
            raise InputError("set_time_options: duration_val without fix_duration=True; the duration's "
                             "start value is the sum of the segment durations",
                             key="time_options.duration_val")
        _positive("duration_val", self.duration_val)
        if self.duration_bounds is not None:
            for side, v in zip(("lower", "upper"), self.duration_bounds):
                if v is not None and not v > 0:
                    raise InputError(f"set_time_options: duration_bounds {side} must be positive (s), "
                                     f"got {v}", key="time_options.duration_bounds")
        if self.fix_initial and self.initial_bounds is not None:
            raise InputError("set_time_options: fix_initial and initial_bounds together; give one "
                             "(fix_initial=True with initial_val, or initial_bounds)",
                             key="time_options.initial_bounds")
        if self.fix_initial and self.initial_val is None:
            raise InputError("set_time_options: fix_initial=True needs initial_val (s)",
                             key="time_options.initial_val")
        if self.initial_val is not None and not np.isfinite(self.initial_val):
            raise InputError(f"set_time_options: initial_val must be finite, got {self.initial_val}",
                             key="time_options.initial_val")
        for option in ("initial_ref", "duration_ref"):
            _positive(option, getattr(self, option))

    @property
    def free_initial(self) -> bool:
        """A first phase's initial time is a design variable (fix_initial=False, or bounds given)."""
        return self.fix_initial is False or (self.fix_initial is None and self.initial_bounds is not None)

    @property
    def constrains_initial(self) -> bool:
        """A linked phase's initial time (the previous phase's final time) is constrained."""
        return bool(self.fix_initial) or self.initial_bounds is not None

    @property
    def constrains_duration(self) -> bool:
        return self.fix_duration or self.duration_bounds is not None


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
    time_options: TimeOptions | None = None  # set_time_options; None: the segment durations only
    segment_fractions: tuple | None = None  # set_segment_spacing: each segment's fixed share; None: free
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

    def copy(self) -> "PhaseSpec":
        """A copy to resolve (PhaseNumerics binds the copy to its ODE): the user's spec stays as given.
        The lists and their items are copied, the ODE's class and options are shared."""
        new = copy.copy(self)
        for name in ("states", "controls", "params", "path_constraints", "boundary_constraints"):
            setattr(new, name, [copy.copy(item) for item in getattr(self, name)])
        for p in new.params:
            p.val = np.array(p.val, dtype=float)
        return new
