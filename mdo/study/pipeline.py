"""First guess -> multiple shooting -> NLP -> refinement -> certification, with grid growth.

A solution the adaptive re-propagation does not certify is mostly the fixed-step grid's error (a start that
converges to long segments leaves tens of metres of RK4 error in the final altitude). Each further round
multiplies every phase's steps per segment by the study's `growth` (kept a multiple of its path intervals) and
re-solves from the last solution, which does not depend on the grid (segment states, control nodes,
durations). An NLP that does not converge ends the rounds: a finer grid does not mend a diverged iterate.

A fallback driver (the study's `nlp.fallback: ipopt`): an NLP the study's optimizer (SLSQP) does not converge
is solved again, from the same start on the same grid, by IPOPT (mdo.optimize.ipopt), with the adaptive barrier
update and, if that does not converge either, the monotone one. Starts far from feasible need it: with
segments stopped at the edge of the model's domain the equality constraints' Jacobian loses rank and SLSQP
stops ("singular matrix C in LSQ subproblem"); with a final mass at the propellant-depletion floor it stalls
at its iteration limit. IPOPT's interior point and restoration phase get out of most such starts
(docs/study-format.md, `nlp`). A start SLSQP converges never reaches the fallback, so its result is the same
with or without it.

A polish (`nlp.polish: ipopt`): an NLP SLSQP does converge is solved again by IPOPT from SLSQP's solution at
`nlp.polish_tol`. SLSQP's test is on the step's change in the objective, with the constraints met to its tol;
IPOPT's is on the optimality conditions. The polished solution is the round's if IPOPT converges, or if it
stops short at a certified point better than SLSQP's (`_round_result`); otherwise SLSQP's stays.
"""
from __future__ import annotations

import contextlib
import importlib.util
import io
import logging
import os
import time

import numpy as np

from mdo.study.build import build_problem, gradient_driver, grown_steps
from mdo.study.spec import Study
from mdo.transcription.guess import get_guess, set_guess, single_to_multiple
from mdo.transcription.history import history_table
from mdo.transcription.refine import certify, refine

_log = logging.getLogger(__name__)


def refined_objective(study: Study, report, nlp_value: float, solution: dict | None = None) -> float:
    """The objective on the refined (adaptive) trajectory where it is a state at a phase end (plus its vehicle
    terms at the solution's design: the refinement re-flies the trajectory, not the vehicle)."""
    o = study.objective
    final = report.final_state.get(o.phase, {})
    if o.loc == "final" and o.name in final and np.isfinite(final[o.name]):
        vehicle = (solution or {}).get("vehicle", {})
        terms = sum(w * float(np.ravel(vehicle[k])[0]) for k, w in o.vehicle_terms.items())
        return float(o.scale * final[o.name] + o.offset + terms)
    return float(nlp_value)


def payload_figures(study: Study, prob, report, solution: dict, reasons: list) -> dict:
    """A co-design solution's payload, NLP and refined ({} without a payload); a required payload (lower,
    equals) the refined trajectory misses by more than certification.max_violation (relative to the larger of
    the requirement and the payload's driver scale) is one more reason it is not certified."""
    o = study.objective
    if not o.has_payload:
        return {}
    out = {"payload_nlp": float(np.ravel(prob.get_val("objective.payload"))[0]),
           "payload_refined": o.payload_of(report.final_state, solution.get("vehicle", {}))}
    p = out["payload_refined"]
    tol = study.certification.max_violation
    for kind, bound in (("lower", o.payload_lower), ("equals", o.payload_equals)):
        if bound is None:
            continue
        scale = max(abs(bound), o.payload_ref or o.ref)
        op = ">=" if kind == "lower" else "=="
        if p is None or not np.isfinite(p):
            reasons.append(f"no refined payload to hold the required {op} {bound:g} {o.units or ''}")
            continue
        miss = (bound - p) if kind == "lower" else abs(p - bound)
        if miss > tol * scale:
            reasons.append(f"refined payload {p:.6g} {o.units or ''} misses the required {op} {bound:g} by "
                           f"{miss:.3g} (tolerance {tol * scale:.3g})")
    return out


def nlp_path(prob, traj) -> dict:
    """The NLP's own trajectory at its path points: {"time", "phase", "segment", states, controls, ODE outputs}
    (time from the start of the first phase)."""
    rows = []
    t0 = 0.0
    for pn, ph in traj.phases.items():
        spec, N = ph.spec, ph.numerics
        t = np.asarray(prob.get_val(f"{pn}.propagate.path:time"), dtype=float)
        n = t.size
        row = {"time": t0 + t, "phase": np.full(n, pn, dtype=object),
               "segment": np.repeat(np.arange(N.nseg), N.npath)}
        for s in spec.states:
            row[s.name] = np.asarray(prob.get_val(f"{pn}.propagate.path:states:{s.name}"), dtype=float)
        for c in spec.controls:
            row[c.name] = np.asarray(prob.get_val(f"{pn}.propagate.path:controls:{c.name}"), dtype=float)
        for prom in N.cache.get(1).output_meta:
            if "." not in prom and prom not in row:
                v = np.asarray(prob.get_val(f"{pn}.ode.{prom}"), dtype=float).ravel()
                if v.size == n:
                    row[prom] = v
        rows.append(row)
        t0 += float(np.sum(prob.get_val(f"{pn}.design.t_duration")))
    return history_table(rows)


