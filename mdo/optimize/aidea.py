"""AIDEA and MP-AIDEA, adaptive inflationary differential evolution, with no OpenMDAO in it.

One population (Maddock & Minisci; the reference code's single-population path):
a DE run from a maximin Latin hypercube with (CR, F) drawn from Parzen kernels
that adapt to successful children, until the population contracts (largest
distance to the barycentre over the run's largest spread <= rho); a local search
from the best member; then either a local restart in a bubble around the best
minimum since the last global restart, or, after `max_local_restarts` local
restarts, a global restart whose points keep away from the minima found.

Several populations (Di Carlo, Vasile & Minisci, "Adaptive multi-population
inflationary differential evolution", Soft Computing 2020; the reference MATLAB
MP_AIDEA): each population runs its DE to contraction in turn, then each gets its
local search and its restart. The rules that need more than one population:

- Basin-of-attraction test (the paper's restart criterion; reference 1.7). Every
  local search leaves a pair (best member BM, local minimum LM) whose distance
  estimates the radius of LM's basin. A new pair whose LM coincides with an older
  one (closer than `basin_same_tol` * sqrt(D) in the unit cube, and values no
  further apart than the two BMs' values) is the same minimum: both keep the
  smaller radius and their visit counts grow. Before a local search, a population
  whose BM lies inside the basin of an archived minimum visited at least
  `basin_min_count` times, and is no better than it, has converged back into a
  known basin: it gets no local search, its point is not a new minimum, and the
  population restarts globally. Each population's first two local searches after
  every completed round of global restarts skip the test, as in the reference.
  Without a local search (local_search=False) every radius is zero and the test
  never fires: the populations then only restart locally.
- Adaptive bubble (the paper's adaptive local restart; reference 1.9). A set of
  D + 1 candidate bubble radii, initialised from the distances between the
  populations' best points (after the first round) or between all archived minima
  (after every completed global-restart round), each with a score: before a local
  restart, the distance a population moved between its last two minima replaces
  the weakest score with the radius that population used, so radii that led to
  new minima survive. Each population draws its radius from the Parzen density of
  the set. Cleaned of the reference's quirks: the distances are reset at each
  re-initialisation, and draws are folded into [0, sqrt(D)] (the unit cube's
  diagonal) instead of [0, 1].
- A population that has restarted globally waits until all have, so the
  populations advance through global rounds together (reference 1.10).
- The local restart centres on the best minimum any population has found since
  this population's last global restart (reference 1.6).

Distances of the restart rules (bubble, exclusion, the basin test) are measured
in the unit cube x~ = (x - lower)/(upper - lower) whatever the DE's `space`, so a
variable's units never decide them: a bubble of radius r is the box
+-r/sqrt(D) * range_j, i.e. +-delta_local * range_j for a fixed
delta_local = r/sqrt(D) (the AIDEA bubble of the paper). The global restart
rejects candidates within `delta_global`*sqrt(D) of the mean-shift centres of
all minima (`exclusion="cluster"`, the reference), or within each minimum's own
estimated basin radius capped by that distance (`exclusion="basin"`, this
project's adaptive variant: one fixed radius covers a nearby better minimum once
a local one is archived).

With a constraint layout the fitness is eq. 5 and the local search is SLSQP on
the objective with the constraints (the reference calls fmincon with them); see
`mdo.optimize.local_search`. The run ends when the evaluation budget is spent;
the local search is capped by what is left, so the budget is never exceeded.

The archive A_best (Maddock & Minisci, section II.D) holds the best point of
every DE generation, the best point before every restart (the local-search
result) and the final populations; its points are clustered by Euclidean
distance in the unit cube and the clusters ranked by their best member.

Where the rules live: `aidea_run` (the populations and the outer loop), `aidea_de_phase` (DE to
contraction, kernel adaptation), `aidea_restarts` (basins, bubbles, restarts), `aidea_result`
(the archive and the result); this module checks the inputs, runs, clusters and reports.
"""
from __future__ import annotations

import logging
from typing import Any, Callable, Mapping

import numpy as np

from mdo.errors import InputError
from mdo.optimize.aidea_result import AIDEAResult, Archive
from mdo.optimize.aidea_run import _Run
from mdo.optimize.clustering import rank_clusters
from mdo.optimize.options import AIDEAOptions

__all__ = ["aidea", "AIDEAResult", "Archive"]

log = logging.getLogger(__name__)


