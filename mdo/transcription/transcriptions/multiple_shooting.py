"""Multiple shooting (eq. 4): every segment starts from its own initial state, an NLP variable, and
defects close the gaps. One propagation lane per segment, so all segments of a phase advance in one
batch and a segment's outputs depend on its own inputs only (block-diagonal partials)."""
from __future__ import annotations

import logging

import numpy as np
import openmdao.api as om

from mdo.errors import InputError
from mdo.transcription.differences import control_sides, differences, fd_steps, param_jacobian
from mdo.transcription.formulas import state_defects
from mdo.transcription.layout import LaneLayout
from mdo.transcription.numerics import T0_KEY
from mdo.transcription.transcriptions.base import Transcription

_log = logging.getLogger(__name__)


def _grid(nseg, no, nw, shared_cols=False):
    seg, r, c = np.meshgrid(np.arange(nseg), np.arange(no), np.arange(nw), indexing="ij")
    rows = seg * no + r
    cols = c if shared_cols else seg * nw + c
    return rows.ravel(), cols.ravel()


class MultipleShooting(Transcription):
    """Segments start from their own initial states (design variables), tied by defect constraints.

    The NLP transcription for gradient drivers. Bounds may be given as linear constraints
    (Trajectory(bounds_as_constraints=True)): SLSQP handles them much faster that way."""

    name = "multiple"
    bounds_as_constraints = True
    gradient_nlp = True

    # ------------------------------------------------------------------ lanes
    def lane_layout(self, N):
        """z = [x0 (per state 1), U (per control nc node values), dt (1)]; y = [xf (per state 1),
        xpath (per state P), upath (per control P), fraction flown (1), peaks (per peak P - 1)]."""
        spec, P = N.spec, N.npath
        zb = [("states", [(f"states:{s.name}", 1, True) for s in spec.states]),
              ("controls", [(f"controls:{c.name}", N.nc, False) for c in spec.controls]),
              ("durations", [("t_duration", 1, True)])]
        yb = [("xf", [(f"x_final:{s.name}", 1, True) for s in spec.states]),
              ("xpath", [(f"path:states:{s.name}", P, True) for s in spec.states]),
              ("upath", [(f"path:controls:{c.name}", P, False) for c in spec.controls]),
              ("flown", [(None, 1, True)]),
              ("peaks", [(pk.output, P - 1, True) for pk in N.peaks])]
        first = [f"{kind}:{s.name}" for s in spec.states for kind in ("x_final", "path:states")]
        return LaneLayout(zb, yb, first, 1, N.nseg, N.lane_peaks.raw_sizes())

    def segment_inputs(self, N, X0, U, DT):
        """X0 (nseg, nx), U (nseg, nu, nc), DT (nseg,) -> z (nseg, nz)."""
        L = N.layout(self)
        zg = L.zgroup
        z = np.empty((N.nseg, L.nz))
        z[:, zg["states"]] = X0
        z[:, zg["controls"]] = np.reshape(U, (N.nseg, -1))
        z[:, zg["durations"]] = np.reshape(DT, (N.nseg, 1))
        return z

    def evaluate(self, N, Z, pvals, starts=None, raw=False):
        """Z (B, nz) per-lane segment inputs -> Y (B, ny); raw=True keeps the dense samples of the
        interval peaks in place of the peaks (N.reduce_lanes turns them into the peaks); starts: each
        lane's start time since the phase's start."""
        L = N.layout(self)
        zg, yg = L.zgroup, L.ygroup
        nb = Z.shape[0]
        x0 = np.ascontiguousarray(Z[:, zg["states"]].T)
        U = Z[:, zg["controls"]].reshape(nb, N.nu, N.nc).transpose(1, 0, 2)
        dt = Z[:, zg["durations"]][:, 0].copy()
        xf, xp, up, q, fr = N._propagate_samples(x0, U, dt, pvals, t0=0.0 if starts is None else starts)
        Y = np.empty((nb, L.ny_raw))
        Y[:, yg["xf"]] = xf.T
        Y[:, yg["xpath"]] = xp.transpose(2, 0, 1).reshape(nb, -1)
        Y[:, yg["upath"]] = up.transpose(2, 0, 1).reshape(nb, -1)
        Y[:, yg["flown"]] = fr[:, None]
        if q:
            Y[:, L.raw_base:] = np.concatenate([a.transpose(2, 0, 1).reshape(nb, -1) for a in q], axis=1)  # (B, 2, K) per peak
        return Y if raw else N.reduce_lanes(Y, L)

    def fd_jacobian(self, N, z, pvals, param_derivs=(), starts=None, fill_failed=True):
        """Central differences of every segment, all perturbed copies in one batch (failed copies as
        mdo.transcription.differences.differences says).

        Returns y (nseg, ny), J (nseg, ny, nz) and, per parameter name in param_derivs, Jp (nseg, ny,
        size). starts (nseg,): each segment's start time since the phase's start; for a time-dependent
        ODE, Jp[T0_KEY] (nseg, ny, 1) is the derivative w.r.t. it (the component chains it into the
        earlier segments' durations).
        """
        L = N.layout(self)
        nseg, nz = z.shape
        h = fd_steps(N.spec.fd_step, z, self.scale(N)[None, :])
        eye = np.eye(nz)
        # lanes: [nominal] + [seg, col, +/-] (+ [seg, start time +/-])
        pert = np.stack([eye, -eye], axis=1)[None] * h[:, :, None, None]  # (nseg, nz, 2, nz)
        Zp = (z[:, None, None, :] + pert).reshape(-1, nz)
        Zall = np.concatenate([z, Zp], axis=0)
        timed = N.time_dependent
        t0 = np.zeros(nseg) if starts is None else np.asarray(starts, dtype=float)
        T0 = 0.0
        if timed:
            ht = N.spec.fd_step * N.spec.duration_ref
            Zall = np.concatenate([Zall, z, z], axis=0)
            T0 = np.concatenate([t0, np.repeat(t0, 2 * nz), t0 + ht, t0 - ht])
        Y = self.evaluate(N, Zall, pvals, T0, raw=True)
        y0 = Y[:nseg]
        Yp = Y[nseg:nseg + nseg * nz * 2].reshape(nseg, nz, 2, -1)
        side = control_sides(N.spec, L, z, h)
        J = differences(y0, Yp[:, :, 0], Yp[:, :, 1], h, side, fill_failed).transpose(0, 2, 1)
        Jp = param_jacobian(N.spec.fd_step, lambda pv: self.evaluate(N, z, pv, t0, raw=True), pvals,
                            param_derivs)
        if timed:
            Yt = Y[nseg + nseg * nz * 2:]
            Jp[T0_KEY] = ((Yt[:nseg] - Yt[nseg:]) / (2 * ht))[:, :, None]
        Jp = {k: N.reduce_jacobian(y0, v, L) for k, v in Jp.items()}
        return N.reduce_lanes(y0, L), N.reduce_jacobian(y0, J, L), Jp

    def exact_jacobian(self, N, z, pvals, param_derivs=(), starts=None):
        """fd_jacobian by forward sensitivities of the RK map with the ODE's own partials
        (mdo.transcription.exact): the derivative of exactly what evaluate computes."""
        return self.exact_tangents(N).jacobian(z, pvals, param_derivs, starts)

    def exact_tangents(self, N):
        if N._tangents is None:
            from mdo.transcription.exact import SegmentTangents
            N._tangents = SegmentTangents(N, self)
        return N._tangents

    def jacobian(self, N, z, pvals, param_derivs=(), starts=None, exact=False, where=""):
        """The Jacobian by the chosen method; where it fails (a perturbed lane outside the model's
        domain makes the differences non-finite or the model raise), by the other one: the exact
        sensitivities perturb nothing, and differences need no partials."""
        last, error = None, None
        for k, use_exact in enumerate([True, False] if exact else [False, True]):
            if use_exact and not exact:
                try:
                    self.exact_tangents(N).check(N.nseg, param_derivs)
                except InputError:
                    break  # the ODE offers no partials of its own to fall back on
            try:
                # differences leave failed copies non-finite here, so that the exact sensitivities get
                # their turn; filled one-sided only when nothing better is left (below)
                res = (self.exact_jacobian(N, z, pvals, param_derivs, starts) if use_exact else
                       self.fd_jacobian(N, z, pvals, param_derivs, starts, fill_failed=False))
            except om.AnalysisError as exc:
                error = exc
                continue
            if np.all(np.isfinite(res[1])) and all(np.all(np.isfinite(v)) for v in res[2].values()):
                if k:
                    _log.info("%s: propagation derivatives by %s, the other method failed", where,
                              "exact sensitivities" if use_exact else "differences")
                return res
            last = res
        if last is not None:
            try:
                return self.fd_jacobian(N, z, pvals, param_derivs, starts)  # failed copies filled one-sided
            except om.AnalysisError:
                return last  # non-finite: compute_partials says so
        raise om.AnalysisError(f"{where}: propagation derivatives failed: {error}") from error

    # ------------------------------------------------------------------ the propagation component
    def add_state_variables(self, comp, spec, nseg):
        for s in spec.states:
            comp.add_input(f"states:{s.name}", shape=(nseg,), units=s.units)

    def check_derivatives(self, N, derivatives, param_derivs):
        if derivatives != "exact":
            return False
        self.exact_tangents(N).check(N.nseg, param_derivs)  # an ODE they cannot take fails here, named
        return True

    def timed_chain(self, N):
        # segment i starts at the sum of the durations before it, so a time-dependent ODE's outputs
        # depend on every earlier duration too (through its start time)
        return N.time_dependent

    def declare_block(self, comp, of, wrt, yo, nw, shared_cols=False):
        N = comp.options["numerics"]
        nseg = N.nseg
        if wrt == "t_duration" and self.timed_chain(N):  # chained through the start times: comp._tri
            seg, r, j = (a.ravel() for a in np.meshgrid(np.arange(nseg), np.arange(yo.size), np.arange(nseg),
                                                          indexing="ij"))
            keep = j <= seg
            seg, r, j = seg[keep], r[keep], j[keep]
            comp.declare_partials(of, wrt, rows=seg * yo.size + r, cols=j)
            comp._tri[of] = (seg, yo[r], j == seg)
            return
        rows, cols = _grid(nseg, yo.size, nw, shared_cols)
        comp.declare_partials(of, wrt, rows=rows, cols=cols)

    # ------------------------------------------------------------------ the Phase
    def add_state_design(self, phase, ivc):
        nseg = phase.spec.num_segments
        for s in phase.spec.states:
            val = np.zeros(nseg)
            val[0] = phase.initial_values.get(s.name, 0.0)  # Trajectory.set_initial_state
            ivc.add_output(f"states:{s.name}", val=val, units=s.units)

    def connect_states(self, phase):
        nseg = phase.spec.num_segments
        for s in phase.spec.states:
            phase.connect(f"design.states:{s.name}", f"propagate.states:{s.name}")
            if nseg > 1:
                phase.connect(f"design.states:{s.name}", f"continuity.states:{s.name}")
                phase.connect(f"propagate.x_final:{s.name}", f"continuity.x_final:{s.name}")

    def continuity_options(self):
        return {"state_defects": True}

    def add_state_terms(self, phase):
        spec = phase.spec
        nseg = spec.num_segments
        for s in spec.states:
            idx = list(range(1, nseg)) if (s.fix_initial and phase.is_first) else None
            if idx is None or idx:
                phase._dv(f"design.states:{s.name}", s.lower, s.upper, s.ref, idx, f"states:{s.name}")
            if nseg > 1:
                phase.add_constraint(f"continuity.defects:{s.name}", equals=0.0, ref=s.defect_ref or s.ref)

    def add_control_design_var(self, phase, c):
        """Control nodes as design variables, each duplicated node bounded once.

        A node that an equality constraint ties to another one (the first node of a segment to the
        last node of the previous segment, the first node of a linked phase to the previous phase's
        last node) carries no bounds of its own: its partner carries the intersection of both. With
        both copies bounded, a control on its bound at a segment end gives three active constraints
        (two bounds and the tie) on two variables; SLSQP's least-squares subproblem is then
        degenerate, its multipliers are not unique, and near the optimum its line searches cycle.
        """
        if c.lower is None and c.upper is None:
            return super().add_control_design_var(phase, c)
        nseg, nc = phase.spec.num_segments, phase.spec.num_control_nodes
        name, label = f"design.controls:{c.name}", f"controls:{c.name}"
        size = nseg * nc
        lo = np.full(size, -np.inf if c.lower is None else float(c.lower))
        hi = np.full(size, np.inf if c.upper is None else float(c.upper))
        free = np.ones(size, dtype=bool)
        if c.continuity:
            free[np.arange(1, nseg) * nc] = False
            if c.name in phase.linked_initial_controls:
                free[0] = False
            nlo, nhi = phase.next_phase_control_bounds.get(c.name, (None, None))
            if nlo is not None:
                lo[-1] = max(lo[-1], float(nlo))
            if nhi is not None:
                hi[-1] = min(hi[-1], float(nhi))
        if phase.bounds_as_constraints:
            idx = np.nonzero(free)[0]
            phase.add_design_var(name, ref=c.ref)
            phase.add_constraint(name, lower=lo[idx] if np.all(np.isfinite(lo)) else None,
                                 upper=hi[idx] if np.all(np.isfinite(hi)) else None, ref=c.ref,
                                 indices=idx, flat_indices=True, linear=True,
                                 alias=f"{phase.pathname}.bounds:{label}")
        else:
            lo[~free], hi[~free] = -np.inf, np.inf
            phase.add_design_var(name, lower=lo.reshape(nseg, nc), upper=hi.reshape(nseg, nc), ref=c.ref)

    # ------------------------------------------------------------------ the Trajectory
    def initial_state_variable(self, phase_name, state):
        return f"{phase_name}.design.states:{state}", 0

    def prepare_fed_initial_state(self, st):
        st.fix_initial = False  # the first segment's initial state stays an NLP variable, tied below

    def feed_initial_state(self, traj, tie, phase_name, st, source):
        """A linear equality ties the first segment's initial state to the source."""
        from mdo.transcription.trajectory import LinkageComp

        traj.add_subsystem(tie, LinkageComp(links=[(st.name, st.units)]))
        traj.connect(source, f"{tie}.{st.name}:a")
        traj.connect(f"{phase_name}.design.states:{st.name}", f"{tie}.{st.name}:b", src_indices=[0])
        traj.add_constraint(f"{tie}.{st.name}", equals=0.0, ref=st.defect_ref or st.ref, linear=True)

    def batch_initial_state_tie(self, out, tie, phase_name, state, value):
        out[f"{tie}.{state}"] = out[f"{phase_name}.design.states:{state}"][:, :1] - value

    # ------------------------------------------------------------------ batch evaluation
    def batch_state_inputs(self, traj, pn, ph):
        return [f"{pn}.design.states:{s.name}" for s in ph.spec.states]

    def batch_propagate(self, N, inp, pn, lanes, pvals, U, DT, prev_final, fed):
        spec = N.spec
        nseg, nc, P, nx, nu = N.nseg, N.nc, N.npath, N.nx, N.nu
        x0 = np.stack([inp[f"{pn}.design.states:{s.name}"][lanes] for s in spec.states], axis=0)  # (nx, m, nseg)
        m = len(lanes)
        with N.fed_initial_time(None if fed is None else np.tile(fed[lanes], nseg)):  # seg-major lanes
            xf, xp, up, pk, fr = N.propagate(
                np.ascontiguousarray(x0.transpose(0, 2, 1).reshape(nx, nseg * m)),
                U[:, lanes].transpose(0, 2, 1, 3).reshape(nu, nseg * m, nc),
                DT[lanes].T.reshape(nseg * m), N.node_params(pvals, m, nseg), peaks=True,
                flown=True, t0=(np.cumsum(DT[lanes], axis=1) - DT[lanes]).T.reshape(nseg * m))
        fr = fr.reshape(nseg, m)
        a = x0.transpose(2, 0, 1)
        b = xf.reshape(nx, nseg, m).transpose(1, 0, 2)
        c = xp.reshape(nx, P, nseg, m).transpose(2, 0, 1, 3)
        d = up.reshape(nu, P, nseg, m).transpose(2, 0, 1, 3)
        if N.npeak:
            pk = pk.reshape(N.npeak, P - 1, nseg, m).transpose(2, 0, 1, 3)
        return a, b, c, d, pk, fr

    def batch_state_outputs(self, out, pn, spec, X0, XF):
        for i, s in enumerate(spec.states):
            out[f"{pn}.design.states:{s.name}"] = X0[:, i].T
            if spec.num_segments > 1:
                out[f"{pn}.continuity.defects:{s.name}"] = state_defects(XF[:, i].T, X0[:, i].T)

    # ------------------------------------------------------------------ guesses
    def guess_state_source(self, pn, state):
        return f"{pn}.design.states:{state}"

    def set_guess_states(self, prob, pre, pn, ph, d, guess, first):
        if "states" not in d:
            raise InputError(f"guess for phase {pn!r} has no segment states; use single_to_multiple",
                             key=f"phases.{pn}.states")
        for s in ph.spec.states:
            prob.set_val(f"{pre}{pn}.design.states:{s.name}", d["states"][s.name])

    def set_line_states(self, prob, pre, pn, ph, name, a, b, f_seg, units):
        prob.set_val(f"{pre}{pn}.design.states:{name}", a + (b - a) * f_seg, units=units)

    def complete_guess(self, traj, guess):
        from mdo.transcription.guess import single_to_multiple
        return single_to_multiple(traj, guess)
