"""Population sampling: maximin Latin hypercubes, the local-restart bubble, global restarts.

The LHS and bubble functions work in the algorithm's working coordinates (unit
cube or raw); the global restart samples the unit cube, where its exclusion
radii are measured.
"""
from __future__ import annotations

import logging

import numpy as np
from scipy.spatial.distance import cdist, pdist

log = logging.getLogger(__name__)


def lhs(n: int, lower: np.ndarray, upper: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One Latin hypercube of n points in the box: one point per stratum and dimension."""
    d = lower.size
    strata = np.argsort(rng.random((d, n)), axis=1).T  # (n, d): a permutation per dimension
    u = (strata + rng.random((n, d))) / n
    return lower + u * (upper - lower)


def maximin_lhs(n: int, lower: np.ndarray, upper: np.ndarray, rng: np.random.Generator,
                candidates: int = 5) -> np.ndarray:
    """Best of `candidates` Latin hypercubes by their smallest pairwise distance (MATLAB's default)."""
    best, best_d = None, -np.inf
    for _ in range(candidates):
        x = lhs(n, lower, upper, rng)
        dmin = pdist(x).min() if n > 1 else 0.0
        if dmin > best_d:
            best, best_d = x, dmin
    return best


def bubble_box(centre: np.ndarray, lower: np.ndarray, upper: np.ndarray, delta: float,
               convention: str = "aidea") -> tuple[np.ndarray, np.ndarray]:
    """Local-restart box around `centre`: +-delta*range per coordinate (AIDEA), half that for IDEA, clipped."""
    half = delta * (upper - lower) * (0.5 if convention == "idea" else 1.0)
    return np.maximum(centre - half, lower), np.minimum(centre + half, upper)


def global_restart_population(n: int, lower: np.ndarray, upper: np.ndarray, centres: np.ndarray,
                              radius, rng: np.random.Generator, candidates: int = 5,
                              max_batches: int = 100) -> tuple[np.ndarray, int]:
    """n points of maximin-LHS batches over the box, each at least `radius` from every centre.

    radius: one distance for every centre, or one per centre (k,). The reference
    loops until n are accepted; after `max_batches` batches the rest is filled with
    plain LHS points so that a box crowded with minima cannot hang the run.
    Returns the population and the number of rejected candidates.
    """
    radius = np.asarray(radius, dtype=float)
    if centres.size == 0 or np.all(radius <= 0):
        return maximin_lhs(n, lower, upper, rng, candidates), 0
    radii = np.broadcast_to(radius, (centres.shape[0],))
    accepted: list[np.ndarray] = []
    rejected = 0
    for _ in range(max_batches):
        batch = maximin_lhs(n, lower, upper, rng, candidates)
        ok = np.all(cdist(batch, centres) >= radii[None, :], axis=1)
        rejected += int((~ok).sum())
        accepted.extend(batch[ok])
        if len(accepted) >= n:
            return np.asarray(accepted[:n]), rejected
    log.info("global restart: %d of %d points after %d batches; filling with plain LHS",
             len(accepted), n, max_batches)
    fill = lhs(n - len(accepted), lower, upper, rng)
    pop = np.vstack([np.asarray(accepted).reshape(-1, lower.size), fill])
    return pop, rejected
