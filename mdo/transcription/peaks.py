"""Path constraints enforced between the path points: the peak of a dense output.

A bound checked only at the path points leaves the path free between them, and an
optimiser uses that freedom: in the ascent, the phase-1 speed rode v = 1000 m/s at four
consecutive checkpoints and peaked at 1003.8 m/s between two of them.

enforce='intervals' replaces the point constraints of a path constraint by one
constraint per interval between consecutive path points, on the maximum (for an upper
bound) or minimum (for a lower bound) of a C1 piecewise-cubic interpolant of the value
over the interval, its end points included:

- a state: the cubic Hermite interpolant of the states and ODE rates at the RK step
  ends (a fourth-order dense output, the order of RK4 itself);
- a control or an ODE output: values at samples_per_step points per RK step (the ODE
  evaluated at the dense states), joined by cubic Hermite pieces whose slopes are
  central differences of the samples.

The maximum of a cubic on a piece is found in closed form (end points and the roots of
its derivative). Because the interpolant is C1 in time, its maximum over the interval is
C1 in the design variables wherever the maximum is unique (envelope theorem: when it
moves from inside a piece to an end, or from one piece to the next, value and slope
agree), unlike the maximum over a set of fixed sample points, whose slope jumps whenever
another sample takes over. No smoothing parameter, no conservatism.

The knot values V and scaled slopes S are computed inside the propagation's lanes, so
their derivatives come from the same batched central differences as the path states;
the peak's derivative is then the interpolant's weights at the nominal maximiser times
the derivatives of V and S (envelope theorem again), not a difference of maxima.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mdo.jit import lazy_kernel


@dataclass
class PeakSpec:
    name: str
    kind: str  # 'max' (for an upper bound) | 'min' (for a lower bound)
    source: tuple  # ('state', index) | ('control', index) | ('output', name)
    units: str | None = None

    @property
    def output(self) -> str:
        return peak_output(self.kind, self.name)

    @property
    def on_steps(self) -> bool:
        """Knots at the RK step ends with exact rates (states) rather than at the dense samples."""
        return self.source[0] == "state"


def peak_output(kind, name) -> str:
    """The propagation's output of a peak: path_max:<name> / path_min:<name>, a dotted ODE output's dots as
    double underscores (an OpenMDAO variable name has none)."""
    return f"path_{kind}:{name.replace('.', '__')}"


def peak_specs(spec, output_meta) -> list[PeakSpec]:
    """PeakSpecs of a phase's enforce='intervals' path constraints (after the spec is validated)."""
    out = []
    seen = set()
    for pc in spec.path_constraints:
        if pc.enforce != "intervals":
            continue
        if pc.name in spec.state_names:
            i = spec.state_names.index(pc.name)
            source, units = ("state", i), spec.states[i].units
        elif pc.name in spec.control_names:
            j = spec.control_names.index(pc.name)
            source, units = ("control", j), spec.controls[j].units
        else:
            source, units = ("output", pc.name), output_meta[pc.name]["units"]
        for kind, bound in (("max", pc.upper), ("min", pc.lower)):
            if bound is None or (pc.name, kind) in seen:
                continue
            seen.add((pc.name, kind))
            out.append(PeakSpec(pc.name, kind, source, units))
    return out


