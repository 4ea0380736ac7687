"""Exact propagation derivatives against finite differences.

1. The ascent (studies/ssto_ascent.yaml, 2 + 4 segments, RK4) from the heuristic start, solved by
   the study's SLSQP with the propagation's partials by forward sensitivities of the RK map
   (derivatives='exact') and by batched central differences ('fd'): derivative evaluations (one
   per SLSQP iteration), model evaluations, wall time, m_p of the NLP and after the refinement;
   and the cost of one propagation Jacobian of each phase at the start.
2. The cost of one propagation Jacobian on the ascent's 4x finer grid (8 + 16 segments).
3. The same for dymos's MinTimeClimbODE (numpy components, no compiled kernels), 8 segments.
4. The exact Jacobian of 1. against central differences at three relative steps (_jacobian_agreement).
With --perturbed, the NLP of 1. also from the heuristic laws with perturbed angles of attack
(deg, phase 1 and 2; the starts of the earlier perturbed-start study; several minutes).
With --perturbed --polish, each of those starts (and the heuristic's) is solved by the study pipeline
(mdo.study.pipeline.solve_guess) with `nlp.polish: ipopt`: SLSQP, then IPOPT from SLSQP's solution, and
the largest difference in m_p between the two kinds of derivatives.
With --perturbed --fd-steps A,B,..., each of those starts is solved with central differences only, at each
of those relative steps (the phases' fd_step, by default 1e-5), by the study's SLSQP (or, with --polish,
by the pipeline with the polish): how far m_p moves when only the differences' step changes, against the
exact-vs-FD difference.
The last line is JSON.

    python benchmarks/bench_sensitivities.py [--perturbed [--polish] [--fd-steps 3e-6,1e-5,3e-5]]
"""
from __future__ import annotations

import argparse
import json
import logging
import sys
import time

import numpy as np

from mdo.blas_threads import limit_blas_threads
from mdo.workdir import use_temporary_workdir

use_temporary_workdir()  # OpenMDAO's <problem>_out folders out of the working tree
limit_blas_threads()  # one BLAS thread, as the platform's own runs have (mdo.blas_threads)


from disciplines import ascent
from mdo.study import build as B
from mdo.transcription import MultipleShooting
from mdo.transcription.guess import set_guess, single_to_multiple

MS = MultipleShooting()


def _problem(derivatives, scale=1, fd_step=None):
    st = ascent.study()
    st.extra["phase_options"] = {"derivatives": derivatives, **({} if fd_step is None else {"fd_step": fd_step})}
    for ph in st.phases.values():
        ph.segments *= scale
    prob, traj = B.build_problem(st, "multiple", driver=True)
    traj.study = st
    return prob, traj


def _phase_jacobians(prob, traj, derivatives):
    """Per phase, a function of no arguments computing its propagation Jacobian at the heuristic start."""
    st = traj.study
    set_guess(prob, traj, single_to_multiple(traj, ascent._heuristic_start(st, traj, None)))
    prob.run_model()
    out = {}
    for name, ph in traj.phases.items():
        comp = ph._get_subsystem("propagate")
        N = comp.options["numerics"]
        z, pv = comp._z(comp._inputs), comp._pvals(comp._inputs)
        f = MS.exact_jacobian if derivatives == "exact" else MS.fd_jacobian
        out[name] = lambda f=f, N=N, z=z, pv=pv, comp=comp: f(N, z, pv, comp._derivs)
    return out


def _jacobian_ms(prob, traj, derivatives, repeat=5):
    """Milliseconds per propagation Jacobian of each phase at the heuristic start."""
    out = {}
    for name, f in _phase_jacobians(prob, traj, derivatives).items():
        f()
        t = time.perf_counter()
        for _ in range(repeat):
            f()
        out[name] = (time.perf_counter() - t) / repeat * 1e3
    return out


