"""OpenMDAO components of a phase: propagation (partials of exact block sparsity, by forward
sensitivities of the RK map or batched finite differences) and continuity (defects, control
continuity)."""
from __future__ import annotations

import numpy as np
import openmdao.api as om

from mdo.transcription.formulas import control_jumps, path_times, state_defects, unflown_time
from mdo.transcription.numerics import T0_KEY, PhaseNumerics
from mdo.transcription.transcriptions.base import Transcription
from mdo.transcription.validity import impossible_parameters

class PropagationComp(om.ExplicitComponent):
    """Propagates a phase's segments with the fixed-step RK, as its transcription lays them out in
    lanes (mdo.transcription.transcriptions): in multiple shooting every segment starts from its own
    input state (states:<s>); in single shooting segments chain from initial_states:<s> and the
    segment start states are outputs.

    A lane that leaves the model's domain is stopped there (mdo.transcription.validity): the
    outputs stay finite, and `t_unflown` (s, per segment) is the part of each segment's duration
    not flown, 0 for a segment flown to its end: (1 - fraction flown) * duration. The fraction
    flown counts whole RK steps, piecewise constant in the inputs, so the partials are those of
    the duration alone. It grades stopped candidates in single shooting (the Phase constrains it
    there) and is reported in multiple shooting.
    """

    def initialize(self):
        self.options.declare("numerics", types=PhaseNumerics, recordable=False)
        self.options.declare("transcription", types=Transcription, recordable=False)
        self.options.declare("fd_in_compute", types=bool, default=False,
                             desc="propagate the perturbed copies together with the nominal lanes in "
                                  "compute and keep the Jacobian for compute_partials: one batch instead "
                                  "of two per gradient point (the batch cost hardly grows with its "
                                  "width), but every line-search evaluation pays for the wide batch")
        self.options.declare("t_initial_input", types=bool, default=False,
                             desc="the phase's initial time is an input (t_initial, s) fed to the ODE's 'time': "
                                  "a free initial time, or a phase that starts when the previous one ends")
        self.options.declare("derivatives", values=("fd", "exact"), default="fd",
                             desc="partials of the propagation: 'exact', forward sensitivities of the RK "
                                  "map with the ODE's own partials (chained through the segments in single "
                                  "shooting), or 'fd', batched central differences")

    def setup(self):
        N: PhaseNumerics = self.options["numerics"]
        tr: Transcription = self.options["transcription"]
        self._cache = None
        spec = N.spec
        nseg, P, nc = N.nseg, N.npath, N.nc
        tr.add_state_variables(self, spec, nseg)
        for s in spec.states:
            self.add_output(f"x_final:{s.name}", shape=(nseg,), units=s.units, ref=s.ref)
            self.add_output(f"path:states:{s.name}", shape=(nseg * P,), units=s.units, ref=s.ref)
        for c in spec.controls:
            self.add_input(f"controls:{c.name}", val=c.val, shape=(nseg, nc), units=c.units)
            self.add_output(f"path:controls:{c.name}", shape=(nseg * P,), units=c.units)
        for pk in N.peaks:
            # smooth max/min over each interval between path points (peaks.py)
            self.add_output(pk.output, shape=(nseg * (P - 1),), units=pk.units)
        self.add_input("t_duration", val=1.0, shape=(nseg,), units="s")
        self._ti = self.options["t_initial_input"]
        if self._ti:
            self.add_input("t_initial", val=spec.initial_time, shape=(1,), units="s")
        for p in spec.params:
            self.add_input(f"parameters:{p.name}", val=p.val, shape=p.shape, units=p.units)
        self.add_output("path:time", shape=(nseg * P,), units="s",
                        desc="the phase's initial time plus the time since its start")
        self.add_output("path:time_phase", shape=(nseg * P,), units="s", desc="time since the phase's start")
        self.add_output("t_unflown", shape=(nseg,), units="s", ref=spec.duration_ref,
                        desc="time of each segment not flown: the propagation left the model's domain")
        self._derivs = [p.name for p in spec.params if getattr(p, "derivs", False)]
        self._exact = tr.check_derivatives(N, self.options["derivatives"], self._derivs)
        self._declare()

    def _declare(self):
        N = self.options["numerics"]
        tr = self.options["transcription"]
        spec = N.spec
        nseg, P = N.nseg, N.npath
        L = tr.layout(N)  # the lane vectors' blocks, named by this component's variables
        outs, ins = L.y, L.z
        self._flown = L.flown
        self._outs, self._ins = outs, ins
        self._pairs = []
        self._timed = tr.timed_chain(N)
        self._tri = {}  # outputs whose partials w.r.t. the durations chain through the start times
        for o, (yo, dep_state) in outs.items():
            for w, (zw, is_state_like) in ins.items():
                if not dep_state and is_state_like:
                    continue  # interpolated controls depend on control nodes only
                tr.declare_block(self, o, w, yo, zw.size)
                self._pairs.append((o, w, yo, zw))
            for pname in self._derivs:
                p = next(q for q in spec.params if q.name == pname)
                tr.declare_block(self, o, f"parameters:{pname}", yo, int(np.prod(p.shape)), shared_cols=True)
        # path time = start of the segment within the phase + tau * duration: exact and constant
        tau = N.path_tau
        rows, cols, vals = [], [], []
        for i in range(nseg):
            for k in range(P):
                for j in range(i + 1):
                    rows.append(i * P + k)
                    cols.append(j)
                    vals.append(1.0 if j < i else tau[k])
        self.declare_partials("path:time", "t_duration", rows=rows, cols=cols, val=vals)
        self.declare_partials("path:time_phase", "t_duration", rows=rows, cols=cols, val=vals)
        self.declare_partials("t_unflown", "t_duration", rows=np.arange(nseg), cols=np.arange(nseg))
        if self._ti:
            # through the ODE's 'time' (central differences, differences.fd_steps' scale: the durations' ref)
            for o, (yo, dep_state) in outs.items():
                if dep_state:
                    tr.declare_block(self, o, "t_initial", yo, 1, shared_cols=True)
            self.declare_partials("path:time", "t_initial", val=1.0)

    # -------------------------------------------------------------- helpers
    def _pvals(self, inputs):
        N = self.options["numerics"]
        return {p.name: np.array(inputs[f"parameters:{p.name}"]) for p in N.spec.params}

    def _z(self, inputs):
        return self.options["transcription"].layout(self.options["numerics"]).pack(inputs)

    @staticmethod
    def _starts(inputs):
        """Each segment's start time since the phase's start."""
        dt = np.asarray(inputs["t_duration"], dtype=float)
        return np.cumsum(dt) - dt

    def _key(self, z, pv):
        return (z.tobytes(), tuple(np.asarray(pv[k]).tobytes() for k in sorted(pv)))

    def _fed(self, inputs):
        N = self.options["numerics"]
        return N.fed_initial_time(float(inputs["t_initial"][0]) if self._ti else None)

    def compute(self, inputs, outputs):
        with self._fed(inputs):
            self._compute(inputs, outputs)

    def compute_partials(self, inputs, partials):
        with self._fed(inputs):
            self._compute_partials(inputs, partials)
            if self._ti:
                self._t_initial_partials(inputs, partials)

    def _t_initial_partials(self, inputs, partials):
        N, tr = self.options["numerics"], self.options["transcription"]
        z, pv = self._z(inputs), self._pvals(inputs)
        h = N.spec.fd_step * N.spec.duration_ref
        ti = float(inputs["t_initial"][0])
        ys = []
        for sgn in (1.0, -1.0):
            with N.fed_initial_time(ti + sgn * h):
                ys.append(tr.evaluate(N, z, pv, self._starts(inputs)))
        d = (ys[0] - ys[1]) / (2 * h)
        for o, (yo, dep_state) in self._outs.items():
            if dep_state:
                partials[o, "t_initial"] = d[:, yo].ravel()

    def _compute(self, inputs, outputs):
        N, tr = self.options["numerics"], self.options["transcription"]
        dt = np.asarray(inputs["t_duration"], dtype=float)
        if not np.all(dt > 0):
            bad = np.nonzero(~(dt > 0))[0]
            raise om.AnalysisError(f"{self.pathname}: a segment's duration must be positive; segment"
                                   f"{'s' if bad.size > 1 else ''} {bad.tolist()} of this phase "
                                   f"{'have' if bad.size > 1 else 'has'} {dt[bad].tolist()} s")
        z = self._z(inputs)
        pv = self._pvals(inputs)
        wrong = impossible_parameters(N.spec, pv)
        if wrong:
            raise om.AnalysisError(f"{self.pathname}: " + "; ".join(
                f"parameter {name!r} = {np.ravel(pv[name]).tolist()} is outside its physical domain" for name in wrong))
        self._cache = None
        y = None
        if self.options["fd_in_compute"] and not self._derivs and not self._exact and not self._timed \
                and not self._ti:
            try:
                y, J, Jp = tr.fd_jacobian(N, z, pv, ())
                self._cache = (self._key(z, pv), y, J, Jp)
            except om.AnalysisError:
                pass  # a perturbed copy failed, not the point: evaluate it alone
        if y is None:
            y = tr.evaluate(N, z, pv, self._starts(inputs))  # (lanes, ny)
        for o, (yo, _) in self._outs.items():
            outputs[o] = y[:, yo].ravel()
        if not np.all(np.isfinite(y)):
            # a stopped lane stays finite: only non-finite inputs get here
            raise om.AnalysisError(f"{self.pathname}: propagation produced non-finite states")
        outputs["t_unflown"] = unflown_time(y[:, self._flown].ravel(), dt)
        outputs["path:time_phase"] = path_times(dt, N.path_tau)
        t_init = float(inputs["t_initial"][0]) if self._ti else float(getattr(N.spec, "initial_time", 0.0))
        outputs["path:time"] = outputs["path:time_phase"] + t_init

    def _compute_partials(self, inputs, partials):
        N, tr = self.options["numerics"], self.options["transcription"]
        z = self._z(inputs)
        pv = self._pvals(inputs)
        if self._cache is not None and self._cache[0] == self._key(z, pv):
            _, y, J, Jp = self._cache
        else:
            y, J, Jp = tr.jacobian(N, z, pv, self._derivs, self._starts(inputs), self._exact, self.pathname)
        Jt = Jp.pop(T0_KEY, None)
        if not np.all(np.isfinite(J)):
            raise om.AnalysisError(f"{self.pathname}: non-finite propagation derivatives")
        partials["t_unflown", "t_duration"] = 1.0 - y[:, self._flown].ravel()
        for o, w, yo, zw in self._pairs:
            if o in self._tri and w == "t_duration":
                seg, rows, own = self._tri[o]
                partials[o, w] = np.where(own, J[seg, rows, zw[0]], Jt[seg, rows, 0])
                continue
            partials[o, w] = J[:, yo][:, :, zw].ravel()
        for pname, jp in Jp.items():
            for o, (yo, _) in self._outs.items():
                partials[o, f"parameters:{pname}"] = jp[:, yo, :].ravel()


