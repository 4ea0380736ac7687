"""Numpy-level propagation of one phase: the shared engine of both transcriptions.

Layouts: states (nx, B); control nodes (nu, B, nc); durations (B,). A "lane" is
one independent trajectory of the batch: a segment, a candidate, or a
perturbed copy of either.

A lane stopped at the edge of the model's domain: mdo.transcription.validity.
"""
from __future__ import annotations

import contextlib
import logging

import numpy as np

from mdo.errors import InputError
from mdo.propagation.fast_ode import FastODECache
from mdo.propagation.rk import FixedStepPlan, propagate_fixed
from mdo.transcription.controls import Interpolant, cgl_nodes
from mdo.transcription.layout import LaneLayout
from mdo.transcription.ode_binding import bind_phase
from mdo.transcription.ode_nodes import evaluate_nodes, node_outputs
from mdo.transcription.validity import domain_test
from mdo.transcription.peaks import DenseGrid, LanePeaks, peak_specs, sample_slopes
from mdo.transcription.spec import PhaseSpec

_log = logging.getLogger(__name__)


#: key of the derivatives w.r.t. each lane's start time in the Jp dict of MultipleShooting.fd_jacobian
#: (time-dependent ODEs)
T0_KEY = "@t0"


class PhaseNumerics:
    def __init__(self, spec: PhaseSpec, cache: FastODECache | None = None):
        #: the spec resolved against the ODE (ode_binding): a copy, the one given stays as it is
        self.spec = spec = spec.copy()
        self.cache = cache or FastODECache(spec.ode_class, spec.ode_options)
        steps = spec.steps_per_segment
        npp = spec.num_path_points
        if int(npp) != npp or npp < 2:
            raise InputError(f"num_path_points must be an integer >= 2, got {npp!r}",
                             key="num_path_points")
        if steps % (npp - 1):
            raise InputError(f"num_path_points - 1 = {npp - 1} must divide steps_per_segment = "
                             f"{steps}, so that path points fall on step boundaries",
                             key="num_path_points")
        if int(spec.num_segments) != spec.num_segments or spec.num_segments < 1:
            raise InputError(f"num_segments must be a positive integer, got {spec.num_segments!r}",
                             key="num_segments")
        self.path_steps = np.arange(npp) * (steps // (npp - 1))
        # path constraints enforced over intervals need the state at every step end (peaks.py)
        self.dense = None
        if any(pc.enforce == "intervals" for pc in spec.path_constraints):
            m = spec.dense_samples_per_step
            if int(m) != m or m < 1:
                raise InputError(f"dense_samples_per_step must be a positive integer, got {m!r}",
                                 key="dense_samples_per_step")
            self.dense = DenseGrid(steps, m, self.path_steps)
        self.plan = FixedStepPlan(spec.method, steps,
                                  record=self.path_steps if self.dense is None else None)
        self.path_tau = self.path_steps / steps
        self.nodes = cgl_nodes(spec.num_control_nodes)
        self.stage_interp = Interpolant(self.nodes, self.plan.tau, spec.control_interp)
        self.path_interp = Interpolant(self.nodes, self.path_tau, spec.control_interp)
        # stage, path (and dense) times in one evaluation: the controls are interpolated once per
        # propagation
        taus = [self.plan.tau, self.path_tau] + ([] if self.dense is None else [self.dense.tau])
        self._tau_split = np.cumsum([t.size for t in taus])[:-1]
        self.both_interp = Interpolant(self.nodes, np.concatenate(taus), spec.control_interp)
        self.nx = len(spec.states)
        self.nu = len(spec.controls)
        self.nc = spec.num_control_nodes
        self.nseg = spec.num_segments
        self.npath = npp
        self.time_inputs = bind_phase(spec, self.cache)
        self.peaks = peak_specs(spec, self.cache.get(2).output_meta) if self.dense is not None else []
        self.npeak = len(self.peaks)
        self.lane_peaks = LanePeaks(self.peaks, self.dense, npp)
        self.reduce_lanes, self.reduce_jacobian = self.lane_peaks.reduce_lanes, self.lane_peaks.reduce_jacobian
        self._layouts = {}  # per transcription (layout())
        self._rhs_cache = {}
        self._domain_cache = {}  # (id(ev), checks) -> (ev, domain test): made once, not at every segment
        self._tangents = None
        #: (name, lower, upper) of states or ODE outputs outside which a lane is stopped (the
        #: phase's validity checks; the Phase shares its list, so later checks apply too)
        self.domain_checks: list = []
        #: a fed initial time (s) for the evaluations in progress (fed_initial_time): a number, or one per
        #: lane; None: spec.initial_time. A phase after a link starts when the previous one ends.
        self.t_initial = None

    @property
    def time_dependent(self) -> bool:
        return bool(self.time_inputs)

    @contextlib.contextmanager
    def fed_initial_time(self, t_initial):
        """Evaluations inside see this phase initial time (a number, or one per lane), not spec's."""
        prev, self.t_initial = self.t_initial, t_initial
        try:
            yield
        finally:
            self.t_initial = prev

    def _nodes_t_initial(self, shape):
        """The fed initial time per node of evaluations laid out `shape` with the lanes last (None:
        not fed, or one number for every node)."""
        ti = self.t_initial
        if ti is None or np.ndim(ti) == 0:
            return None
        return np.broadcast_to(np.asarray(ti, dtype=float), shape).reshape(-1)

    def set_time(self, ev, t_phase, t_initial=None):
        """Feed the ODE's time inputs: t_phase (s since the phase's start, one value per node);
        'time' is the phase's initial time plus it: t_initial (per node) if given, else the fed one
        (fed_initial_time), else spec.initial_time."""
        t0 = t_initial if t_initial is not None else self.t_initial
        if t0 is None:
            t0 = float(getattr(self.spec, "initial_time", 0.0))
        for name, fac, off in self.time_inputs:
            t = t_phase + t0 if name == "time" and np.any(t0 != 0.0) else t_phase
            ev.set_input(name, t if (fac == 1.0 and off == 0.0) else (np.asarray(t) + off) * fac)

    def _rhs(self, nb):
        r = self._rhs_cache.get(nb)
        if r is None:
            ev = self.cache.get(nb)
            rhs = ev.kernel([s.name if s.in_ode else None for s in self.spec.states],
                            [c.name for c in self.spec.controls],
                            [s.rate_source for s in self.spec.states])
            if self.time_inputs:
                kernel, set_time = rhs, self.set_time

                def rhs(x, u, t, out):  # the stage times t are times since the phase's start
                    set_time(ev, t)
                    return kernel(x, u, t, out)
            fac = self.rate_factors()
            if fac is not None:
                unscaled = rhs

                def rhs(x, u, t, out):
                    k = unscaled(x, u, t, out)
                    k *= fac
                    return k
            r = (ev, rhs)
            self._rhs_cache[nb] = r
        return r

    def rate_factors(self):
        """(nx, 1) factors from each rate source's units times s to its state's units; None if all are 1."""
        f = np.array([getattr(s, "rate_factor", 1.0) for s in self.spec.states])
        return None if np.all(f == 1.0) else f[:, None]

    def _domain(self, ev):
        key = (id(ev), tuple(tuple(c) for c in self.domain_checks))  # checks added later make a new test
        hit = self._domain_cache.get(key)
        if hit is None or hit[0] is not ev:
            hit = self._domain_cache[key] = (ev, domain_test(self.spec, self.domain_checks, ev))
        return hit[1]

    def param_values(self, overrides: dict | None = None) -> dict:
        vals = {p.name: p.val for p in self.spec.params}
        if overrides:
            for k, v in overrides.items():
                if k in vals:
                    vals[k] = np.asarray(v, dtype=float)
        return vals

    def set_params(self, ev, pvals: dict, nb: int):
        for p in self.spec.params:
            v = np.asarray(pvals[p.name], dtype=float)
            if p.dynamic:
                v = np.broadcast_to(v.ravel() if v.size == nb else v.ravel()[:1], (nb,)).copy()
            ev.set_input(p.name, v)

    # ------------------------------------------------------------ propagate
    def controls_at_times(self, U):
        """U (nu, B, ..., nc) -> (at the stage times (m, ..., nu, B), at the path points (P, ..., nu, B)
        [, at the dense points (F, ..., nu, B) when a path constraint is enforced over intervals]).

        One slope pass and one Hermite evaluation for every segment given, with the
        lane axis last so each evaluation time is one contiguous block.
        """
        d = self.both_interp.slopes(U)
        order = (U.ndim - 1,) + tuple(range(2, U.ndim - 1)) + (0, 1)
        ut = np.ascontiguousarray(U.transpose(order))  # (nc, ..., nu, B)
        both = self.both_interp.evaluate_nodes_first(ut, None if d is None else d.transpose(order))
        return tuple(np.split(both, self._tau_split))

    def propagate(self, x0, U, dt, pvals, peaks=False, flown=False, t0=0.0):
        """x0 (nx, B), U (nu, B, nc), dt (B,) -> xf (nx, B), xpath (nx, P, B), upath (nu, P, B)
        [, with peaks=True the interval peaks (npeak, P - 1, B) of self.peaks]
        [, with flown=True the fraction of each lane's segment flown (B,), 1 unless stopped].
        t0: each lane's start time since the phase's start (s; read by a time-dependent ODE only)."""
        xf, xp, up, q, fr = self._propagate_samples(x0, U, dt, pvals, samples=peaks, t0=t0)
        res = (xf, xp, up)
        if peaks:
            res += (np.empty((0, self.npath - 1, x0.shape[1])) if q is None else self.lane_peaks.lane_peaks(q),)
        return res + (fr,) if flown else res

    def _propagate_samples(self, x0, U, dt, pvals, samples=True, t0=0.0):
        """propagate() with the peaks' raw knot data (list per peak of (2, K, B); None without peaks)
        and the fractions flown."""
        nb = x0.shape[1]
        ev, rhs = self._rhs(nb)
        self.set_params(ev, pvals, nb)
        controls = None
        if self.nu:
            with np.errstate(all="ignore"):
                controls = self.controls_at_times(U)
        return self._advance(ev, rhs, x0, dt, controls, pvals if (samples and self.npeak) else None, t0)

    def layout(self, transcription) -> LaneLayout:
        """The lane vectors' layout of this transcription (a MultipleShooting or SingleShooting)."""
        L = self._layouts.get(transcription.name)
        if L is None:
            L = self._layouts[transcription.name] = transcription.lane_layout(self)
        return L

    def _advance(self, ev, rhs, x0, dt, controls, pvals=None, t0=0.0):
        """One segment for every lane; the parameters are already in the ODE evaluator ev.

        controls: (at the stage times (m, nu, B), at the path points (P, nu, B)[, dense]), or None.
        Returns xf, xpath, upath, the interval peaks' knot data (None unless pvals is given) and
        the fraction of the segment each lane flew (module docstring).
        """
        # a candidate with non-finite inputs is flagged by the caller, not warned about here
        with np.errstate(all="ignore"):
            nb = x0.shape[1]
            if self.nu:
                ust, up = controls[0], controls[1]
                ust = np.ascontiguousarray(ust)
                upath = up.transpose(1, 0, 2)  # (nu, P, B)
            else:
                ust, upath = None, np.zeros((0, self.npath, nb))
            want = pvals is not None and self.npeak
            rates = np.empty((self.nx, self.plan.steps + 1, nb)) if want else None
            n_flown = np.empty(nb, dtype=int)
            xf, rec = propagate_fixed(rhs, x0, dt, self.plan, ust, t0=t0, rates=rates, flown=n_flown,
                                      domain=self._domain(ev))
            frac = n_flown / self.plan.steps
            # non-finite inputs are no trajectory at all: they stay non-finite (stopping would
            # freeze them at a finite start and hide the bad input)
            # (a segment of zero or negative duration is no trajectory either: propagated backwards
            # it would give finite, meaningless states)
            given = np.isfinite(dt) & (np.asarray(dt) > 0) & np.isfinite(x0).all(axis=0)
            if ust is not None:
                given &= np.isfinite(ust).all(axis=(0, 1))
            if not given.all():
                xf[:, ~given] = np.nan
                rec[..., ~given] = np.nan
                frac[~given] = np.nan
            if self.dense is None:
                return xf, rec, upath, None, frac
            xpath = rec[:, self.path_steps]
            q = None
            if want:
                ud = controls[2] if self.nu else np.zeros((self.dense.size, 0, nb))
                q = self._dense_samples(rec, rates, ud, dt, pvals, t0)
        return xf, xpath, upath, q, frac

    def node_params(self, pvals, nb, per_lane, lanes_fastest=True):
        """Parameters for nb lanes of per_lane nodes each: a dynamic parameter with one value per lane
        gets one per node, the lanes varying fastest (point-major nodes: tiled) or slowest (lane-major:
        repeated); any other value is left as it is (set_params broadcasts a single value)."""
        out = {}
        for p in self.spec.params:
            v = np.asarray(pvals[p.name], dtype=float)
            if p.dynamic and v.size == nb and nb > 1:
                v = np.tile(v.ravel(), per_lane) if lanes_fastest else np.repeat(v.ravel(), per_lane)
            out[p.name] = v
        return out

    def _tiled_params(self, pvals, nb, npts):
        """Parameters for npts points of nb lanes laid out point-major (node_params)."""
        return self.node_params(pvals, nb, npts)

    def _dense_samples(self, rec, rates, ud, dt, pvals, t0=0.0):
        """The peaks' knot data from the states rec and rates (nx, steps + 1, B) at every step end
        (the propagation's own) and the controls at the dense points ud (F, nu, B): per peak
        (2, K, B), values V and slopes S per knot spacing (see peaks.py)."""
        D = self.dense
        nb = rec.shape[2]
        h = np.asarray(dt, dtype=float) / D.steps
        xd = outputs = None
        if any(not pk.on_steps for pk in self.peaks):
            xd = D.states(rec, rates, dt)  # (nx, F, B)
        names = [pk.source[1] for pk in self.peaks if pk.source[0] == "output"]
        if names:
            nn = D.size * nb
            ev = evaluate_nodes(self, xd.reshape(self.nx, nn), ud.transpose(1, 0, 2).reshape(self.nu, nn),
                                self.node_params(pvals, nb, D.size),
                                (t0 + D.tau[:, None] * np.asarray(dt, dtype=float)[None, :]).reshape(nn)
                                if self.time_inputs else None, self._nodes_t_initial((D.size, nb)))
            outputs = node_outputs(ev, names, (D.size, nb))
        res = []
        for pk in self.peaks:
            kind, ref = pk.source
            if kind == "state":
                res.append(np.stack([rec[ref], rates[ref] * h]))
                continue
            v = ud[:, ref] if kind == "control" else outputs[ref]
            res.append(np.stack([v, sample_slopes(v, 0)]))
        return res

    def propagate_chain(self, xinit, U, DT, pvals, peaks=False, flown=False):
        """Single shooting through the phase's segments.

        xinit (nx, B); U (nu, B, nseg, nc); DT (B, nseg).
        Returns X0, XF (nseg, nx, B); XP (nseg, nx, P, B); UP (nseg, nu, P, B)
        [, with peaks=True PK (nseg, npeak, P - 1, B)]
        [, with flown=True the fraction of each segment flown FR (nseg, B)].
        """
        X0, XF, XP, UP, Q, FR = self._chain(xinit, U, DT, pvals, peaks and self.npeak > 0)
        res = (X0, XF, XP, UP)
        if peaks:
            PK = np.empty((self.nseg, self.npeak, self.npath - 1, xinit.shape[1]))
            if Q is not None:
                for i in range(self.nseg):
                    PK[i] = self.lane_peaks.lane_peaks([q[i] for q in Q])
            res += (PK,)
        return res + (FR,) if flown else res

    def _chain(self, xinit, U, DT, pvals, samples):
        """propagate_chain's work; with samples, also the peaks' knot data Q (per peak (nseg, 2, K, B));
        and the fractions flown FR (nseg, B)."""
        nb = xinit.shape[1]
        ev, rhs = self._rhs(nb)
        # the same for every segment of the chain; the dense samples' evaluators have other widths
        self.set_params(ev, pvals, nb)
        X0 = np.empty((self.nseg, self.nx, nb))
        XF = np.empty_like(X0)
        XP = np.empty((self.nseg, self.nx, self.npath, nb))
        UP = np.empty((self.nseg, self.nu, self.npath, nb))
        FR = np.empty((self.nseg, nb))
        Q = [np.empty((self.nseg, 2, K, nb)) for K in self.lane_peaks.raw_sizes()] if samples else None
        ctl = None
        if self.nu:
            with np.errstate(all="ignore"):
                ctl = self.controls_at_times(U)  # each (n_eval, nseg, nu, B)
        x = xinit
        t0 = np.zeros(nb)
        for i in range(self.nseg):
            X0[i] = x
            c = tuple(a[:, i] for a in ctl) if self.nu else None
            XF[i], XP[i], UP[i], q, FR[i] = self._advance(ev, rhs, x, DT[:, i], c, pvals if samples else None,
                                                          t0.copy())
            t0 = t0 + DT[:, i]
            if samples:
                for a, b in zip(Q, q):
                    a[i] = b
            x = XF[i]
        return X0, XF, XP, UP, Q, FR

    # ------------------------------------------------------------ path ODE
    def path_outputs(self, XP, UP, pvals, names, DT=None):
        """Evaluate ODE outputs at path points. XP (nseg, nx, P, B) -> {name: (B, nseg*P)}; DT (B, nseg)
        the durations (the path times of a time-dependent ODE)."""
        nb = XP.shape[3]
        return node_outputs(self.path_evaluation(XP, UP, pvals, DT), names, (nb, -1))

    def path_evaluation(self, XP, UP, pvals, DT=None):
        """path_outputs' evaluation: the evaluator, its outputs holding every ODE output at the path
        points, candidate-major, then segment, then point."""
        nseg, nx, P, nb = XP.shape
        nn = nb * nseg * P
        pv = self.node_params(pvals, nb, nseg * P, lanes_fastest=False)
        t = ti = None
        if self.time_inputs:
            if DT is None:
                raise InputError("path_outputs of a time-dependent ODE needs the segment durations",
                                 key="DT")
            DT = np.asarray(DT, dtype=float).reshape(nb, nseg)
            start = np.cumsum(DT, axis=1) - DT
            ti = self._nodes_t_initial((nseg, P, nb))  # lanes last, then candidate-major like the nodes
            t = (start[:, :, None] + self.path_tau[None, None, :] * DT[:, :, None]).reshape(nn)
            ti = None if ti is None else ti.reshape(nseg, P, nb).transpose(2, 0, 1).reshape(nn)
        # node order: candidate-major, then segment, then point (the Phase ODE's order per candidate)
        return evaluate_nodes(self, XP.transpose(1, 3, 0, 2).reshape(nx, nn),
                              UP.transpose(1, 3, 0, 2).reshape(UP.shape[1], nn), pv, t, ti)
