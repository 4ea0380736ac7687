"""US Standard Atmosphere 1976, exact form (``us76``), with its extensions above 86 km and below -5 km.

Vectorised numpy, analytic in its input (complex step works), SI units, geometric altitude. The C2
spline form that the optimisation uses by default is built from this one (``disciplines.atmosphere``).
Sources and the derivation of every formula: docs/physics.md.

By geometric altitude Z:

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

Evaluation: ``us76`` gives values only (the layers, the common case, as one gather behind one min/max
guard; the other regions split node by node); ``us76_with_derivatives`` is the term-by-term form that
the components' partials and the spline construction use; both agree to round-off. ``_tail`` and
``_below_point`` are point forms (one altitude, any arithmetic) that the compiled kernels call.
"""
from __future__ import annotations

import numpy as np

from disciplines.common import const as _c, real_part as _real, soft_floor as _soft_floor
from disciplines.constants import G0, GAMMA_AIR, R0_US76, R_AIR
from mdo.jit import jitable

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
# Point form below the grid of the smooth form (one altitude, float or compiled arithmetic)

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
