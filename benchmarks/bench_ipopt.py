"""IPOPT (IpoptDriver) against SLSQP (the study's default driver) on the ascent, from the heuristic start.

Both solve the paper's ascent in multiple shooting on the 2+4 segment grid (`disciplines.ascent`), in the same
run, from the same heuristic first guess, with total colouring: `ascent.solve` converges the NLP and refines
the answer. Prints, per driver: converged or not (and IPOPT's or SLSQP's status), NLP iterations, model and
derivative evaluations, failed trial points, wall time (heuristic start + NLP) and m_p (NLP and refined).
IPOPT runs with the driver's defaults first; if that does not converge, with the settings given by
RETRY (adaptive barrier update, no bound relaxation) as a second, reported try; `--variant` adds IPOPT runs
with other settings. Times vary with the machine's load: the evaluation counts do not. The last line is one
JSON object.

    python benchmarks/bench_ipopt.py [--tol 1e-6] [--max-iter 500] [--print-level 0] [--no-retry]
                                     [--variant mu_strategy=adaptive,nlp_scaling_method=none ...]
"""
from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import tempfile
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


def _run(driver_factory):
    from disciplines import ascent as A

    if driver_factory is None:  # the study's own driver: BackoffScipyDriver (SLSQP) with total colouring
        prob, traj = A.build_problem("multiple")
    else:
        driver = driver_factory()
        driver.declare_coloring(show_summary=False, show_sparsity=False)
        prob, traj = A.build_problem("multiple", driver=driver)
    r = A.solve(prob, traj)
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
           "m_p_refined_kg": float(r["m_p_refined"])}
    prob.cleanup()
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tol", type=float, default=1e-6, help="IPOPT's tol (default 1e-6)")
    ap.add_argument("--max-iter", type=int, default=500)
    ap.add_argument("--print-level", type=int, default=0)
    ap.add_argument("--no-retry", action="store_true", help="no second IPOPT try when the first fails")
    ap.add_argument("--variant", action="append", default=[],
                    help="an extra IPOPT run with these IPOPT options, KEY=VALUE[,KEY=VALUE...]")
    args = ap.parse_args(argv)
    from mdo.blas_threads import limit_blas_threads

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

    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-ipopt-") as tmp:
        os.environ["OPENMDAO_WORKDIR"] = tmp
        rows.append(("SLSQP", _run(None)))
        rows.append(("IPOPT", _run(ipopt())))
        if not rows[-1][1]["converged"] and not args.no_retry:
            rows.append(("IPOPT " + ",".join(f"{k}={v}" for k, v in RETRY.items()), _run(ipopt(RETRY))))
        for k, spec in enumerate(args.variant):
            rows.append((f"IPOPT {spec}", _run(ipopt(_settings(spec)))))

    print("the ascent, multiple shooting on 2+4 segments, from the heuristic start (total colouring on both)")
    print(f"{'driver':44s} {'conv.':>5s} {'iter':>5s} {'model':>6s} {'deriv':>6s} {'failed':>6s} {'wall s':>7s} "
          f"{'model s':>7s} {'deriv s':>7s} {'m_p NLP kg':>11s} {'m_p ref. kg':>11s}")
    for name, r in rows:
        print(f"{name:44s} {'yes' if r['converged'] else 'NO':>5s} {r['nlp_iterations']:5d} {r['model_evals']:6d} "
              f"{r['deriv_evals']:6d} {r['failed_trials']:6d} {r['wall_s']:7.1f} {r['model_s']:7.1f} "
              f"{r['deriv_s']:7.1f} {r['m_p_nlp_kg']:11.1f} {r['m_p_refined_kg']:11.1f}")
    for name, r in rows:
        if not r["converged"]:
            print(f"{name} did NOT converge: {r['status']}")
    figures = {}
    for k, (name, r) in enumerate(rows):
        key = name.split()[0].lower() + (f"_try{k}" if " " in name else "")
        figures.update({f"{key}_converged": r["converged"], f"{key}_nlp_iterations": r["nlp_iterations"],
                        f"{key}_model_evals": r["model_evals"], f"{key}_deriv_evals": r["deriv_evals"],
                        f"{key}_failed_trials": r["failed_trials"], f"{key}_wall_s": round(r["wall_s"], 2),
                        f"{key}_model_s": round(r["model_s"], 2), f"{key}_deriv_s": round(r["deriv_s"], 2),
                        f"{key}_m_p_nlp_kg": round(r["m_p_nlp_kg"], 1),
                        f"{key}_m_p_refined_kg": round(r["m_p_refined_kg"], 1)})
    s, i = dict(rows)["SLSQP"], dict(rows)["IPOPT"]
    figures["ipopt_over_slsqp_wall_ratio"] = round(i["wall_s"] / s["wall_s"], 3)
    figures["ipopt_minus_slsqp_m_p_kg"] = round(i["m_p_nlp_kg"] - s["m_p_nlp_kg"], 1)
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
