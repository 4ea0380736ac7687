"""Controls on Chebyshev-Gauss-Lobatto nodes, interpolated by pchip or linearly.

The nodes sit at normalised segment times tau_j = (1 - cos(pi j / (n-1))) / 2,
so the first and the last are the segment ends. Evaluation points are known
when the transcription is built (the RK stage times are fixed fractions of the
segment), so everything that depends only on the times is precomputed into an
`Interpolant`; evaluating it is a handful of vectorised operations over the
batch.
"""
from __future__ import annotations

import numpy as np

from mdo.errors import InputError
from mdo.transcription.peaks import hermite_basis  # the one cubic Hermite basis

METHODS = ("pchip", "linear")


def cgl_nodes(n: int) -> np.ndarray:
    """Chebyshev-Gauss-Lobatto points on [0, 1], ascending, ends included."""
    if int(n) != n or n < 2:
        raise InputError(f"a segment needs at least 2 control nodes, got {n!r}",
                         key="num_control_nodes")
    j = np.arange(int(n))
    tau = 0.5 * (1.0 - np.cos(np.pi * j / (n - 1)))
    tau[0], tau[-1] = 0.0, 1.0
    return tau


class _SlopeRule:
    """The node-only parts of the pchip slopes, computed once per node set."""

    def __init__(self, x: np.ndarray):
        x = np.asarray(x, dtype=float)
        self.n = x.size
        h = x[1:] - x[:-1]
        self.h = h
        if self.n > 2:
            w1 = 2.0 * h[1:] + h[:-1]
            w2 = h[1:] + 2.0 * h[:-1]
            self.w1, self.w2, self.w12 = w1, w2, w1 + w2
            # both ends in one pass: (h0, h1) is (h[0], h[1]) at the start and (h[-1], h[-2]) at the end
            self.e_h0 = np.array([h[0], h[-1]])
            self.e_h1 = np.array([h[1], h[-2]])
            self.e_c0 = 2.0 * self.e_h0 + self.e_h1
            self.e_sum = self.e_h0 + self.e_h1
            self.e_m0 = np.array([0, -1])
            self.e_m1 = np.array([1, -2])
            self.e_d = np.array([0, self.n - 1])

    def __call__(self, y: np.ndarray) -> np.ndarray:
        h = self.h
        delta = (y[..., 1:] - y[..., :-1]) / h
        d = np.zeros_like(y, dtype=np.result_type(y, float))
        if self.n == 2:
            d[..., 0] = delta[..., 0]
            d[..., 1] = delta[..., 0]
            return d
        d0, d1 = delta[..., :-1], delta[..., 1:]
        same = (np.sign(d0) * np.sign(d1)) > 0
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            hm = self.w12 / (self.w1 / d0 + self.w2 / d1)
        d[..., 1:-1] = np.where(same, hm, 0.0)
        m0 = delta[..., self.e_m0]
        m1 = delta[..., self.e_m1]
        d[..., self.e_d] = _end_slope(self.e_h0, self.e_h1, m0, m1, self.e_c0, self.e_sum)
        return d


