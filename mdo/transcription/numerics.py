"""Numpy-level propagation of one phase: the shared engine of both transcription modes.

Layouts: states (nx, B); control nodes (nu, B, nc); durations (B,). A "lane" is
one independent trajectory of the batch: a segment, a candidate, or a
perturbed copy of either.

The model's domain. Every segment is propagated with lanes stopped at the edge of the domain
(mdo.propagation.rk.propagate_fixed): a lane whose Runge-Kutta step ends where its rates are
not finite, or where a state or ODE output named in `domain_checks` (the phase's validity
checks: name, lower, upper) is out of its range, keeps the start of that step, its last state
inside the domain, with zero rates, to the end of the segment. So every value computed from finite inputs is finite -- a random
candidate in the bounds gives finite segment end states, path points and defects -- and the
stop shows up where it belongs: in the constraints (the stop state is far from where the
segment should have gone) and in the fraction of the segment flown (1 for a lane never
stopped), which the propagation returns with the states. The next segment starts from its
own initial state (in single shooting, the previous segment's end state, so from the stop).
"""
from __future__ import annotations

import contextlib
import logging

import numpy as np
from openmdao.utils.units import unit_conversion

from mdo.errors import InputError
from mdo.propagation.fast_ode import FastODECache
from mdo.propagation.rk import FixedStepPlan, propagate_fixed
from mdo.transcription.controls import Interpolant, cgl_nodes
from mdo.transcription.layout import LaneLayout
from mdo.transcription.ode_nodes import evaluate_nodes, node_outputs
from mdo.transcription.peaks import DenseGrid, peak, peak_jacobian, peak_specs, sample_slopes
from mdo.transcription.spec import PhaseSpec

_log = logging.getLogger(__name__)


def _rate_units(meta):
    for tag in meta["tags"]:
        if tag.startswith("dymos.state_units:"):
            return tag.split(":", 1)[1]
    u = meta["units"]
    if u is None:
        return None
    from openmdao.utils.units import simplify_unit
    return simplify_unit(f"({u})*s")


#: ODE inputs that receive the time (dymos's names)
TIME_INPUTS = ("time", "time_phase")
#: key of the derivatives w.r.t. each lane's start time in the Jp dict of ms_jacobian (time-dependent ODEs)
T0_KEY = "@t0"


# A step below this fraction of |value| loses the difference to rounding (about eps/fraction
# relative): it keeps the step sound for a variable whose ref is far below its magnitude.
_FD_MIN_REL = 1e-3


#: One-sided differences that disagree by more than this (relative to the larger) mark a kink:
#: a smooth function's differ by O(h) ~ 1e-6, pchip's kink in a node at a bound by percents.
_KINK_REL = 1e-3


def fd_steps(rel, value, ref):
    """Central-difference steps: rel times the variable's natural scale, its ref.

    Scaling by |value| instead is wrong for variables that sit far from zero on a
    scale much finer than their magnitude: the orbit radius is 6.4e6 m while the
    trajectory varies it by ~1e4 m (its ref), so a relative step of 1e-5 was 64 m
    and left O(h^2) truncation errors of ~1e-4 in the derivatives wrt r. The
    floor _FD_MIN_REL * |value| bounds the rounding error when a ref is tiny.
    Parameters keep steps relative to max(|value|, 1): most are not design
    variables and have no declared scale, and their values are their scale.
    """
    return rel * np.maximum(ref, _FD_MIN_REL * np.abs(value))


