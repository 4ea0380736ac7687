"""Environment of the ascent: US Standard Atmosphere 1976, WGS-84 J2-J4 gravity, altitude.

Everything is vectorised numpy and analytic in its inputs, so the same functions serve the
OpenMDAO components (including complex step), the batched propagator and the tests.
SI units throughout; altitudes are geometric, latitudes geocentric. Sources and the derivation
of every formula: docs/physics.md.

Atmosphere, exact form (``us76``), by geometric altitude Z:

* ``-5 km <= Z <= 86 km``: the US76 seven-layer model in geopotential altitude
  H = r0 Z/(r0 + Z), r0 = 6 356 766 m. T is the molecular-scale temperature (equal to the
  kinetic temperature below 80 km, 0.04 % above it at 86 km). Below 0 km the layer-0
  formula is simply continued; it is finite for every Z > -r0 (H and T stay finite and T
  grows), and US76 itself tabulates it down to -5 km. Slopes jump at the layer breaks
  (Z = 11.019, 20.063, 32.162, 47.350, 51.412, 71.802 km): T and a are C0 there, rho C0
  with a slope jump (d ln rho/dh: -0.128 -> -0.158 1/km at 11 km), p is C1.
* ``86 km < Z <= 125 km``: the C1 polynomial fits of ln rho and ln p to COESA-76 (the
  value and slope at 86 km are taken from the layer model itself, so the join is C1 to
  round-off); T = p/(rho R) and a = sqrt(gamma p/rho).
* ``Z > 125 km``: an exponential tail. The slopes of ln rho and ln T at 125 km are kept
  (C1 join) and relax over 10 km to a density scale height of 10 km and a constant
  temperature; p = rho R T. rho and p tend to zero (they underflow to exactly 0 above
  about 7000 km, which is harmless: no NaN, no division by rho).
* ``Z < -5 km``: the layer-0 formula is evaluated at a saturating altitude
  zeta = Z_lo - D tanh((Z_lo - Z)/D) (Z_lo = -5 km, D = 50 km), a C2 join at -5 km. So the
  state stays finite and smooth for any finite input, T <= 649 K and p <= 7.3e6 Pa,
  with the slopes decaying to zero far below ground.

Atmosphere, smooth form (``us76_smooth``, the default for optimisation): clamped cubic
splines of ln rho, ln p and a on a 1 km grid over -5 ... 150 km, built on first use from the
exact form, with T = a**2/(gamma R) so that the speed-of-sound relation holds exactly.
It is C2 inside the grid and joins the exact extensions outside it with value and slope
(C1). Interpolation error against the exact form over -1 ... 125 km (measured with
``smooth_atmosphere_error``): 0.24 % in rho, 0.012 % in p, 0.12 % in a and 0.25 % in T,
all of it next to the layer breaks.

Gravity: the zonal field of U(r, phi) = (mu/r) [1 - sum_{n=2..4} J_n (a/r)^n P_n(sin phi)],
g = grad U, components along the outward radial (g_r < 0) and local north (g_phi).
Radii below 1000 km are mapped through a soft floor (same tanh form as above), only so
that absurd candidates (r <= 0) give finite numbers.

Altitude: h = r - R_ell(phi), R_ell = a b / sqrt(b^2 cos^2 phi + a^2 sin^2 phi), the radius of
the ellipsoid along the radial line. Against the exact height along the ellipsoid normal
the radial form reads high by at most 0.66 m for -5 ... 120 km (largest near 45 deg), zero on
the equator and the poles.

Evaluation (the components' ``compute`` is the propagator's hot path; numpy's fixed cost, about
0.3 us a call, dominates up to a few hundred nodes): values only, never derivatives; the common
region (spline grid, US76 layers, radius above the soft floor) behind one min/max guard, the
other regions split node by node; one real node in float arithmetic with ``math`` (same
formula functions, taking the arithmetic's functions as arguments). ``compute_partials`` and
the ``*_with_derivatives`` functions keep the term-by-term forms; both agree to round-off.
"""
from __future__ import annotations

import functools
import logging
import math

import numpy as np
from scipy.interpolate import CubicSpline