def _jacobian_agreement(steps=(1e-4, 1e-5, 1e-6)):
    """The exact propagation Jacobian against central differences at each relative step, at the heuristic start:
    per phase, the largest difference relative to the largest entry of its row, at each step, and over the
    entries the largest of the smallest difference over the steps (each entry against its best step: the
    differences' truncation error falls with the step and their rounding error grows)."""
    exact = {k: f()[1] for k, f in _phase_jacobians(*_problem("exact"), "exact").items()}
    fd = {h: {k: f()[1] for k, f in _phase_jacobians(*_problem("fd", fd_step=h), "fd").items()} for h in steps}
    out = {}
    for name, J in exact.items():
        scale = np.maximum(np.abs(J).max(axis=-1, keepdims=True), 1e-300)
        d = {h: np.abs(fd[h][name] - J) / scale for h in steps}
        out[name] = {**{f"fd_step_{h:g}": float(f"{np.max(v):.3g}") for h, v in d.items()},
                     "best_step_per_entry": float(f"{np.max(np.min(np.stack(list(d.values())), axis=0)):.3g}")}
    return out


def _min_time_climb_jacobian_ms(repeat=3):
    """ms per propagation Jacobian of a MinTimeClimbODE phase, {'exact': .., 'fd': ..}; None without dymos."""
    try:
        from dymos.examples.min_time_climb.min_time_climb_ode import MinTimeClimbODE
    except ImportError:
        return None
    from mdo.transcription.phase import Phase
    ph = Phase(MinTimeClimbODE, num_segments=8, num_control_nodes=3, steps_per_segment=10, method="rk4",
               num_path_points=3)
    for name, src, ref in (("r", "flight_dynamics.r_dot", 1e5), ("h", "flight_dynamics.h_dot", 1e4),
                           ("v", "flight_dynamics.v_dot", 1e2), ("gam", "flight_dynamics.gam_dot", 1.0),
                           ("m", "prop.m_dot", 1e4)):
        ph.add_state(name, rate_source=src, ref=ref)
    ph.add_control("alpha", lower=-0.14, upper=0.14, ref=0.1)
    for p, v, u in (("S", 49.2386, "m**2"), ("Isp", 1600.0, "s"), ("throttle", 1.0, None)):
        ph.add_parameter(p, v, units=u)
    N = ph.numerics
    rng = np.random.default_rng(0)
    z = np.column_stack([rng.uniform(0, 1e5, 8), rng.uniform(1e3, 1e4, 8), rng.uniform(150, 300, 8),
                         rng.uniform(0, 0.2, 8), rng.uniform(1.7e4, 1.9e4, 8), rng.uniform(0, 0.05, (8, 3)),
                         np.full(8, 20.0)])
    pv = N.param_values()
    out = {}
    for kind, f in (("exact", MS.exact_jacobian), ("fd", MS.fd_jacobian)):
        f(N, z, pv)
        t = time.perf_counter()
        for _ in range(repeat):
            f(N, z, pv)
        out[kind] = round((time.perf_counter() - t) / repeat * 1e3, 2)
    return out


PERTURBED = ((5.2, 20.0), (4.8, 20.5), (5.0, 19.0), (5.0, 21.0), (4.5, 20.0), (5.5, 20.0), (5.3, 20.3),
             (5.4, 20.7))


def _solve(deriv, alpha_deg=None, fd_step=None):
    prob, traj = _problem(deriv, fd_step=fd_step)
    laws = None if alpha_deg is None else ascent.heuristic_laws(alpha=np.radians(alpha_deg))
    try:
        r = ascent.solve(prob, traj, laws=laws)
    except Exception as exc:  # a failed solve is a figure too
        return {"error": f"{type(exc).__name__}: {exc}"[:300]}
    return {"success": bool(r["success"]), "m_p_kg": round(float(r["m_p_nlp"]), 2),
            "m_p_refined_kg": round(float(r["m_p_refined"]), 2), "model_evals": int(r["model_evals"]),
            "deriv_evals": int(r["deriv_evals"]), "wall_s": round(float(r["wall_s"]), 3)}


