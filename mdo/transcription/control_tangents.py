"""Derivatives of the interpolated controls with respect to their node values.

Linear interpolation is linear in the nodes. pchip is not: its node slopes switch rules where two
secants change sign (zero slope at a local extremum, clipped end slopes). Away from those
switches the slopes are smooth and their derivative is that of the rule in force. At a switch
(two equal neighbouring nodes, typically both on a control bound) the interpolant has only
one-sided derivatives; `slope_tangents` gives the directional derivative along each direction,
the rule being the one the perturbed nodes would take (ties broken by the sign of the
perturbation). The transcription takes, for a node on its upper bound, the derivative along the
decreasing direction (negated), and the increasing one elsewhere: the derivative into the
feasible side, which is where the optimiser can move the node (the finite-difference Jacobian
makes the same choice with its one-sided differences).

Near a tie (`near_ties`) the rule in force is of little use: with a node 1.4e-8 above its bound next
to one on it (an optimiser's iterate on its way to the bound), the derivative of the rule in force holds
for moves below 1.4e-8 only, and differed by 50 % from the derivative for any larger move. On the ascent
(derivatives='exact') SLSQP stalled on such entries (300 iterations); the exact Jacobian takes its
columns of nodes near a tie from the propagation's differences (the one-sided rule into the bounds,
`differences.control_sides`), whose step spans the gap, and converges as the differences do.

"On the bound" is up to round-off (TIE_REL of the bound's scale): an optimiser's iterate holds a
node on its bound as 1 - 1e-15 and its neighbour as 1 - 5e-16, which would otherwise make the
tiny secant between them decide the rule, and the derivative jump by tens of percent between two
iterates a few ulps apart; such nodes are taken as on the bound (equal). Elsewhere the rule is
the one of the values as they are.
"""
from __future__ import annotations

import numpy as np

from mdo.transcription.controls import Interpolant


#: a node closer to its bound than this fraction of the bound's scale is on the bound
TIE_REL = 1e-10

#: a pchip node closer than this fraction of its control's ref to a bound, or to a neighbour near one,
#: is near a tie (near_ties)
NEAR_TIE_REF = 1e-3


def _sg(v, dv, tol=0.0):
    """sign of v, or of its perturbation dv where |v| <= tol (a tie)."""
    return np.where(np.abs(v) > tol, np.sign(v), np.sign(dv))


def slope_tangents(rule, y: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """Directional derivatives of the pchip node slopes.

    rule: a controls._SlopeRule; y (..., n) node values; dy (..., nd, n) directions.
    Returns dd (..., nd, n)."""
    h = rule.h
    y = y[..., None, :]
    tol = np.zeros(y.shape[:-1] + (1,))  # exact ties: node_tangents puts round-off on the bounds
    delta = (y[..., 1:] - y[..., :-1]) / h
    ddel = (dy[..., 1:] - dy[..., :-1]) / h
    delta = np.broadcast_to(delta, ddel.shape)
    dd = np.zeros(ddel.shape[:-1] + (rule.n,))
    if rule.n == 2:
        dd[..., 0] = ddel[..., 0]
        dd[..., 1] = ddel[..., 0]
        return dd
    d0, d1 = delta[..., :-1], delta[..., 1:]
    e0, e1 = ddel[..., :-1], ddel[..., 1:]
    same = _sg(d0, e0, tol) * _sg(d1, e1, tol) > 0
    w1, w2, w12 = rule.w1, rule.w2, rule.w12
    with np.errstate(divide="ignore", invalid="ignore"):
        den = w1 * d1 + w2 * d0
        dhm = w12 * (w1 * d1 ** 2 * e0 + w2 * d0 ** 2 * e1) / den ** 2
        # both secants zero: hm(eps) = eps w12 e0 e1 / (w1 e1 + w2 e0)
        both = w12 * e0 * e1 / (w1 * e1 + w2 * e0)
    dd[..., 1:-1] = np.where(same, np.where(den != 0, dhm, both), 0.0)
    for end, (i0, i1, node) in enumerate(((0, 1, 0), (-1, -2, -1))):
        h0 = rule.e_h0[end]
        c0, hs = rule.e_c0[end], rule.e_sum[end]
        m0, m1 = delta[..., i0], delta[..., i1]
        g0, g1 = ddel[..., i0], ddel[..., i1]
        d = (c0 * m0 - h0 * m1) / hs
        g = (c0 * g0 - h0 * g1) / hs
        t = tol[..., 0]
        s0 = _sg(m0, g0, t)
        zero = _sg(d, g, t) != s0
        d = np.where(zero, 0.0, d)
        g = np.where(zero, 0.0, g)
        gap = np.abs(d) - np.abs(3.0 * m0)
        dgap = _sg(d, g, t) * g - s0 * 3.0 * g0
        clip = (s0 != _sg(m1, g1, t)) & (_sg(gap, dgap, t) > 0)
        dd[..., node] = np.where(clip, 3.0 * g0, g)
    return dd


def node_tangents(interp: Interpolant, y: np.ndarray, lower=None, upper=None) -> np.ndarray:
    """d(interpolated values)/d(node values) for every lane.

    y (B, n) node values of one control; lower, upper its bounds (None: none).
    Returns T (B, n_eval, n): T[b, e, k] the derivative of the value at evaluation time e with
    respect to node k (into the feasible side at a pchip switch, module docstring)."""
    y = np.array(y, dtype=float)
    nb, n = y.shape
    sigma = np.ones((nb, n))
    if lower is not None:
        lo = float(lower)
        y[np.abs(y - lo) <= TIE_REL * max(abs(lo), 1.0)] = lo
    if upper is not None:
        hi = float(upper)
        on = y >= hi - TIE_REL * max(abs(hi), 1.0)
        y[on] = hi
        sigma[on] = -1.0
    dy = np.eye(n)[None] * sigma[:, :, None]  # (B, n directions, n nodes)
    if interp.method == "linear":
        vals = dy @ interp.matrix.T
    else:
        dd = slope_tangents(interp._slopes, y, dy)
        vals = interp.evaluate(dy, dd)  # (B, n directions, n_eval)
    return (vals * sigma[:, :, None]).transpose(0, 2, 1)


def near_ties(spec, layout, z, scale) -> np.ndarray:
    """(..., nz) bool: the pchip control nodes within NEAR_TIE_REF of their control's ref (scale, as
    z) of a bound, or of a neighbour of their segment that is (module docstring); False elsewhere and
    for other interpolations. Ties between neighbouring nodes away from the bounds (a constant
    control) keep the tangents of the rule the perturbed nodes take."""
    out = np.zeros(np.shape(z), dtype=bool)
    if spec.control_interp != "pchip":
        return out
    for c in spec.controls:
        idx = layout.z[f"controls:{c.name}"][0]
        v = z[..., idx]
        tol = NEAR_TIE_REF * np.asarray(scale)[..., idx]
        gap = np.full(v.shape, np.inf)
        for b in (c.lower, c.upper):
            if b is not None:
                gap = np.minimum(gap, np.abs(v - float(b)))
        at = gap < tol
        # and a node within the same distance of a neighbour that is near a bound (a staircase onto it)
        close = np.abs(np.diff(v, axis=-1)) < tol[..., 1:]
        near = at.copy()
        near[..., 1:] |= close & at[..., :-1]
        near[..., :-1] |= close & at[..., 1:]
        out[..., idx] = near
    return out