from disciplines.common import FLOAT_ERRORS, NodeComponent, const as _c, node_arrays, one_real_node
from mdo.jit import PointKernel, jitable

logger = logging.getLogger(__name__)

# --------------------------------------------------------------------------------------------
# Constants
G0 = 9.80665                      # m/s**2, standard gravity (US76 and Isp definitions)
WGS84_A = 6378137.0               # m
WGS84_F = 1.0 / 298.257223563
WGS84_B = WGS84_A * (1.0 - WGS84_F)
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)
MU_EARTH = 3.986004418e14         # m**3/s**2
OMEGA_EARTH = 7.292115e-5         # rad/s
J2 = 1.08262668e-3                # JGM-3/EGM96 unnormalised zonal coefficients
J3 = -2.53265649e-6
J4 = -1.61962159e-6

R_STAR = 8314.32                  # J/(kmol K), US76 universal gas constant
M0_AIR = 28.9644                  # kg/kmol, sea-level mean molecular weight
R_AIR = R_STAR / M0_AIR           # J/(kg K)
GAMMA_AIR = 1.4
R0_US76 = 6356766.0               # m, effective Earth radius of the geopotential conversion

# US76 layers: base geopotential altitude [m'] and lapse rate [K/m'].
_H_BASE = np.array([0.0, 11000.0, 20000.0, 32000.0, 47000.0, 51000.0, 71000.0])
_LAPSE = np.array([-6.5e-3, 0.0, 1.0e-3, 2.8e-3, 0.0, -2.8e-3, -2.0e-3])
_T0, _P0 = 288.15, 101325.0

Z_TOP_LAYERS = 86000.0            # m, end of the layer model
Z_TOP_FIT = 125000.0              # m, end of the polynomial fit
Z_LOW = -5000.0                   # m, start of the saturating continuation below ground
_LOW_WIDTH = 50000.0              # m, D of the continuation
_FIT_SCALE = 10000.0              # m, x = (Z - 86 km)/10 km in the fits
_TAIL_SCALE_HEIGHT = 10000.0      # m, asymptotic density scale height of the tail
_TAIL_RELAX = 10000.0             # m, length over which the tail slopes relax

# COESA-76 fits of docs/physics.md. The constant and linear terms are replaced
# below by the layer model's own value and slope at 86 km (they agree to 1e-6).
_FIT_LNRHO_HIGH = (-0.1349014, 0.03465789, 0.001054189)
_FIT_LNP_HIGH = (0.02424227, -0.04043769, 0.03247295, -0.00434302)

SMOOTH_Z_MIN = -5000.0            # m, spline grid
SMOOTH_Z_MAX = 150000.0
SMOOTH_DZ = 1000.0

_R_FLOOR = 1.0e6                  # m, soft floor of the gravity radius
_R_FLOOR_WIDTH = 0.5e6


def _base_values():
    """Temperature and pressure at the base of each layer, by the US76 recurrence."""
    tb, pb = [_T0], [_P0]
    for i in range(len(_H_BASE) - 1):
        dh = _H_BASE[i + 1] - _H_BASE[i]
        t1 = tb[-1] + _LAPSE[i] * dh
        if _LAPSE[i] == 0.0:
            p1 = pb[-1] * np.exp(-G0 * dh / (R_AIR * tb[-1]))
        else:
            p1 = pb[-1] * (tb[-1] / t1) ** (G0 / (R_AIR * _LAPSE[i]))
        tb.append(t1)
        pb.append(p1)
    return np.array(tb), np.log(np.array(pb))


_T_BASE, _LNP_BASE = _base_values()


def _real(x):
    return x.real if np.iscomplexobj(x) else x


def _soft_floor(x, x0, width):
    """Identity above x0; below it x0 - width*tanh((x0 - x)/width), bounded by x0 - width.

    C2 at x0 (tanh'' = 0 there) and analytic, so it can carry a complex step.
    Returns the mapped value and its derivative.
    """
    below = _real(x) < x0
    if not np.any(below):
        return x, np.ones_like(x)
    u = (x0 - x) / width
    u = np.where(_real(u) > 40.0, 40.0, u)        # tanh is 1 to double precision beyond 40
    th = np.tanh(u)
    y = np.where(below, x0 - width * th, x)
    dy = np.where(below, 1.0 - th * th, 1.0)
    return y, dy


