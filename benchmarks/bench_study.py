"""Wall time and model evaluations per stage of a study (default: the quick ascent study `make run` runs).

Runs the study into a temporary directory (serially, so the stages' times add up to the run's) and prints,
per strategy, the runs, certified runs, the strategy's evaluations and time (first guesses), the NLP's
evaluations and time (NLP + refinement + certification rounds), and the best objective; then the whole
command's wall time. The last line is one JSON object.

    python benchmarks/bench_study.py [STUDY.yaml] [--runs N]
"""
from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import tempfile
import time
import warnings

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("study", nargs="?", default=os.path.join(ROOT, "studies", "ssto_ascent_quick.yaml"))
    ap.add_argument("--runs", type=int, default=None, help="runs of aidea / random (default: the study's)")
    args = ap.parse_args(argv)
    from mdo.blas_threads import limit_blas_threads

    limit_blas_threads()  # one BLAS thread, as the platform's own runs have
    warnings.filterwarnings("ignore")
    logging.basicConfig(level=logging.WARNING)
    with tempfile.TemporaryDirectory(prefix="bench-study-") as tmp:
        os.environ["OPENMDAO_WORKDIR"] = tmp
        from mdo.study import load, run

        t0 = time.perf_counter()
        study = load(args.study)
        t_load = time.perf_counter() - t0
        summary = run(study, runs=args.runs, out=os.path.join(tmp, "results"), progress=False)
        wall = time.perf_counter() - t0
    figures = {"load_s": round(t_load, 3), "total_wall_s": round(wall, 2)}
    print(f"study {study.name}: loaded in {t_load:.2f} s, whole run {wall:.1f} s")
    print(f"{'strategy':10s} {'runs':>4s} {'cert.':>5s} {'guess evals':>11s} {'guess s':>8s} {'NLP evals':>9s} "
          f"{'NLP s':>7s} {'best':>12s}")
    for s, st in summary["strategies"].items():
        runs = [r for r in summary["runs"] if r["strategy"] == s]
        ge = sum(int(r.get("strategy_evals") or 0) for r in runs)
        gs = sum(float(r.get("strategy_s") or 0) for r in runs)
        ne = sum(int(r.get("nlp_evals") or 0) for r in runs)
        ns = sum(float(r.get("wall_s") or 0) for r in runs) - gs
        best = st["best_objective"]
        print(f"{s:10s} {st['runs']:4d} {st['certified_runs']:5d} {ge:11d} {gs:8.1f} {ne:9d} {ns:7.1f} "
              f"{'-' if best is None else f'{best:.1f}':>12s}")
        figures.update({f"{s}_runs": st["runs"], f"{s}_certified_runs": st["certified_runs"],
                        f"{s}_strategy_evals": ge, f"{s}_strategy_s": round(gs, 2), f"{s}_nlp_evals": ne,
                        f"{s}_nlp_and_certification_s": round(ns, 2),
                        f"{s}_best_objective_{study.objective.units or 'units'}": best})
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
