"""AIDEA's restart rules: the basin-of-attraction test, the adaptive bubble, local and global restarts.

All distances here are in the unit cube (see `mdo.optimize.aidea`), whatever the DE's space.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial.distance import pdist

from mdo.optimize import parzen_adaptation as kern
from mdo.optimize.clustering import mean_shift
from mdo.optimize.sampling import bubble_box, global_restart_population, maximin_lhs

if TYPE_CHECKING:
    from mdo.optimize.aidea_run import _Population

# one logger for the whole algorithm, as before it was split into modules
log = logging.getLogger("mdo.optimize.aidea")


@dataclass
class _Basin:
    bm: np.ndarray  # unit coordinates
    lm: np.ndarray
    fbm: float
    flm: float
    radius: float
    count: int = 1


class _Restarts:
    """The restart part of `mdo.optimize.aidea_run._Run`: a mixin so that the run's state stays one object."""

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