# --------------------------------------------------------------------------------------------
# Exact atmosphere, region by region. Each returns (T, dT, lnp, dlnp, lnrho, dlnrho) per metre
# of geometric altitude.

def _layers(z):
    """US76 layers 0-6 (layer 0 continued below 0 km) for Z > -r0."""
    h = R0_US76 * z / (R0_US76 + z)
    dh_dz = (R0_US76 / (R0_US76 + z)) ** 2
    idx = np.searchsorted(_H_BASE[1:], _real(h), side="right")
    hb, lb, tb, lnpb = _H_BASE[idx], _LAPSE[idx], _T_BASE[idx], _LNP_BASE[idx]
    t = tb + lb * (h - hb)
    iso = lb == 0.0
    lb_safe = np.where(iso, 1.0, lb)
    lnp = np.where(iso, lnpb - G0 * (h - hb) / (R_AIR * tb),
                   lnpb - G0 / (R_AIR * lb_safe) * np.log(t / tb))
    dt = lb * dh_dz
    dlnp = -G0 / (R_AIR * t) * dh_dz
    return t, dt, lnp, dlnp, lnp - np.log(R_AIR * t), dlnp - dt / t


def _layer_join_at_86km():
    t, dt, lnp, dlnp, lnr, dlnr = _layers(np.array([Z_TOP_LAYERS]))
    return (lnr[0], dlnr[0] * _FIT_SCALE), (lnp[0], dlnp[0] * _FIT_SCALE)


_J86_RHO, _J86_P = _layer_join_at_86km()
# Polynomial coefficients in x, lowest order first.
_FIT_LNRHO = np.array(_J86_RHO + _FIT_LNRHO_HIGH)
_FIT_LNP = np.array(_J86_P + _FIT_LNP_HIGH)
_FIT_DLNRHO = np.polynomial.polynomial.polyder(_FIT_LNRHO)
_FIT_DLNP = np.polynomial.polynomial.polyder(_FIT_LNP)


def _poly(c, x):
    y = np.zeros_like(x) + c[-1]
    for ci in c[-2::-1]:
        y = y * x + ci
    return y


def _fit(z):
    """86-125 km: COESA-76 fits of ln rho and ln p; T = p/(rho R)."""
    x = (z - Z_TOP_LAYERS) / _FIT_SCALE
    lnr = _poly(_FIT_LNRHO, x)
    lnp = _poly(_FIT_LNP, x)
    dlnr = _poly(_FIT_DLNRHO, x) / _FIT_SCALE
    dlnp = _poly(_FIT_DLNP, x) / _FIT_SCALE
    t = np.exp(lnp - lnr) / R_AIR
    return t, t * (dlnp - dlnr), lnp, dlnp, lnr, dlnr


def _tail_join():
    t, dt, lnp, dlnp, lnr, dlnr = _fit(np.array([Z_TOP_FIT]))
    return lnr[0], dlnr[0], np.log(t[0]), dt[0] / t[0]


_TAIL_LNRHO, _TAIL_DLNRHO, _TAIL_LNT, _TAIL_DLNT = _tail_join()


@jitable
def _tail(z):
    """Above 125 km: slopes of ln rho, ln T relax from their 125 km values to -1/H and 0."""
    u = z - Z_TOP_FIT
    e = np.exp(-u / _TAIL_RELAX)
    k = _TAIL_DLNRHO + 1.0 / _TAIL_SCALE_HEIGHT
    lnr = _TAIL_LNRHO - u / _TAIL_SCALE_HEIGHT + k * _TAIL_RELAX * (1.0 - e)
    dlnr = -1.0 / _TAIL_SCALE_HEIGHT + k * e
    lnt = _TAIL_LNT + _TAIL_DLNT * _TAIL_RELAX * (1.0 - e)
    dlnt = _TAIL_DLNT * e
    t = np.exp(lnt)
    lnp = lnr + np.log(R_AIR) + lnt
    return t, t * dlnt, lnp, dlnr + dlnt, lnr, dlnr


