"""Flat-kernel mean-shift clustering and the ranked clusters of an AIDEA archive.

Mean shift (as the reference's Clustering_MeanShift): start from a random
unvisited point; move the mean to the centroid of every point within `band`
(squared distance below band^2), marking those points visited and giving them a
vote for this cluster, until the mean moves less than 1e-3*band; merge the
result with an existing centre closer than band/2 (centres averaged, votes
summed), else keep it as a new centre; repeat until every point is visited.
Each point belongs to the centre that gave it the most votes.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def mean_shift(points: np.ndarray, band: float, rng: np.random.Generator,
               max_iter: int = 1000) -> tuple[np.ndarray, np.ndarray]:
    """Cluster centres (k, D) and the cluster label of every point (n,).

    Squared distances come from one matrix-vector product (|p|^2 - 2 p.m + |m|^2) and the votes are
    kept per cluster as (point, count) pairs, so an archive of 10^4 points in 66 dimensions clusters
    in about a second rather than tens of seconds.
    """
    points = np.asarray(points, dtype=float)
    n = points.shape[0]
    if n == 0:
        return np.empty((0, points.shape[1] if points.ndim == 2 else 0)), np.empty(0, dtype=int)
    if band <= 0:
        raise ValueError(f"mean-shift band must be > 0, found {band}")
    d = points.shape[1]
    sq = np.einsum("ij,ij->i", points, points)
    centres = np.empty((0, d))
    votes: list[list[np.ndarray]] = []  # per centre: index arrays, one per pass that claimed a point
    visited = np.zeros(n, dtype=bool)
    band2 = band * band
    while not visited.all():
        start = rng.choice(np.flatnonzero(~visited))
        mean = points[start].copy()
        claimed = []
        for _ in range(max_iter):
            inside = np.flatnonzero(sq - 2.0 * (points @ mean) + mean @ mean < band2)
            claimed.append(inside)
            visited[inside] = True
            old = mean
            mean = points[inside].mean(axis=0) if inside.size else mean
            if np.linalg.norm(mean - old) < 1e-3 * band:
                break
        visited[start] = True
        near = np.flatnonzero(np.linalg.norm(centres - mean, axis=1) < band / 2) if len(centres) else []
        if len(near):
            k = int(near[0])
            centres[k] = (mean + centres[k]) / 2
            votes[k].extend(claimed)
        else:
            centres = np.vstack([centres, mean])
            votes.append(claimed)
    # each point to the centre that claimed it most often (the first such centre on a tie)
    best = np.zeros(n)
    labels = np.zeros(n, dtype=int)
    for k, parts in enumerate(votes):
        count = np.bincount(np.concatenate(parts), minlength=n) if parts else np.zeros(n)
        better = count > best
        labels[better] = k
        best[better] = count[better]
    return centres, labels


@dataclass
class Cluster:
    """One cluster of archived points, with its best member (raw coordinates)."""

    rank: int
    x: np.ndarray
    fun: float
    centre: np.ndarray
    members: np.ndarray  # indices into the archive
    size: int


def rank_clusters(x_unit: np.ndarray, f: np.ndarray, x_raw: np.ndarray, band: float,
                  rng: np.random.Generator, lower: np.ndarray, upper: np.ndarray) -> list[Cluster]:
    """Cluster archive points by Euclidean distance in the unit cube; rank by each cluster's best value."""
    if len(f) == 0:
        return []
    centres, labels = mean_shift(x_unit, band, rng)
    out = []
    for k in range(centres.shape[0]):
        members = np.flatnonzero(labels == k)
        if members.size == 0:
            continue
        best = members[np.argmin(f[members])]
        out.append(Cluster(0, x_raw[best].copy(), float(f[best]), lower + centres[k] * (upper - lower),
                           members, int(members.size)))
    out.sort(key=lambda c: (not np.isfinite(c.fun), c.fun))
    for i, c in enumerate(out):
        c.rank = i + 1
    return out
