"""A trajectory's variables as plain data, and the exact single -> multiple mapping.

A guess is {"initial": {state: value}, "parameters": {name: array},
"phases": {phase: {"states": {s: (nseg,)}, "controls": {u: (nseg, nc)},
"t_duration": (nseg,)[, "t_initial": s, a phase's own initial time (set_time_options)]}}}. "states" (segment initial states) may be absent in a
single-shooting guess; `single_to_multiple` fills it by propagating with the
phase's own fixed-step integrator, so the multiple-shooting defects of the
result are zero to round-off.
"""
from __future__ import annotations

import copy

import numpy as np

from mdo.errors import InputError


def get_guess(prob, traj, prefix=None) -> dict:
    pre = _prefix(traj, prefix)
    g = {"initial": {}, "parameters": {}, "phases": {}}
    names = list(traj.phases)
    for pn, ph in traj.phases.items():
        spec = ph.spec
        d = {"controls": {c.name: np.array(prob.get_val(f"{pre}{pn}.design.controls:{c.name}"))
                          for c in spec.controls},
             "t_duration": np.array(prob.get_val(f"{pre}{pn}.design.t_duration"))}
        d["states"] = {s.name: np.array(prob.get_val(pre + ph.transcription.guess_state_source(pn, s.name)))
                       for s in spec.states}
        if getattr(ph, "time_comp", False) and ph.is_first:  # set_time_options: its own initial time
            d["t_initial"] = float(np.ravel(prob.get_val(f"{pre}{pn}.design.t_initial"))[0])
        g["phases"][pn] = d
        for p in spec.params:
            g["parameters"][p.name] = np.array(prob.get_val(f"{pre}parameters:{p.name}"))
    g["initial"] = {s: float(v[0]) for s, v in g["phases"][names[0]]["states"].items()}
    if hasattr(traj, "guess_extra"):  # a trajectory with more variables (mdo.study.codesign: the vehicle's)
        g.update(traj.guess_extra(prob, pre))
    return g


def set_guess(prob, traj, guess, prefix=None) -> None:
    pre = _prefix(traj, prefix)
    names = list(traj.phases)
    for pn, d in guess["phases"].items():
        ph = traj.phases[pn]
        for c in ph.spec.controls:
            if c.name in d.get("controls", {}):
                prob.set_val(f"{pre}{pn}.design.controls:{c.name}", d["controls"][c.name])
        prob.set_val(f"{pre}{pn}.design.t_duration", d["t_duration"])
        if "t_initial" in d and getattr(ph, "time_comp", False) and ph.is_first:
            prob.set_val(f"{pre}{pn}.design.t_initial", d["t_initial"])
        ph.transcription.set_guess_states(prob, pre, pn, ph, d, guess, pn == names[0])
    for p, v in guess.get("parameters", {}).items():
        try:
            prob.set_val(f"{pre}parameters:{p}", v)
        except KeyError:
            pass
    if hasattr(traj, "set_guess_extra"):
        traj.set_guess_extra(prob, guess, pre)


def single_to_multiple(traj, guess) -> dict:
    """Fill every segment's initial state by fixed-step single shooting (zero defects)."""
    g = copy.deepcopy(guess)
    if hasattr(traj, "guess_parameters"):  # parameters that follow from other variables of the guess
        g["parameters"] = traj.guess_parameters(g)
    names = list(traj.phases)
    x = None
    from mdo.transcription.timing import fed_initial_times
    fed = fed_initial_times(traj, g)
    for i, pn in enumerate(names):
        ph = traj.phases[pn]
        N = ph.numerics
        spec = ph.spec
        d = g["phases"][pn]
        if x is None:
            init = g.get("initial") or {s: v[0] for s, v in d["states"].items()}
            try:
                x = np.array([[init[s.name]] for s in spec.states], dtype=float)
            except KeyError as e:
                raise InputError(f"guess has no initial value of state {e.args[0]!r}", key="initial") from None
        else:
            prev = traj.phases[names[i - 1]].spec.state_names
            x = np.array([[xprev[prev.index(s.name)]] for s in spec.states])
        U = np.stack([np.asarray(d["controls"][c.name], dtype=float) for c in spec.controls], axis=0)[:, None] \
            if spec.controls else np.zeros((0, 1, N.nseg, N.nc))  # a phase without controls
        DT = np.asarray(d["t_duration"], dtype=float)[None, :]
        pv = N.param_values({k: v for k, v in g.get("parameters", {}).items()})
        with N.fed_initial_time(fed.get(pn)):  # a phase after a link: its ODE's 'time' starts there
            X0, XF, _, _ = N.propagate_chain(x, U, DT, pv)
        d["states"] = {s.name: X0[:, j, 0].copy() for j, s in enumerate(spec.states)}
        xprev = XF[-1, :, 0]
        x = None if i + 1 == len(names) else xprev
    return g


def set_linear_guess(prob, traj, phase: str, duration: float, states: dict, controls: dict | None = None,
                     duration_units: str = "s", prefix=None) -> None:
    """A dymos-style linear first guess of one phase, set into `prob`: the state and control values at the
    phase's two ends, interpolated linearly in time (what dymos's `set_state_val(name, [v0, v1])` does at its
    nodes), and segment durations summing to `duration`, equal or as set_segment_spacing shares them.

    states / controls: {name: ((v0, v1), units)}, units those of the numbers given (None: the variable's own).
    Multiple shooting takes each segment's initial state from the line; single shooting flies from the
    phase's first state, so only v0 of a state is used there (and only where the phase's initial state is an
    input of the problem: the first phase's)."""
    from mdo.transcription.controls import cgl_nodes

    pre = _prefix(traj, prefix) + phase + "."
    spec = traj.phases[phase].spec
    n = spec.num_segments
    known = {s.name for s in spec.states}
    for name in list(states) + list(controls or {}):
        if name not in known and name not in {c.name for c in spec.controls}:
            raise InputError(f"phase {phase!r} has no state or control {name!r}", key=f"{phase}.{name}")
    if spec.segment_fractions is None:  # equal segments
        f_seg = np.arange(n) / n  # each segment's start, as a fraction of the phase
        f_node = (np.arange(n)[:, None] + cgl_nodes(spec.num_control_nodes)[None, :]) / n
        dts = np.full(n, duration / n)
    else:
        share = np.asarray(spec.segment_fractions)
        f_seg = np.cumsum(share) - share
        f_node = f_seg[:, None] + share[:, None] * cgl_nodes(spec.num_control_nodes)[None, :]
        dts = duration * share
    ph = traj.phases[phase]
    for name, ((a, b), units) in states.items():
        ph.transcription.set_line_states(prob, _prefix(traj, prefix), phase, ph, name, a, b, f_seg, units)
    for name, ((a, b), units) in (controls or {}).items():
        prob.set_val(pre + f"design.controls:{name}", a + (b - a) * f_node, units=units)
    prob.set_val(pre + "design.t_duration", dts, units=duration_units)


def _prefix(traj, prefix):
    if prefix is not None:
        return prefix
    return traj.pathname + "." if traj.pathname else ""
