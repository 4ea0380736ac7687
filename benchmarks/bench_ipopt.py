"""IPOPT (IpoptDriver) against SLSQP (the study's default driver) on the ascent, from the heuristic start.

Both solve the paper's ascent in multiple shooting (`disciplines.ascent`, studies/ssto_ascent.yaml), in the same
run, from the same heuristic first guess, with total colouring, on each grid of --grids: the study's 2+4
segments and, by default, the 4x finer 8+16 (every phase's `segments` times 4, each segment's duration bounds and
ref divided by 4 so that the phases' durations keep the study's ranges; control nodes, RK4 steps and path
points a segment as in the study). On every grid the heuristic guess is made on that grid (the same flown
heuristic trajectory cut into that grid's segments): `ascent.solve` converges the NLP and refines the answer.
Prints, per grid and driver: converged or not (and IPOPT's or SLSQP's status), NLP iterations, model and
derivative evaluations, failed trial points, wall time (heuristic start + NLP) and m_p (NLP and refined).
IPOPT runs with the driver's defaults first; if that does not converge, with the settings given by
RETRY (adaptive barrier update, no bound relaxation) as a second, reported try; `--variant` adds IPOPT runs
with other settings. Times vary with the machine's load: the evaluation counts do not. The last line is one
JSON object.

    python benchmarks/bench_ipopt.py [--grids 2+4,8+16] [--keep-segment-bounds] [--tol 1e-6] [--max-iter 500]
                                     [--drivers slsqp,ipopt] [--derivatives fd|exact] [--print-level 0] [--no-retry]
                                     [--variant mu_strategy=adaptive,nlp_scaling_method=none ...]
"""
from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import warnings

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

#: the second try's IPOPT settings, when the first does not converge
RETRY = {"mu_strategy": "adaptive", "bound_relax_factor": 0.0}


def _settings(spec: str) -> dict:
    out = {}
    for item in filter(None, spec.split(",")):
        key, _, val = item.partition("=")
        val = val.strip()
        try:  # IPOPT's option types: a number written with '.' or 'e' is a float, digits an integer
            val = float(val) if any(c in val.lower() for c in ".e") else int(val)
        except ValueError:
            pass
        out[key.strip()] = val
    return out


def _grid(spec: str) -> tuple:
    """'8+16' -> (8, 16): segments of the airbreathing and rocket phases."""
    parts = tuple(int(x) for x in spec.split("+"))
    if len(parts) != 2 or min(parts) < 1:
        raise SystemExit(f"--grids: expected N1+N2 segments (e.g. 8+16), found {spec!r}")
    return parts


#: --keep-segment-bounds: every grid keeps the study's per-segment duration bounds (a different problem on a
#: finer grid: the phase's least duration grows with the segment count)
KEEP_SEGMENT_BOUNDS = False
#: --derivatives: the propagation's partials, the study's default ('fd') or forward sensitivities ('exact')
DERIVATIVES = None


def _problem(grid, driver):
    """(Problem, Trajectory) of the ascent on `grid` (segments per phase), the study's settings otherwise."""
    from disciplines import ascent as A
    from mdo.study import build as B

    st = A.study()
    if DERIVATIVES is not None:
        st.extra["phase_options"] = dict(st.extra.get("phase_options", {}), derivatives=DERIVATIVES)
    for ph, n in zip(st.phases.values(), grid):
        # the same problem on more segments: each segment's duration bounds and ref scaled by the study's
        # segments / n, so that the phase's duration has the study's range (4 x [50, 500] s unscaled on 16
        # segments would force the rocket phase to 800 s or more, longer than its propellant lasts at the
        # least throttle)
        f = 1.0 if KEEP_SEGMENT_BOUNDS else ph.segments / int(n)
        ph.duration.lower, ph.duration.upper, ph.duration.ref = (ph.duration.lower * f, ph.duration.upper * f,
                                                                 ph.duration.ref * f)
        ph.segments = int(n)
    prob, traj = B.build_problem(st, "multiple", driver=driver)
    traj.study = st  # what ascent.solve refines and certifies against (and builds the heuristic start on)
    return prob, traj