class DenseGrid:
    """Knots of a segment's interpolants and the windows of the intervals between path points.

    Dense samples: samples_per_step points per RK step plus the segment end (tau).
    windows(on_steps)[i]: knot indices of interval i (from path point i to path point i+1).
    """

    def __init__(self, steps: int, samples_per_step: int, path_steps: np.ndarray):
        m = int(samples_per_step)
        self.steps, self.m = int(steps), m
        nf = self.steps * m + 1
        self.tau = np.arange(nf) / (self.steps * m)
        f = np.arange(nf)
        n = np.minimum(f // m, self.steps - 1)
        s = f / m - n
        self.left = n
        self.h00, self.h10, self.h01, self.h11 = hermite_basis(s)
        self.step_points = np.arange(self.steps + 1) * m  # dense indices of the step ends
        stride = int(path_steps[1] - path_steps[0])
        P = path_steps.size
        self._windows = {
            True: np.arange(P - 1)[:, None] * stride + np.arange(stride + 1)[None, :],
            False: np.arange(P - 1)[:, None] * stride * m + np.arange(stride * m + 1)[None, :],
        }

    @property
    def size(self) -> int:
        return self.tau.size

    def knots(self, on_steps: bool) -> int:
        return self.steps + 1 if on_steps else self.size

    def windows(self, on_steps: bool) -> np.ndarray:
        return self._windows[on_steps]

    def states(self, x_steps: np.ndarray, rates: np.ndarray, dt: np.ndarray) -> np.ndarray:
        """x_steps, rates (nx, steps + 1, B) at the step ends, dt (B,) -> states (nx, size, B)."""
        n = self.left
        h = np.asarray(dt, dtype=float) / self.steps
        col = (slice(None), None)
        return (self.h00[col] * x_steps[:, n] + self.h01[col] * x_steps[:, n + 1]
                + (self.h10[col] * rates[:, n] + self.h11[col] * rates[:, n + 1]) * h)


def hermite_basis(s):
    return (2 * s ** 3 - 3 * s ** 2 + 1, s ** 3 - 2 * s ** 2 + s, -2 * s ** 3 + 3 * s ** 2, s ** 3 - s ** 2)


def sample_slopes(v: np.ndarray, axis: int) -> np.ndarray:
    """Slopes (per knot spacing) of samples along axis: central differences, one-sided second
    order at the ends."""
    v = np.moveaxis(v, axis, -1)
    s = np.empty_like(v)
    s[..., 1:-1] = 0.5 * (v[..., 2:] - v[..., :-2])
    s[..., 0] = -1.5 * v[..., 0] + 2.0 * v[..., 1] - 0.5 * v[..., 2]
    s[..., -1] = 1.5 * v[..., -1] - 2.0 * v[..., -2] + 0.5 * v[..., -3]
    return np.moveaxis(s, -1, axis)


def _piece_max(v0, v1, s0, s1):
    """Maximum over s in [0, 1] of the cubic Hermite piece with end values v and slopes s -> (value, s*)."""
    a = 2 * (v0 - v1) + s0 + s1
    b = 3 * (v1 - v0) - 2 * s0 - s1
    # p'(s) = A s^2 + B s + C
    A, B, C = 3 * a, 2 * b, s0
    with np.errstate(all="ignore"):
        disc = B * B - 4 * A * C
        sq = np.sqrt(np.maximum(disc, 0.0))
        q = -0.5 * (B + np.where(B >= 0, sq, -sq))
        r1 = np.where(A != 0, q / A, np.where(B != 0, -C / B, 0.0))
        r2 = np.where(q != 0, C / q, 0.0)
    cands = [np.zeros_like(v0), np.ones_like(v0)]
    for r in (r1, r2):
        r = np.where(np.isfinite(r) & (disc >= 0), r, 0.0)
        cands.append(np.clip(r, 0.0, 1.0))
    S = np.stack(cands)
    vals = v0 + S * (s0 + S * (b + S * a))
    k = np.argmax(np.where(np.isnan(vals), -np.inf, vals), axis=0)
    best = np.take_along_axis(S, k[None], 0)[0]
    return v0 + best * (s0 + best * (b + best * a)), best


def peak(V: np.ndarray, S: np.ndarray, windows: np.ndarray, kind: str):
    """Peak of the interpolant of knot values V and slopes S (..., K) over each window.

    Returns (peak (..., W), piece (..., W) knot index of the maximiser's piece, s (..., W)).
    """
    sign = 1.0 if kind == "max" else -1.0
    v, s = sign * V, sign * S
    j0, j1 = windows[:, :-1], windows[:, 1:]  # (W, n pieces)
    val, sb = _piece_max(v[..., j0], v[..., j1], s[..., j0], s[..., j1])
    k = np.argmax(np.where(np.isnan(val), -np.inf, val), axis=-1)[..., None]
    best = np.take_along_axis(val, k, -1)[..., 0]
    piece = np.take_along_axis(np.broadcast_to(j0, val.shape), k, -1)[..., 0]
    return sign * best, piece, np.take_along_axis(sb, k, -1)[..., 0]


def peak_jacobian(V, S, dV, dS, windows, kind):
    """d peak / dz from V, S (..., K) and their derivatives dV, dS (..., K, nz) -> (..., W, nz).

    At the nominal maximiser (envelope theorem) the peak moves with the interpolant there:
    h00 dV_j + h10 dS_j + h01 dV_j+1 + h11 dS_j+1 (the same for a minimum)."""
    _, j, s = peak(V, S, windows, kind)
    h00, h10, h01, h11 = (h[..., None] for h in hermite_basis(s))
    take = lambda d, idx: np.take_along_axis(d, idx[..., None], axis=-2)  # noqa: E731
    return (h00 * take(dV, j) + h10 * take(dS, j) + h01 * take(dV, j + 1) + h11 * take(dS, j + 1))


class LanePeaks:
    """The interval peaks of a phase's propagation lanes: from the raw knot data (values and slopes
    at each knot, written by the propagation) to the peaks the constraints read, and their
    derivatives from the raw data's. One per phase (PhaseNumerics.lane_peaks)."""

    def __init__(self, peaks, dense, npath):
        self.peaks, self.dense, self.npath = peaks, dense, npath
        self.npeak = len(peaks)

    def raw_sizes(self):
        """Per peak, the knots K of its interpolant: its lane block holds V (K) and S (K)."""
        return [self.dense.knots(pk.on_steps) for pk in self.peaks]

    def _raw_blocks(self, Y, layout, extra=()):
        """Per peak: (V, S) views of lane outputs Y (L, ny_raw, *extra) as (L, [rep,] K, *extra), rep
        the layout's segments per lane (no axis for one)."""
        off = layout.raw_base
        rep = layout.rep
        L = Y.shape[0]
        out = []
        for K in self.raw_sizes():
            n = 2 * K * rep
            blk = Y[:, off:off + n].reshape((L,) + ((rep,) if rep > 1 else ()) + (2, K) + tuple(extra))
            ax = -2 - len(extra)  # the (V, S) axis
            out.append((np.take(blk, 0, axis=ax), np.take(blk, 1, axis=ax)))
            off += n
        return out

    def reduce_lanes(self, Y, layout):
        """Lane outputs with the peaks' raw knot data (L, ny_raw) -> with the interval peaks (L, ny)."""
        if not self.npeak:
            return Y
        parts = [Y[:, :layout.raw_base]]
        for pk, (V, S) in zip(self.peaks, self._raw_blocks(Y, layout)):
            parts.append(peak(V, S, self.dense.windows(pk.on_steps), pk.kind)[0].reshape(Y.shape[0], -1))
        return np.concatenate(parts, axis=1)

    def reduce_jacobian(self, Y, J, layout):
        """Y (L, ny_raw), J = dY/dz (L, ny_raw, nz) -> d(reduce_lanes(Y))/dz (L, ny, nz)."""
        if not self.npeak:
            return J
        L, nz = Y.shape[0], J.shape[-1]
        parts = [J[:, :layout.raw_base]]
        for pk, (V, S), (dV, dS) in zip(self.peaks, self._raw_blocks(Y, layout),
                                        self._raw_blocks(J, layout, (nz,))):
            d = peak_jacobian(V, S, dV, dS, self.dense.windows(pk.on_steps), pk.kind)
            parts.append(d.reshape(L, -1, nz))
        return np.concatenate(parts, axis=1)

    def lane_peaks(self, q):
        """Raw knot data q (list per peak of (2, K, B)) -> peaks (npeak, P - 1, B)."""
        out = np.empty((self.npeak, self.npath - 1, q[0].shape[-1] if q else 0))
        compiled = _compiled_peaks()
        for k, (pk, a) in enumerate(zip(self.peaks, q)):
            windows = self.dense.windows(pk.on_steps)
            if compiled is not None and a.dtype == np.float64:
                compiled(a, windows, 1.0 if pk.kind == "max" else -1.0, out[k])
            else:
                out[k] = peak(a[0].T, a[1].T, windows, pk.kind)[0].T
        return out


# peak()'s values for lane data a (2, K, B) -> out (W, B): the same operations as _piece_max and peak, in the
# same order (argmax ties and NaN included), one compiled loop instead of some forty numpy calls on small arrays
_PIECE_SOURCE = """
def piece(v0, v1, s0, s1):
    a = 2.0 * (v0 - v1) + s0 + s1
    b = 3.0 * (v1 - v0) - 2.0 * s0 - s1
    A = 3.0 * a
    B = 2.0 * b
    C = s0
    disc = B * B - 4.0 * A * C
    sq = np.sqrt(max(disc, 0.0)) if disc == disc else np.nan
    q = -0.5 * (B + (sq if B >= 0 else -sq))
    if A != 0:
        r1 = q / A
    elif B != 0:
        r1 = -C / B
    else:
        r1 = 0.0
    r2 = C / q if q != 0 else 0.0
    best_key = -np.inf
    best = 0.0
    for c in range(4):
        if c == 0:
            r = 0.0
        elif c == 1:
            r = 1.0
        else:
            r = r1 if c == 2 else r2
            if not (np.isfinite(r) and disc >= 0):
                r = 0.0
            r = min(max(r, 0.0), 1.0)
        val = v0 + r * (s0 + r * (b + r * a))
        key = -np.inf if val != val else val
        if c == 0 or key > best_key:
            best_key = key
            best = r
    return v0 + best * (s0 + best * (b + best * a))
"""
_PEAKS_SOURCE = """
def peaks(a, windows, sign, out):
    nw, nk = windows.shape
    nb = a.shape[2]
    for w in range(nw):
        for b in range(nb):
            best_key = -np.inf
            best = 0.0
            for p in range(nk - 1):
                j0 = windows[w, p]
                j1 = windows[w, p + 1]
                val = piece(sign * a[0, j0, b], sign * a[0, j1, b], sign * a[1, j0, b], sign * a[1, j1, b])
                key = -np.inf if val != val else val
                if p == 0 or key > best_key:
                    best_key = key
                    best = val
            out[w, b] = sign * best
"""
_piece = lazy_kernel(_PIECE_SOURCE, "piece", "interval-peak-piece")
_compiled_peaks = lazy_kernel(_PEAKS_SOURCE, "peaks", "interval-peaks", calls=(_piece,))
