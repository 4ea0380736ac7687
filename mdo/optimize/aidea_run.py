"""One AIDEA / MP-AIDEA run: the populations' state and the outer loop (DE to contraction, local search,
restart), which `mdo.optimize.aidea.aidea` drives."""
from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from mdo.optimize.aidea_de_phase import _DEPhase
from mdo.optimize.aidea_restarts import _Basin, _Restarts
from mdo.optimize.aidea_result import Archive
from mdo.optimize.evaluator import Evaluator
from mdo.optimize.local_search import local_search, method_name
from mdo.optimize.options import AIDEAOptions
from mdo.optimize.sampling import maximin_lhs

# one logger for the whole algorithm, as before it was split into modules
log = logging.getLogger("mdo.optimize.aidea")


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


class _Run(_DEPhase, _Restarts):
    """State of one run; `run()` is the outer loop. The DE runs (`_DEPhase`) and the restart rules
    (`_Restarts`) are mixins that read and write this same state."""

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
