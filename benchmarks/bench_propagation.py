"""Propagation and transcription throughput on the paper's ascent case.

Prints:
- single-shooting trajectory evaluations per second at batch 1, 20 and 200
  (the NLP's grid, and a coarse grid of the kind a global search would use), and at batch 20
  on the NLP's grid with the generic (uncompiled) ODE kernel as the same-run baseline;
- the time of one objective + constraints + Jacobian evaluation of the
  multiple-shooting NLP (run_model + colored compute_totals);
- the time to solution from the heuristic start (heuristic + SLSQP), the
  propellant mass found, and the refinement figures.
The last line is one JSON object.

    python benchmarks/bench_propagation.py [--quick]
"""
from __future__ import annotations

import argparse
import contextlib
import io
import json
import logging
import sys
import time
import warnings

import numpy as np

from mdo.blas_threads import limit_blas_threads
from mdo.workdir import use_temporary_workdir

use_temporary_workdir()  # OpenMDAO's <problem>_out folders out of the working tree
limit_blas_threads()  # one BLAS thread, as the platform's own runs have (mdo.blas_threads)



def _single_shooting_rate(steps, method, n, repeats, rounds=3, jit=True):
    import os
    os.environ["MDO_JIT"] = "1" if jit else "0"  # read when the propagators build their kernels
    try:
        return _rate(steps, method, n, repeats, rounds)
    finally:
        os.environ["MDO_JIT"] = "1"


def _rate(steps, method, n, repeats, rounds):
    from disciplines import ascent as A
    from mdo.transcription.heuristic import heuristic_guess
    from mdo.transcription.guess import set_guess
    prob, traj = A.build_problem("single", driver=True, steps=steps, method=method,
                                 num_path_points=(steps[0] + 1, steps[1] + 1))
    hr = heuristic_guess(traj, A.heuristic_laws(), A.INITIAL)
    set_guess(prob, traj, hr.guess)
    prob.final_setup()
    dv0 = prob.driver.get_design_var_values(driver_scaling=False)
    rng = np.random.default_rng(0)
    # distinct members up to 1 % below the heuristic point: above it the full throttle would leave the
    # engine's domain (throttle <= 1), which the engine FMU refuses
    dv = {k: np.tile(np.asarray(v).ravel(), (n, 1)) * (1 - 0.01 * rng.uniform(0, 1, (n, np.size(v))))
          for k, v in dv0.items()}
    traj.evaluate_design_batch(dv)  # builds the evaluators for this batch size
    # best of several rounds: the machine is shared, and the slowest rounds measure the neighbours
    best = np.inf
    for _ in range(rounds):
        t = time.perf_counter()
        for _ in range(repeats):
            traj.evaluate_design_batch(dv)
        best = min(best, (time.perf_counter() - t) / repeats)
    return n / best


def _nlp_eval_jac_ms(fd_in_compute, repeats=10):
    """One objective + constraints + Jacobian evaluation through the driver's own functions (the
    calls SLSQP makes, with the driver's total coloring), timed at the point a short run reached."""
    from disciplines import ascent as A
    from mdo.transcription.guess import set_guess, single_to_multiple
    from mdo.transcription.heuristic import heuristic_guess
    prob, traj = A.build_problem("multiple", maxiter=3, fd_in_compute=fd_in_compute)
    hr = heuristic_guess(traj, A.heuristic_laws(), A.INITIAL)
    set_guess(prob, traj, single_to_multiple(traj, hr.guess))
    with contextlib.redirect_stdout(io.StringIO()):  # the 3-iteration run's "Iteration limit reached"
        prob.run_driver()  # sets up the driver's functions and computes the coloring
    drv = prob.driver
    vals = drv.get_design_var_values()
    x = np.concatenate([np.ravel(vals[name]) for name in drv._dvlist])

    def one():
        drv._objfunc(x)
        drv._gradfunc(x)

    one()
    best = np.inf
    for _ in range(3):
        t = time.perf_counter()
        for _ in range(repeats):
            one()
        best = min(best, (time.perf_counter() - t) / repeats)
    return best * 1e3, drv._coloring_info.coloring.total_solves()


def _solve():
    from disciplines import ascent as A
    prob, traj = A.build_problem("multiple", maxiter=600)
    t = time.perf_counter()
    res = A.solve(prob, traj)
    res["total_s"] = time.perf_counter() - t
    return res


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="skip the full solve")
    args = ap.parse_args(argv)
    warnings.filterwarnings("ignore")
    logging.basicConfig(level=logging.WARNING)
    figs = {}
    for label, steps, method in (("", (20, 15), "rk4"), ("_coarse_bs3x5", (5, 5), "bs3")):
        for n, rep in ((1, 10), (20, 10), (200, 2)):
            rate = _single_shooting_rate(steps, method, n, rep)
            figs[f"traj_per_s_batch{n}{label}"] = round(rate, 1)
            print(f"single shooting, grid {method} {steps} steps/segment, batch {n:4d}: {rate:9.1f} trajectories/s")
    # the same-run baseline: the generic kernel (every component's numpy compute, no compiled loops)
    base = _single_shooting_rate((20, 15), "rk4", 20, 5, jit=False)
    figs["traj_per_s_batch20_generic_kernel"] = round(base, 1)
    figs["speedup_batch20_fused_vs_generic"] = round(figs["traj_per_s_batch20"] / base, 2)
    print(f"single shooting, grid rk4 (20, 15), batch 20, generic kernel (no numba): {base:9.1f} trajectories/s "
          f"(fused kernels: x{figs['speedup_batch20_fused_vs_generic']:.1f})")
    ms, colors = _nlp_eval_jac_ms(True)
    ms2, _ = _nlp_eval_jac_ms(False)
    figs["nlp_eval_jac_ms"] = round(ms, 2)
    figs["nlp_eval_jac_ms_separate_fd"] = round(ms2, 2)
    figs["nlp_total_colors"] = int(colors)
    print(f"multiple-shooting NLP objective + constraints + Jacobian: {ms:.1f} ms with the finite-difference "
          f"copies propagated in the same batch as the nominal lanes, {ms2:.1f} ms with a separate batch "
          f"({colors} colors)")
    if not args.quick:
        r = _solve()
        rep = r["report"]
        figs["heuristic_solve_s"] = round(r["wall_s"], 2)
        figs["heuristic_mp_kg"] = round(r["m_p_nlp"], 1)
        figs["refined_mp_kg"] = round(r["m_p_refined"], 1)
        figs["nlp_success"] = r["success"]
        figs["nlp_model_evals"] = r["model_evals"]
        errs = {name: err for _, name, _, _, err in rep.final_errors}
        figs["refined_h_error_m"] = round(float(errs.get("final:h", np.nan)), 3)
        figs["refined_v_error_m_per_s"] = round(float(errs.get("final:v", np.nan)), 4)
        figs["refined_gamma_error_deg"] = round(float(np.degrees(errs.get("final:gamma", np.nan))), 6)
        figs["refined_max_bound_violation_pct"] = round(100 * rep.max_relative_violation, 4)
        print(f"heuristic start -> SLSQP: {r['wall_s']:.1f} s, success {r['success']}, "
              f"{r['model_evals']} model evaluations, m_p = {r['m_p_nlp']:.1f} kg")
        print(rep.summary())
    print(json.dumps(figs))
    return 0


if __name__ == "__main__":
    sys.exit(main())
