"""Refinement: re-propagate a solution adaptively (DOP853 or RK45, 1e-9) and report
every defect, final-condition error and path-bound violation."""
from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from mdo.transcription.timing import fed_initial_times
from mdo.transcription.history import simulate
from mdo.transcription.ode_nodes import evaluate_nodes, node_outputs

_log = logging.getLogger(__name__)

# what failed, said in words: the segment re-propagated from its own initial state (the NLP's variable), or
# flown on from the end of the previous segment (the continuous trajectory)
_FAILED = {"own": "propagation failed from its own initial state",
           "flown": "propagation failed, flown on from the previous segment's end"}


@dataclass
class RefinementReport:
    method: str
    rtol: float
    defects: list = field(default_factory=list)  # (phase, segment, state, defect, defect/ref)
    final_errors: list = field(default_factory=list)  # (phase, name, value, target, error)
    violations: list = field(default_factory=list)  # (phase, name, kind, bound, worst, abs, rel)
    final_state: dict = field(default_factory=dict)  # {phase: {state: value}}
    failed: list = field(default_factory=list)  # (phase, segment, 'own' | 'flown'): propagation failed
    nfev: int = 0

    @property
    def max_scaled_defect(self):
        return max((abs(d[4]) for d in self.defects), default=0.0)

    @property
    def max_relative_violation(self):
        return max((v[6] for v in self.violations), default=0.0)

    def summary(self) -> str:
        lines = [f"refinement with {self.method} at rtol {self.rtol:g} ({self.nfev} ODE evaluations)"]
        lines.append(f"  max scaled defect {self.max_scaled_defect:.3g}")
        for ph, name, val, tgt, err in self.final_errors:
            lines.append(f"  final {ph}.{name}: {val:.9g} (target {tgt:.9g}, error {err:.3g})")
        for ph, seg, kind in self.failed:
            lines.append(f"  {ph} segment {seg}: {_FAILED[kind]} (values are NaN)")
        for ph, name, kind, b, worst, a, r in self.violations:
            lines.append(f"  {ph}.{name} {kind} bound {b:.6g} violated: worst {worst:.6g} "
                         f"(by {a:.3g}, {100 * r:.3g} %)")
        if not self.violations:
            lines.append("  no path-bound violation")
        return "\n".join(lines)


def certify(report: RefinementReport, final_tolerances: dict, max_violation: float) -> list[str]:
    """Why the refined solution is not certified; an empty list when it is.

    final_tolerances: {name: tolerance} on |error| of the boundary equalities, the name as
    the report gives it ('final:h') or with its phase ('rocket.final:h'); equalities not named
    are not checked. max_violation: the largest relative bound violation accepted along the
    flown path (states, path constraints, boundary inequalities). A failed propagation is never
    certified.
    """
    reasons = [f"{ph} segment {seg}: {_FAILED[kind]}" for ph, seg, kind in report.failed]
    for ph, name, val, target, err in report.final_errors:
        tol = final_tolerances.get(f"{ph}.{name}", final_tolerances.get(name))
        if tol is not None and not abs(err) <= tol:
            reasons.append(f"{ph}.{name}: error {err:.4g} exceeds {tol:.4g}")
    for ph, name, kind, bound, worst, _, rel in report.violations:
        if not rel <= max_violation:
            reasons.append(f"{ph}.{name} {kind} bound {bound:.6g}: worst {worst:.6g} ({100 * rel:.3g} % > "
                           f"{100 * max_violation:.3g} %)")
    return reasons


def _values(ph, x, u, params, name, t=None, t_initial=None):
    spec = ph.spec
    if name in spec.state_names:
        return x[spec.state_names.index(name)]
    if name in spec.control_names:
        return u[spec.control_names.index(name)]
    N = ph.numerics
    return node_outputs(evaluate_nodes(N, x, u, N.param_values(params), t, t_initial), [name])[name]