def _drop_unchecked_bounds(study: Study, traj, report) -> None:
    """Forget path violations of the state bounds the study holds at segment starts only (the paper's reading
    of the phase-1 speed bound); a path constraint of the same name is still checked (its own bounds)."""
    skip = set(study.certification.bounds_at_segment_starts_only)
    if not skip:
        return
    kept = []
    for v in report.violations:
        ph, name, kind, bound = v[:4]
        if f"{ph}.{name}" in skip:
            spec = traj.phases[ph].spec
            st = next(s for s in spec.states if s.name == name)
            held_by_path = any(pc.name == name and getattr(pc, kind) == bound for pc in spec.path_constraints)
            if getattr(st, kind) == bound and not held_by_path:
                continue
        kept.append(v)
    report.violations = kept


def solve_round(study: Study, prob, traj, start: dict, label: str = "solve") -> dict:
    """One NLP solve of `prob` (set up, its Trajectory `traj`) from `start`, refined and checked. Returns the
    round's figures; the solution, the refinement report, the Trajectory and the NLP's path under
    'solution', '_report', '_traj', '_nlp_path'."""
    cert = study.certification
    set_guess(prob, traj, start)
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()) as said:  # scipy's banner: the result is logged below
        prob.run_driver()
    if said.getvalue().strip():
        _log.debug("%s: the driver said: %s", label, said.getvalue().strip())
    res = prob.driver.result
    t_nlp = time.perf_counter() - t0
    sol = get_guess(prob, traj)
    J = float(np.asarray(prob.get_val("objective.J")).ravel()[0])
    path = nlp_path(prob, traj)
    report = refine(traj, sol, method=cert.method, rtol=cert.rtol)
    _drop_unchecked_bounds(study, traj, report)
    reasons = certify(report, cert.final_tolerances, cert.max_violation)
    payload = payload_figures(study, prob, report, sol, reasons)
    if not res.success:
        reasons = ["the NLP did not converge: " + str(getattr(res, "exit_status", "") or "")] + reasons
    return {"success": bool(res.success), "objective_nlp": J, "objective_refined": refined_objective(study, report, J, sol),
            "model_evals": int(getattr(res, "model_evals", 0) or 0),
            "deriv_evals": int(getattr(res, "deriv_evals", 0) or 0), "nlp_s": t_nlp,
            "final_errors": {f"{ph}.{name}": float(err) for ph, name, _, _, err in report.final_errors},
            "max_violation": float(report.max_relative_violation), "reasons": reasons, **payload,
            "solution": sol, "_report": report, "_traj": traj, "_nlp_path": path}


#: IPOPT's barrier updates the fallback tries in turn: with the adaptive one most far starts of the ascent
#: converge, and about half of those it does not converge the monotone one does
FALLBACK_BARRIERS = ("adaptive", "monotone")


_WARNED = set()


def fallback_available(study: Study, role: str = "fallback") -> bool:
    """Whether the study's fallback (or, role 'polish', its polish) driver can run here: IPOPT needs the optional
    extra `ipopt` (cyipopt). Without it that step is skipped, with one warning per process, and the study runs as
    with `none`."""
    kind = study.nlp.fallback if role == "fallback" else study.nlp.polish
    if kind == "none":
        return False
    if importlib.util.find_spec("cyipopt") is not None:
        return True
    if (role, kind) not in _WARNED:
        _WARNED.add((role, kind))
        what = "NLPs SLSQP does not converge are not solved again" if role == "fallback" else \
            "SLSQP's solutions are not polished"
        _log.warning("the study's NLP %s %r needs the optional extra 'ipopt' (cyipopt), which is not installed: %s",
                     role, kind, what)
    return False


def fallback_driver(study: Study, recorder: str | None = None, mu_strategy: str = FALLBACK_BARRIERS[0],
                    role: str = "fallback"):
    """The study's IPOPT driver for its fallback (nlp.fallback, at nlp.fallback_tol) or, role 'polish', its polish
    (nlp.polish, at nlp.polish_tol): IPOPT's barrier update `mu_strategy`, total colouring and, given a path, a
    recorder of the objective and the design variables (as build_problem records the first driver); None where
    the study has no such step or it cannot run here."""
    n = study.nlp
    if not fallback_available(study, role):
        return None
    from mdo.optimize.ipopt import IpoptDriver

    tol = n.fallback_tol if role == "fallback" else n.polish_tol
    return gradient_driver(IpoptDriver(max_iter=n.fallback_maxiter, tol=tol, mu_strategy=mu_strategy), recorder)


