"""Single shooting (eq. 5's problem): the states are propagated through all segments of a phase, and
on into the next phase, from the first phase's initial state; controls, durations and parameters are
the only variables. The problem of the global search (AIDEA) and of the heuristic: every point in the
bounds is a whole trajectory. One propagation lane per phase."""
from __future__ import annotations

import numpy as np
import openmdao.api as om

from mdo.errors import InputError
from mdo.transcription.differences import control_sides, differences, fd_steps, param_jacobian
from mdo.transcription.layout import LaneLayout
from mdo.transcription.numerics import T0_KEY
from mdo.transcription.transcriptions.base import Transcription


def _multiple():
    from mdo.transcription.transcriptions.multiple_shooting import MultipleShooting
    return MultipleShooting()  # the segments' own sensitivities, chained


class SingleShooting(Transcription):
    """Segments chain from the phase's initial states (inputs); the segment start states are outputs.

    Its partials are central differences, or with derivatives='exact' the segments' forward
    sensitivities chained through the segment starts. Every control node keeps its own bounds (the global
    search samples in them), and bounds stay design-variable bounds."""

    name = "single"

    # ------------------------------------------------------------------ lanes
    def lane_layout(self, N):
        """z = [xinit (per state 1), U (per control nseg * nc, segment-major), DT (nseg)]; y = [X0 (per
        state nseg), XF (per state nseg), XP (per state nseg * P), UP (per control nseg * P), fraction
        flown (nseg), peaks (per peak nseg * (P - 1))]."""
        spec, P, n = N.spec, N.npath, N.nseg
        zb = [("states", [(f"initial_states:{s.name}", 1, True) for s in spec.states]),
              ("controls", [(f"controls:{c.name}", n * N.nc, False) for c in spec.controls]),
              ("durations", [("t_duration", n, True)])]
        yb = [("x0", [(f"states:{s.name}", n, True) for s in spec.states]),
              ("xf", [(f"x_final:{s.name}", n, True) for s in spec.states]),
              ("xpath", [(f"path:states:{s.name}", n * P, True) for s in spec.states]),
              ("upath", [(f"path:controls:{c.name}", n * P, False) for c in spec.controls]),
              ("flown", [(None, n, True)]),
              ("peaks", [(pk.output, n * (P - 1), True) for pk in N.peaks])]
        first = [f"{kind}:{s.name}" for s in spec.states for kind in ("states", "x_final", "path:states")]
        return LaneLayout(zb, yb, first, n, n, N.lane_peaks.raw_sizes())

    def evaluate(self, N, Z, pvals, starts=None, raw=False):
        """Z (B, nz) = [xinit, U (u, seg, node), DT] -> Y (B, ny) = [X0, XF, XP, UP, FR, PK] (var, seg, ...;
        FR the fraction of each segment flown); raw as in MultipleShooting.evaluate. The chain
        times its segments itself (starts unused)."""
        L = N.layout(self)
        zg, yg = L.zgroup, L.ygroup
        nb = Z.shape[0]
        xinit = np.ascontiguousarray(Z[:, zg["states"]].T)
        U = Z[:, zg["controls"]].reshape(nb, N.nu, N.nseg, N.nc).transpose(1, 0, 2, 3)
        DT = Z[:, zg["durations"]]
        X0, XF, XP, UP, Q, FR = N._chain(xinit, U, DT, pvals, N.npeak > 0)
        Y = np.empty((nb, L.ny_raw))
        Y[:, yg["x0"]] = X0.transpose(2, 1, 0).reshape(nb, -1)
        Y[:, yg["xf"]] = XF.transpose(2, 1, 0).reshape(nb, -1)
        Y[:, yg["xpath"]] = XP.transpose(3, 1, 0, 2).reshape(nb, -1)
        Y[:, yg["upath"]] = UP.transpose(3, 1, 0, 2).reshape(nb, -1)
        Y[:, yg["flown"]] = FR.T
        if Q:
            Y[:, L.raw_base:] = np.concatenate([a.transpose(3, 0, 1, 2).reshape(nb, -1) for a in Q],
                                               axis=1)  # (B, seg, 2, K) per peak
        return Y if raw else N.reduce_lanes(Y, L)

    def fd_jacobian(self, N, z, pvals, param_derivs=(), starts=None, fill_failed=True):
        """Central differences of the one lane z (1, nz), all perturbed copies in one batch: y (1, ny),
        J (1, ny, nz), {parameter: (1, ny, size)}."""
        L = N.layout(self)
        z = z[0]
        nz = z.size
        h = fd_steps(N.spec.fd_step, z, self.scale(N))
        eye = np.eye(nz) * h[:, None]
        Zall = np.concatenate([z[None, :], z[None, :] + eye, z[None, :] - eye], axis=0)
        Y = self.evaluate(N, Zall, pvals, raw=True)
        y0 = Y[:1]
        side = control_sides(N.spec, L, z, h)
        J = differences(y0[0], Y[1:nz + 1], Y[nz + 1:], h, side, fill_failed).T
        Jp = param_jacobian(N.spec.fd_step, lambda pv: self.evaluate(N, z[None, :], pv, raw=True)[0], pvals,
                            param_derivs)
        Jp = {k: N.reduce_jacobian(y0, v[None], L) for k, v in Jp.items()}
        return N.reduce_lanes(y0, L), N.reduce_jacobian(y0, J[None], L), Jp

    def exact_jacobian(self, N, z, pvals, param_derivs=()):
        """fd_jacobian's outputs by the chain rule through the segments' exact sensitivities
        (MultipleShooting.exact_jacobian at the chain's own segment starts): segment i starts where
        segment i - 1 ends, and at the sum of the durations before it."""
        MS = _multiple()
        Ls, Lm = N.layout(self), N.layout(MS)
        nseg, nx = N.nseg, N.nx
        Y = self.evaluate(N, z, pvals)
        y = Y[0]
        X0 = np.stack([y[Ls.y[f"states:{s.name}"][0]] for s in N.spec.states], axis=1)  # (nseg, nx)
        U = np.stack([z[0, Ls.z[f"controls:{c.name}"][0]].reshape(nseg, N.nc) for c in N.spec.controls], axis=1) \
            if N.nu else np.zeros((nseg, 0, N.nc))
        DT = z[0, Ls.z["t_duration"][0]]
        starts = np.cumsum(DT) - DT
        _, Jm, Jpm = MS.exact_jacobian(N, MS.segment_inputs(N, X0, U, DT), pvals, param_derivs, starts)
        Jt = Jpm.pop(T0_KEY, None)
        cols = {name: Jpm[name].shape[-1] for name in param_derivs}
        nd = Ls.nz + sum(cols.values())  # z, then each parameter's elements
        pcols, c0 = {}, Ls.nz
        for name, size in cols.items():
            pcols[name], c0 = slice(c0, c0 + size), c0 + size
        D = np.zeros((Ls.ny, nd))
        dx0 = np.zeros((nx, nd))  # d(segment start state)/d(z, parameters), the first: the initial states
        dx0[:, Ls.z_states] = np.eye(nx)
        dur = Ls.z["t_duration"][0]
        for i in range(nseg):
            dzi = np.zeros((Lm.nz, nd))  # the segment's inputs w.r.t. the lane's
            dzi[Lm.zgroup["states"]] = dx0
            for c in N.spec.controls:
                dzi[Lm.z[f"controls:{c.name}"][0], Ls.z[f"controls:{c.name}"][0].reshape(nseg, -1)[i]] = 1.0
            dzi[Lm.z["t_duration"][0], dur[i]] = 1.0
            Di = Jm[i] @ dzi
            for name, sl in pcols.items():
                Di[:, sl] += Jpm[name][i]
            if Jt is not None:  # the segment's start time: the sum of the durations before it
                Di[:, dur[:i]] += Jt[i]
            for name, (rows, _) in Lm.y.items():
                D[Ls.y[name][0].reshape(nseg, -1)[i]] = Di[rows]
            D[Ls.flown.reshape(nseg, -1)[i]] = Di[Lm.flown]
            for j, s in enumerate(N.spec.states):
                D[Ls.y[f"states:{s.name}"][0][i]] = dx0[j]
            dx0 = np.stack([Di[Lm.y[f"x_final:{s.name}"][0][0]] for s in N.spec.states])
        Jp = {name: D[None, :, sl] for name, sl in pcols.items()}
        return Y, D[None, :, :Ls.nz], Jp

    def check_derivatives(self, N, derivatives, param_derivs):
        if derivatives != "exact":
            return False
        _multiple().exact_tangents(N).check(N.nseg, param_derivs)  # an ODE they cannot take fails here, named
        return True

    def jacobian(self, N, z, pvals, param_derivs=(), starts=None, exact=False, where=""):
        """The exact chain (derivatives='exact') where it gives finite values, else central differences."""
        if exact:
            try:
                res = self.exact_jacobian(N, z, pvals, param_derivs)
                if np.all(np.isfinite(res[1])) and all(np.all(np.isfinite(v)) for v in res[2].values()):
                    return res
            except om.AnalysisError:
                pass
        return self.fd_jacobian(N, z, pvals, param_derivs)

    # ------------------------------------------------------------------ the propagation component
    def add_state_variables(self, comp, spec, nseg):
        for s in spec.states:
            comp.add_input(f"initial_states:{s.name}", shape=(1,), units=s.units)
            comp.add_output(f"states:{s.name}", shape=(nseg,), units=s.units, ref=s.ref)

    def declare_block(self, comp, of, wrt, yo, nw, shared_cols=False):
        comp.declare_partials(of, wrt)

    # ------------------------------------------------------------------ the Phase
    def propagation_promotes(self, spec):
        return [f"initial_states:{s.name}" for s in spec.states]

    def connect_states(self, phase):
        for s in phase.spec.states:
            if s.name in phase.initial_values:
                phase.set_input_defaults(f"initial_states:{s.name}", val=phase.initial_values[s.name],
                                         units=s.units)

    def add_domain_terms(self, phase):
        # grades a candidate stopped at the edge of the domain by the time it did not fly (the
        # global search's problem). Not in multiple shooting: there the stop shows in the defects,
        # and a constraint without gradient that is violated makes SLSQP's linearised constraints
        # incompatible.
        if phase.validity:
            phase.add_constraint("propagate.t_unflown", upper=0.0, ref=phase.spec.duration_ref)

    def bound_states(self, traj, pn, first, starts_only=()):
        """Phase pn's state bounds as constraints (before setup): each bounded state at every path point,
        or, for the states named in `starts_only`, at the segment initial states only. first: the
        trajectory's first phase (its fixed initial states are no constraint). Returns the aliases,
        "<phase>.state_bounds:<state>".

        Why: multiple shooting bounds its segment-state design variables; single shooting has no state
        variables, so without this its problem (eq. 5 of the global search) lacks the state bounds of
        (4) and ranks trajectories that fly through v < 0 or loop by their final conditions alone."""
        spec = traj.phases[pn].numerics.spec  # the resolved bounds (in the states' units)
        nseg, npath = spec.num_segments, spec.num_path_points
        added = []
        for s in spec.states:
            lo = s.lower if s.lower is not None and np.isfinite(s.lower) else None
            hi = s.upper if s.upper is not None and np.isfinite(s.upper) else None
            if lo is None and hi is None:
                continue
            at_starts = s.name in starts_only
            skip = 1 if (first and s.fix_initial) else 0
            n = nseg if at_starts else nseg * npath
            if skip >= n:
                continue
            src = f"{pn}.propagate.states:{s.name}" if at_starts else f"{pn}.propagate.path:states:{s.name}"
            alias = f"{pn}.state_bounds:{s.name}"
            traj.add_constraint(src, lower=lo, upper=hi, ref=s.ref, indices=list(range(skip, n)),
                                flat_indices=True, alias=alias)
            added.append(alias)
        return added

    # ------------------------------------------------------------------ the Trajectory
    def check_link(self, traj, a, b, only):
        shared = set(traj.phases[a].spec.state_names) & set(traj.phases[b].spec.state_names)
        skipped = shared - (only if only is not None else shared)
        if skipped:
            raise InputError(f"link_phases: single shooting propagates {b!r} on from {a!r}'s end "
                             f"state, so every shared state is linked; vars leaves out "
                             f"{sorted(skipped)}", key="links.vars")

    def link_state_by_connection(self, traj, a, b, var):
        nseg_a = traj.phases[a].spec.num_segments
        traj.connect(f"{a}.propagate.x_final:{var}", f"{b}.initial_states:{var}", src_indices=[nseg_a - 1])
        return True

    def add_trajectory_terms(self, traj, name, phase):
        # the free initial states of the first phase are design variables
        for s in phase.spec.states:
            if not s.fix_initial:
                traj.add_design_var(f"{name}.initial_states:{s.name}", lower=s.lower, upper=s.upper, ref=s.ref)

    def initial_state_variable(self, phase_name, state):
        return f"{phase_name}.initial_states:{state}", None

    def prepare_fed_initial_state(self, st):
        st.fix_initial = True  # the phase's input, fed from the source: not a design variable of its own

    def feed_initial_state(self, traj, tie, phase_name, st, source):
        traj.connect(source, f"{phase_name}.initial_states:{st.name}")

    def batch_feed_initial_state(self, inputs, phase_name, state, value):
        inputs[f"{phase_name}.initial_states:{state}"] = value

    # ------------------------------------------------------------------ batch evaluation
    def batch_state_inputs(self, traj, pn, ph):
        # a linked phase flies on from the previous phase's end: only the others have inputs
        if pn in {b for _, b in traj.links}:
            return []
        return [f"{pn}.initial_states:{s.name}" for s in ph.spec.states]

    def batch_propagate(self, N, inp, pn, lanes, pvals, U, DT, prev_final, fed):
        spec = N.spec
        if f"{pn}.initial_states:{spec.states[0].name}" in inp:
            xinit = np.stack([inp[f"{pn}.initial_states:{s.name}"][lanes, 0] for s in spec.states], axis=0)
        else:
            xinit = prev_final[:, lanes]
        with N.fed_initial_time(None if fed is None else fed[lanes]):
            return N.propagate_chain(np.ascontiguousarray(xinit), U[:, lanes], DT[lanes], pvals, peaks=True,
                                     flown=True)

    def batch_state_outputs(self, out, pn, spec, X0, XF):
        for i, s in enumerate(spec.states):
            out[f"{pn}.propagate.states:{s.name}"] = X0[:, i].T

    # ------------------------------------------------------------------ guesses
    def guess_state_source(self, pn, state):
        return f"{pn}.propagate.states:{state}"

    def set_guess_states(self, prob, pre, pn, ph, d, guess, first):
        if not first:
            return  # flies on from the previous phase's end
        init = guess.get("initial") or {s: v[0] for s, v in d["states"].items()}
        for s, v in init.items():
            prob.set_val(f"{pre}{pn}.initial_states:{s}", v)

    def set_line_states(self, prob, pre, pn, ph, name, a, b, f_seg, units):
        # flies from the phase's first state: only v0 is used, and only where the phase's initial
        # state is an input of the problem (the first phase's)
        if ph.is_first:
            prob.set_val(f"{pre}{pn}.initial_states:{name}", a, units=units)