def _below(z):
    """Below -5 km: layer 0 at a saturating altitude (finite for any finite Z)."""
    zeta, dzeta = _soft_floor(z, Z_LOW, _LOW_WIDTH)
    t, dt, lnp, dlnp, lnr, dlnr = _layers(zeta)
    return t, dt * dzeta, lnp, dlnp * dzeta, lnr, dlnr * dzeta


def _exact_logs(z):
    zr = _real(z)
    if np.all((zr >= Z_LOW) & (zr <= Z_TOP_LAYERS)):   # the common case: one region
        return _layers(z)
    out = [np.empty_like(z) for _ in range(6)]
    regions = ((zr < Z_LOW, _below),
               ((zr >= Z_LOW) & (zr <= Z_TOP_LAYERS), _layers),
               ((zr > Z_TOP_LAYERS) & (zr <= Z_TOP_FIT), _fit),
               (zr > Z_TOP_FIT, _tail))
    for mask, fn in regions:
        if np.any(mask):
            for o, v in zip(out, fn(z[mask])):
                o[mask] = v
    # NaN input stays NaN (it belongs to no region).
    nan = np.isnan(zr)
    if np.any(nan):
        for o in out:
            o[nan] = np.nan
    return out


def _as_altitude(h):
    h = np.asarray(h)
    if not np.iscomplexobj(h):
        h = h.astype(float)
    return h


def _assemble(t, dt, lnp, dlnp, lnr, dlnr):
    p = np.exp(lnp)
    rho = np.exp(lnr)
    a = np.sqrt(GAMMA_AIR * R_AIR * t)
    return (t, p, rho, a), (dt, p * dlnp, rho * dlnr, 0.5 * a * dt / t)


def us76_with_derivatives(h):
    """Exact form: ``((T, p, rho, a), (dT/dh, dp/dh, drho/dh, da/dh))`` at geometric h [m]."""
    h = _as_altitude(h)
    shape = h.shape
    vals, ders = _assemble(*_exact_logs(h.ravel()))
    return tuple(v.reshape(shape) for v in vals), tuple(d.reshape(shape) for d in ders)


def _layer_value_table():
    """Per layer (columns): base H, lapse, base T, base ln p, G0/(R lapse) (0 if isothermal) and
    G0/(R T_base) (0 unless isothermal), so that one gather serves both pressure laws."""
    iso = _LAPSE == 0.0
    e = np.where(iso, 0.0, G0 / (R_AIR * np.where(iso, 1.0, _LAPSE)))
    k_iso = np.where(iso, G0 / (R_AIR * _T_BASE), 0.0)
    return np.array([_H_BASE, _LAPSE, _T_BASE, _LNP_BASE, e, k_iso])


_LAYER_VALUES = _layer_value_table()
_LAYER_BREAKS = _H_BASE[1:].copy()
_EXACT_FAST_MID = _c(0.5 * (Z_LOW + Z_TOP_LAYERS))
_EXACT_FAST_HALF = 0.5 * (Z_TOP_LAYERS - Z_LOW)
_R0_US76 = _c(R0_US76)
_R_AIR_C = _c(R_AIR)
_GAMMA_R = _c(GAMMA_AIR * R_AIR)


def _exact_values(z):
    """``(T, p, rho, a)`` of the exact form for an ndarray z, no derivatives. The common case,
    every node in the layers (-5 ... 86 km), is one gather and ~20 ufunc calls; anything else
    (other regions, NaN, empty) takes the general path."""
    zr = z.real
    if not (z.size and np.maximum.reduce(np.abs(zr - _EXACT_FAST_MID), axis=None) <= _EXACT_FAST_HALF):
        return _split_values(z, ((zr >= Z_LOW) & (zr <= Z_TOP_LAYERS), _layer_values),
                             ((zr > Z_TOP_LAYERS) & (zr <= Z_TOP_FIT), _values_of(_fit)),
                             (zr > Z_TOP_FIT, _values_of(_tail)), (zr < Z_LOW, _values_of(_below)))
    return _layer_values(z)


