"""Time histories: states, controls and ODE outputs on a fine grid, for plots and CSV."""
from __future__ import annotations

import contextlib
import csv
import os
import tempfile

import numpy as np

from mdo.propagation.adaptive import SingleODE, propagate_adaptive
from mdo.transcription.controls import SegmentControls
from mdo.transcription.ode_nodes import evaluate_nodes
from mdo.transcription.timing import fed_initial_times


#: A segment that needs more evaluations than this is reported as failed. A certified ascent segment takes
#: a few hundred at rtol 1e-9 (refining the ascent: ~500); one that diverges (an unconverged iterate flown underground) millions.
MAX_NFEV_PER_SEGMENT = 10_000


def simulate(traj, guess, method="DOP853", rtol=1e-9, points_per_segment=20, chain=True):
    """Adaptive propagation of a guess, segment by segment.

    chain=True flies the trajectory (each segment starts where the previous one
    ended: what the vehicle would do); chain=False starts each segment from its
    own initial state (gives the defects). Returns a list of per-segment dicts.
    """
    with contextlib.ExitStack() as fed_times:
        return _simulate(traj, guess, method, rtol, points_per_segment, chain, fed_times)


def _simulate(traj, guess, method, rtol, points_per_segment, chain, fed_times):
    out = []
    names = list(traj.phases)
    x = None
    t_phase0 = 0.0
    fed = fed_initial_times(traj, guess)
    for pn in names:
        ph = traj.phases[pn]
        N = ph.numerics
        fed_times.enter_context(N.fed_initial_time(fed.get(pn)))  # a phase after a link: its ODE's 'time'
        spec = ph.spec
        d = guess["phases"][pn]
        rhs1 = SingleODE(N)
        rhs1.set_params(N.param_values(guess.get("parameters")))
        scale = np.array([s.ref for s in spec.states])
        t0 = t_phase0
        if x is not None:
            prev = dict(zip(prev_names, x))
            x = np.array([prev.get(s.name, d["states"][s.name][0] if "states" in d else np.nan)
                          for s in spec.states])
        for i in range(N.nseg):
            x0_own = np.array([d["states"][s.name][i] for s in spec.states]) if "states" in d else None
            if x is None or not chain:
                x = x0_own if x0_own is not None else np.array([guess["initial"][s.name] for s in spec.states])
            U = np.stack([np.asarray(d["controls"][c.name])[i] for c in spec.controls], axis=0) \
                if spec.controls else np.zeros((0, N.nc))
            dt = float(d["t_duration"][i])
            ctl = SegmentControls(U, t0, dt, spec.control_interp) if spec.controls else (lambda t: np.zeros(0))

            def f(t, xx, _c=ctl, _tp=t_phase0):
                return rhs1(xx, _c(t), t - _tp)

            tt = np.linspace(t0, t0 + dt, points_per_segment)
            # a diverged NLP iterate (non-finite start, integration failure) gives NaN, status -1
            status, nfev, xs, x_end = -1, 0, np.full((N.nx, tt.size), np.nan), np.full(N.nx, np.nan)
            if np.all(np.isfinite(x)) and np.isfinite(dt) and dt > 0:
                res = propagate_adaptive(f, x, (t0, t0 + dt), method=method, rtol=rtol, atol=rtol * scale,
                                         max_nfev=MAX_NFEV_PER_SEGMENT)
                status, nfev = res.status, res.nfev
                if res.status >= 0 and res.sol is not None and res.t.size > 1:
                    xs, x_end = res.sol(tt), res.x[:, -1].copy()
                else:
                    status = -1
            out.append({"phase": pn, "segment": i, "t": tt, "x": xs, "x_start": x.copy(),
                        "x_end": x_end, "x_start_own": x0_own, "controls": ctl, "t_phase_start": t_phase0,
                        "nfev": nfev, "status": status})
            x = x_end.copy()
            t0 += dt
        t_phase0 = t0
        prev_names = spec.state_names
    return out


def time_history(traj, guess, method="DOP853", rtol=1e-9, points_per_segment=20):
    """{"time", "phase", "segment", states..., controls..., ODE outputs...} on a fine grid."""
    segs = simulate(traj, guess, method, rtol, points_per_segment, chain=True)
    fed = fed_initial_times(traj, guess)
    rows = []
    for sg in segs:
        ph = traj.phases[sg["phase"]]
        N = ph.numerics
        spec = ph.spec
        nt = sg["t"].size
        u = np.array([sg["controls"](t) for t in sg["t"]]).T if spec.controls else np.zeros((0, nt))
        ev = evaluate_nodes(N, sg["x"], u, N.param_values(guess.get("parameters")),
                            sg["t"] - sg["t_phase_start"], fed.get(sg["phase"]))
        row = {"time": sg["t"], "phase": np.full(nt, sg["phase"], dtype=object),
               "segment": np.full(nt, sg["segment"])}
        for j, s in enumerate(spec.states):
            row[s.name] = sg["x"][j]
        for j, c in enumerate(spec.controls):
            row[c.name] = u[j]
        for prom, meta in ev.output_meta.items():
            if "." in prom:
                continue
            v = np.array(ev.output(prom), dtype=float)
            if v.shape and v.shape[0] == nt and v.ndim == 1:
                row.setdefault(prom, v)
        rows.append(row)
    return history_table(rows)


def history_table(rows: list) -> dict:
    """Blocks of rows ({column: values}, each block with "time", "phase", "segment" first) -> one table
    {column: all rows}; a column that some blocks lack (an output only one phase's ODE has) is NaN there."""
    cols: dict[str, list] = {"time": [], "phase": [], "segment": []}
    done: list[int] = []
    for row in rows:
        nt = len(row["time"])
        for k in row:
            if k not in cols:  # a column only a later block has: earlier rows are NaN
                cols[k] = [np.full(n, np.nan) for n in done]
        for k in cols:
            cols[k].append(row.get(k, np.full(nt, np.nan)))
        done.append(nt)
    return {k: np.concatenate(v) for k, v in cols.items()}


def write_csv(history: dict, path: str) -> None:
    """Atomic write: a temporary file in the same folder, then a rename."""
    keys = list(history)
    n = len(history[keys[0]])
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=d, suffix=".tmp")
    with os.fdopen(fd, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(keys)
        for i in range(n):
            w.writerow([history[k][i] for k in keys])
    os.replace(tmp, path)
