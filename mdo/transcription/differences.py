"""Finite differences of a phase's propagation: the steps, the one-sided rule at kinks and failed
copies, and the parameters' columns. The transcriptions batch the perturbed copies; the rules are
here once."""
from __future__ import annotations

import numpy as np

# A step below this fraction of |value| loses the difference to rounding (about eps/fraction
# relative): it keeps the step sound for a variable whose ref is far below its magnitude.
_FD_MIN_REL = 1e-3


#: One-sided differences that disagree by more than this (relative to the larger) mark a kink:
#: a smooth function's differ by O(h) ~ 1e-6, pchip's kink in a node at a bound by percents.
_KINK_REL = 1e-3


def fd_steps(rel, value, ref):
    """Central-difference steps: rel times the variable's natural scale, its ref.

    Scaling by |value| instead is wrong for variables that sit far from zero on a
    scale much finer than their magnitude: the orbit radius is 6.4e6 m while the
    trajectory varies it by ~1e4 m (its ref), so a relative step of 1e-5 was 64 m
    and left O(h^2) truncation errors of ~1e-4 in the derivatives wrt r. The
    floor _FD_MIN_REL * |value| bounds the rounding error when a ref is tiny.
    Parameters keep steps relative to max(|value|, 1): most are not design
    variables and have no declared scale, and their values are their scale.
    """
    return rel * np.maximum(ref, _FD_MIN_REL * np.abs(value))


def control_sides(spec, layout, z, h):
    """+1 / -1 where a control node sits within a step of its lower / upper bound (0 elsewhere).

    pchip's slopes switch rule where two secants change sign, so the interpolant is not
    differentiable in a node that rests on a bound next to a flat neighbour: a central
    difference there averages the two one-sided slopes (3-6 % off in the ascent), while the
    optimiser can only move the node inwards. Those nodes get the one-sided difference into
    the bounds. z, h: (..., nz) laid out as `layout`.
    """
    side = np.zeros(z.shape)
    if spec.control_interp != "pchip":
        return side
    for c in spec.controls:
        idx = layout.z[f"controls:{c.name}"][0]
        cols = slice(idx[0], idx[-1] + 1)  # a view: the sides are written through it
        zc, hc = z[..., cols], h[..., cols]
        sc = side[..., cols]
        if c.lower is not None:
            sc[zc - hc <= c.lower] = 1.0
        if c.upper is not None:
            sc[zc + hc >= c.upper] = -1.0
    return side


def differences(y0, yp, ym, h, side, fill_failed=True):
    """Central differences; one-sided into the bounds (side +1: forward, -1: backward) where
    the two one-sided differences disagree, that is at a kink. Where they agree the function
    is smooth there and the central difference is the more accurate.
    With fill_failed, a perturbed copy that failed (non-finite) gives the one-sided difference
    with the other copy, and a column whose two copies both failed is zero, so that one failed
    copy never ends a solve at an accepted point; without, such columns stay non-finite (for a
    caller that has a better fallback: the exact sensitivities).
    y0 (..., ny); yp, ym (..., nz, ny); h, side (..., nz)."""
    h = h[..., None]
    with np.errstate(invalid="ignore"):
        central = (yp - ym) / (2.0 * h)
    bad_p = ~np.isfinite(yp).all(axis=-1)[..., None]
    bad_m = ~np.isfinite(ym).all(axis=-1)[..., None]
    failed = fill_failed and (bad_p.any() or bad_m.any())
    if not side.any() and not failed:
        return central
    with np.errstate(invalid="ignore"):
        fwd = (yp - y0[..., None, :]) / h
        bwd = (y0[..., None, :] - ym) / h
        size = np.maximum(np.abs(fwd).max(axis=-1), np.abs(bwd).max(axis=-1))
        kink = np.abs(fwd - bwd).max(axis=-1) > _KINK_REL * size
    s = np.where(kink, side, 0.0)[..., None]
    out = np.where(s > 0, fwd, np.where(s < 0, bwd, central))
    if failed:
        out = np.where(bad_p, np.where(bad_m, 0.0, bwd), np.where(bad_m, fwd, out))
    return out


def param_jacobian(fd_step, evaluate, pvals, param_derivs):
    """Central differences w.r.t. each named parameter, one element at a time.

    Parameters have no declared scale, so the step is relative to max(|value|, 1).
    Returns {name: array (..., size)}, the trailing axis over the parameter's elements.
    """
    Jp = {}
    for name in param_derivs:
        base = np.asarray(pvals[name], dtype=float).ravel()
        cols = []
        for k in range(base.size):
            hk = fd_step * max(abs(base[k]), 1.0)
            outs = []
            for sgn in (1.0, -1.0):
                b = base.copy()
                b[k] += sgn * hk
                outs.append(evaluate({**pvals, name: b.reshape(np.shape(pvals[name]))}))
            cols.append((outs[0] - outs[1]) / (2 * hk))
        Jp[name] = np.stack(cols, axis=-1)
    return Jp