class ContinuityComp(om.ExplicitComponent):
    """State defects (multiple shooting) and control continuity inside a phase (eq. 2)."""

    def initialize(self):
        self.options.declare("numerics", types=PhaseNumerics, recordable=False)
        self.options.declare("state_defects", types=bool, default=True,
                             desc="the states' defects (segments that start from their own states)")

    def setup(self):
        N = self.options["numerics"]
        spec = N.spec
        nseg, nc = N.nseg, N.nc
        self._any = False
        if nseg < 2:
            return
        if self.options["state_defects"]:
            for s in spec.states:
                self.add_input(f"states:{s.name}", shape=(nseg,), units=s.units)
                self.add_input(f"x_final:{s.name}", shape=(nseg,), units=s.units)
                self.add_output(f"defects:{s.name}", shape=(nseg - 1,), units=s.units)
                ar = np.arange(nseg - 1)
                self.declare_partials(f"defects:{s.name}", f"x_final:{s.name}", rows=ar, cols=ar, val=1.0)
                self.declare_partials(f"defects:{s.name}", f"states:{s.name}", rows=ar, cols=ar + 1,
                                      val=-1.0)
                self._any = True
        for c in spec.controls:
            if not c.continuity:
                continue
            self.add_input(f"controls:{c.name}", shape=(nseg, nc), units=c.units)
            self.add_output(f"control_jumps:{c.name}", shape=(nseg - 1,), units=c.units)
            ar = np.arange(nseg - 1)
            rows = np.concatenate([ar, ar])
            cols = np.concatenate([(ar + 1) * nc, ar * nc + nc - 1])
            vals = np.concatenate([np.ones(nseg - 1), -np.ones(nseg - 1)])
            self.declare_partials(f"control_jumps:{c.name}", f"controls:{c.name}", rows=rows, cols=cols,
                                  val=vals)
            self._any = True

    def compute(self, inputs, outputs):
        N = self.options["numerics"]
        if N.nseg < 2:
            return
        for name in self._var_rel_names["output"]:
            kind, var = name.split(":", 1)
            if kind == "defects":
                outputs[name] = state_defects(inputs[f"x_final:{var}"], inputs[f"states:{var}"])
            else:
                outputs[name] = control_jumps(inputs[f"controls:{var}"])
