"""The atmosphere of the ascent: the US76 model's smooth (C2) form, and the Atmosphere component.

Atmosphere, smooth form (``us76_smooth``, the default for optimisation): clamped cubic
splines of ln rho, ln p and a on a 1 km grid over -5 ... 150 km, built on first use from the
exact form, with T = a**2/(gamma R) so that the speed-of-sound relation holds exactly.
It is C2 inside the grid and joins the exact extensions outside it with value and slope
(C1). Interpolation error against the exact form over -1 ... 125 km (measured with
``smooth_atmosphere_error``): 0.24 % in rho, 0.012 % in p, 0.12 % in a and 0.25 % in T,
all of it next to the layer breaks.

The exact form (``disciplines.us76``) is the other choice of the component (``smooth=False``).

Evaluation (``compute`` is the propagator's hot path; numpy's fixed cost, about 0.3 us a call,
dominates up to a few hundred nodes): values only, never derivatives; every node inside the grid
is one gather and a Horner scheme behind one min/max guard, other batches split by region; one real
node in float arithmetic through the point form ``_smooth_point`` (the compiled kernels' form too).
``compute_partials`` uses ``us76_smooth_with_derivatives``; the forms agree to round-off.
"""
from __future__ import annotations

import functools
import logging
import math

import numpy as np
from scipy.interpolate import CubicSpline

from disciplines.common import NodeComponent, const as _c, node_arrays, one_real_node, real_part as _real
from disciplines.constants import GAMMA_AIR, R_AIR
from disciplines.us76 import (_P0, _T0, _assemble, _as_altitude, _below, _below_point, _exact_logs,
                              _split_values, _tail, _values_of, us76, us76_with_derivatives)
from mdo.jit import PointKernel, jitable

logger = logging.getLogger(__name__)

SMOOTH_Z_MIN = -5000.0            # m, spline grid
SMOOTH_Z_MAX = 150000.0
SMOOTH_DZ = 1000.0


@functools.lru_cache(maxsize=1)
def _spline_tables():
    """Cubic coefficients of ln rho, ln p and a on the 1 km grid, clamped to exact slopes.

    Returns the grid and an array c of shape (n-1, 4, 3): interval, power (highest first),
    quantity (ln rho, ln p, a), so that one gather fetches every coefficient of a node.
    """
    z = np.arange(SMOOTH_Z_MIN, SMOOTH_Z_MAX + 0.5 * SMOOTH_DZ, SMOOTH_DZ)
    (t, p, rho, a), (dt, dp, drho, da) = us76_with_derivatives(z)
    coeffs = []
    for y, dy in ((np.log(rho), drho / rho), (np.log(p), dp / p), (a, da)):
        s = CubicSpline(z, y, bc_type=((1, dy[0]), (1, dy[-1])))
        coeffs.append(np.asarray(s.c).T)       # (n-1, 4)
    logger.debug("built US76 smooth splines on %d nodes (%.0f..%.0f m)", z.size, z[0], z[-1])
    return z, np.ascontiguousarray(np.stack(coeffs, axis=-1))


