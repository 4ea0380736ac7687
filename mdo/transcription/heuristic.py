"""Heuristic initialisation (paper section II.C).

The user gives a control law per phase (constant, or linear in time since the
phase start). Each phase is propagated adaptively and stops at the first event
that fires: a user condition, a state (or path-constrained output) leaving its
phase bounds, the final condition, or the phase's maximum duration. The flown
phase is then cut into its segments: equal segment durations (clipped to the
duration bounds), segment initial states from the dense output, control nodes
from the law at the CGL node times.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from mdo.errors import InputError
from mdo.propagation.adaptive import Event, SingleODE, propagate_adaptive

_log = logging.getLogger(__name__)


@dataclass
class PhaseLaw:
    controls: dict  # name -> value | (value at phase start, rate per second)
    max_duration: float
    events: list = field(default_factory=list)  # user Events; func(t, x, vals)
    bound_events: bool = True

    def value(self, name, t_rel):
        v = self.controls[name]
        if isinstance(v, (tuple, list)):
            return float(v[0]) + float(v[1]) * t_rel
        return float(v)


@dataclass
class HeuristicResult:
    guess: dict
    phases: list  # per phase: dict(name, duration, event, x_end)
    nfev: int


def _bound_events(ph):
    evs = []
    spec = ph.spec
    for j, s in enumerate(spec.states):
        if s.lower is not None:
            evs.append(Event(f"{s.name} < {s.lower:g}", lambda t, x, v, _n=s.name, _b=s.lower: v[_n] - _b, -1.0))
        if s.upper is not None:
            evs.append(Event(f"{s.name} > {s.upper:g}", lambda t, x, v, _n=s.name, _b=s.upper: _b - v[_n], -1.0))
    for pc in spec.path_constraints:
        if pc.lower is not None:
            evs.append(Event(f"{pc.name} < {pc.lower:g}", lambda t, x, v, _n=pc.name, _b=pc.lower: v[_n] - _b, -1.0))
        if pc.upper is not None:
            evs.append(Event(f"{pc.name} > {pc.upper:g}", lambda t, x, v, _n=pc.name, _b=pc.upper: _b - v[_n], -1.0))
    return evs


def heuristic_guess(traj, laws: dict, initial: dict, parameters: dict | None = None, method="DOP853",
                    rtol=1e-9) -> HeuristicResult:
    names = list(traj.phases)
    for pn in names:
        if pn not in laws:
            raise InputError(f"heuristic: no control law for phase {pn!r}", key=f"heuristic.{pn}")
    guess = {"initial": dict(initial), "parameters": dict(parameters or {}), "phases": {}}
    info = []
    nfev = 0
    xd = dict(initial)
    t_start = 0.0
    prev, ends = {b: a for a, b in traj.links}, {}
    for pn in names:
        ph = traj.phases[pn]
        N = ph.numerics
        t0_phase = ends[prev[pn]] if pn in prev else ph.spec.initial_time  # the ODE's 'time' where fed
        spec = ph.spec
        law: PhaseLaw = laws[pn]
        for c in spec.controls:
            if c.name not in law.controls:
                raise InputError(f"heuristic: phase {pn!r} law has no value for control {c.name!r}",
                                 key=f"heuristic.{pn}.{c.name}")
        try:
            x0 = np.array([xd[s.name] for s in spec.states], dtype=float)
        except KeyError as e:
            raise InputError(f"heuristic: no initial value for state {e.args[0]!r}", key="initial") from None
        rhs1 = SingleODE(N)
        rhs1.set_params(N.param_values(guess["parameters"]))
        cn = spec.control_names
        out_names = [n for n in rhs1.ev.output_meta if "." not in n]

        def ctl(t, _t0=t_start, _law=law):
            return np.array([_law.value(c, t - _t0) for c in cn])

        def f(t, x, _t0=t_start):
            return rhs1(x, ctl(t), t - _t0)

        def vals(t, x, _t0=t_start):
            rhs1(x, ctl(t), t - _t0)
            v = rhs1.outputs(out_names)
            v.update(zip(spec.state_names, x))
            v.update(zip(cn, ctl(t)))
            return v

        events = list(law.events) + (_bound_events(ph) if law.bound_events else [])
        scale = np.array([s.ref for s in spec.states])
        with N.fed_initial_time(t0_phase if getattr(ph, "feeds_time", False) else None):
            res = propagate_adaptive(f, x0, (t_start, t_start + law.max_duration), method=method, rtol=rtol,
                                     atol=rtol * scale, events=events, outputs=vals)
        nfev += res.nfev
        t_end = res.t_event if res.t_event is not None else float(res.t[-1])
        T = t_end - t_start
        if T <= 0:
            raise InputError(f"heuristic: phase {pn!r} ended at once (event {res.event!r})",
                             key=f"heuristic.{pn}")
        nseg = N.nseg
        dts = np.full(nseg, T / nseg)
        lo, hi = spec.duration_lower, spec.duration_upper
        if (lo is not None and dts[0] < lo) or (hi is not None and dts[0] > hi):
            _log.warning("heuristic: phase %s segment duration %.4g s outside [%s, %s]; clipped",
                         pn, dts[0], lo, hi)
            dts = np.clip(dts, lo if lo is not None else -np.inf, hi if hi is not None else np.inf)
        starts = t_start + np.concatenate([[0.0], np.cumsum(dts)[:-1]])
        xs = np.array([res.sol(min(t, t_end)) for t in starts])  # (nseg, nx)
        ctrls = {}
        for c in spec.controls:
            tn = starts[:, None] + N.nodes[None, :] * dts[:, None]
            ctrls[c.name] = np.vectorize(lambda t, _c=c.name: law.value(_c, t - t_start))(tn)
        guess["phases"][pn] = {"states": {s.name: xs[:, j].copy() for j, s in enumerate(spec.states)},
                               "controls": ctrls, "t_duration": dts}
        x_end = res.sol(t_start + dts.sum()) if dts.sum() <= t_end - t_start + 1e-9 else res.x[:, -1]
        xd.update(zip(spec.state_names, x_end))
        info.append({"phase": pn, "duration": float(dts.sum()), "event": res.event, "x_end": x_end})
        _log.info("heuristic phase %s: %.3f s, stopped by %s", pn, T, res.event or "max duration")
        t_start += float(dts.sum())
        ends[pn] = t0_phase + float(dts.sum())
    return HeuristicResult(guess, info, nfev)