def _run(driver_factory, grid=(2, 4)):
    from disciplines import ascent as A

    if driver_factory is None:  # the study's own driver: BackoffScipyDriver (SLSQP) with total colouring
        prob, traj = _problem(grid, True)
    else:
        driver = driver_factory()
        driver.declare_coloring(show_summary=False, show_sparsity=False)
        prob, traj = _problem(grid, driver)
    r = A.solve(prob, traj)
    n_dv = sum(int(m["size"]) for m in prob.driver._designvars.values())
    n_con = sum(int(m["size"]) for m in prob.driver._cons.values())
    d = prob.driver
    if hasattr(d, "nlp_iterations"):
        nit, failed = d.nlp_iterations, d.failed_evaluations
    else:
        sr = getattr(d, "_scipy_optimize_result", None)
        nit, failed = (int(sr.nit) if sr is not None else -1), d.failed_evaluations
    out = {"converged": bool(r["success"]), "status": str(d.result.exit_status), "nlp_iterations": int(nit),
           "model_evals": int(r["model_evals"]), "deriv_evals": int(r["deriv_evals"]),
           "failed_trials": int(failed), "wall_s": float(r["wall_s"]), "model_s": float(d.result.model_time),
           "deriv_s": float(d.result.deriv_time), "m_p_nlp_kg": float(r["m_p_nlp"]),
           "m_p_refined_kg": float(r["m_p_refined"]), "n_design_vars": n_dv, "n_constraints": n_con,
           "heuristic_s": float(r["heuristic_s"])}
    prob.cleanup()
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grids", default="2+4,8+16",
                    help="comma-separated grids N1+N2 (segments of the two phases); default 2+4,8+16")
    ap.add_argument("--keep-segment-bounds", action="store_true",
                    help="keep the study's per-segment duration bounds on every grid (not the same problem)")
    ap.add_argument("--derivatives", choices=("fd", "exact"), default=None,
                    help="the propagation's partials (default: the study's, central differences)")
    ap.add_argument("--drivers", default="slsqp,ipopt", help="which of slsqp,ipopt to run (default both)")
    ap.add_argument("--tol", type=float, default=1e-6, help="IPOPT's tol (default 1e-6)")
    ap.add_argument("--max-iter", type=int, default=500)
    ap.add_argument("--print-level", type=int, default=0)
    ap.add_argument("--no-retry", action="store_true", help="no second IPOPT try when the first fails")
    ap.add_argument("--variant", action="append", default=[],
                    help="an extra IPOPT run with these IPOPT options, KEY=VALUE[,KEY=VALUE...]")
    args = ap.parse_args(argv)
    global KEEP_SEGMENT_BOUNDS, DERIVATIVES
    KEEP_SEGMENT_BOUNDS, DERIVATIVES = bool(args.keep_segment_bounds), args.derivatives
    drivers = set(filter(None, args.drivers.split(",")))
    from mdo.blas_threads import limit_blas_threads
    from mdo.workdir import use_temporary_workdir

    limit_blas_threads()  # one BLAS thread, as the platform's own runs have
    warnings.filterwarnings("ignore")
    logging.basicConfig(level=logging.WARNING)
    from mdo.optimize.ipopt import IpoptDriver

    def ipopt(extra=None):
        def make():
            d = IpoptDriver(tol=args.tol, max_iter=args.max_iter, print_level=args.print_level)
            d.opt_settings.update(extra or {})
            return d
        return make

    grids = [_grid(g) for g in filter(None, args.grids.split(","))]
    use_temporary_workdir()  # OpenMDAO's <problem>_out folders (colouring files) out of the working tree
    rows = []  # (grid, driver name, figures)
    for grid in grids:
        if "slsqp" in drivers:
            rows.append((grid, "SLSQP", _run(None, grid)))
        if "ipopt" in drivers:
            rows.append((grid, "IPOPT", _run(ipopt(), grid)))
        if "ipopt" in drivers and not rows[-1][2]["converged"] and not args.no_retry:
            name = "IPOPT " + ",".join(f"{k}={v}" for k, v in RETRY.items())
            rows.append((grid, name, _run(ipopt(RETRY), grid)))
        for spec in args.variant:
            rows.append((grid, f"IPOPT {spec}", _run(ipopt(_settings(spec)), grid)))
        r = rows[-1][2]
        print(f"grid {grid[0]}+{grid[1]} done ({r['n_design_vars']} design variables, {r['n_constraints']} "
              "constraints)", flush=True)

    print("the ascent, multiple shooting, from the heuristic start on each grid (total colouring on both drivers)")
    print(f"{'grid':6s} {'driver':44s} {'conv.':>5s} {'iter':>5s} {'model':>6s} {'deriv':>6s} {'failed':>6s} "
          f"{'wall s':>7s} {'model s':>7s} {'deriv s':>7s} {'m_p NLP kg':>11s} {'m_p ref. kg':>11s}")
    for grid, name, r in rows:
        print(f"{grid[0]:>2d}+{grid[1]:<3d} {name:44s} {'yes' if r['converged'] else 'NO':>5s} "
              f"{r['nlp_iterations']:5d} {r['model_evals']:6d} {r['deriv_evals']:6d} {r['failed_trials']:6d} "
              f"{r['wall_s']:7.1f} {r['model_s']:7.1f} {r['deriv_s']:7.1f} {r['m_p_nlp_kg']:11.1f} "
              f"{r['m_p_refined_kg']:11.1f}")
    for grid, name, r in rows:
        if not r["converged"]:
            print(f"{grid[0]}+{grid[1]} {name} did NOT converge: {r['status']}")
    figures = {"derivatives": DERIVATIVES or "fd", "ipopt_tol": args.tol, "ipopt_max_iter": args.max_iter}
    for k, (grid, name, r) in enumerate(rows):
        g = f"seg{grid[0]}_{grid[1]}_"
        key = g + name.split()[0].lower() + (f"_try{k}" if " " in name else "")
        figures.update({f"{key}_converged": r["converged"], f"{key}_nlp_iterations": r["nlp_iterations"],
                        f"{key}_model_evals": r["model_evals"], f"{key}_deriv_evals": r["deriv_evals"],
                        f"{key}_failed_trials": r["failed_trials"], f"{key}_wall_s": round(r["wall_s"], 2),
                        f"{key}_model_s": round(r["model_s"], 2), f"{key}_deriv_s": round(r["deriv_s"], 2),
                        f"{key}_m_p_nlp_kg": round(r["m_p_nlp_kg"], 1),
                        f"{key}_m_p_refined_kg": round(r["m_p_refined_kg"], 1)})
        figures[g + "n_design_vars"], figures[g + "n_constraints"] = r["n_design_vars"], r["n_constraints"]
    for grid in grids:
        g = f"seg{grid[0]}_{grid[1]}_"
        by = {name: r for gr, name, r in rows if gr == grid}
        if "SLSQP" not in by or "IPOPT" not in by:
            continue
        s, i = by["SLSQP"], by["IPOPT"]
        figures[g + "ipopt_over_slsqp_wall_ratio"] = round(i["wall_s"] / s["wall_s"], 3)
        figures[g + "ipopt_minus_slsqp_m_p_kg"] = round(i["m_p_nlp_kg"] - s["m_p_nlp_kg"], 1)
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
