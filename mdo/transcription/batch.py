"""Batched numpy evaluation of a Trajectory over many candidate designs.

This is the AIDEA driver's batch protocol and the heart of the heuristic and
of the eq. 5 penalty. All candidates advance through phases and segments in
lock-step; nothing here goes through run_model. The values computed carry the
same names as the Trajectory's outputs, so any constraint or objective the
model declares (with its indices) is read off them.

Grading of candidates that leave the model's domain. Every point in the bounds gets finite
responses, so a penalty built on them (eq. 5) is finite and orders the candidates:

- A trajectory that leaves the domain -- a phase's validity checks (below the ground, above the
  atmosphere model's range, no mass left) or non-finite rates -- is stopped where it leaves it
  (mdo.transcription.validity): it keeps its last state inside the domain, with zero rates, to
  the end of that segment; the next segment and phase start from there.
- Its responses are then the model's own at that stop: path constraints at the remaining path
  points, final conditions, linkage and the objective all read the stop state, so they are
  violated by how far the trajectory is from where it should have gone.
- What it did not fly is one more response, `<phase>.propagate.t_unflown` (s, per segment:
  (1 - fraction of the segment's RK steps flown) x duration), an output of the Trajectory as
  well, constrained to <= 0 in single shooting. In the penalty it adds w * t_unflown / ref, so
  a stop costs more the earlier it comes. It is a constraint rather than a term folded into
  the objective so that the objective keeps its meaning (m_p is m_p) and so that the same
  Trajectory output grades the candidate in run_model and in batch evaluation.

So, for a fixed stop, the fitness grows with each constraint violation, and the earlier the
stop the larger t_unflown. Only non-finite inputs give non-finite responses (the `bad` lanes
of evaluate_sources, NaN in evaluate_design_batch).
"""
from __future__ import annotations

import logging

import numpy as np

from mdo.transcription.formulas import (control_jumps, link_residual, objective, path_times, segment_spacing,
                                        unflown_time)
from mdo.transcription.timing import phase_times
from mdo.transcription.validity import impossible_candidates

_log = logging.getLogger(__name__)

FAIL_PENALTY = 1.0e12


def _distinct_lanes(spec, inp, pn, lanes, pvals, prev_final, fed):
    """The candidates of one parameter group that phase pn must propagate: (the distinct ones among lanes, for
    each of lanes its index among them or None when all are distinct, their parameters).

    A gradient stencil in single shooting is 2 D candidates that differ in one variable each: those that
    differ only in a later phase fly this one exactly alike (the ascent's rocket-phase variables are two
    thirds of the stencil, and the air-breathing phase two thirds of its propagation cost). Candidates
    are alike when every input of the phase is bit for bit the same: its own inputs, its parameters, the
    state it starts from and its initial time. The lanes of a batch are propagated independently, so
    each distinct one gets the bits it would get alone, and its copies get them too.
    """
    m = len(lanes)
    if m < 2:
        return lanes, None, pvals
    cols = [v[lanes].reshape(m, -1) for k, v in inp.items() if k.startswith(pn + ".")]
    dynamic = {p.name for p in spec.params if p.dynamic}  # one value per lane; the others are the group's
    cols += [np.reshape(pvals[k], (m, 1)) for k in dynamic]
    if prev_final is not None:
        cols.append(prev_final[:, lanes].T)
    if fed is not None:
        cols.append(fed[lanes].reshape(m, 1))
    key = np.ascontiguousarray(np.concatenate(cols, axis=1))
    rows = key.view(np.dtype((np.void, key.dtype.itemsize * key.shape[1]))).ravel()
    _, keep, inv = np.unique(rows, return_index=True, return_inverse=True)
    if keep.size == m:
        return lanes, None, pvals
    pv = {k: (v[keep] if k in dynamic else v) for k, v in pvals.items()}
    return lanes[keep], inv.ravel(), pv


