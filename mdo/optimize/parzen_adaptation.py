"""Adaptation of (CR, F): Parzen kernels on a mesh and the "dd" update rule.

The kernel set is an array of rows [CR, F, dd, iter]. It starts as the regular
(n_k + 1) x (n_k + 1) mesh over the configured CR and F ranges with dd = iter = 0.
Samples are drawn from the Parzen density of the rows (Gaussian kernels with one
shared bandwidth matrix), folded into [0, 1] the way the reference code does, and
clipped to the configured ranges.
"""
from __future__ import annotations

import numpy as np

CR, F, DD, ITER = 0, 1, 2, 3


def initial_kernels(n_k: int, cr_range: tuple[float, float], f_range: tuple[float, float]) -> np.ndarray:
    """The (n_k + 1)^2 mesh rows [CR, F, 0, 0], CR varying slowest."""
    cr = np.linspace(cr_range[0], cr_range[1], n_k + 1)
    f = np.linspace(f_range[0], f_range[1], n_k + 1)
    cc, ff = np.meshgrid(cr, f, indexing="ij")
    rows = np.zeros(((n_k + 1) ** 2, 4))
    rows[:, CR] = cc.ravel()
    rows[:, F] = ff.ravel()
    return rows


def bandwidth(centres: np.ndarray) -> np.ndarray:
    """Shared bandwidth: the covariance of the centres (normalised by N) times N^(-1/(2m)), m = dim."""
    n, m = centres.shape
    cov = np.atleast_2d(np.cov(centres, rowvar=False, bias=True))
    return cov * n ** (-1.0 / (2 * m))


def _factor(sigma: np.ndarray) -> np.ndarray:
    """A matrix L with L L^T = sigma (or a regularised sigma when it is singular)."""
    s = sigma.copy()
    for _ in range(20):
        try:
            return np.linalg.cholesky(s)
        except np.linalg.LinAlgError:
            w, v = np.linalg.eigh(s)
            keep = w > 1e-12 * max(1.0, np.abs(w).max())
            if keep.any() and np.all(w[~keep] > -1e-12):
                return v[:, keep] * np.sqrt(w[keep])
            s = s + max(1e-15, abs(s.min()))
    return np.zeros_like(s)


def fold_unit(sample: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Reference folding into [0, 1]: below 0 -> centre/2, above 1 -> (centre + 1)/2."""
    out = np.where(sample < 0.0, centre / 2.0, sample)
    return np.where(sample > 1.0, (centre + 1.0) / 2.0, out)


def sample_parzen(centres: np.ndarray, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Draw n points from the Parzen density of `centres` (N x m); returns (folded samples, chosen rows)."""
    pick = rng.integers(0, centres.shape[0], size=n)
    chol = _factor(bandwidth(centres))
    z = rng.standard_normal((n, chol.shape[1]))
    raw = centres[pick] + z @ chol.T
    return fold_unit(raw, centres[pick]), pick


def sample_cr_f(kernels: np.ndarray, n: int, rng: np.random.Generator,
                cr_range: tuple[float, float], f_range: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """One (CR, F) per individual: Parzen draw, [0, 1] folding, then clipping to the ranges."""
    s, _ = sample_parzen(kernels[:, [CR, F]], n, rng)
    return np.clip(s[:, 0], *cr_range), np.clip(s[:, 1], *f_range)


def sort_for_update(kernels: np.ndarray) -> np.ndarray:
    """Rows ordered by stored dd ascending, older iter first on ties (done once a generation)."""
    order = np.lexsort((kernels[:, ITER], kernels[:, DD]))
    return kernels[order].copy()


def update_kernel(kernels: np.ndarray, cr: float, f: float, dd: float, generation: int,
                  dd_crf: float, gate_value: float | None = None) -> int:
    """Apply the dd rule for one accepted child, in place; returns the row changed, or -1.

    The first row (in the current order) whose stored dd is below dd gets F := f,
    dd := dd, iter := generation, and CR := cr only if the gate value (dd, or the
    relative improvement in the relative variant) exceeds dd_crf.
    """
    if not np.isfinite(dd) or dd <= 0.0:
        return -1
    gate = dd if gate_value is None else gate_value
    below = np.flatnonzero(kernels[:, DD] < dd)
    if below.size == 0:
        return -1
    j = int(below[0])
    kernels[j, F] = f
    if gate > dd_crf:
        kernels[j, CR] = cr
    kernels[j, DD] = dd
    kernels[j, ITER] = generation
    return j