def _smooth_inside(z):
    """Spline evaluation for altitudes inside the grid: values and derivatives."""
    grid, c = _spline_tables()
    i = np.clip(((_real(z) - SMOOTH_Z_MIN) // SMOOTH_DZ).astype(np.intp), 0, grid.size - 2)
    s = (z - grid[i])[:, None]
    ci = c[i]                                   # (m, 4, 3)
    y = ((ci[:, 0] * s + ci[:, 1]) * s + ci[:, 2]) * s + ci[:, 3]
    dy = (3.0 * ci[:, 0] * s + 2.0 * ci[:, 1]) * s + ci[:, 2]
    p, rho = np.exp(y[:, 1]), np.exp(y[:, 0])
    a, da = y[:, 2], dy[:, 2]
    k = 1.0 / (GAMMA_AIR * R_AIR)
    return (k * a * a, p, rho, a), (2.0 * k * a * da, p * dy[:, 1], rho * dy[:, 0], da)


@functools.lru_cache(maxsize=1)
def _spline_value_table():
    """The spline coefficients as one (15, n-1) block for a single gather per call: row
    3 k + j is the power-(3 - k) coefficient of quantity j (ln rho, ln p, a), rows 12-14 the
    knot (thrice, so that the whole Horner scheme runs on same-shape (3, m) blocks: numpy's
    broadcasting path costs about 0.3 us more a call)."""
    grid, c = _spline_tables()
    n1 = grid.size - 1
    tab = np.empty((15, n1))
    tab[:12] = c.reshape(n1, 12).T
    tab[12:] = grid[:-1]
    return tab


_SMOOTH_FAST_MIN = _c(SMOOTH_Z_MIN)
_SMOOTH_INV_DZ = _c(1.0 / SMOOTH_DZ)
# The fast path takes SMOOTH_Z_MIN <= z <= SMOOTH_Z_MAX - SMOOTH_DZ, as |z - mid| <= half (one
# reduction; NaN fails it). Up there the index arithmetic cannot pass the last interval.
_SMOOTH_FAST_MID = _c(0.5 * (SMOOTH_Z_MIN + SMOOTH_Z_MAX - SMOOTH_DZ))
_SMOOTH_FAST_HALF = 0.5 * (SMOOTH_Z_MAX - SMOOTH_DZ - SMOOTH_Z_MIN)
_K_T_FLOAT = 1.0 / (GAMMA_AIR * R_AIR)
_K_T = _c(_K_T_FLOAT)


def _spline_gather(z, i):
    """``(T, p, rho, a)`` of the splines at z in intervals i: one gather, a Horner scheme on
    (3, m) blocks and one exp of the two logarithms."""
    g = _spline_value_table().take(i, axis=1)
    s = z - g[12:15]
    y = ((g[0:3] * s + g[3:6]) * s + g[6:9]) * s + g[9:12]
    e = np.exp(y[0:2])
    a = y[2]
    return _K_T * a * a, e[1], e[0], a


def _smooth_values(z):
    """``(T, p, rho, a)`` of the smooth form for an ndarray z (real or complex), no derivatives.

    The common case, every node inside the grid, costs a dozen ufunc calls whatever the size;
    anything else (outside the grid, NaN, empty) is split by region.
    """
    zr = z.real
    if not (z.size and np.maximum.reduce(np.abs(zr - _SMOOTH_FAST_MID), axis=None) <= _SMOOTH_FAST_HALF):
        return _smooth_values_split(z)
    # uniform grid: the interval index is arithmetic (z >= z_min, so truncation is floor)
    return _spline_gather(z, ((zr - _SMOOTH_FAST_MIN) * _SMOOTH_INV_DZ).astype(np.intp))


def _smooth_values_split(z):
    """``_smooth_values`` for a batch that leaves the fast range (a candidate climbing past the
    grid is common in a global search): the grid's nodes through the gather, the others
    through the exact form that the smooth form joins outside the grid."""
    zr = z.real
    inside = (zr >= SMOOTH_Z_MIN) & (zr <= SMOOTH_Z_MAX)
    n_last = _spline_value_table().shape[1] - 1

    def gather(zi):
        i = ((zi.real - _SMOOTH_FAST_MIN) * _SMOOTH_INV_DZ).astype(np.intp)
        return _spline_gather(zi, np.minimum(i, n_last))

    if z.size and inside.all():
        return gather(z)
    # above the grid the exact form is its tail, below it the saturating continuation
    return _split_values(z, (inside, gather), (zr > SMOOTH_Z_MAX, _values_of(_tail)),
                         (zr < SMOOTH_Z_MIN, _values_of(_below)))


@functools.lru_cache(maxsize=1)
def _spline_value_rows():
    """``_spline_value_table`` as one tuple of floats per interval (the one-node path)."""
    return tuple(tuple(row) for row in _spline_value_table().T.tolist())


_SMOOTH_FAST_LO = SMOOTH_Z_MIN
_SMOOTH_FAST_HI = SMOOTH_Z_MAX - SMOOTH_DZ


@jitable
def _smooth_point(z, rows, exp, sqrt, k_t, tail, below):
    """``(T, p, rho, a)`` of the smooth form at one altitude, as ``_smooth_values_split`` gives it:
    the spline of z's interval (rows[i] is interval i's coefficients: ``_spline_value_rows()`` in
    Python, its 2-D array when compiled), above the grid the exact form's tail, below it the
    saturating continuation; NaN gives NaN. ``tail`` and ``below`` are the exact form's point
    functions (``us76._tail``, ``us76._below_point``), taken as arguments so that the compiled
    kernel's cache key covers their module as well as this one."""
    if z < SMOOTH_Z_MIN:
        return below(z, exp, sqrt)
    if not z <= SMOOTH_Z_MAX:  # NaN too: it must not reach the index arithmetic
        t, _, lnp, _, lnr, _ = tail(z)
        return t, exp(lnp), exp(lnr), sqrt(GAMMA_AIR * R_AIR * t)
    c = rows[min(int((z - SMOOTH_Z_MIN) * (1.0 / SMOOTH_DZ)), len(rows) - 1)]
    s = z - c[12]
    lnrho = ((c[0] * s + c[3]) * s + c[6]) * s + c[9]
    lnp = ((c[1] * s + c[4]) * s + c[7]) * s + c[10]
    a = ((c[2] * s + c[5]) * s + c[8]) * s + c[11]
    return k_t * a * a, exp(lnp), exp(lnrho), a


def _smooth_values_one(z: float):
    """``_smooth_values`` for one real altitude in float arithmetic, or None in the fast range's
    complement (NaN included): then the array path decides."""
    if not _SMOOTH_FAST_LO <= z <= _SMOOTH_FAST_HI:
        return None
    return _smooth_point(z, _spline_value_rows(), math.exp, math.sqrt, _K_T_FLOAT, _tail, _below_point)


@functools.lru_cache(maxsize=1)
def _spline_point_table():
    """``_spline_value_table`` with one row per interval, for the compiled point form."""
    return np.ascontiguousarray(_spline_value_table().T)


def us76_smooth_with_derivatives(h):
    """Smooth form: ``((T, p, rho, a), (dT/dh, dp/dh, drho/dh, da/dh))``."""
    h = _as_altitude(h)
    shape = h.shape
    z = h.ravel()
    zr = _real(z)
    inside = (zr >= SMOOTH_Z_MIN) & (zr <= SMOOTH_Z_MAX)
    if inside.all():
        vals, ders = _smooth_inside(z)
    else:
        vals = [np.empty_like(z) for _ in range(4)]
        ders = [np.empty_like(z) for _ in range(4)]
        for mask, fn in ((inside, _smooth_inside),
                         (~inside, lambda x: _assemble(*_exact_logs(x)))):
            if np.any(mask):
                v_part, d_part = fn(z[mask])
                for out, v in zip(vals + ders, v_part + d_part):
                    out[mask] = v
    return tuple(v.reshape(shape) for v in vals), tuple(d.reshape(shape) for d in ders)


def us76_smooth(h):
    """C2 spline form of ``us76``: ``(T, p, rho, a)`` (see the module notes for its error)."""
    h = _as_altitude(h)
    return tuple(v.reshape(h.shape) for v in _smooth_values(h.ravel()))


def smooth_atmosphere_error(z_min=-1000.0, z_max=125000.0, step=10.0):
    """Largest relative error of the smooth form against the exact one, per quantity.

    Returns a dict ``{"T": ..., "p": ..., "rho": ..., "a": ...}`` of fractions, sampled on a
    ``step``-metre grid over [z_min, z_max].
    """
    z = np.arange(z_min, z_max + 0.5 * step, step)
    exact = us76(z)
    smooth = us76_smooth(z)
    return {name: float(np.max(np.abs(s / e - 1.0)))
            for name, e, s in zip(("T", "p", "rho", "a"), exact, smooth)}




# --------------------------------------------------------------------------------------------
# OpenMDAO components

class Atmosphere(NodeComponent):
    """US76 atmosphere per node: ``h`` [m] -> ``T`` [K], ``p`` [Pa], ``rho``, ``a`` [m/s].

    ``smooth=True`` (default) uses the C2 spline form, ``False`` the exact layers.
    Supports complex step.
    """

    def __init__(self, num_nodes=1, smooth=True, **kwargs):
        super().__init__(num_nodes=num_nodes, smooth=smooth, **kwargs)

    def initialize(self):
        super().initialize()
        self.options.declare("smooth", types=bool, default=True,
                             desc="C2 spline form (True) or exact US76 layers (False)")

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_input("h", val=np.zeros(nn), units="m", desc="geometric altitude")
        self.add_output("T", val=np.full(nn, _T0), units="K", desc="temperature")
        self.add_output("p", val=np.full(nn, _P0), units="Pa", desc="static pressure")
        self.add_output("rho", val=np.full(nn, 1.225), units="kg/m**3", desc="density")
        self.add_output("a", val=np.full(nn, 340.0), units="m/s", desc="speed of sound")
        ar = self._diag()
        for name in ("T", "p", "rho", "a"):
            self.declare_partials(name, "h", rows=ar, cols=ar)
        # read once: option look-ups cost on the hot path
        self._smooth, self._one = self.options["smooth"], nn == 1

    def _evaluate(self, h):
        if self._smooth:
            return us76_smooth_with_derivatives(h)
        return us76_with_derivatives(h)

    def compute(self, inputs, outputs):
        h = inputs["h"]
        vals = None
        if self._smooth:
            z = one_real_node(h) if self._one else None
            if z is not None:
                vals = _smooth_values_one(z[0])
            vals = _smooth_values(h) if vals is None else node_arrays(*vals)
        else:
            vals = us76(h)
        t, p, rho, a = vals
        outputs["T"] = t
        outputs["p"] = p
        outputs["rho"] = rho
        outputs["a"] = a

    def point_kernel(self):
        if not self._smooth:
            return None
        return PointKernel(_smooth_point, ("h",), ("T", "p", "rho", "a"),
                           (_spline_point_table(), np.exp, np.sqrt, _K_T_FLOAT, _tail, _below_point))

    def compute_partials(self, inputs, partials):
        _, ders = self._evaluate(inputs["h"])
        for name, d in zip(("T", "p", "rho", "a"), ders):
            partials[name, "h"] = d