def _split_values(z, *regions):
    """``(T, p, rho, a)`` region by region: ``regions`` are (mask, values function) pairs; a node
    in no region (NaN) stays NaN."""
    vals = [np.full_like(z, np.nan) for _ in range(4)]
    for mask, fn in regions:
        if mask.any():
            for out, v in zip(vals, fn(z[mask])):
                out[mask] = v
    return tuple(vals)


def _values_of(region):
    """The values of a region function returning (T, dT, ln p, d ln p, ln rho, d ln rho)."""
    def values(z):
        t, _, lnp, _, lnr, _ = region(z)
        return t, np.exp(lnp), np.exp(lnr), np.sqrt(GAMMA_AIR * R_AIR * t)
    return values


def _layer_values(z):
    """The layers' values for z in [Z_LOW, Z_TOP_LAYERS]."""
    h = _R0_US76 * z / (_R0_US76 + z)
    hb, lb, tb, lnpb, e, k_iso = _LAYER_VALUES.take(np.searchsorted(_LAYER_BREAKS, h.real, side="right"), axis=1)
    dh = h - hb
    t = tb + lb * dh
    # one of the two terms is zero: the gradient layers' power law, the isothermal exponential
    p = np.exp(lnpb - e * np.log(t / tb) - k_iso * dh)
    return t, p, p / (_R_AIR_C * t), np.sqrt(_GAMMA_R * t)


def us76(h):
    """US76 to 86 km, COESA fit to 125 km, exponential tail above: ``(T, p, rho, a)``.

    h: geometric altitude [m], any shape, real or complex. Returns T [K] (molecular-scale),
    p [Pa], rho [kg/m**3], a [m/s]. Finite for every finite h (see the module notes).
    """
    h = _as_altitude(h)
    return tuple(v.reshape(h.shape) for v in _exact_values(h.ravel()))


# --------------------------------------------------------------------------------------------
# Smooth (C2) form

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


_L0_T, _L0_LAPSE, _L0_LNP = float(_T_BASE[0]), float(_LAPSE[0]), float(_LNP_BASE[0])


@jitable
def _below_point(z, exp, sqrt):
    """``_below`` at one altitude z < Z_LOW, as values (T, p, rho, a): layer 0 at the soft-floored
    altitude. A candidate that dives below the spline grid is common in a global search; without this
    form every node of its batch went back to the components' numpy code for the rest of the segment."""
    u = min((Z_LOW - z) / _LOW_WIDTH, 40.0)  # tanh is 1 to double precision beyond 40
    zeta = Z_LOW - _LOW_WIDTH * np.tanh(u)
    h = R0_US76 * zeta / (R0_US76 + zeta)
    t = _L0_T + _L0_LAPSE * h
    lnp = _L0_LNP - G0 / (R_AIR * _L0_LAPSE) * np.log(t / _L0_T)
    p = exp(lnp)
    return t, p, p / (R_AIR * t), sqrt(GAMMA_AIR * R_AIR * t)


@jitable
def _smooth_point(z, rows, exp, sqrt, k_t):
    """``(T, p, rho, a)`` of the smooth form at one altitude, as ``_smooth_values_split`` gives it:
    the spline of z's interval (rows[i] is interval i's coefficients: ``_spline_value_rows()`` in
    Python, its 2-D array when compiled), above the grid the exact form's tail, below it the
    saturating continuation; NaN gives NaN."""
    if z < SMOOTH_Z_MIN:
        return _below_point(z, exp, sqrt)
    if not z <= SMOOTH_Z_MAX:  # NaN too: it must not reach the index arithmetic
        t, _, lnp, _, lnr, _ = _tail(z)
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
    return _smooth_point(z, _spline_value_rows(), math.exp, math.sqrt, _K_T_FLOAT)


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
# Gravity and altitude

