"""Throughput of a whole AIDEA run on the ascent's single-shooting problem, against the raw batch rate.

Prints, for one AIDEA run (AIDEADriver on the study's AIDEA problem, `mdo.study.strategies.aidea_problem`:
the ascent in single shooting with its state bounds):
- its wall and CPU time, and evaluations per second over the whole run (driver, archive, clustering,
  local search included);
- the time spent inside the batch evaluator and the rest (the optimiser's own overhead);
- the share of evaluations made by the local search and the share of finite fitness values;
and, measured in the same process, bench_propagation's `traj_per_s_batch20` (single-shooting
trajectories per second at batch 20 around the heuristic). The last line is one JSON object.

    python benchmarks/bench_aidea_ascent.py [--evals N] [--preset NAME] [--seed S] [--reading strict|paper] [--profile]
    python benchmarks/bench_aidea_ascent.py --evals 120000 --seeds 1-10 [--reading paper]

With --seeds, the runs are made one after the other in this process and only each run's wall time (its
problem's set-up included, as the study counts it) and CPU time are printed: the time per run on one
core, so run nothing else meanwhile.
"""
from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import time
import warnings

import numpy as np

from mdo.blas_threads import limit_blas_threads
from mdo.workdir import use_temporary_workdir

use_temporary_workdir()  # OpenMDAO's <problem>_out folders out of the working tree
limit_blas_threads()  # one BLAS thread, as the platform's own runs have (mdo.blas_threads)


sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))


def _raw_batch20_rate() -> float:
    from bench_propagation import _single_shooting_rate

    return _single_shooting_rate((20, 15), "rk4", 20, 10)


def _aidea_run(evals: int, preset: str, seed: int, profile: bool, strict: bool = True) -> dict:
    from disciplines import ascent as A
    from mdo.optimize.driver import AIDEADriver
    from mdo.transcription.guess import set_guess
    from mdo.transcription.heuristic import heuristic_guess

    from mdo.study.strategies import aidea_problem

    # the study's own AIDEA problem: single shooting with the phases' state bounds (Trajectory.bound_states)
    t_setup = time.perf_counter()
    st = A.study(strict_phase1_speed=strict)
    prob, traj = aidea_problem(st, AIDEADriver(preset=preset, max_evals=evals, seed=seed, progress=False))
    # the paper's initial state (Table I) and, as the model's design point, the heuristic's
    set_guess(prob, traj, heuristic_guess(traj, A.heuristic_laws(), A.INITIAL).guess)
    prob.final_setup()
    inside = {"s": 0.0, "calls": 0, "rows": 0, "finite": 0}
    original = traj.evaluate_design_batch

    def timed(dv):
        t = time.perf_counter()
        out = original(dv)
        inside["s"] += time.perf_counter() - t
        inside["calls"] += 1
        j = out["objective.J"]
        inside["rows"] += len(j)
        inside["finite"] += int(np.isfinite(j).all(axis=1).sum())
        return out

    traj.evaluate_design_batch = timed
    prof = None
    if profile:
        import cProfile

        prof = cProfile.Profile()
        prof.enable()
    t, c = time.perf_counter(), time.process_time()
    setup = t - t_setup
    prob.run_driver()
    wall, cpu = time.perf_counter() - t, time.process_time() - c
    if prof is not None:
        import pstats

        prof.disable()
        pstats.Stats(prof, stream=sys.stderr).sort_stats("tottime").print_stats(25)
    res = prob.driver.aidea_result
    prob.cleanup()
    return dict(nfev=res.nfev, wall_s=wall, cpu_s=cpu, setup_s=setup, eval_s=inside["s"], calls=inside["calls"], rows=inside["rows"],
                finite=inside["finite"], ls_evals=res.local_search_evals, n_ls=res.n_local_searches,
                best=res.fun, n_dim=int(res.x.size), clusters=len(res.clusters))


def _seeds(text: str) -> list[int]:
    """'3' -> [3]; '1-10' -> [1, ..., 10]; '1,4,7' -> [1, 4, 7]."""
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b) + 1)) if b else [int(a)]
    return out


