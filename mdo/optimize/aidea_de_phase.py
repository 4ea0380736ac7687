"""AIDEA's DE runs to contraction: lock-step generations of several populations, selection, (CR, F) kernel
adaptation, the per-generation history."""
from __future__ import annotations

import logging
from typing import TYPE_CHECKING

import numpy as np

from mdo.optimize import de, parzen_adaptation as kern

if TYPE_CHECKING:
    from mdo.optimize.aidea_run import _Population

# one logger for the whole algorithm, as before it was split into modules
log = logging.getLogger("mdo.optimize.aidea")


class _DEPhase:
    """The DE part of `mdo.optimize.aidea_run._Run`: a mixin so that the run's state stays one object."""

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