class BatchEvaluator:
    def __init__(self, traj):
        self.traj = traj
        self._resp = None
        self._shapes = None  # input shapes are fixed once the model is set up
        self._targets = {}

    # ---------------------------------------------------------------- inputs
    def _rel(self, name: str) -> str:
        pre = self.traj.pathname + "." if self.traj.pathname else ""
        return name[len(pre):] if pre and name.startswith(pre) else name

    def _base_values(self, skip=()):
        """Current values of the trajectory's inputs; those in skip (about to be overwritten
        whole by design variables) are only allocated, not read through get_val."""
        if self._shapes is not None and skip:
            vals = {}
            for k, shape in self._shapes.items():
                vals[k] = None if k in skip else np.array(self.traj.get_val(k))
            return vals
        base = self._read_base()
        self._shapes = {k: v.shape for k, v in base.items()}
        return base

    def _read_base(self):
        t = self.traj
        base = {}
        for pn, ph in t.phases.items():
            spec = ph.spec
            for k in ph.transcription.batch_state_inputs(t, pn, ph):
                base[k] = np.array(t.get_val(k))
            for c in spec.controls:
                base[f"{pn}.design.controls:{c.name}"] = np.array(t.get_val(f"{pn}.design.controls:{c.name}"))
            base[f"{pn}.design.t_duration"] = np.array(t.get_val(f"{pn}.design.t_duration"))
            if ph.time_comp and ph.is_first:
                base[f"{pn}.design.t_initial"] = np.array(t.get_val(f"{pn}.design.t_initial"))
            for p in spec.params:
                base[f"parameters:{p.name}"] = np.array(t.get_val(f"parameters:{p.name}"))
        return base

    def _dv_targets(self, names):
        """[(dv name, source key, flat indices or None)] for these design variables, resolved once."""
        key = tuple(names)
        hit = self._targets.get(key)
        if hit is None:
            dvmeta = self._dv_meta()
            hit = []
            for name in names:
                rel = self._rel(name)
                meta = dvmeta.get(name) or dvmeta.get(rel)
                src = rel
                if meta is not None and not meta["source"].startswith("_auto_ivc"):
                    src = self._rel(meta["source"])
                idx = None if meta is None else meta.get("indices")
                hit.append((name, src, None if idx is None else idx.flat()))
            self._targets[key] = hit
        return hit

    def _inputs(self, dv: dict, n: int):
        targets = self._dv_targets(dv)
        whole = {src for _, src, idx in targets if idx is None}
        base = self._base_values(skip=whole)
        shapes = self._shapes
        vals = {}
        for k, v in base.items():
            size = int(np.prod(shapes[k]))
            vals[k] = np.empty((n, size)) if v is None else np.broadcast_to(v.ravel(), (n, size)).copy()
        for name, src, idx in targets:
            if src not in vals:
                raise KeyError(f"design variable {name!r} is not an input of trajectory {self.traj.pathname!r}")
            x = np.asarray(dv[name], dtype=float).reshape(n, -1)
            if idx is None:
                vals[src][:] = x
            else:
                vals[src][:, idx] = x
        return {k: v.reshape((n,) + shapes[k]) for k, v in vals.items()}

    def _dv_meta(self):
        if getattr(self, "_dvm", None) is None:
            self._dvm = self._model().get_design_vars(recurse=True, use_prom_ivc=True)
        return self._dvm

    def _model(self):
        ref = self.traj._problem_meta.get("model_ref") if self.traj._problem_meta else None
        return ref() if ref is not None else self.traj

    # ---------------------------------------------------------------- core
    def evaluate_sources(self, dv: dict, n: int | None = None):
        """-> ({output name relative to the trajectory: (n, size)}, bad (n,) bool)."""
        if n is None:
            n = next(iter(dv.values())).shape[0] if dv else 1
        t = self.traj
        inp = self._inputs(dv, n)
        out = {}
        bad = np.zeros(n, dtype=bool)
        prev_final = prev_t_final = None
        for pn, ph in t.phases.items():
            N = ph.numerics
            spec = ph.spec
            nseg, nc, P, nx, nu = N.nseg, N.nc, N.npath, N.nx, N.nu
            U = np.stack([inp[f"{pn}.design.controls:{c.name}"] for c in spec.controls], axis=0) \
                if nu else np.zeros((0, n, nseg, nc))
            DT = inp[f"{pn}.design.t_duration"]
            pv_all = {p.name: inp[f"parameters:{p.name}"] for p in spec.params}
            bad |= impossible_candidates(spec, pv_all, n)  # failed candidates, however finite their flight
            groups = self._param_groups(spec, pv_all, n)
            X0 = np.empty((nseg, nx, n))
            XF = np.empty_like(X0)
            XP = np.empty((nseg, nx, P, n))
            UP = np.empty((nseg, nu, P, n))
            PK = np.empty((nseg, N.npeak, P - 1, n))
            FR = np.empty((nseg, n))
            t_init = fed = None
            if ph.time_comp:  # set_time_options: the phase's own initial time, or the previous phase's end
                t_init = (inp[f"{pn}.design.t_initial"] if ph.is_first else prev_t_final).reshape(n)
                fed = t_init if ph.feeds_time else None  # the ODE's 'time' starts there, per candidate
            runs = [(lanes, *_distinct_lanes(spec, inp, pn, lanes, pvals, prev_final, fed)) for lanes, pvals in groups]
            for lanes, sub, inv, pv_sub in runs:
                res = ph.transcription.batch_propagate(N, inp, pn, sub, pv_sub, U, DT, prev_final, fed)
                a, b, c, d, pk, fr = res if inv is None else (None if v is None else v[..., inv] for v in res)
                X0[:, :, lanes], XF[:, :, lanes], XP[..., lanes], UP[..., lanes] = a, b, c, d
                FR[:, lanes] = fr
                if N.npeak:
                    PK[..., lanes] = pk
            prev_final = XF[-1]
            for i, s in enumerate(spec.states):
                out[f"{pn}.propagate.x_final:{s.name}"] = XF[:, i].T
                out[f"{pn}.propagate.path:states:{s.name}"] = XP[:, i].transpose(2, 0, 1).reshape(n, -1)
            ph.transcription.batch_state_outputs(out, pn, spec, X0, XF)
            for j, c in enumerate(spec.controls):
                out[f"{pn}.propagate.path:controls:{c.name}"] = UP[:, j].transpose(2, 0, 1).reshape(n, -1)
                Uc = inp[f"{pn}.design.controls:{c.name}"]
                out[f"{pn}.design.controls:{c.name}"] = Uc.reshape(n, -1)
                if nseg > 1:
                    out[f"{pn}.continuity.control_jumps:{c.name}"] = control_jumps(Uc)
            for k, pk in enumerate(N.peaks):
                out[f"{pn}.propagate.{pk.output}"] = PK[:, k].transpose(2, 0, 1).reshape(n, -1)
            out[f"{pn}.design.t_duration"] = DT
            if spec.segment_fractions is not None and nseg > 1:  # set_segment_spacing
                out[f"{pn}.segment_spacing.spacing"] = segment_spacing(DT, spec.segment_fractions)
            if ph.time_comp:  # set_time_options: the phase's duration and final time (timing.py)
                if ph.is_first:
                    out[f"{pn}.design.t_initial"] = t_init.reshape(n, 1)
                out[f"{pn}.time.duration"], prev_t_final = phase_times(t_init, DT)
                out[f"{pn}.time.t_final"] = prev_t_final
            out[f"{pn}.propagate.t_unflown"] = unflown_time(FR.T, DT)
            out[f"{pn}.propagate.path:time_phase"] = path_times(DT, N.path_tau)
            out[f"{pn}.propagate.path:time"] = out[f"{pn}.propagate.path:time_phase"] + (
                spec.initial_time if fed is None else fed[:, None])
            # ODE outputs at the path points, for every output the ODE has
            ev_out = self._path_ode(N, XP, UP, pv_all, [(sub, pv_sub) for _, sub, _, pv_sub in runs], n, DT, fed)
            for lanes, sub, inv, _ in runs:
                if inv is not None:
                    for arr in ev_out.values():
                        arr[lanes] = arr[sub[inv]]
            for abs_rel, arr in ev_out.items():
                out[f"{pn}.ode.{abs_rel}"] = arr
            for prom, meta in N.cache.get(2).output_meta.items():
                out.setdefault(f"{pn}.ode.{prom}", out[f"{pn}.ode.{meta['abs']}"])
        for lname, units, sp, a, b, var, kind in getattr(t, "_links", []):
            if kind == "state":
                va = out[f"{a}.propagate.x_final:{var}"][:, -1:]
                vb = out[t.phases[b].transcription.initial_state_variable(b, var)[0]][:, :1]
            else:
                va = out[f"{a}.design.controls:{var}"][:, -1:]
                vb = out[f"{b}.design.controls:{var}"][:, :1]
            out[f"linkage.{lname}"] = link_residual(va, vb)
        o = getattr(t, "objective_in_use", None) or t.objective_spec
        if o is not None:
            value = None
            if o["name"] is not None:
                src, idx = t.phases[o["phase"]].source_of(o["name"], o["loc"])
                value = out[f"{o['phase']}.{src}"][:, idx]
            J = objective(value, [out[f"{pn}.design.t_duration"] for pn in t.phases], o["scale"],
                          float(o["offset"]), o["time_weight"])
            out["objective.J"] = np.broadcast_to(J, (n,)).reshape(n, 1).astype(float)
        # non-finite states or objective mark a failed candidate (non-finite inputs: a trajectory
        # that leaves the domain is stopped with finite states); ODE outputs follow from them
        for k, v in out.items():
            if ".propagate.x_final:" in k or k == "objective.J":
                bad |= ~np.all(np.isfinite(v.reshape(n, -1)), axis=1)
        return out, bad

    @staticmethod
    def _param_groups(spec, pv_all, n):
        """Candidates that share static parameter values can share one propagation."""
        static = [p.name for p in spec.params if not p.dynamic]
        if not static:
            return [(np.arange(n), {p.name: pv_all[p.name].reshape(n) for p in spec.params})]
        key = np.concatenate([pv_all[s].reshape(n, -1) for s in static], axis=1)
        if np.all(key == key[:1]):
            # the common case (one vehicle for all candidates): skip the sort in np.unique
            uniq, inv = key[:1], np.zeros(n, dtype=int)
        else:
            uniq, inv = np.unique(key, axis=0, return_inverse=True)
        groups = []
        for g in range(uniq.shape[0]):
            lanes = np.nonzero(inv.ravel() == g)[0]
            pv = {}
            for p in spec.params:
                v = pv_all[p.name][lanes]
                pv[p.name] = v.reshape(len(lanes)) if p.dynamic else v[0]
            groups.append((lanes, pv))
        return groups

    @staticmethod
    def _path_ode(N, XP, UP, pv_all, groups, n, DT, fed=None):
        ev_all = {}
        if len(groups) == 1 and len(groups[0][0]) == n:
            # every candidate in one evaluation: a copy of each output is all that is needed
            (lanes, pvals), = groups
            with N.fed_initial_time(None if fed is None else fed[lanes]):
                ev = N.path_evaluation(XP[..., lanes], UP[..., lanes], pvals, DT[lanes])
            for abs_rel in ev.abs_outputs:
                ev_all[abs_rel] = np.array(ev.abs_output(abs_rel), dtype=float).reshape(n, -1)
            return ev_all
        for lanes, pvals in groups:
            with N.fed_initial_time(None if fed is None else fed[lanes]):
                ev = N.path_evaluation(XP[..., lanes], UP[..., lanes], pvals, DT[lanes])
            for abs_rel in ev.abs_outputs:
                v = np.asarray(ev.abs_output(abs_rel)).reshape(len(lanes), -1)
                ev_all.setdefault(abs_rel, np.empty((n, v.shape[1])))[lanes] = v
        return ev_all

    # ---------------------------------------------------------------- responses
    def responses(self):
        if self._resp is None:
            model = self._model()
            pre = self.traj.pathname + "." if self.traj.pathname else ""
            resp = {}
            for kind, getter in (("con", model.get_constraints), ("obj", model.get_objectives)):
                for name, meta in getter(recurse=True, use_prom_ivc=True).items():
                    if pre and not meta["source"].startswith(pre):
                        continue
                    resp[name] = (kind, meta)
            self._resp = resp
        return self._resp

    def evaluate_design_batch(self, dv):
        n = next(iter(dv.values())).shape[0] if dv else 1
        with np.errstate(all="ignore"):
            vals, bad = self.evaluate_sources(dv, n)
        res = {}
        for name, (_, meta) in self.responses().items():
            src = self._rel(meta["source"])
            v = vals[src].reshape(n, -1)
            idx = meta.get("indices")
            if idx is not None:
                v = v[:, idx.flat()]
            v = np.array(v, dtype=float)
            v[bad] = np.nan
            res[name] = v
        return res

    def penalty(self, dv, w_alpha=1.0, w_beta=1000.0):
        """Eq. 5 in driver-scaled units: J + w_alpha * sum|control continuity| + w_beta * sum(violations),
        computed by mdo.optimize.penalty (the AIDEA driver's own function).

        A failed candidate gets FAIL_PENALTY (finite) instead of raising.
        """
        from mdo.optimize.penalty import PenaltyLayout, scale
        res = self.evaluate_design_batch(dv)
        resp = self.responses()
        n = next(iter(res.values())).shape[0]
        cons = {k: meta for k, (kind, meta) in resp.items() if kind == "con"}
        layout = PenaltyLayout.from_meta(cons, w_alpha, w_beta,
                                         lambda name, meta: self._is_control_link(meta["source"]))
        J = np.zeros(n)
        for k, (kind, meta) in resp.items():
            if kind == "obj":
                J = J + scale(res[k][:, 0], meta)
        g = layout.flatten({k: scale(res[k], meta) for k, meta in cons.items()}, n)
        return layout(J, g, FAIL_PENALTY)

    def _is_control_link(self, src):
        """Is the constraint with this source a control-continuity residual (a w_alpha term of eq. 5)?"""
        from mdo.optimize.penalty import control_link_names, is_control_continuity
        return is_control_continuity(self._rel(src), control_link_names(self.traj))

