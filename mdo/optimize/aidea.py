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
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np
from scipy.spatial.distance import pdist

from mdo.errors import InputError
from mdo.optimize import de, parzen_adaptation as kern
from mdo.optimize.clustering import Cluster, mean_shift, rank_clusters
from mdo.optimize.evaluator import Evaluator
from mdo.optimize.local_search import local_search, method_name
from mdo.optimize.options import AIDEAOptions
from mdo.optimize.sampling import bubble_box, global_restart_population, maximin_lhs

log = logging.getLogger(__name__)


@dataclass
class Archive:
    """A_best: points in the caller's coordinates, values, what put them there, evaluations used then."""

    x: list = field(default_factory=list)
    f: list = field(default_factory=list)
    # "generation", "restart" (the best before a restart, after the local search), "final"
    kind: list = field(default_factory=list)
    nfev: list = field(default_factory=list)
    population: list = field(default_factory=list)

    def add(self, x: np.ndarray, f: float, kind: str, nfev: int, population: int = 0) -> None:
        self.x.append(np.array(x, dtype=float))
        self.f.append(float(f))
        self.kind.append(kind)
        self.nfev.append(int(nfev))
        self.population.append(int(population))

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        if not self.x:
            return np.empty((0, 0)), np.empty(0)
        return np.vstack(self.x), np.asarray(self.f)

    def __len__(self) -> int:
        return len(self.f)


@dataclass
class AIDEAResult:
    x: np.ndarray
    fun: float
    nfev: int
    clusters: list[Cluster]
    archive: Archive
    history: list[dict]
    local_minima: list[tuple[np.ndarray, float]]
    n_de_runs: int
    n_local_searches: int
    n_local_restarts: int
    n_global_restarts: int
    n_failed: int
    cr_replacement_fraction: float
    message: str
    options: AIDEAOptions
    n_basin_hits: int = 0  # DE runs that converged back into a known basin (no local search)
    local_search_evals: int = 0
    bubbles: list = field(default_factory=list)  # bubble radius (unit cube) of every local restart

    def history_array(self, key: str) -> np.ndarray:
        """One column of the per-generation history, e.g. 'best', 'spread', 'cr_mean'."""
        return np.array([h[key] for h in self.history], dtype=float)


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


@dataclass
class _Population:
    index: int
    pop: np.ndarray | None = None
    fpop: np.ndarray | None = None
    kernels: np.ndarray | None = None
    restart: str = "global"
    inite: int = 0  # local restarts since the last global restart
    stall: int = 0  # local restarts in a row without a better minimum
    iglob: int = 0  # global restarts
    since: int = 0  # index into the run's minima where this population's current global cycle starts
    fmin: float = np.inf
    bubble: float | None = None  # radius of the last local restart, unit cube
    own_minima: list = field(default_factory=list)  # unit coordinates
    n_ls_round: int = 0  # local searches since the last complete round of global restarts
    go_global: bool = False
    bx: np.ndarray | None = None
    bf: float = np.inf
    run: int = 0  # number of the current DE run (over all populations)
    g: int = 0  # generations of the current DE run
    spreads: list = field(default_factory=list)


@dataclass
class _Basin:
    bm: np.ndarray  # unit coordinates
    lm: np.ndarray
    fbm: float
    flm: float
    radius: float
    count: int = 1