def _solve_polished(deriv, alpha_deg=None, fd_step=None):
    """The study pipeline's solve of one start with nlp.polish: ipopt."""
    from mdo.study import pipeline

    prob, traj = _problem(deriv, fd_step=fd_step)
    st = traj.study
    st.nlp.polish = "ipopt"
    laws = None if alpha_deg is None else ascent.heuristic_laws(alpha=np.radians(alpha_deg))
    guess = traj.transcription.complete_guess(traj, ascent._heuristic_start(st, traj, laws))
    prob.cleanup()
    t = time.perf_counter()
    try:
        r = pipeline.solve_guess(st, guess, reshoot=False, label=f"{deriv} {alpha_deg}")
    except Exception as exc:  # a failed solve is a figure too
        return {"error": f"{type(exc).__name__}: {exc}"[:300]}
    return {"certified": bool(r["certified"]), "driver": r["driver"], "m_p_kg": round(float(r["objective_nlp"]), 2),
            "solves": [f"{x['driver']} {'converged' if x['nlp_success'] else 'not converged'}" for x in r["rounds"]],
            "model_evals": int(r["model_evals"]), "wall_s": round(time.perf_counter() - t, 2)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--perturbed", action="store_true", help="also the perturbed heuristic starts")
    ap.add_argument("--polish", action="store_true",
                    help="with --perturbed: only the starts, by the study pipeline with nlp.polish: ipopt")
    ap.add_argument("--fd-steps", type=lambda v: [float(x) for x in v.split(",")], default=None,
                    help="with --perturbed: only the starts, with central differences at each of these relative "
                         "steps (comma-separated)")
    args = ap.parse_args(argv)
    if args.fd_steps:
        if not args.perturbed:
            ap.error("--fd-steps goes with --perturbed")
        logging.basicConfig(level=logging.WARNING)
        solve = _solve_polished if args.polish else _solve
        runs = {}
        for a in (None,) + PERTURBED:
            key = "heuristic" if a is None else f"{a[0]}/{a[1]} deg"
            runs[key] = {f"{h:g}": solve("fd", a, fd_step=h) for h in args.fd_steps}
            print(key, runs[key], flush=True)
        spread = {k: round(max(r["m_p_kg"] for r in v.values()) - min(r["m_p_kg"] for r in v.values()), 2)
                  for k, v in runs.items() if all("m_p_kg" in r for r in v.values())}
        print(json.dumps({"fd_steps": runs, "m_p_spread_over_steps_kg": spread,
                          "m_p_spread_over_steps_kg_max": max(spread.values()) if spread else None}))
        return 0
    if args.polish:
        if not args.perturbed:
            ap.error("--polish goes with --perturbed")
        logging.basicConfig(level=logging.WARNING)
        runs = {}
        for a in (None,) + PERTURBED:
            key = "heuristic" if a is None else f"{a[0]}/{a[1]} deg"
            runs[key] = {d: _solve_polished(d, a) for d in ("exact", "fd")}
            print(key, runs[key], flush=True)
        diffs = {k: round(abs(v["exact"]["m_p_kg"] - v["fd"]["m_p_kg"]), 2) for k, v in runs.items()
                 if "m_p_kg" in v["exact"] and "m_p_kg" in v["fd"]}
        print(json.dumps({"polished": runs, "m_p_diff_exact_fd_kg": diffs,
                          "m_p_diff_exact_fd_kg_max": max(diffs.values()) if diffs else None}))
        return 0
    logging.basicConfig(level=logging.WARNING)
    figures = {}
    fine = {}
    for deriv in ("exact", "fd"):
        prob, traj = _problem(deriv, scale=4)
        fine[deriv] = {k: round(v, 2) for k, v in _jacobian_ms(prob, traj, deriv, repeat=3).items()}
    figures["fine_grid_8_16_jacobian_ms"] = fine
    figures["min_time_climb_8seg_jacobian_ms"] = _min_time_climb_jacobian_ms()
    figures["jacobian_exact_vs_fd_row_rel"] = _jacobian_agreement()
    print(figures, flush=True)
    for deriv in ("exact", "fd"):
        prob, traj = _problem(deriv)
        figures[deriv] = dict(_solve(deriv), jacobian_ms={k: round(v, 2) for k, v in
                                                          _jacobian_ms(prob, traj, deriv).items()})
        print(deriv, figures[deriv], flush=True)
    if args.perturbed:
        figures["perturbed"] = {}
        for a in PERTURBED:
            key = f"{a[0]}/{a[1]} deg"
            figures["perturbed"][key] = {d: _solve(d, a) for d in ("exact", "fd")}
            print(key, figures["perturbed"][key], flush=True)
    if all("m_p_kg" in figures.get(k, {}) for k in ("exact", "fd")):
        figures["m_p_diff_kg"] = round(figures["exact"]["m_p_kg"] - figures["fd"]["m_p_kg"], 2)
        figures["wall_ratio_exact_over_fd"] = round(figures["exact"]["wall_s"] / figures["fd"]["wall_s"], 3)
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