def _several(args, seeds) -> int:
    """One AIDEA run per seed, one after the other: the wall and CPU time of each."""
    runs = {}
    for seed in seeds:
        r = _aidea_run(args.evals, args.preset, seed, False, args.reading == "strict")
        runs[seed] = r
        print(f"seed {seed}: {r['wall_s']:.1f} s wall, {r['cpu_s']:.1f} s CPU (set-up before it {r['setup_s']:.1f} s), "
              f"{r['nfev']} evaluations, "
              f"best penalised fitness {r['best']:.6g}", flush=True)
    walls = [r["wall_s"] + r["setup_s"] for r in runs.values()]  # as the study counts a run: set-up included
    limit = args.target_s
    print(f"{len(walls)} runs ({args.reading} reading, {args.evals} evaluations each): wall {min(walls):.1f} to "
          f"{max(walls):.1f} s, mean {np.mean(walls):.1f} s; {sum(w <= limit for w in walls)} of {len(walls)} "
          f"within {limit:g} s")
    print(json.dumps({"reading": args.reading, "preset": args.preset, "evals": args.evals,
                      "wall_s_per_seed": {str(k): round(r["wall_s"] + r["setup_s"], 2) for k, r in runs.items()},
                      "setup_s_per_seed": {str(k): round(r["setup_s"], 2) for k, r in runs.items()},
                      "cpu_s_per_seed": {str(k): round(r["cpu_s"], 2) for k, r in runs.items()},
                      "wall_s_max": round(max(walls), 2), "wall_s_mean": round(float(np.mean(walls)), 2),
                      f"runs_within_{limit:g}_s": int(sum(w <= limit for w in walls)), "runs": len(walls)}))
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--evals", type=int, default=20000, help="evaluation budget of the AIDEA run")
    ap.add_argument("--preset", default="maddock2018")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--seeds", default=None,
                    help="several runs, one after the other ('1-10', '1,4'): each run's wall and CPU time only")
    ap.add_argument("--reading", choices=("strict", "paper"), default="strict",
                    help="the phase-1 speed bound's reading (studies/ssto_ascent.yaml or ssto_ascent_paper.yaml)")
    ap.add_argument("--target-s", type=float, default=60.0, help="with --seeds: count the runs within this time")
    ap.add_argument("--profile", action="store_true", help="cProfile of the run on stderr")
    args = ap.parse_args(argv)
    warnings.filterwarnings("ignore")
    logging.basicConfig(level=logging.ERROR)
    if args.seeds is not None:
        return _several(args, _seeds(args.seeds))
    raw_before = _raw_batch20_rate()
    r = _aidea_run(args.evals, args.preset, args.seed, args.profile, args.reading == "strict")
    raw_after = _raw_batch20_rate()
    raw = max(raw_before, raw_after)  # the quieter of the two measurements around the run
    run_rate = r["nfev"] / r["wall_s"]
    eval_rate = r["rows"] / r["eval_s"] if r["eval_s"] > 0 else float("nan")
    overhead = r["wall_s"] - r["eval_s"]
    figs = {
        "preset": args.preset, "evals": r["nfev"], "n_design_vars": r["n_dim"],
        "run_wall_s": round(r["wall_s"], 2),
        "run_cpu_s": round(r["cpu_s"], 2),
        "run_evals_per_s": round(run_rate, 1),
        "batch_evaluator_s": round(r["eval_s"], 2),
        "batch_evaluator_evals_per_s": round(eval_rate, 1),
        "optimiser_overhead_s": round(overhead, 3),
        "optimiser_overhead_pct": round(100 * overhead / r["wall_s"], 2),
        "mean_batch_size_evals": round(r["rows"] / max(r["calls"], 1), 1),
        "local_search_evals_pct": round(100 * r["ls_evals"] / max(r["nfev"], 1), 1),
        "finite_fitness_pct": round(100 * r["finite"] / max(r["rows"], 1), 2),
        "best_penalised_fitness": None if not np.isfinite(r["best"]) else round(float(r["best"]), 3),
        "traj_per_s_batch20": round(raw, 1),
        "traj_per_s_batch20_before_after": [round(raw_before, 1), round(raw_after, 1)],
        "ratio_batch20_over_run": round(raw / run_rate, 3),
    }
    print(f"AIDEA ({args.preset}) on the ascent, {r['n_dim']} design variables, {r['nfev']} evaluations: "
          f"{r['wall_s']:.1f} s ({r['cpu_s']:.1f} s of CPU), {run_rate:.0f} evaluations/s over the whole run")
    print(f"  inside the batch evaluator: {r['eval_s']:.1f} s ({eval_rate:.0f} evaluations/s, mean batch "
          f"{figs['mean_batch_size_evals']}); optimiser overhead {overhead:.2f} s "
          f"({figs['optimiser_overhead_pct']:.1f} %)")
    print(f"  local search: {figs['local_search_evals_pct']} % of the evaluations; finite fitness: "
          f"{figs['finite_fitness_pct']} %")
    print(f"  bench_propagation traj_per_s_batch20 in this process: {raw:.0f}/s "
          f"(before {raw_before:.0f}, after {raw_after:.0f}); ratio raw/run = {figs['ratio_batch20_over_run']}")
    print(json.dumps(figs))
    return 0


if __name__ == "__main__":
    sys.exit(main())