class _Run:
    """State of one run; `run()` is the outer loop."""

    def __init__(self, fun, lower, upper, opts: AIDEAOptions, rng, batch, callback, layout, x0):
        self.o = opts
        self.rng = rng
        self.callback = callback
        self.layout = layout
        self.ev = Evaluator(fun, lower, upper, opts.space, opts.max_evals, batch, layout)
        self.dim = lower.size
        self.sqrt_d = float(np.sqrt(self.dim))
        self.lower, self.upper = lower, upper
        self.wl = np.zeros(self.dim) if opts.space == "unit" else lower.copy()
        self.wu = np.ones(self.dim) if opts.space == "unit" else upper.copy()
        self.ls_method = method_name(opts.local_search)
        self.adaptive_restart = opts.max_local_restarts is None
        self.adaptive_bubble = opts.delta_local is None
        self.x0 = x0
        self.archive = Archive()
        self.history: list[dict] = []
        self.minima_u: list[np.ndarray] = []  # every local minimum, unit coords (reference archiveALL)
        self.minima_f: list[float] = []
        self.local_minima: list[tuple[np.ndarray, float]] = []
        self.basins: list[_Basin] = []
        self.bubble_set: np.ndarray | None = None  # rows [radius, score]
        self.bubbles: list[float] = []
        self.generation = 0
        self.n_de_runs = self.n_ls = self.n_lr = self.n_gr = self.n_basin_hits = self.ls_evals = 0
        self.n_kernel_updates = self.n_cr_updates = 0
        self.stopped = False
        self.pops = [_Population(i) for i in range(opts.n_populations)]

    # --- DE run to contraction ---------------------------------------------------------------
    def _fresh_kernels(self, p: _Population) -> np.ndarray:
        keep = (self.o.persist_kernels is True) or (self.o.persist_kernels == "local" and p.restart == "local")
        if p.kernels is None or not keep:
            return kern.initial_kernels(self.o.n_kernels, self.o.cr_range, self.o.f_range)
        return p.kernels

    def de_phase(self, pops: list[_Population], starts: list[np.ndarray]) -> None:
        """DE runs of these populations to contraction, in lock-step: one generation of every population
        that has not contracted yet is one call of the evaluator (a larger batch for a batched model).

        Each population keeps its own kernels, best point, spreads and contraction test, and draws its
        random numbers in population order, so one population gives exactly the single-population run.
        The reference runs the populations one after the other; the order changes which random numbers
        each gets, not the algorithm.
        """
        o, ev, n = self.o, self.ev, self.o.n_pop
        m_all = min(n * len(pops), ev.remaining)
        f_all = np.full(n * len(pops), np.inf)
        x_all = np.vstack(starts)
        f_all[:m_all] = ev(x_all[:m_all])
        running = []
        for k, p in enumerate(pops):
            self.n_de_runs += 1
            p.pop, p.fpop = starts[k], f_all[k * n:(k + 1) * n].copy()
            ib = int(np.argmin(p.fpop))
            p.bx, p.bf = p.pop[ib].copy(), float(p.fpop[ib])
            p.run = self.n_de_runs
            if m_all < n * len(pops) or ev.remaining == 0:
                continue
            p.kernels = self._fresh_kernels(p)
            p.spreads = [de.spread(p.pop)]
            p.g = 0
            running.append(p)
        while running and ev.remaining > 0 and not self.stopped:
            trials, draws = [], []
            for p in running:
                if o.fixed_cr is not None:
                    cr, f = np.full(n, o.fixed_cr), np.full(n, o.fixed_f)
                else:
                    cr, f = kern.sample_cr_f(p.kernels, n, self.rng, o.cr_range, o.f_range)
                strategy = o.strategy if self.rng.random() < o.prob_strategy else o.alt_strategy
                r1, r2, r3 = (de.distinct_indices if o.distinct_indices else de.rotation_indices)(n, self.rng)
                donor = de.mutate(strategy, p.pop, p.bx, f, r1, r2, r3)
                trial = de.crossover(p.pop, donor, cr, self.rng, o.force_jrand)
                trials.append(de.bounce_back(trial, p.pop, self.wl, self.wu))
                draws.append((cr, f, strategy))
            m_all = min(n * len(running), ev.remaining)
            f_all = np.full(n * len(running), np.inf)
            f_all[:m_all] = ev(np.vstack(trials)[:m_all])
            still = []
            for k, p in enumerate(running):
                m = int(np.clip(m_all - k * n, 0, n))
                if m == 0:
                    break
                self._select(p, trials[k][:m], f_all[k * n:k * n + m], *draws[k])
                if self.stopped or m < n or ev.remaining == 0:
                    break
                if not (de.contracted(p.spreads, o.rho) or p.g >= o.max_generations):
                    still.append(p)
            running = still

    def _select(self, p: _Population, trial, ftrial, cr, f, strategy) -> None:
        """Selection and kernel update of one generation of population p (m <= n_pop trials evaluated)."""
        o, ev = self.o, self.ev
        m = len(ftrial)
        self.generation += 1
        p.g += 1
        k = int(np.argmin(ftrial))
        if ftrial[k] < p.bf:
            p.bx, p.bf = trial[k].copy(), float(ftrial[k])
        if o.fixed_cr is None:
            p.kernels = kern.sort_for_update(p.kernels)
        pop, fpop = p.pop.copy(), p.fpop
        accept = np.flatnonzero(ftrial <= fpop[:m])
        for i in accept:
            parent = fpop[i]
            # an improvement on an infeasible parent has no magnitude: it adapts nothing
            dd = abs(parent - ftrial[i]) if np.isfinite(parent) else np.nan
            if o.fixed_cr is None and np.isfinite(dd) and dd > 0:
                gate = dd / max(abs(parent), 1e-300) if o.dd_relative else None
                j = kern.update_kernel(p.kernels, cr[i], f[i], dd, self.generation, o.dd_crf, gate)
                if j >= 0:
                    self.n_kernel_updates += 1
                    self.n_cr_updates += int((gate if gate is not None else dd) > o.dd_crf)
        pop[accept], fpop[accept] = trial[accept], ftrial[accept]
        p.pop, p.fpop = pop, fpop
        self.archive.add(ev.to_raw(p.bx), p.bf, "generation", ev.nfev, p.index)
        p.spreads.append(de.spread(pop))
        self._log_generation(p, p.g, strategy, cr, f, p.spreads, p.bf)

    def _log_generation(self, p, g, strategy, cr, f, spreads, bf):
        finite = p.fpop[np.isfinite(p.fpop)]
        info = dict(generation=self.generation, run=p.run, run_generation=g, population=p.index, iglob=p.iglob,
                    nfev=self.ev.nfev, best=bf, best_ever=self.ev.best_f,
                    mean=float(finite.mean()) if finite.size else np.inf,
                    spread=spreads[-1], spread_ratio=spreads[-1] / max(max(spreads), 1e-300),
                    cr_mean=float(cr.mean()), cr_std=float(cr.std()), f_mean=float(f.mean()),
                    f_std=float(f.std()), strategy=strategy)
        self.history.append(info)
        if self.callback is not None and self.callback(dict(info, best_x=self.ev.best_x)):
            self.stopped = True

    # --- basins of attraction --------------------------------------------------------------------
    def _in_known_basin(self, bm_u: np.ndarray, fbm: float) -> bool:
        for b in self.basins:
            if b.count >= self.o.basin_min_count and fbm >= b.flm and np.linalg.norm(bm_u - b.lm) <= b.radius:
                return True
        return False

    def _add_basin(self, bm_u, fbm, lm_u, flm) -> None:
        new = _Basin(bm_u, lm_u, fbm, flm, float(np.linalg.norm(bm_u - lm_u)))
        tol = self.o.basin_same_tol * self.sqrt_d
        for b in self.basins:
            if np.linalg.norm(lm_u - b.lm) <= tol and abs(flm - b.flm) <= abs(fbm - b.fbm):
                new.radius = b.radius = min(new.radius, b.radius)
                b.count += 1
                new.count += 1
        self.basins.append(new)

    # --- bubbles -----------------------------------------------------------------------------------
    def _init_bubbles(self, points_u: np.ndarray) -> None:
        d = pdist(points_u) if len(points_u) > 1 else np.zeros(1)
        d_min, d_max = float(d.min()), float(d.max()) + 0.1 * self.sqrt_d
        self.bubble_set = np.column_stack([np.linspace(d_min, d_max, self.dim + 1), np.zeros(self.dim + 1)])
        log.debug("bubble set initialised over [%.4g, %.4g] (unit cube)", d_min, d_max)

    def _adapt_bubbles(self, active: list[_Population]) -> None:
        for p in active:
            if p.go_global or p.bubble is None or len(p.own_minima) < 2:
                continue
            moved = float(np.linalg.norm(p.own_minima[-1] - p.own_minima[-2]))
            b = self.bubble_set[np.argsort(self.bubble_set[:, 1], kind="stable")]
            weaker = np.flatnonzero(b[:, 1] < moved)
            if weaker.size:
                b[weaker[0]] = [p.bubble, moved]
            self.bubble_set = b

    def _draw_bubble(self) -> float:
        scale = self.sqrt_d  # the unit cube's diagonal: folding keeps a radius inside (0, diagonal]
        s, _ = kern.sample_parzen(self.bubble_set[:, :1] / scale, 1, self.rng)
        return max(float(s[0, 0]) * scale, 1e-6 * scale)

    # --- restarts ------------------------------------------------------------------------------------
    def _xref(self, p: _Population) -> np.ndarray:
        fs = self.minima_f[p.since:]
        k = p.since + int(np.argmin(fs))
        return self.ev.unit_to_work(self.minima_u[k])

    def _local_restart(self, p: _Population) -> np.ndarray:
        o = self.o
        if self.adaptive_bubble:
            radius = self._draw_bubble()
            delta = radius / self.sqrt_d
        else:
            delta, radius = o.delta_local, o.delta_local * self.sqrt_d
        p.bubble = radius
        self.bubbles.append(radius)
        lo, hi = bubble_box(self._xref(p), self.wl, self.wu, delta, o.bubble)
        p.inite += 1
        p.restart = "local"
        self.n_lr += 1
        log.debug("population %d: local restart %d, bubble %.4g (unit cube)", p.index, p.inite, radius)
        return maximin_lhs(o.n_pop, lo, hi, self.rng, o.lhs_candidates)

    def _exclusion(self) -> tuple[np.ndarray, np.ndarray]:
        """Centres (unit cube) and radii a global restart keeps away from."""
        o = self.o
        cap = (o.delta_global or 0.0) * self.sqrt_d
        if o.exclusion == "basin":
            if not self.basins:
                return np.empty((0, self.dim)), np.empty(0)
            lm = np.vstack([b.lm for b in self.basins])
            floor = o.basin_same_tol * self.sqrt_d
            radii = np.clip([b.radius for b in self.basins], floor, max(cap, floor))
            return lm, radii
        if not self.minima_u or cap <= 0:
            return np.empty((0, self.dim)), np.empty(0)
        centres, _ = mean_shift(np.vstack(self.minima_u), cap, self.rng)
        return centres, np.full(len(centres), cap)

    def _global_restart(self, p: _Population) -> np.ndarray:
        o = self.o
        self.n_gr += 1
        centres, radii = self._exclusion()
        pop_u, rejected = global_restart_population(o.n_pop, np.zeros(self.dim), np.ones(self.dim), centres,
                                                    radii, self.rng, o.lhs_candidates,
                                                    o.global_restart_max_batches)
        p.iglob += 1
        p.inite = p.stall = 0
        p.since = len(self.minima_u)
        p.fmin = np.inf
        p.restart = "global"
        log.info("population %d: global restart %d, %d minima, %d excluded regions, %d candidates rejected, "
                 "best so far %.6g", p.index, p.iglob, len(self.minima_u), len(centres), rejected, self.ev.best_f)
        return self.ev.unit_to_work(pop_u)

    # --- outer loop ----------------------------------------------------------------------------
    def _first_populations(self) -> list[np.ndarray]:
        o = self.o
        pops = [maximin_lhs(o.n_pop, self.wl, self.wu, self.rng, o.lhs_candidates) for _ in self.pops]
        if self.x0 is not None:
            rows = self.ev.to_work(self.x0)
            if len(rows) > o.n_pop * len(pops):
                log.warning("%d initial points given, %d used (n_pop x n_populations)", len(rows),
                            o.n_pop * len(pops))
            for i, x in enumerate(rows[:o.n_pop * len(pops)]):
                pops[i // o.n_pop][i % o.n_pop] = x
        return pops

    def _local_search(self, p: _Population) -> None:
        o, ev = self.o, self.ev
        # the reference's share: with several populations each local search gets at most its share of what
        # is left (but D evaluations at least), always capped by the remaining budget
        share = max(ev.remaining // len(self.pops), self.dim) if len(self.pops) > 1 else ev.remaining
        budget = min(o.local_search_max_evals, share, ev.remaining)
        if self.layout is not None:
            ls = local_search(ev.full, p.bx, p.bf, self.wl, self.wu, budget, o.local_search_ftol,
                              self.ls_method, self.layout)
        else:
            ls = local_search(ev, p.bx, p.bf, self.wl, self.wu, budget, o.local_search_ftol, self.ls_method)
        self.n_ls += 1
        self.ls_evals += ls.nfev
        if ls.fun < p.bf:
            p.bx, p.bf = ls.x, ls.fun
            ib = int(np.argmin(p.fpop))
            p.pop[ib], p.fpop[ib] = p.bx, p.bf

    def run(self) -> None:
        o, ev = self.o, self.ev
        starts = self._first_populations()
        while ev.remaining > 0 and not self.stopped:
            level = min(p.iglob for p in self.pops)
            active = [p for p in self.pops if p.iglob == level]
            ran = active
            self.de_phase(active, [starts[p.index] for p in active])
            if ev.remaining == 0 or self.stopped:
                break
            for p in ran:
                self._after_contraction(p)
                if ev.remaining == 0:
                    break
            if ev.remaining == 0:
                break
            if self.adaptive_bubble:
                if self.bubble_set is None:
                    self._init_bubbles(np.vstack([ev.work_to_unit(p.bx) for p in ran]))
                else:
                    self._adapt_bubbles(ran)
            for p in ran:
                if p.go_global or (not self.adaptive_restart and
                                   (p.inite if o.restart_rule == "count" else p.stall) >= o.max_local_restarts):
                    starts[p.index] = self._global_restart(p)
                    p.go_global = False
                else:
                    starts[p.index] = self._local_restart(p)
            if len({p.iglob for p in self.pops}) == 1 and any(p.restart == "global" for p in ran) \
                    and len(self.pops) > 1:
                # a round of global restarts is complete: the basin test waits again, bubbles start afresh
                for p in self.pops:
                    p.n_ls_round = 0
                if self.adaptive_bubble and len(self.minima_u) > 1:
                    self._init_bubbles(np.vstack(self.minima_u))
        for p in self.pops:
            if p.pop is not None:
                for x, f in zip(p.pop, p.fpop):
                    self.archive.add(ev.to_raw(x), f, "final", ev.nfev, p.index)

    def _after_contraction(self, p: _Population) -> None:
        """Local search (unless the basin test says the DE came back to a known minimum), archive, counters."""
        ev = self.ev
        bm_u, fbm = ev.work_to_unit(p.bx), p.bf
        if self.adaptive_restart and p.n_ls_round >= 2 and self._in_known_basin(bm_u, fbm):
            self.n_basin_hits += 1
            p.go_global = True
            log.debug("population %d converged into a known basin (f = %.6g): global restart", p.index, fbm)
            return
        if self.ls_method is not None:
            self._local_search(p)
        p.n_ls_round += 1
        lm_u = ev.work_to_unit(p.bx)
        self.archive.add(ev.to_raw(p.bx), p.bf, "restart", ev.nfev, p.index)
        if self.adaptive_restart:
            self._add_basin(bm_u, fbm, lm_u, p.bf)
        self.minima_u.append(lm_u)
        self.minima_f.append(p.bf)
        p.own_minima.append(lm_u)
        self.local_minima.append((ev.to_raw(p.bx), p.bf))
        improved = p.bf < p.fmin
        p.fmin = min(p.fmin, p.bf)
        p.stall = 0 if improved else p.stall + 1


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