def pchip_slopes(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Fritsch-Carlson (Fritsch-Butland weighted harmonic mean) slopes.

    y: (..., n) node values along the last axis; x: (n,) ascending nodes.
    Same shape-preserving rules as the classic pchip: zero slope at a local
    extremum, and the one-sided three-point end slopes clipped to keep the
    interpolant monotone.
    """
    return _SlopeRule(x)(np.asarray(y))


def _end_slope(h0, h1, m0, m1, c0=None, hsum=None):
    c0 = 2.0 * h0 + h1 if c0 is None else c0
    hsum = h0 + h1 if hsum is None else hsum
    d = (c0 * m0 - h0 * m1) / hsum
    s0 = np.sign(m0)
    d = np.where(np.sign(d) != s0, 0.0, d)
    clip = (s0 != np.sign(m1)) & (np.abs(d) > np.abs(3.0 * m0))
    return np.where(clip, 3.0 * m0, d)


class Interpolant:
    """Control values at fixed normalised times from node values.

    __call__(y) takes y of shape (..., n_nodes) and returns (..., n_eval).
    """

    def __init__(self, nodes: np.ndarray, tau_eval: np.ndarray, method: str = "pchip"):
        if method not in METHODS:
            raise InputError(f"control interpolation must be one of {METHODS}, got {method!r}",
                             key="control_interp")
        self.method = method
        self.nodes = np.asarray(nodes, dtype=float)
        tau = np.clip(np.asarray(tau_eval, dtype=float), 0.0, 1.0)
        self.tau = tau
        n = self.nodes.size
        k = np.clip(np.searchsorted(self.nodes, tau, side="right") - 1, 0, n - 2)
        self.k = k
        hk = self.nodes[k + 1] - self.nodes[k]
        s = (tau - self.nodes[k]) / hk
        self.s = s
        if method == "linear":
            # A fixed matrix: y_eval = y @ M.T
            m = np.zeros((tau.size, n))
            m[np.arange(tau.size), k] += 1.0 - s
            m[np.arange(tau.size), k + 1] += s
            self.matrix = m
        else:
            self._slopes = _SlopeRule(self.nodes)
            h00, h10, h01, h11 = hermite_basis(s)
            self.h00, self.h10, self.h01, self.h11 = h00, h10 * hk, h01, h11 * hk

    def __call__(self, y: np.ndarray) -> np.ndarray:
        y = np.asarray(y)
        if self.method == "linear":
            return y @ self.matrix.T
        return self.evaluate(y, self.slopes(y))

    def slopes(self, y: np.ndarray) -> np.ndarray | None:
        """The pchip node slopes of y (None for linear): share them between Interpolants on the same nodes."""
        return self._slopes(np.asarray(y)) if self.method == "pchip" else None

    def evaluate(self, y: np.ndarray, d: np.ndarray | None) -> np.ndarray:
        """Interpolate y given its node slopes d from slopes()."""
        y = np.asarray(y)
        if self.method == "linear":
            return y @ self.matrix.T
        k = self.k
        return (self.h00 * y[..., k] + self.h10 * d[..., k]
                + self.h01 * y[..., k + 1] + self.h11 * d[..., k + 1])

    def evaluate_nodes_first(self, yt: np.ndarray, dt: np.ndarray | None) -> np.ndarray:
        """evaluate() with the node axis first: yt, dt (n_nodes, ...) -> (n_eval, ...).

        The same products and sums per value as evaluate(), in the layout the
        propagator consumes (one contiguous block per evaluation time).
        """
        yt = np.asarray(yt)
        if self.method == "linear":
            return np.tensordot(self.matrix, yt, axes=(1, 0))
        tail = (None,) * (yt.ndim - 1)
        k = self.k
        return (self.h00[(slice(None),) + tail] * yt[k] + self.h10[(slice(None),) + tail] * dt[k]
                + self.h01[(slice(None),) + tail] * yt[k + 1] + self.h11[(slice(None),) + tail] * dt[k + 1])


def interpolate(nodes_y: np.ndarray, tau_eval, method: str = "pchip", nodes=None) -> np.ndarray:
    """One-off interpolation on CGL nodes (or the given nodes)."""
    nodes_y = np.asarray(nodes_y, dtype=float)
    nodes = cgl_nodes(nodes_y.shape[-1]) if nodes is None else nodes
    return Interpolant(nodes, np.atleast_1d(tau_eval), method)(nodes_y)


class SegmentControls:
    """Controls of one segment as functions of time, for adaptive propagation.

    Node values y (nu, n_nodes) on CGL points over [t0, t0 + dt]; the slopes are
    computed once, so an evaluation is a few scalar operations.
    """

    def __init__(self, y, t0, dt, method="pchip"):
        self.y = np.atleast_2d(np.asarray(y, dtype=float))
        self.nodes = cgl_nodes(self.y.shape[1])
        self.t0, self.dt, self.method = float(t0), float(dt), method
        self.d = pchip_slopes(self.y, self.nodes) if method == "pchip" else None

    def __call__(self, t):
        tau = min(max((t - self.t0) / self.dt, 0.0), 1.0)
        x = self.nodes
        k = min(max(int(np.searchsorted(x, tau, side="right")) - 1, 0), x.size - 2)
        h = x[k + 1] - x[k]
        s = (tau - x[k]) / h
        y0, y1 = self.y[:, k], self.y[:, k + 1]
        if self.method == "linear":
            return y0 + s * (y1 - y0)
        d0, d1 = self.d[:, k], self.d[:, k + 1]
        h00, h10, h01, h11 = hermite_basis(s)
        return h00 * y0 + h10 * h * d0 + h01 * y1 + h11 * h * d1
