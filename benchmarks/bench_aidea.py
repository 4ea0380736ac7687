"""AIDEA against scipy's differential_evolution, pygmo's sade, fcmaes' BiteOpt and DE and OpenMDAO's pymooDriver DE.

Same evaluation budget for every optimiser on a problem, on two families:
- test functions: 10-D Rastrigin, Schwefel, Ackley, Griewank and Rosenbrock and CEC 2014
  functions 1, 4, 6 and 10 (through pygmo); success: final error below --tol; the median is
  the median final error;
- space trajectories: the ESA GTOP problems of fcmaes' `astro` module (Cassini2, Messenger
  reduced, Rosetta, Sagas, GTOC1, Tandem EVEES constrained); success: best value within
  --astro-rtol * |f*| of the best-known value f*; the median is the median best value in the
  problem's units (see ASTRO below for f*, units and sources).
Optimisers whose package (or AIDEA preset) is missing are skipped with a message. Every
finished run is appended to --runs-file (JSON lines), so an interrupted benchmark can be
resumed with --resume, and the rows of one optimiser can be rerun alone into the same file.

Settings: AIDEA through mdo.optimize.aidea.aidea (the pure algorithm) with the `maddock2018`
preset (the paper's, the project default), the `reference` preset (the MATLAB code's) and the
`mp-aidea` preset (multi-population) when it exists; scipy with its defaults (popsize 15*D,
tol 0.01) and polish=False (the polish would exceed the budget); sade with a population of
10*D and its default tolerances; fcmaes BiteOpt (bitecpp, M=1) and DE (decpp, popsize 31)
with their defaults; pymooDriver DE with a population of 100. Each stops at the budget or at
its own convergence test; evaluations an optimiser makes past the budget (fcmaes DE finishes
its generation) are not counted in its best value. pymoo_de goes through an OpenMDAO model
(~0.3 ms per evaluation), so it runs on the space-trajectory problems only when named in
--optimisers.

Usage: bench_aidea.py [--seeds 10] [--budget N] [--dim 10] [--problems ...] [--optimisers ...] [--quick]
The budget defaults to 100 000 evaluations for the test functions and 150 000 for the space
trajectories (the CEC 2011 competition's budget, whose problems 12-13 are GTOP Cassini2 and
Messenger full); --budget sets both. --quick: 3 seeds and 20 000 evaluations, for development.
The last line printed is one JSON object of the figures, keys
<problem>_<optimiser>_success_rate and <problem>_<optimiser>_median_<quantity>_<unit>.
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import os
import sys
import time
import warnings
from dataclasses import dataclass
from typing import Callable

import numpy as np

from mdo.blas_threads import limit_blas_threads
from mdo.workdir import use_temporary_workdir

use_temporary_workdir()  # OpenMDAO's <problem>_out folders out of the working tree
limit_blas_threads()  # one BLAS thread, as the platform's own runs have (mdo.blas_threads)


sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

# --- test functions (batched: X of shape (n, D) -> n values) --------------------------------------


def rastrigin(x):
    return 10 * x.shape[1] + np.sum(x ** 2 - 10 * np.cos(2 * np.pi * x), axis=1)


SCHWEFEL_X = 420.968746227503


def schwefel(x):
    return 418.9828872724338 * x.shape[1] - np.sum(x * np.sin(np.sqrt(np.abs(x))), axis=1)


def ackley(x):
    d = x.shape[1]
    return (-20 * np.exp(-0.2 * np.sqrt(np.sum(x ** 2, axis=1) / d))
            - np.exp(np.sum(np.cos(2 * np.pi * x), axis=1) / d) + 20 + np.e)


def griewank(x):
    i = np.arange(1, x.shape[1] + 1)
    return 1 + np.sum(x ** 2, axis=1) / 4000 - np.prod(np.cos(x / np.sqrt(i)), axis=1)


def rosenbrock(x):
    return np.sum(100 * (x[:, 1:] - x[:, :-1] ** 2) ** 2 + (1 - x[:, :-1]) ** 2, axis=1)


def classic(dim):
    """name -> (batched function, lower, upper, f*)"""
    out = {
        "rastrigin": (rastrigin, -5.12, 5.12, 0.0),
        "schwefel": (schwefel, -500.0, 500.0, None),
        "ackley": (ackley, -32.768, 32.768, 0.0),
        "griewank": (griewank, -600.0, 600.0, 0.0),
        "rosenbrock": (rosenbrock, -5.0, 10.0, 0.0),
    }
    f, lo, hi, _ = out["schwefel"]
    out["schwefel"] = (f, lo, hi, float(schwefel(np.full((1, dim), SCHWEFEL_X))[0]))
    return {k: (f, np.full(dim, lo), np.full(dim, hi), fs) for k, (f, lo, hi, fs) in out.items()}


def cec2014(dim, ids=(1, 4, 6, 10)):
    import pygmo as pg

    out = {}
    for i in ids:
        prob = pg.problem(pg.cec2014(prob_id=i, dim=dim))

        def f(x, prob=prob):
            return np.array([prob.fitness(row)[0] for row in x])

        lo, hi = prob.get_bounds()
        out[f"cec2014_f{i}"] = (f, np.asarray(lo), np.asarray(hi), 100.0 * i)
    return out


# --- space trajectories: ESA GTOP problems through fcmaes' astro module ----------------------------
# f*: the best-known values, taken from the stop values (stop_val) of fcmaes' own GTOP benchmark,
# examples/benchmark_gtop.py in the fcmaes repository; they are the best-known solutions listed on
# the ESA GTOP pages each fcmaes.astro class links (https://www.esa.int/gsp/ACT/projects/gtop/).
# name -> (fcmaes.astro constructor, f*, quantity_unit of the objective)
ASTRO = {
    "cassini2": (lambda a: a.Cassini2(), 8.38305, "dv_km_s"),  # total delta-v, km/s (22-D)
    "messenger": (lambda a: a.Messenger(), 8.62995, "dv_km_s"),  # Messenger reduced, total delta-v (18-D)
    "rosetta": (lambda a: a.Rosetta(), 1.34335, "dv_km_s"),  # total delta-v, km/s (22-D)
    "sagas": (lambda a: a.Sagas(), 18.188, "tof_years"),  # time to reach 50 AU, years (12-D)
    # -J of the GTOC1 problem (final mass times the relative speed along the asteroid's velocity) (8-D)
    "gtoc1": (lambda a: a.Gtoc1(), -1581949.0, "neg_J_kg_km2_s2"),
    # Tandem, sequence E-V-E-E-S (fcmaes' Tandem(5)), with the 10-year time-of-flight constraint:
    # minus the mass delivered, kg (18-D)
    "tandem": (lambda a: a.Tandem(5), -1500.0, "neg_final_mass_kg"),
}


@dataclass
class Problem:
    f: Callable  # batched: X of shape (n, D) -> n values
    lo: np.ndarray
    hi: np.ndarray
    fstar: float
    family: str  # "test": scored by the error f - f*; "astro": scored by the best value
    quantity: str  # what the median is, with its unit, for the JSON keys
    budget: int  # the default evaluation budget


def astro(names=None):
    from fcmaes import astro as a

    out = {}
    for name, (make, fstar, quantity) in ASTRO.items():
        if names is not None and name not in names:
            continue
        p = make(a)

        def f(x, fun=p.fun):
            return np.array([fun(row) for row in x])

        out[name] = Problem(f, np.asarray(p.bounds.lb, float), np.asarray(p.bounds.ub, float), fstar, "astro",
                            quantity, ASTRO_BUDGET)
    return out


TEST_BUDGET = 100_000
ASTRO_BUDGET = 150_000  # the CEC 2011 competition's budget (its problems 12-13 are GTOP Cassini2, Messenger full)


# --- optimisers: each returns the best value found and the evaluations used -------------------------


class Counted:
    """Counts evaluations and keeps the best value among the first `budget` of them."""

    def __init__(self, f, budget, skip=0):
        self.f, self.budget, self.n, self.best, self.skip = f, budget, 0, np.inf, skip

    def __call__(self, x):
        x = np.atleast_2d(x)
        v = self.f(x)
        if self.skip:  # a driver's start-up run of the model, not part of the search
            self.skip -= 1
            return v
        room = self.budget - self.n  # an optimiser that overshoots the budget gains nothing by it
        if room > 0:
            self.best = min(self.best, float(np.min(v[:room])))
        self.n += len(x)
        return v


def run_aidea(f, lo, hi, budget, seed, preset="maddock2018"):
    from mdo.optimize.aidea import aidea

    c = Counted(f, budget)
    aidea(c, lo, hi, options={"max_evals": budget}, seed=seed, preset=preset)
    return c.best, c.n


def run_aidea_reference(f, lo, hi, budget, seed):
    return run_aidea(f, lo, hi, budget, seed, preset="reference")


def run_aidea_mp(f, lo, hi, budget, seed):
    return run_aidea(f, lo, hi, budget, seed, preset="mp-aidea")


def run_scipy(f, lo, hi, budget, seed):
    from scipy.optimize import differential_evolution

    d = lo.size
    popsize = 15
    c = Counted(f, budget)
    differential_evolution(lambda x: c(np.asarray(x).T), list(zip(lo, hi)), popsize=popsize,
                           maxiter=budget // (popsize * d) - 1, polish=False, seed=seed, vectorized=True,
                           updating="deferred")
    return c.best, c.n


def run_sade(f, lo, hi, budget, seed):
    import pygmo as pg

    d = lo.size
    pop_size = 10 * d
    c = Counted(f, budget)

    class UDP:
        def fitness(self, x):
            return [float(c(np.asarray(x)[None, :])[0])]

        def get_bounds(self):
            return (list(lo), list(hi))

    algo = pg.algorithm(pg.sade(gen=budget // pop_size - 1, seed=seed))
    pop = pg.population(pg.problem(UDP()), size=pop_size, seed=seed)
    algo.evolve(pop)
    return c.best, c.n


def _fcmaes_args(f, lo, hi, budget, seed):
    from numpy.random import PCG64DXSM, Generator
    from scipy.optimize import Bounds

    c = Counted(f, budget)
    return c, (lambda x: float(c(np.asarray(x)[None, :])[0])), Bounds(lo, hi), Generator(PCG64DXSM(seed))


def run_bite(f, lo, hi, budget, seed):
    from fcmaes import bitecpp

    c, fun, bounds, rg = _fcmaes_args(f, lo, hi, budget, seed)
    bitecpp.minimize(fun, bounds, max_evaluations=budget, rg=rg)
    return c.best, c.n


def run_fcmaes_de(f, lo, hi, budget, seed):
    from fcmaes import decpp

    c, fun, bounds, rg = _fcmaes_args(f, lo, hi, budget, seed)
    decpp.minimize(fun, bounds=bounds, max_evaluations=budget, rg=rg)
    return c.best, c.n


def run_pymoo(f, lo, hi, budget, seed):
    import openmdao.api as om
    from openmdao.drivers.pymoo_driver import pymooDriver

    c = Counted(f, budget, skip=1)

    class Fun(om.ExplicitComponent):
        def setup(self):
            self.add_input("x", np.zeros(lo.size))
            self.add_output("f", 0.0)

        def compute(self, inputs, outputs):
            outputs["f"] = c(inputs["x"][None, :])[0]

    p = om.Problem(reports=False)
    p.model.add_subsystem("fun", Fun(), promotes=["*"])
    p.model.add_design_var("x", lower=lo, upper=hi)
    p.model.add_objective("f")
    p.driver = pymooDriver(optimizer="DE", disp=False)
    p.driver.alg_settings["pop_size"] = 100
    p.driver.run_settings["termination"] = ("n_eval", budget)
    p.driver.run_settings["seed"] = int(seed) + 1  # pymoo treats seed 0 as unseeded
    p.setup()
    # the driver runs the model once at the start value before searching: make that a random point,
    # not the zeros default, which is the optimum of several test functions
    p.set_val("x", np.random.default_rng(seed).uniform(lo, hi))
    p.run_driver()
    return c.best, c.n - 1  # the driver's final re-run at the optimum is not a search evaluation


# name -> (runner, package it needs, AIDEA preset it needs)
OPTIMISERS = {
    "aidea": (run_aidea, None, "maddock2018"),
    "aidea_reference": (run_aidea_reference, None, "reference"),
    "aidea_mp": (run_aidea_mp, None, "mp-aidea"),
    "scipy_de": (run_scipy, "scipy", None),
    "pygmo_sade": (run_sade, "pygmo", None),
    "fcmaes_bite": (run_bite, "fcmaes", None),
    "fcmaes_de": (run_fcmaes_de, "fcmaes", None),
    "pymoo_de": (run_pymoo, "pymoo", None),
}
SLOW_ON_ASTRO = ("pymoo_de",)  # run on the astro problems only when named in --optimisers


def problems(dim, names=None):
    out = {k: Problem(f, lo, hi, fs, "test", "error", TEST_BUDGET) for k, (f, lo, hi, fs) in classic(dim).items()}
    if importlib.util.find_spec("pygmo") is not None:
        out.update({k: Problem(f, lo, hi, fs, "test", "error", TEST_BUDGET)
                    for k, (f, lo, hi, fs) in cec2014(dim).items()})
    else:
        print("pygmo is not installed: skipping the CEC 2014 functions and pygmo_sade")
    if importlib.util.find_spec("fcmaes") is not None:
        out.update(astro())
    else:
        print("fcmaes is not installed: skipping the space-trajectory problems, fcmaes_bite and fcmaes_de")
    if names:
        groups = {"test": [k for k, p in out.items() if p.family == "test"],
                  "astro": [k for k, p in out.items() if p.family == "astro"]}
        wanted = [k for n in names for k in groups.get(n, [n])]
        unknown = [n for n in wanted if n not in out]
        if unknown:
            raise SystemExit(f"unknown problem(s) {unknown}; choose from {list(out)} or 'test', 'astro'")
        out = {k: out[k] for k in out if k in wanted}
    return out


def success_threshold(p, args):
    """The largest best value that counts as a success."""
    if p.family == "astro":
        return p.fstar + args.astro_rtol * abs(p.fstar)
    return p.fstar + args.tol


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=None, help="seeded runs per optimiser and problem (default 10)")
    ap.add_argument("--budget", "--evals", dest="budget", type=int, default=None,
                    help=f"evaluations per run for every problem (default {TEST_BUDGET} for the test functions, "
                         f"{ASTRO_BUDGET} for the space trajectories)")
    ap.add_argument("--dim", type=int, default=10, help="dimension of the test functions")
    ap.add_argument("--tol", type=float, default=1e-6, help="test functions: success if the final error < this")
    ap.add_argument("--astro-rtol", type=float, default=0.05,
                    help="space trajectories: success if best <= f* + this * |f*|")
    ap.add_argument("--problems", "--functions", dest="problems", nargs="*", default=None,
                    help="problem names, or 'test' / 'astro' for a family (default: all)")
    ap.add_argument("--optimisers", nargs="*", default=None, help=f"default: all of {list(OPTIMISERS)}")
    ap.add_argument("--quick", action="store_true", help="3 seeds and 20 000 evaluations unless given: for development")
    ap.add_argument("--runs-file", default=None, help="append every run here (JSON lines)")
    ap.add_argument("--resume", action="store_true", help="skip the runs already in --runs-file")
    ap.add_argument("--table-only", action="store_true", help="only summarise --runs-file")
    args = ap.parse_args(argv)
    if args.seeds is None:
        args.seeds = 3 if args.quick else 10
    if args.budget is None and args.quick:
        args.budget = 20_000
    warnings.filterwarnings("ignore")

    probs = problems(args.dim, args.problems)
    budget = {k: args.budget or p.budget for k, p in probs.items()}
    from mdo.optimize.options import PRESETS

    named = args.optimisers is not None
    opts = []
    for name in args.optimisers if named else list(OPTIMISERS):
        if name not in OPTIMISERS:
            ap.error(f"unknown optimiser {name}; choose from {list(OPTIMISERS)}")
        _, pkg, preset = OPTIMISERS[name]
        if pkg is not None and importlib.util.find_spec(pkg) is None:
            print(f"skipping {name}: package {pkg} is not installed")
            continue
        if preset is not None and preset not in PRESETS:
            print(f"skipping {name}: AIDEA preset {preset!r} does not exist (presets: {sorted(PRESETS)})")
            continue
        opts.append(name)

    def runs_on(opt, p):
        return named or p.family != "astro" or opt not in SLOW_ON_ASTRO

    done = {}
    if args.runs_file and (args.resume or args.table_only) and os.path.exists(args.runs_file):
        with open(args.runs_file) as fh:
            for line in fh:
                r = json.loads(line)
                p = probs.get(r["function"])
                if p is not None and r["evals"] == budget[r["function"]] and r["dim"] == p.lo.size:
                    done[(r["optimiser"], r["function"], r["seed"])] = r
    print(f"protocol: {args.seeds} seeds; budget {args.budget or TEST_BUDGET} evaluations (test functions, "
          f"dim {args.dim}, success if error < {args.tol:g}) and {args.budget or ASTRO_BUDGET} evaluations "
          f"(space trajectories, success if best <= f* + {args.astro_rtol:g}|f*|)")
    if not args.table_only:
        for opt in opts:
            t_opt = time.perf_counter()
            for fname, p in probs.items():
                if not runs_on(opt, p):
                    continue
                for seed in range(args.seeds):
                    if (opt, fname, seed) in done:
                        continue
                    t0 = time.perf_counter()
                    try:
                        best, nfev = OPTIMISERS[opt][0](p.f, p.lo, p.hi, budget[fname], seed)
                    except Exception as exc:  # one broken run must not end a long benchmark: it scores +inf
                        print(f"error: {opt} on {fname}, seed {seed}: {type(exc).__name__}: {exc}")
                        best, nfev = np.inf, 0
                    rec = dict(optimiser=opt, function=fname, seed=seed, evals=budget[fname], dim=int(p.lo.size),
                               best=best, error=max(best - p.fstar, 0.0), nfev=int(nfev),
                               time_s=time.perf_counter() - t0)
                    if nfev > budget[fname]:
                        print(f"note: {opt} used {nfev} > {budget[fname]} evaluations on {fname}; "
                              "the best value counts only the first ones")
                    done[(opt, fname, seed)] = rec
                    if args.runs_file:
                        with open(args.runs_file, "a") as fh:
                            fh.write(json.dumps(rec) + "\n")
                print(f"  {opt:16s} {fname:14s} done ({time.perf_counter() - t_opt:.0f} s so far)", flush=True)

    figures: dict = {"protocol_seeds": args.seeds}
    top_success = {o: 0 for o in opts}
    top_median = {o: 0 for o in opts}
    ranked = set()  # the optimisers with at least one row in the table
    print(f"\n{'problem':14s} {'optimiser':16s} {'success':>8s}  {'median':>12s}  {'best':>12s}  {'runs':>4s}  "
          f"{'s/run':>6s}")
    for fname, p in probs.items():
        thr = success_threshold(p, args)
        what = ("median = final error f - f*; success: error < %g" % args.tol if p.family == "test" else
                f"median = best value, {p.quantity}; f* = {p.fstar:g}; success: best <= {thr:.6g}")
        print(f"{fname} ({budget[fname]} evaluations; {what})")
        rows = {}
        for opt in opts:
            recs = [r for (o, fn, s), r in done.items() if o == opt and fn == fname and s < args.seeds]
            if not recs:
                continue
            best = np.array([r.get("best", r["error"] + p.fstar) for r in recs])
            score = np.maximum(best - p.fstar, 0.0) if p.family == "test" else best
            ok = best - p.fstar < args.tol if p.family == "test" else best <= thr
            rows[opt] = (float(np.mean(ok)), float(np.median(score)), float(np.min(score)), len(recs),
                         float(np.median([r["time_s"] for r in recs])))
        if not rows:
            continue
        max_sr = max(v[0] for v in rows.values())
        min_med = min(v[1] for v in rows.values())
        ranked.update(rows)
        for opt, (sr, med, low, n, ts) in rows.items():
            m_sr = "*" if sr == max_sr and max_sr > 0 else " "  # when no run succeeds, no one is top
            m_med = "*" if med <= min_med + 1e-12 * abs(min_med) else " "
            top_success[opt] += m_sr == "*"
            top_median[opt] += m_med == "*"
            print(f"{'':14s} {opt:16s} {sr:>7.2f}{m_sr}  {med:>12.6g}{m_med} {low:>12.6g}  {n:>4d}  {ts:>6.2f}")
            unit = "error" if p.family == "test" else p.quantity
            figures[f"{fname}_{opt}_success_rate"] = sr
            figures[f"{fname}_{opt}_median_{unit}"] = med if np.isfinite(med) else None
    print("* = top success rate (when any run succeeds) / lowest median on the problem (ties share it)")
    print("rows where each optimiser has the top success rate / the lowest median:")
    for opt in (o for o in opts if o in ranked):
        print(f"  {opt:16s} {top_success[opt]:3d} / {top_median[opt]:3d}")
        figures[f"rows_top_success_rate_{opt}"] = top_success[opt]
        figures[f"rows_lowest_median_{opt}"] = top_median[opt]
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