def _bounds(lower, upper) -> tuple[np.ndarray, np.ndarray]:
    lo = np.atleast_1d(np.asarray(lower, dtype=float))
    hi = np.atleast_1d(np.asarray(upper, dtype=float))
    if lo.ndim != 1 or lo.shape != hi.shape or lo.size == 0:
        raise InputError(f"lower and upper must be 1-D arrays of one length, found shapes {lo.shape} and "
                         f"{hi.shape}", key="lower")
    for name, v in (("lower", lo), ("upper", hi)):
        if not np.all(np.isfinite(v)):
            raise InputError(f"finite bounds expected, found {name}[{int(np.flatnonzero(~np.isfinite(v))[0])}]"
                             f" = {v[~np.isfinite(v)][0]}", key=name)
    bad = np.flatnonzero(lo >= hi)
    if bad.size:
        j = int(bad[0])
        raise InputError(f"lower < upper expected, found lower[{j}] = {lo[j]} >= upper[{j}] = {hi[j]}",
                         key="lower")
    return lo, hi


def _initial_points(x0, lo, hi) -> np.ndarray | None:
    if x0 is None:
        return None
    x = np.atleast_2d(np.asarray(x0, dtype=float))
    if x.ndim != 2 or x.shape[1] != lo.size:
        raise InputError(f"initial points of shape (k, {lo.size}) expected, found {np.shape(x0)}", key="x0")
    out = ~np.all(np.isfinite(x) & (x >= lo) & (x <= hi), axis=1)
    if out.any():
        i = int(np.flatnonzero(out)[0])
        raise InputError(f"initial points inside the bounds expected, found row {i} = {x[i].tolist()}", key="x0")
    return x


def aidea(fun: Callable, lower, upper, *, options: AIDEAOptions | Mapping[str, Any] | None = None,
          seed: int | np.random.Generator | None = None, batch: bool = True,
          callback: Callable[[dict], bool | None] | None = None, preset: str = "maddock2018",
          constraints=None, x0=None) -> AIDEAResult:
    """Minimise `fun` over the box [lower, upper] with AIDEA (one population) or MP-AIDEA (several).

    fun: with batch=True maps an array (n, D) to n values; with batch=False maps one
    point (D,) to a value. NaN, inf or an exception marks a point infeasible (+inf);
    it still counts against the budget.
    constraints: a `mdo.optimize.penalty.PenaltyLayout`. Then fun returns the objective
    and the constraint vector of every point -- (f (n,), g (n, m)) or one (n, 1 + m)
    array -- the fitness is the layout's eq. 5 penalty and the local search is SLSQP
    on f with the constraints (or Nelder-Mead on the penalty, by option).
    x0: initial points (k, D) in the caller's coordinates, inside the bounds; they
    replace the first k members of the first population(s).
    options: a dict or AIDEAOptions overriding the preset (see `mdo.optimize.options`).
    seed: an int or a numpy Generator; the same seed gives the same run.
    callback: called after every DE generation with a dict (generation, run, population,
    iglob (the population's global restarts so far), nfev, best, best_ever, best_x, mean, spread, spread_ratio, cr_mean, cr_std, f_mean,
    f_std, strategy); returning True stops the run.
    Bad bounds or options raise InputError (a ValueError) before any evaluation.
    """
    lo, hi = _bounds(lower, upper)
    opts = AIDEAOptions.from_any(options, preset).resolved(lo.size)
    start = _initial_points(x0, lo, hi)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    run = _Run(fun, lo, hi, opts, rng, batch, callback, constraints, start)
    run.run()
    ev = run.ev
    xa, fa = run.archive.arrays()
    clusters = rank_clusters((xa - lo) / (hi - lo), fa, xa, opts.cluster_radius, rng, lo, hi) if len(fa) else []
    message = "stopped by callback" if run.stopped else "evaluation budget spent"
    frac = run.n_cr_updates / run.n_kernel_updates if run.n_kernel_updates else 0.0
    log.info("AIDEA: f = %.6g after %d evaluations (%d in local searches), %d DE runs, %d local / %d global "
             "restarts, %d basin hits, %d clusters; %.0f%% of kernel updates replaced CR", ev.best_f, ev.nfev,
             run.ls_evals, run.n_de_runs, run.n_lr, run.n_gr, run.n_basin_hits, len(clusters), 100 * frac)
    return AIDEAResult(x=ev.best_x, fun=ev.best_f, nfev=ev.nfev, clusters=clusters, archive=run.archive,
                       history=run.history, local_minima=run.local_minima, n_de_runs=run.n_de_runs,
                       n_local_searches=run.n_ls, n_local_restarts=run.n_lr, n_global_restarts=run.n_gr,
                       n_failed=ev.n_failed, cr_replacement_fraction=frac, message=message, options=opts,
                       n_basin_hits=run.n_basin_hits, local_search_evals=run.ls_evals, bubbles=run.bubbles)