def _convert(item, kind, given, units, values, scales):
    """item's `values` (affine) and `scales` (factor only) from the units `given` to `units`; then
    item.given_units = None, so a second conversion (a rebuilt PhaseNumerics) does nothing."""
    if given is None:
        return
    try:
        fac, off = unit_conversion(given, units)
    except (KeyError, ValueError, TypeError, AttributeError):
        raise InputError(f"{kind} {item.name!r}: units {given!r} cannot be converted to its units {units!r}",
                         key=f"{kind.replace(' ', '_')}s.{item.name}.units") from None
    for a in values:
        v = getattr(item, a)
        if v is not None:
            setattr(item, a, (np.asarray(v, dtype=float) + off) * fac if np.ndim(v) else (float(v) + off) * fac)
    for a in scales:
        v = getattr(item, a)
        if v is not None:
            setattr(item, a, v * abs(fac))
    item.given_units = None


class PhaseNumerics:
    def __init__(self, spec: PhaseSpec, cache: FastODECache | None = None):
        self.spec = spec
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
        self._validate()
        self.peaks = peak_specs(spec, self.cache.get(2).output_meta) if self.dense is not None else []
        self.npeak = len(self.peaks)
        #: the lane vectors z and y of each mode (layout.py): False multiple, True single shooting
        self.layouts = {single: LaneLayout(spec, self.nseg, npp, self.nc, self.peaks, single, self._raw_sizes())
                        for single in (False, True)}
        self._rhs_cache = {}
        self._tangents = None
        #: (name, lower, upper) of states or ODE outputs outside which a lane is stopped (the
        #: phase's validity checks; the Phase shares its list, so later checks apply too)
        self.domain_checks: list = []
        #: a fed initial time (s) for the evaluations in progress (fed_initial_time): a number, or one per
        #: lane; None: spec.initial_time. A phase after a link starts when the previous one ends.
        self.t_initial = None

    # ------------------------------------------------------------ set-up
    def _validate(self):
        spec = self.spec
        ev2 = self.cache.get(2)
        ev3 = self.cache.get(3)
        ins, outs = ev2.input_meta, ev2.output_meta
        rates = ev2.state_rate_sources()
        if not spec.states:
            raise InputError("a phase needs at least one state", key="states")
        for s in spec.states:
            # A state the ODE does not read (x, y of the brachistochrone) is fine
            # as long as something gives its rate.
            if s.name not in ins and s.rate_source is None and s.name not in rates:
                raise InputError(f"state {s.name!r} is neither an input of {spec.ode_class.__name__} "
                                 f"nor has a rate source; its inputs are {sorted(ins)} and its outputs "
                                 f"{sorted(outs)}", key=f"states.{s.name}")
            if s.rate_source is None:
                if s.name not in rates:
                    raise InputError(f"state {s.name!r} has no rate source: give rate_source= or tag "
                                     f"an output 'dymos.state_rate_source:{s.name}'; outputs are "
                                     f"{sorted(outs)}", key=f"states.{s.name}")
                s.rate_source = rates[s.name]
            elif s.rate_source not in outs:
                raise InputError(f"rate source {s.rate_source!r} of state {s.name!r} is not an output "
                                 f"of {spec.ode_class.__name__}; outputs are {sorted(outs)}",
                                 key=f"states.{s.name}.rate_source")
            s.units = ins[s.name]["units"] if s.name in ins else _rate_units(outs[s.rate_source])
            s.in_ode = s.name in ins
            # the rate source's units times s need not be the state's (the ODE input's): dymos's
            # MinTimeClimbODE reads h in ft and gives h_dot in m/s. The rate is scaled to the state's.
            s.rate_factor = 1.0
            ru = _rate_units(outs[s.rate_source])
            if s.in_ode and ru is not None and s.units is not None and ru != s.units:
                s.rate_factor = float(unit_conversion(ru, s.units)[0])
        for c in spec.controls:
            if c.name not in ins:
                raise InputError(f"control {c.name!r} is not an input of {spec.ode_class.__name__}; "
                                 f"its inputs are {sorted(ins)}", key=f"controls.{c.name}")
            c.units = ins[c.name]["units"]
        for p in spec.params:
            if p.name not in ins:
                raise InputError(f"parameter {p.name!r} is not an input of {spec.ode_class.__name__}; "
                                 f"its inputs are {sorted(ins)}", key=f"parameters.{p.name}")
            sh2, sh3 = ins[p.name]["shape"], ev3.input_meta[p.name]["shape"]
            p.dynamic = sh2[0] == 2 and sh3[0] == 3
            p.shape = (1,) if p.dynamic else tuple(sh2)
            p.val = np.broadcast_to(np.asarray(p.val, dtype=float), p.shape).copy()
            if p.units is None:
                p.units = ins[p.name]["units"]
        # a time-dependent ODE: 'time' (the phase's initial time plus the time since its start) and
        # 'time_phase' (the time since the phase's start), as dymos names them, fed where declared
        self.time_inputs = []
        for name in TIME_INPUTS:
            if name in ins and name not in spec.control_names and name not in spec.param_names \
                    and name not in spec.state_names:
                fac, off = (1.0, 0.0)
                units = ins[name]["units"]
                if units is not None and units != "s":
                    fac, off = unit_conversion("s", units)
                self.time_inputs.append((name, fac, off))
        known = set(spec.state_names) | set(spec.control_names) | set(outs)
        for pc in spec.path_constraints + spec.boundary_constraints:
            if pc.name not in known:
                raise InputError(f"constraint on {pc.name!r}: not a state, control or ODE output; "
                                 f"choose from {sorted(known)}", key=f"constraints.{pc.name}")
        self._convert_given_units(outs)
        for s in spec.states:
            ev2.output_slot(s.rate_source)
        if spec.duration_lower is not None and spec.duration_lower <= 0:
            raise InputError(f"segment duration lower bound must be positive, got {spec.duration_lower}",
                             key="duration.lower")
        if (spec.duration_lower is not None and spec.duration_upper is not None
                and spec.duration_lower > spec.duration_upper):
            raise InputError(f"segment duration bounds are inconsistent: lower {spec.duration_lower} "
                             f"> upper {spec.duration_upper}", key="duration")

    def _convert_given_units(self, outs):
        """Numbers given in other units (add_state(..., units=...), add_control, the constraints') to
        the variables' own units, once; and the indices of path constraints checked."""
        spec = self.spec
        units = {s.name: s.units for s in spec.states}
        units.update({c.name: c.units for c in spec.controls})
        for s in spec.states:
            _convert(s, "state", s.given_units, s.units, ("lower", "upper", "final_value"), ("ref", "defect_ref"))
        for c in spec.controls:
            _convert(c, "control", c.given_units, c.units, ("lower", "upper", "val"), ("ref",))
        for kind, cons in (("path constraint", spec.path_constraints),
                           ("boundary constraint", spec.boundary_constraints)):
            for pc in cons:
                u = units[pc.name] if pc.name in units else outs[pc.name]["units"]
                _convert(pc, kind, pc.given_units, u, ("lower", "upper", "equals"), ("ref",))
        for pc in spec.path_constraints:
            shape = outs[pc.name]["shape"] if pc.name in outs and pc.name not in units else (2,)
            k = int(np.prod(shape[1:]))
            pc.node_size = k
            if pc.indices is not None and (max(pc.indices) >= k or (pc.enforce == "intervals" and k > 1)):
                raise InputError(f"path constraint {pc.name!r}: indices {pc.indices} "
                                 + (f"with enforce='intervals' (one value per node only)" if k > 1 else
                                    f"out of range: it has {k} value{'s' if k > 1 else ''} per node"),
                                 key=f"path_constraints.{pc.name}.indices")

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
        """domain(x) -> (B,) bool, lanes outside the domain_checks at the stage just evaluated by
        ev (whose outputs still hold that stage's values); None without checks."""
        rows = {s.name: i for i, s in enumerate(self.spec.states)}
        checks = []
        for name, lo, hi in self.domain_checks:
            if name in rows:
                checks.append((rows[name], None, lo, hi))
            elif name in ev.output_meta:
                checks.append((None, ev.output_slot(name), lo, hi))
            else:
                raise InputError(f"validity check on {name!r}: not a state or ODE output; choose from "
                                 f"{sorted(set(rows) | set(ev.output_meta))}", key=f"validity.{name}")
        if not checks:
            return None

        def domain(x):
            bad = None
            for row, slot, lo, hi in checks:
                v = x[row] if slot is None else slot[0][slot[1]]
                for b in ((v < lo) if lo is not None else None, (v > hi) if hi is not None else None):
                    if b is not None:
                        bad = b if bad is None else bad | b
            return bad
        return domain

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
            res += (np.empty((0, self.npath - 1, x0.shape[1])) if q is None else self._lane_peaks(q),)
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

    def layout(self, single=False) -> LaneLayout:
        """The lane vectors' layout of multiple (single=False) or single shooting."""
        return self.layouts[single]

    def _raw_base(self, single):
        """Lane outputs before the peaks' blocks: states, path states and controls, fraction flown."""
        return self.layouts[single].raw_base

    def _raw_sizes(self):
        """Per peak, the knots K of its interpolant: its lane block holds V (K) and S (K)."""
        return [self.dense.knots(pk.on_steps) for pk in self.peaks]

    def _raw_blocks(self, Y, single, extra=()):
        """Per peak: (V, S) views of lane outputs Y (L, ny_raw, *extra) as (L, [nseg,] K, *extra)."""
        off = self._raw_base(single)
        L = Y.shape[0]
        out = []
        for K in self._raw_sizes():
            n = 2 * K * (self.nseg if single else 1)
            blk = Y[:, off:off + n].reshape((L,) + ((self.nseg,) if single else ()) + (2, K) + tuple(extra))
            ax = -2 - len(extra)  # the (V, S) axis
            out.append((np.take(blk, 0, axis=ax), np.take(blk, 1, axis=ax)))
            off += n
        return out

    def reduce_lanes(self, Y, single=False):
        """Lane outputs with the peaks' raw knot data (L, ny_raw) -> with the interval peaks (L, ny)."""
        if not self.npeak:
            return Y
        parts = [Y[:, :self._raw_base(single)]]
        for pk, (V, S) in zip(self.peaks, self._raw_blocks(Y, single)):
            parts.append(peak(V, S, self.dense.windows(pk.on_steps), pk.kind)[0].reshape(Y.shape[0], -1))
        return np.concatenate(parts, axis=1)

    def reduce_jacobian(self, Y, J, single=False):
        """Y (L, ny_raw), J = dY/dz (L, ny_raw, nz) -> d(reduce_lanes(Y))/dz (L, ny, nz)."""
        if not self.npeak:
            return J
        L, nz = Y.shape[0], J.shape[-1]
        parts = [J[:, :self._raw_base(single)]]
        for pk, (V, S), (dV, dS) in zip(self.peaks, self._raw_blocks(Y, single),
                                        self._raw_blocks(J, single, (nz,))):
            d = peak_jacobian(V, S, dV, dS, self.dense.windows(pk.on_steps), pk.kind)
            parts.append(d.reshape(L, -1, nz))
        return np.concatenate(parts, axis=1)

    def _lane_peaks(self, q):
        """Raw knot data q (list per peak of (2, K, B)) -> peaks (npeak, P - 1, B)."""
        out = np.empty((self.npeak, self.npath - 1, q[0].shape[-1] if q else 0))
        for k, (pk, a) in enumerate(zip(self.peaks, q)):
            out[k] = peak(a[0].T, a[1].T, self.dense.windows(pk.on_steps), pk.kind)[0].T
        return out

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
                    PK[i] = self._lane_peaks([q[i] for q in Q])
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
        Q = [np.empty((self.nseg, 2, K, nb)) for K in self._raw_sizes()] if samples else None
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

    # ------------------------------------------------------------ multiple shooting
    def ms_layout(self):
        """Per-segment input vector z = [x0, U (u-major, node), dt]; output y = [xf, xpath, upath,
        fraction flown, peaks]."""
        L = self.layouts[False]
        return L.nz, L.ny  # with the peaks reduced

    def ms_eval_lanes(self, Z, pvals, raw=False, t0=0.0):
        """Z (B, nz) per-lane segment inputs -> Y (B, ny); raw=True keeps the dense samples of the
        interval peaks in place of the peaks (reduce_lanes turns them into the peaks); t0 as in
        propagate."""
        L = self.layouts[False]
        zg, yg = L.zgroup, L.ygroup
        nb = Z.shape[0]
        x0 = np.ascontiguousarray(Z[:, zg["states"]].T)
        U = Z[:, zg["controls"]].reshape(nb, self.nu, self.nc).transpose(1, 0, 2)
        dt = Z[:, zg["durations"]][:, 0].copy()
        xf, xp, up, q, fr = self._propagate_samples(x0, U, dt, pvals, t0=t0)
        Y = np.empty((nb, L.ny_raw))
        Y[:, yg["xf"]] = xf.T
        Y[:, yg["xpath"]] = xp.transpose(2, 0, 1).reshape(nb, -1)
        Y[:, yg["upath"]] = up.transpose(2, 0, 1).reshape(nb, -1)
        Y[:, yg["flown"]] = fr[:, None]
        if q:
            Y[:, L.raw_base:] = np.concatenate([a.transpose(2, 0, 1).reshape(nb, -1) for a in q], axis=1)  # (B, 2, K) per peak
        return Y if raw else self.reduce_lanes(Y)

    def ms_z(self, X0, U, DT):
        """X0 (nseg, nx), U (nseg, nu, nc), DT (nseg,) -> z (nseg, nz)."""
        zg = self.layouts[False].zgroup
        z = np.empty((self.nseg, self.layouts[False].nz))
        z[:, zg["states"]] = X0
        z[:, zg["controls"]] = np.reshape(U, (self.nseg, -1))
        z[:, zg["durations"]] = np.reshape(DT, (self.nseg, 1))
        return z

    def ms_scale(self):
        return self.layouts[False].z_scale(self.spec)

    def _control_sides(self, z, h, single=False):
        """+1 / -1 where a control node sits within a step of its lower / upper bound (0 elsewhere).

        pchip's slopes switch rule where two secants change sign, so the interpolant is not
        differentiable in a node that rests on a bound next to a flat neighbour: a central
        difference there averages the two one-sided slopes (3-6 % off in the ascent), while the
        optimiser can only move the node inwards. Those nodes get the one-sided difference into
        the bounds. z, h: (..., nz) laid out as layout(single).
        """
        side = np.zeros(z.shape)
        if self.spec.control_interp != "pchip":
            return side
        for c in self.spec.controls:
            idx = self.layouts[single].z[f"controls:{c.name}"][0]
            cols = slice(idx[0], idx[-1] + 1)  # a view: the sides are written through it
            zc, hc = z[..., cols], h[..., cols]
            sc = side[..., cols]
            if c.lower is not None:
                sc[zc - hc <= c.lower] = 1.0
            if c.upper is not None:
                sc[zc + hc >= c.upper] = -1.0
        return side

    @staticmethod
    def _differences(y0, yp, ym, h, side, fill_failed=True):
        """Central differences; one-sided into the bounds (side +1: forward, -1: backward) where
        the two one-sided differences disagree, that is at a kink. Where they agree the function
        is smooth there and the central difference is the more accurate.
        With fill_failed, a perturbed copy that failed (non-finite) gives the one-sided difference
        with the other copy, and a column whose two copies both failed is zero, so that one failed
        copy never ends a solve at an accepted point; without, such columns stay non-finite (for a
        caller that has a better fallback: the exact sensitivities).
        y0 (..., ny); yp, ym (..., nz, ny); h, side (..., nz)."""
        h = h[..., None]
        with np.errstate(invalid="ignore"):
            central = (yp - ym) / (2.0 * h)
        bad_p = ~np.isfinite(yp).all(axis=-1)[..., None]
        bad_m = ~np.isfinite(ym).all(axis=-1)[..., None]
        failed = fill_failed and (bad_p.any() or bad_m.any())
        if not side.any() and not failed:
            return central
        with np.errstate(invalid="ignore"):
            fwd = (yp - y0[..., None, :]) / h
            bwd = (y0[..., None, :] - ym) / h
            size = np.maximum(np.abs(fwd).max(axis=-1), np.abs(bwd).max(axis=-1))
            kink = np.abs(fwd - bwd).max(axis=-1) > _KINK_REL * size
        s = np.where(kink, side, 0.0)[..., None]
        out = np.where(s > 0, fwd, np.where(s < 0, bwd, central))
        if failed:
            out = np.where(bad_p, np.where(bad_m, 0.0, bwd), np.where(bad_m, fwd, out))
        return out

    def ms_jacobian(self, z, pvals, param_derivs=(), t0=None, fill_failed=True):
        """Central differences of every segment, all perturbed copies in one batch (failed copies as
        `_differences` says).

        Returns y (nseg, ny), J (nseg, ny, nz) and, per parameter name in
        param_derivs, Jp (nseg, ny, size). t0 (nseg,): each segment's start time since the
        phase's start; for a time-dependent ODE, Jp[T0_KEY] (nseg, ny, 1) is the derivative
        w.r.t. it (the component chains it into the earlier segments' durations).
        """
        nseg, nz = z.shape
        h = fd_steps(self.spec.fd_step, z, self.ms_scale()[None, :])
        eye = np.eye(nz)
        # lanes: [nominal] + [seg, col, +/-] (+ [seg, start time +/-])
        pert = np.stack([eye, -eye], axis=1)[None] * h[:, :, None, None]  # (nseg, nz, 2, nz)
        Zp = (z[:, None, None, :] + pert).reshape(-1, nz)
        Zall = np.concatenate([z, Zp], axis=0)
        timed = self.time_dependent
        t0 = np.zeros(nseg) if t0 is None else np.asarray(t0, dtype=float)
        T0 = 0.0
        if timed:
            ht = self.spec.fd_step * self.spec.duration_ref
            Zall = np.concatenate([Zall, z, z], axis=0)
            T0 = np.concatenate([t0, np.repeat(t0, 2 * nz), t0 + ht, t0 - ht])
        Y = self.ms_eval_lanes(Zall, pvals, raw=True, t0=T0)
        y0 = Y[:nseg]
        Yp = Y[nseg:nseg + nseg * nz * 2].reshape(nseg, nz, 2, -1)
        side = self._control_sides(z, h)
        J = self._differences(y0, Yp[:, :, 0], Yp[:, :, 1], h, side, fill_failed).transpose(0, 2, 1)
        Jp = self._param_jacobian(lambda pv: self.ms_eval_lanes(z, pv, raw=True, t0=t0), pvals, param_derivs)
        if timed:
            Yt = Y[nseg + nseg * nz * 2:]
            Jp[T0_KEY] = ((Yt[:nseg] - Yt[nseg:]) / (2 * ht))[:, :, None]
        Jp = {k: self.reduce_jacobian(y0, v) for k, v in Jp.items()}
        return self.reduce_lanes(y0), self.reduce_jacobian(y0, J), Jp

    def ms_jacobian_exact(self, z, pvals, param_derivs=(), t0=None):
        """ms_jacobian by forward sensitivities of the RK map with the ODE's own partials
        (mdo.transcription.exact): the derivative of exactly what ms_eval_lanes computes."""
        return self.exact_tangents().jacobian(z, pvals, param_derivs, t0)

    def exact_tangents(self):
        if self._tangents is None:
            from mdo.transcription.exact import SegmentTangents
            self._tangents = SegmentTangents(self)
        return self._tangents

    def _param_jacobian(self, evaluate, pvals, param_derivs):
        """Central differences w.r.t. each named parameter, one element at a time.

        Parameters have no declared scale, so the step is relative to max(|value|, 1).
        Returns {name: array (..., size)}, the trailing axis over the parameter's elements.
        """
        Jp = {}
        for name in param_derivs:
            base = np.asarray(pvals[name], dtype=float).ravel()
            cols = []
            for k in range(base.size):
                hk = self.spec.fd_step * max(abs(base[k]), 1.0)
                outs = []
                for sgn in (1.0, -1.0):
                    b = base.copy()
                    b[k] += sgn * hk
                    outs.append(evaluate({**pvals, name: b.reshape(np.shape(pvals[name]))}))
                cols.append((outs[0] - outs[1]) / (2 * hk))
            Jp[name] = np.stack(cols, axis=-1)
        return Jp

    # ------------------------------------------------------------ single shooting
    def ss_layout(self):
        L = self.layouts[True]
        return L.nz, L.ny  # with the peaks reduced

    def ss_eval_lanes(self, Z, pvals, raw=False):
        """Z (B, nz) = [xinit, U (u, seg, node), DT] -> Y (B, ny) = [X0, XF, XP, UP, FR, PK] (var, seg, ...;
        FR the fraction of each segment flown); raw as in ms_eval_lanes."""
        L = self.layouts[True]
        zg, yg = L.zgroup, L.ygroup
        nb = Z.shape[0]
        xinit = np.ascontiguousarray(Z[:, zg["states"]].T)
        U = Z[:, zg["controls"]].reshape(nb, self.nu, self.nseg, self.nc).transpose(1, 0, 2, 3)
        DT = Z[:, zg["durations"]]
        X0, XF, XP, UP, Q, FR = self._chain(xinit, U, DT, pvals, self.npeak > 0)
        Y = np.empty((nb, L.ny_raw))
        Y[:, yg["x0"]] = X0.transpose(2, 1, 0).reshape(nb, -1)
        Y[:, yg["xf"]] = XF.transpose(2, 1, 0).reshape(nb, -1)
        Y[:, yg["xpath"]] = XP.transpose(3, 1, 0, 2).reshape(nb, -1)
        Y[:, yg["upath"]] = UP.transpose(3, 1, 0, 2).reshape(nb, -1)
        Y[:, yg["flown"]] = FR.T
        if Q:
            Y[:, L.raw_base:] = np.concatenate([a.transpose(3, 0, 1, 2).reshape(nb, -1) for a in Q],
                                               axis=1)  # (B, seg, 2, K) per peak
        return Y if raw else self.reduce_lanes(Y, single=True)

    def ss_scale(self):
        return self.layouts[True].z_scale(self.spec)

    def ss_jacobian(self, z, pvals, param_derivs=()):
        nz = z.size
        h = fd_steps(self.spec.fd_step, z, self.ss_scale())
        eye = np.eye(nz) * h[:, None]
        Zall = np.concatenate([z[None, :], z[None, :] + eye, z[None, :] - eye], axis=0)
        Y = self.ss_eval_lanes(Zall, pvals, raw=True)
        y0 = Y[:1]
        side = self._control_sides(z, h, single=True)
        J = self._differences(y0[0], Y[1:nz + 1], Y[nz + 1:], h, side).T
        Jp = self._param_jacobian(lambda pv: self.ss_eval_lanes(z[None, :], pv, raw=True)[0], pvals,
                                  param_derivs)
        Jp = {k: self.reduce_jacobian(y0, v[None], single=True)[0] for k, v in Jp.items()}
        return self.reduce_lanes(y0, single=True)[0], self.reduce_jacobian(y0, J[None], single=True)[0], Jp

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