def _solve_start(study: Study, steps, guess: dict, reshoot: bool, rec: str | None, label: str) -> list[dict]:
    """One round: the study's driver on the grid `steps` from `guess` (re-shot into multiple shooting if asked);
    if it converges and the study asks for a polish, IPOPT from its solution; if it does not converge, the
    fallback driver from the same start, with each of FALLBACK_BARRIERS in turn until one converges. Returns the
    solves' figures in order."""
    prob, traj = build_problem(study, "multiple", steps=steps, recorder=rec)
    start = single_to_multiple(traj, guess) if reshoot else guess
    outs = [dict(solve_round(study, prob, traj, start, label), driver=study.nlp.optimizer)]
    prob.cleanup()
    if outs[0]["success"]:
        if fallback_available(study, "polish"):
            prec = None if rec is None else rec[:-len(".sql")] + "_polish.sql"
            prob, traj = build_problem(study, "multiple", steps=steps,
                                       driver=fallback_driver(study, prec, "monotone", role="polish"))
            outs.append(dict(solve_round(study, prob, traj, outs[0]["solution"], label), driver="ipopt polish"))
            prob.cleanup()
        return outs
    if not fallback_available(study):
        return outs
    for mu in FALLBACK_BARRIERS:
        _log.info("%s: %s did not converge (%s); solving again with the fallback %s (%s barrier update)", label,
                  outs[-1]["driver"], outs[-1]["reasons"][0], study.nlp.fallback, mu)
        frec = None if rec is None else rec[:-len(".sql")] + f"_{study.nlp.fallback}_{mu}.sql"
        prob, traj = build_problem(study, "multiple", steps=steps, driver=fallback_driver(study, frec, mu))
        outs.append(dict(solve_round(study, prob, traj, start, label), driver=study.nlp.fallback, barrier=mu))
        prob.cleanup()
        if outs[-1]["success"]:
            break
    return outs


def _round_result(solves: list[dict]) -> dict:
    """The round's result: its last converged solve. A polish that stopped short of IPOPT's tolerance still
    replaces SLSQP's solution where the refinement certifies its point and its refined objective is lower: the
    certification is what every answer of the platform rests on, and IPOPT's tolerance is far tighter than
    SLSQP's. On the ascent, from the heuristic's SLSQP solution (196 265.7 kg, exact derivatives) IPOPT reaches a
    local solution near 196 249 kg, and there its dual infeasibility jumps between 5e-5 and 2e-2 until its
    iteration limit. Such a result keeps the polish's exit status under 'polish_stopped'."""
    done = next((o for o in reversed(solves) if o["success"]), solves[-1])
    last = solves[-1]
    if last is done or last["driver"] != "ipopt polish":
        return done
    polish_certified = last["reasons"][1:] == []  # an unconverged solve's first reason is the NLP's status
    if polish_certified and last["objective_refined"] < done["objective_refined"]:
        return dict(last, success=True, reasons=[], polish_stopped=last["reasons"][0])
    return done


def solve_guess(study: Study, guess: dict, reshoot: bool = True, recorder_dir: str | None = None,
                label: str = "solve") -> dict:
    """Converge and certify one first guess, growing the grid until certified (see the module docstring).
    Returns the last round's figures (solve_round) with 'certified', 'rounds' and the totals (every solve's,
    the fallback's included); 'driver' names the driver whose solution it is."""
    cert = study.certification
    steps = tuple(ph.steps_per_segment for ph in study.phases.values())
    t0 = time.perf_counter()
    rounds, evals, devals, out = [], 0, 0, {}
    for k in range(cert.max_rounds):
        rec = None if recorder_dir is None else os.path.join(recorder_dir, f"{label}_round{k + 1}.sql")
        solves = _solve_start(study, steps, guess, reshoot and k == 0, rec, label)
        for out in solves:
            evals += out["model_evals"]
            devals += out["deriv_evals"]
            rounds.append({"steps": list(steps), "driver": out["driver"], "nlp_success": out["success"],
                           "nlp_s": out["nlp_s"], "model_evals": out["model_evals"], "reasons": out["reasons"],
                           **({"barrier": out["barrier"]} if "barrier" in out else {})})
        out = _round_result(solves)
        if not out["success"] or not out["reasons"]:
            break
        _log.info("%s: steps %s not certified: %s", label, steps, "; ".join(out["reasons"]))
        guess = out["solution"]
        steps = grown_steps(study, steps, cert.growth)
    out.update(certified=not out["reasons"], rounds=rounds, model_evals=evals, deriv_evals=devals,
               wall_s=time.perf_counter() - t0)
    _log.info("%s: %s, objective %.6g (refined %.6g), %d model evaluations, %.1f s", label,
              "certified" if out["certified"] else "not certified", out["objective_nlp"],
              out["objective_refined"], evals, out["wall_s"])
    return out
