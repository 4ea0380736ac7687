"""What an AIDEA run returns: the archive A_best and the result record."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mdo.optimize.clustering import Cluster
from mdo.optimize.options import AIDEAOptions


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