def _legendre(s):
    """P_n, P_n' and P_n'' (n = 2, 3, 4) at s = sin(lat)."""
    s2 = s * s
    p = (0.5 * (3.0 * s2 - 1.0),
         0.5 * (5.0 * s2 - 3.0) * s,
         0.125 * ((35.0 * s2 - 30.0) * s2 + 3.0))
    dp = (3.0 * s,
          0.5 * (15.0 * s2 - 3.0),
          0.5 * (35.0 * s2 - 15.0) * s)
    ddp = (3.0,
           15.0 * s,
           0.5 * (105.0 * s2 - 15.0))
    return p, dp, ddp


def _zonal_terms(r):
    """Soft-floored radius, its slope, mu/r^2 and k_n = J_n (a/r)^n for n = 2, 3, 4."""
    r_eff, dr_eff = _soft_floor(np.asarray(r), _R_FLOOR, _R_FLOOR_WIDTH)
    q = WGS84_A / r_eff
    q2 = q * q
    k = (J2 * q2, J3 * q2 * q, J4 * q2 * q2)
    return r_eff, dr_eff, MU_EARTH / (r_eff * r_eff), k


def _gravity_legendre_form(r, lat):
    """``gravity`` written term by term with the Legendre polynomials (any radius, soft floor)."""
    lat = np.asarray(lat)
    _, _, mu_r2, (k2, k3, k4) = _zonal_terms(r)
    (p2, p3, p4), (d2, d3, d4), _ = _legendre(np.sin(lat))
    g_r = -mu_r2 * (1.0 - 3.0 * k2 * p2 - 4.0 * k3 * p3 - 5.0 * k4 * p4)
    g_phi = -mu_r2 * np.cos(lat) * (k2 * d2 + k3 * d3 + k4 * d4)
    return g_r, g_phi


# The same field as polynomials in q = a/r and s = sin(lat), coefficients folded:
#   g_r   = -(mu/a^2) q^2 [1 + q^2 ((A1 s^2 + A0) + q (s (B1 s^2 + B0) + q ((C2 s^2 + C1) s^2 + C0)))]
#         (evaluated as -(mu/a^2) q^4 (...) - (mu/a^2) q^2, sharing -(mu/a^2) q^4 with g_phi)
#   g_phi = -(mu/a^2) q^4 cos(lat) [s (3 J2 + q^2 (E1 s^2 + E0)) + q (F1 s^2 + F0)]
# (-3 J2 P2, -4 J3 P3/s, -5 J4 P4 and the P_n' of the north component, expanded.)
_GRAVITY_CONSTANTS = (WGS84_A, -MU_EARTH / WGS84_A ** 2, -4.5 * J2, 1.5 * J2, -10.0 * J3, 6.0 * J3,
                      -21.875 * J4, 18.75 * J4, -1.875 * J4, 3.0 * J2, 17.5 * J4, -7.5 * J4,
                      7.5 * J3, -1.5 * J3)
_GRAVITY_ARRAY = tuple(_c(k) for k in _GRAVITY_CONSTANTS)


@jitable
def _gravity_point(r, lat, sin, cos, k):
    """``_gravity_kernel`` at the soft-floored radius, so at any radius (NaN gives NaN): the compiled
    form of ``gravity``. An RK stage of a candidate that is diving out of the model's domain can reach
    absurd radii (seen: -1e100 m) before the step's end stops it; with a floor test here instead, that
    one stage sent every node of its batch back to the components' numpy code."""
    if r < _R_FLOOR:
        r = _R_FLOOR - _R_FLOOR_WIDTH * np.tanh(min((_R_FLOOR - r) / _R_FLOOR_WIDTH, 40.0))
    return _gravity_kernel(r, lat, sin, cos, k)


@jitable
def _gravity_kernel(r, lat, sin, cos, k):
    """g_r, g_phi above the soft floor, in either arithmetic: numpy arrays with ``k`` =
    ``_GRAVITY_ARRAY`` or one node's floats with ``math`` functions and ``_GRAVITY_CONSTANTS``."""
    a, kmu, a1, a0, b1, b0, c2, c1, c0, j2x3, e1, e0, f1, f0 = k
    s = sin(lat)
    s2 = s * s
    q = a / r
    q2 = q * q
    kq2 = kmu * q2
    kq4 = kq2 * q2
    g_r = kq4 * ((a1 * s2 + a0) + q * (s * (b1 * s2 + b0) + q * ((c2 * s2 + c1) * s2 + c0))) + kq2
    g_phi = kq4 * cos(lat) * (s * (j2x3 + q2 * (e1 * s2 + e0)) + q * (f1 * s2 + f0))
    return g_r, g_phi


