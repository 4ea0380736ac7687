"""A phase's time: its initial time, total duration and final time from the segment durations.

The segment durations are the transcription's time variables (design variables in both modes);
a phase's duration is their sum and its final time its initial time plus that sum. Both are
linear in the inputs with constant partials, so constraints on them (set_time_options) are
declared linear. The first phase's initial time is a design-variable output of the phase (fixed
or free); a linked phase's is the previous phase's final time (Trajectory.setup connects them).
"""
from __future__ import annotations

import numpy as np
import openmdao.api as om

from mdo.errors import InputError
from mdo.transcription.formulas import segment_spacing
from mdo.transcription.spec import TimeOptions


class PhaseTimeComp(om.ExplicitComponent):
    """duration = sum(t_duration); t_final = t_initial + duration (s)."""

    def initialize(self):
        self.options.declare("num_segments", types=int)

    def setup(self):
        nseg = self.options["num_segments"]
        self.add_input("t_initial", val=0.0, shape=(1,), units="s")
        self.add_input("t_duration", val=1.0, shape=(nseg,), units="s")
        self.add_output("duration", shape=(1,), units="s", desc="the phase's total duration")
        self.add_output("t_final", shape=(1,), units="s", desc="the phase's final time")
        cols = np.arange(nseg)
        self.declare_partials("duration", "t_duration", rows=np.zeros(nseg, dtype=int), cols=cols, val=1.0)
        self.declare_partials("t_final", "t_duration", rows=np.zeros(nseg, dtype=int), cols=cols, val=1.0)
        self.declare_partials("t_final", "t_initial", val=1.0)

    def compute(self, inputs, outputs):
        outputs["duration"], outputs["t_final"] = (v[0] for v in phase_times(inputs["t_initial"],
                                                                              inputs["t_duration"][None]))


def phase_times(t_initial, DT):
    """The component's rule, for a batch too: t_initial (n,), DT (n, nseg) -> duration (n, 1), t_final (n, 1)."""
    duration = np.sum(DT, axis=1, keepdims=True)
    return duration, np.reshape(t_initial, (-1, 1)) + duration


def fed_initial_times(traj, guess) -> dict:
    """{phase: its initial time (s)} for the phases whose ODE is fed one (Phase.feeds_time), from a
    guess: a phase's own (the guess's "t_initial", else its initial_val), or after a link the previous
    phase's initial time plus its duration."""
    prev = {b: a for a, b in traj.links}
    ends, out = {}, {}
    for pn, ph in traj.phases.items():
        d = guess["phases"][pn]
        t0 = ends[prev[pn]] if pn in prev and pn in guess["phases"] and prev[pn] in ends else \
            float(d.get("t_initial", ph.spec.initial_time))
        ends[pn] = t0 + float(np.sum(d["t_duration"]))
        if getattr(ph, "feeds_time", False):
            out[pn] = t0
    return out


#: dymos set_time_options options this transcription has no counterpart for
_DYMOS_TIME_UNSUPPORTED = ("name", "targets", "time_phase_targets", "t_initial_targets", "t_duration_targets",
                           "t_final_targets", "input_initial", "input_duration", "initial_scaler",
                           "initial_adder", "duration_scaler", "duration_adder", "initial_ref0",
                           "duration_ref0", "opt_initial", "opt_duration")


def time_options(fix_initial, initial_val, initial_bounds, initial_ref, fix_duration, duration_val, duration_bounds,
                 duration_ref, units, unsupported) -> TimeOptions:
    """Phase.set_time_options' arguments (dymos's names, times in `units`) as TimeOptions in s; a dymos
    option with no counterpart here is an error that says so."""
    for k in unsupported:
        raise InputError(f"set_time_options: option {k!r} is not supported here"
                         + (" (a dymos option with no counterpart in this transcription)"
                            if k in _DYMOS_TIME_UNSUPPORTED else "")
                         + "; options are fix_initial, initial_val, initial_bounds, initial_ref, "
                         "fix_duration, duration_val, duration_bounds, duration_ref, units",
                         key=f"time_options.{k}")
    fac = 1.0
    if units != "s":
        from openmdao.utils.units import unit_conversion
        try:
            fac, off = unit_conversion(units, "s")
        except (KeyError, ValueError, TypeError) as exc:
            raise InputError(f"set_time_options: units {units!r} is not a unit of time ({exc})",
                             key="time_options.units") from None
        if off:
            raise InputError(f"set_time_options: units {units!r} is not a unit of time",
                             key="time_options.units")

    def sec(v):
        return None if v is None else float(v) * fac

    def pair(v):
        if v is None:
            return None
        try:
            return tuple(sec(b) for b in v)
        except TypeError:
            return v  # TimeOptions names the bad value

    return TimeOptions(fix_initial=fix_initial, initial_val=sec(initial_val), initial_bounds=pair(initial_bounds),
                       initial_ref=sec(initial_ref) if initial_ref is not None else 1.0,
                       fix_duration=bool(fix_duration), duration_val=sec(duration_val),
                       duration_bounds=pair(duration_bounds), duration_ref=sec(duration_ref))


class SegmentSpacingComp(om.ExplicitComponent):
    """d_k = f_0 t_{k+1} - f_{k+1} t_0 (s), k = 0 .. n-2: zero when every segment's duration t_k is the
    fraction f_k of the phase's duration (dymos's fixed segment spacing, `segment_ends`; equal fractions
    by default). Linear in the durations, with constant partials: declare its constraint linear.

    Why: with every segment's duration free, the n - 1 ways of moving the segment boundaries along the
    trajectory change the objective only through the discretisation error. The reduced Hessian is nearly
    singular along them and quasi-Newton solvers stall there (dymos's minimum time to climb: IPOPT at its
    iteration limit with free segments, converged in 74 iterations with equal ones; docs/dymos-examples.md).
    """

    def initialize(self):
        self.options.declare("num_segments", types=int, lower=2)
        self.options.declare("fractions", default=None, allow_none=True,
                             desc="each segment's share of the phase (n positive numbers; default equal)")

    def setup(self):
        n = self.options["num_segments"]
        f = self.options["fractions"]
        self._f = segment_fractions(f, n)
        self.add_input("t_duration", val=1.0, shape=(n,), units="s")
        self.add_output("spacing", shape=(n - 1,), units="s", desc="f_0 t_{k+1} - f_{k+1} t_0")
        r = np.arange(n - 1)
        self.declare_partials("spacing", "t_duration", rows=np.r_[r, r], cols=np.r_[r + 1, np.zeros(n - 1, int)],
                              val=np.r_[np.full(n - 1, self._f[0]), -self._f[1:]] * n)

    def compute(self, inputs, outputs):
        outputs["spacing"] = segment_spacing(inputs["t_duration"], self._f)


def segment_fractions(fractions, n) -> np.ndarray:
    """Each of n segments' share of its phase (summing to 1): None or "equal" for 1/n each, else n positive
    numbers (normalised)."""
    if fractions is None or (isinstance(fractions, str) and fractions == "equal"):
        return np.full(n, 1.0 / n)
    try:
        f = np.asarray(fractions, dtype=float)
    except (TypeError, ValueError):
        f = None
    if f is None or f.shape != (n,) or not np.all(np.isfinite(f) & (f > 0)):
        raise InputError(f"segment spacing: give 'equal' or {n} positive fractions (one per segment), got "
                         f"{fractions!r}", key="segment_spacing")
    return f / f.sum()