def refine(traj, guess, method="DOP853", rtol=1e-9, samples_per_segment=50) -> RefinementReport:
    rep = RefinementReport(method, rtol)
    params = guess.get("parameters")
    own = simulate(traj, guess, method, rtol, 2, chain=False)
    rep.nfev += sum(s["nfev"] for s in own)
    rep.failed += [(s["phase"], s["segment"], "own") for s in own if s["status"] < 0]
    # defects: end of each segment vs the start of the next (within and across linked phases)
    for a, b in zip(own[:-1], own[1:]):
        pa, pb = traj.phases[a["phase"]], traj.phases[b["phase"]]
        if a["phase"] != b["phase"] and (a["phase"], b["phase"]) not in traj.links:
            continue
        for j, s in enumerate(pb.spec.states):
            if s.name not in pa.spec.state_names or b["x_start_own"] is None:
                continue
            xa = a["x_end"][pa.spec.state_names.index(s.name)]
            dfc = xa - b["x_start_own"][j]
            rep.defects.append((b["phase"], b["segment"], s.name, float(dfc), float(dfc / (s.defect_ref or s.ref))))
    flown = simulate(traj, guess, method, rtol, samples_per_segment, chain=True)
    fed = fed_initial_times(traj, guess)  # a phase after a link: its ODE's 'time' starts at the previous end
    rep.nfev += sum(s["nfev"] for s in flown)
    rep.failed += [(s["phase"], s["segment"], "flown") for s in flown if s["status"] < 0]
    for pn, ph in traj.phases.items():
        segs = [s for s in flown if s["phase"] == pn]
        spec = ph.spec
        x = np.concatenate([s["x"] for s in segs], axis=1)
        u = (np.concatenate([np.array([s["controls"](t) for t in s["t"]]).T for s in segs], axis=1)
             if spec.controls else np.zeros((0, x.shape[1])))
        rep.final_state[pn] = {s.name: float(segs[-1]["x_end"][j]) for j, s in enumerate(spec.states)}
        xe = segs[-1]["x_end"][:, None]
        ue = u[:, -1:]
        xs, us = segs[0]["x_start"][:, None], u[:, :1]
        tp = np.concatenate([s["t"] for s in segs]) - segs[0]["t_phase_start"]  # since the phase's start
        for bc in spec.boundary_constraints:
            xx, uu, tt = (xe, ue, tp[-1:]) if bc.loc == "final" else (xs, us, tp[:1])
            val = float(_values(ph, xx, uu, params, bc.name, tt, fed.get(pn))[0])
            if bc.equals is not None:
                rep.final_errors.append((pn, f"{bc.loc}:{bc.name}", val, float(bc.equals), val - float(bc.equals)))
            else:
                for kind, bnd in (("lower", bc.lower), ("upper", bc.upper)):
                    if bnd is None:
                        continue
                    err = (bnd - val) if kind == "lower" else (val - bnd)
                    if err > 0:
                        rep.violations.append((pn, f"{bc.loc}:{bc.name}", kind, float(bnd), val, float(err),
                                               float(err / max(abs(bnd), 1e-30))))
        checks = {(s.name, s.lower, s.upper): s.ref for s in spec.states}
        for pc in spec.path_constraints:
            checks.setdefault((pc.name, pc.lower, pc.upper), pc.ref)
        checks = [(n, lo, hi, ref) for (n, lo, hi), ref in checks.items()]
        for name, lo, hi, ref in checks:
            v = _values(ph, x, u, params, name, tp, fed.get(pn))
            for kind, bnd in (("lower", lo), ("upper", hi)):
                if bnd is None:
                    continue
                over = (bnd - v) if kind == "lower" else (v - bnd)
                k = int(np.argmax(over))
                if over[k] > 0:
                    rep.violations.append((pn, name, kind, float(bnd), float(v[k]), float(over[k]),
                                           float(over[k] / max(abs(bnd), ref))))
    _log.debug("%s", rep.summary())
    return rep