def gravity(r, lat):
    """Radial (outward, negative) and north components ``(g_r, g_phi)`` [m/s**2].

    r: geocentric radius [m]; lat: geocentric latitude [rad]; broadcast against each other.
    g = grad U with U = (mu/r) [1 - sum J_n (a/r)^n P_n(sin lat)], n = 2, 3, 4.
    """
    r, lat = np.asarray(r), np.asarray(lat)
    # the soft floor is the identity above _R_FLOOR; below it (or NaN, or empty) the general form
    if not (r.size and np.minimum.reduce(r.real, axis=None) >= _R_FLOOR):
        return _gravity_legendre_form(r, lat)
    return _gravity_kernel(r, lat, np.sin, np.cos, _GRAVITY_ARRAY)


def gravity_with_derivatives(r, lat):
    """``(g_r, g_phi, dg_r/dr, dg_r/dlat, dg_phi/dr, dg_phi/dlat)`` of ``gravity``."""
    lat = np.asarray(lat)
    r_eff, dr_eff, mu_r2, (k2, k3, k4) = _zonal_terms(r)
    s, c = np.sin(lat), np.cos(lat)
    (p2, p3, p4), (d2, d3, d4), (dd2, dd3, dd4) = _legendre(s)
    sum_d = k2 * d2 + k3 * d3 + k4 * d4
    g_r = -mu_r2 * (1.0 - 3.0 * k2 * p2 - 4.0 * k3 * p3 - 5.0 * k4 * p4)
    g_phi = -mu_r2 * c * sum_d
    # d/dr of mu k_n / r^2 is -(n + 2)/r times it; d/dlat of P_n(sin lat) is P_n' cos lat.
    dgr_dr = mu_r2 / r_eff * (2.0 - 12.0 * k2 * p2 - 20.0 * k3 * p3 - 30.0 * k4 * p4)
    dgr_dlat = mu_r2 * c * (3.0 * k2 * d2 + 4.0 * k3 * d3 + 5.0 * k4 * d4)
    dgphi_dr = mu_r2 * c / r_eff * (4.0 * k2 * d2 + 5.0 * k3 * d3 + 6.0 * k4 * d4)
    dgphi_dlat = -mu_r2 * (c * c * (k2 * dd2 + k3 * dd3 + k4 * dd4) - s * sum_d)
    return g_r, g_phi, dgr_dr * dr_eff, dgr_dlat, dgphi_dr * dr_eff, dgphi_dlat


def ellipsoid_radius(lat):
    """Radius of the WGS-84 ellipsoid at geocentric latitude ``lat`` [rad] and its slope."""
    lat = np.asarray(lat)
    s, c = np.sin(lat), np.cos(lat)
    d = WGS84_B ** 2 * c * c + WGS84_A ** 2 * s * s
    rad = WGS84_A * WGS84_B / np.sqrt(d)
    drad = -WGS84_A * WGS84_B * (WGS84_A ** 2 - WGS84_B ** 2) * s * c / d ** 1.5
    return rad, drad


_ALTITUDE_CONSTANTS = (WGS84_A * WGS84_B, WGS84_B ** 2, WGS84_A ** 2)
_ALTITUDE_ARRAY = tuple(_c(k) for k in _ALTITUDE_CONSTANTS)


@jitable
def _altitude_kernel(r, lat, sin, cos, sqrt, k):
    """h = r - R_ell(lat): ellipsoid_radius without its slope, in the same operation order
    (numpy arrays with ``_ALTITUDE_ARRAY``, or floats with ``math`` and ``_ALTITUDE_CONSTANTS``)."""
    ab, b2, a2 = k
    s, c = sin(lat), cos(lat)
    return r - ab / sqrt(b2 * c * c + a2 * s * s)


def ellipsoid_altitude(r, lat):
    """Altitude over the WGS-84 ellipsoid along the radial line, h = r - R_ell(lat) [m]."""
    return _altitude_kernel(np.asarray(r), np.asarray(lat), np.sin, np.cos, np.sqrt, _ALTITUDE_ARRAY)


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
                           (_spline_point_table(), np.exp, np.sqrt, _K_T_FLOAT))

    def compute_partials(self, inputs, partials):
        _, ders = self._evaluate(inputs["h"])
        for name, d in zip(("T", "p", "rho", "a"), ders):
            partials[name, "h"] = d


class Gravity(NodeComponent):
    """WGS-84 J2-J4 gravity per node: ``r`` [m], ``lat`` [rad] -> ``g_r``, ``g_phi`` [m/s**2]."""

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_input("r", val=np.full(nn, WGS84_A), units="m", desc="geocentric radius")
        self.add_input("lat", val=np.zeros(nn), units="rad", desc="geocentric latitude")
        self.add_output("g_r", val=np.full(nn, -9.8), units="m/s**2",
                        desc="radial gravity, positive outward")
        self.add_output("g_phi", val=np.zeros(nn), units="m/s**2",
                        desc="northward gravity")
        ar = self._diag()
        self.declare_partials(["g_r", "g_phi"], ["r", "lat"], rows=ar, cols=ar)
        self._one = nn == 1

    def compute(self, inputs, outputs):
        r, lat = inputs["r"], inputs["lat"]
        x = one_real_node(r, lat) if self._one else None
        g = None
        if x is not None and x[0] >= _R_FLOOR:
            try:
                g = _gravity_kernel(x[0], x[1], math.sin, math.cos, _GRAVITY_CONSTANTS)
            except FLOAT_ERRORS:
                pass
        g_r, g_phi = gravity(r, lat) if g is None else node_arrays(*g)
        outputs["g_r"] = g_r
        outputs["g_phi"] = g_phi

    def point_kernel(self):
        return PointKernel(_gravity_point, ("r", "lat"), ("g_r", "g_phi"), (np.sin, np.cos, _GRAVITY_CONSTANTS))

    def compute_partials(self, inputs, partials):
        _, _, grr, grl, gpr, gpl = gravity_with_derivatives(inputs["r"], inputs["lat"])
        partials["g_r", "r"] = grr
        partials["g_r", "lat"] = grl
        partials["g_phi", "r"] = gpr
        partials["g_phi", "lat"] = gpl


class Altitude(NodeComponent):
    """Altitude over the WGS-84 ellipsoid per node: ``r`` [m], ``lat`` [rad] -> ``h`` [m]."""

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_input("r", val=np.full(nn, WGS84_A), units="m", desc="geocentric radius")
        self.add_input("lat", val=np.zeros(nn), units="rad", desc="geocentric latitude")
        self.add_output("h", val=np.zeros(nn), units="m", desc="altitude over the ellipsoid")
        ar = self._diag()
        self.declare_partials("h", "r", rows=ar, cols=ar, val=1.0)
        self.declare_partials("h", "lat", rows=ar, cols=ar)
        self._one = nn == 1

    def compute(self, inputs, outputs):
        r, lat = inputs["r"], inputs["lat"]
        x = one_real_node(r, lat) if self._one else None
        if x is not None:
            try:
                outputs["h"] = np.array((_altitude_kernel(x[0], x[1], math.sin, math.cos, math.sqrt,
                                                          _ALTITUDE_CONSTANTS),))
                return
            except FLOAT_ERRORS:
                pass
        outputs["h"] = _altitude_kernel(r, lat, np.sin, np.cos, np.sqrt, _ALTITUDE_ARRAY)

    def point_kernel(self):
        return PointKernel(_altitude_kernel, ("r", "lat"), ("h",), (np.sin, np.cos, np.sqrt, _ALTITUDE_CONSTANTS))

    def compute_partials(self, inputs, partials):
        partials["h", "lat"] = -ellipsoid_radius(inputs["lat"])[1]
