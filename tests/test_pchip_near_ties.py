"""Exact propagation derivatives where pchip control nodes nearly tie: a node a few 1e-8 off its bound
next to one on it, as an optimiser's iterates leave them on their way to a bound.

There the derivative of pchip's slope rule in force holds only for moves below the gap; on the ascent
(derivatives='exact') SLSQP stalled on such entries (300 iterations, no convergence, while the same
solve with central differences converged). The exact Jacobian takes the columns of nodes near a tie
from the propagation's differences (control_tangents.near_ties). The oracle here is one-sided
differences (Richardson-extrapolated) at steps far above the gap and far below the nodes' spread."""
from __future__ import annotations

import numpy as np
import pytest

from mdo.transcription import MultipleShooting
from mdo.transcription.control_tangents import near_ties, node_tangents
from mdo.transcription.phase import Phase

MS = MultipleShooting()
STATES = ("r", "lon", "lat", "v", "gamma", "chi", "m")
#: the rocket throttle of the ascent's last segment at an SLSQP iterate: three nodes on the lower bound to
#: round-off, the fourth 1.4e-8 above it, the last 0.0115 above
NEAR_TIE = np.array([0.4 - 1e-16, 0.4 - 2e-16, 0.4 - 3e-16, 0.4 + 1.434e-8, 0.4115107459979631])


def _numerics():
    from disciplines.ode import SpaceplaneODE
    ph = Phase(SpaceplaneODE, {"mode": "rocket"}, num_segments=2, num_control_nodes=5, steps_per_segment=10,
               method="rk4", num_path_points=6)
    for s, ref in zip(STATES, (1e4, 0.1, 0.01, 1000.0, 0.1, 0.1, 1e4)):
        ph.add_state(s, ref=ref)
    ph.add_control("alpha", lower=0.0, upper=1.0, ref=0.1)
    ph.add_control("throttle", lower=0.4, upper=1.0)
    return ph.numerics


def _point(N):
    nseg = N.nseg
    X0 = np.column_stack([np.full(nseg, 6378137.0 + 4e4), np.zeros(nseg), np.zeros(nseg), np.full(nseg, 3000.0),
                          np.full(nseg, 0.1), np.full(nseg, np.pi / 2), np.full(nseg, 1.5e5)])
    alpha = np.array([0.30, 0.25, 0.22, 0.20, 0.18])  # well apart: no tie
    throttle = np.stack([np.linspace(0.95, 0.6, N.nc), NEAR_TIE])
    U = np.stack([np.tile(alpha, (nseg, 1)), throttle], axis=1)
    return MS.segment_inputs(N, X0, U, np.full(nseg, 60.0))


def _one_sided(N, z, pv, seg, col, eps):
    """Upwards (the feasible side of the lower bound) derivative of segment seg's raw outputs w.r.t. z[seg,
    col], from one-sided differences at eps and 2 eps with the O(eps) term extrapolated away."""
    def d(e):
        zp = z.copy()
        zp[seg, col] += e
        return (MS.evaluate(N, zp, pv)[seg] - MS.evaluate(N, z, pv)[seg]) / e
    return 2.0 * d(eps) - d(2.0 * eps)


def test_near_ties_are_the_nodes_close_to_a_bound():
    N = _numerics()
    z = _point(N)
    L = N.layout(MS)
    near = near_ties(N.spec, L, z, MS.scale(N)[None, :])
    th = L.z["controls:throttle"][0]
    assert near[1, th[:4]].all() and not near[1, th[4]]  # the last node is 0.0115 above the bound
    assert not near[0, th].any() and not near[:, L.z["controls:alpha"][0]].any()
    assert not near[:, :N.nx].any()


def test_exact_columns_of_nodes_near_a_tie_are_the_derivatives_for_moves_above_the_gap():
    N = _numerics()
    z = _point(N)
    pv = N.param_values()
    L = N.layout(MS)
    th = L.z["controls:throttle"][0]
    _, J, _ = MS.exact_jacobian(N, z, pv)
    up = L.y["path:controls:throttle"][0]
    xf = L.y["x_final:v"][0]
    for k in range(4):  # the nodes on (or within a tie of) the lower bound
        want = _one_sided(N, z, pv, 1, th[k], 1e-4)  # 1e-4: 7000 times the gap, 1 % of the spread
        for rows in (up, xf):
            # the differences' one-sided step (1e-5 of the ref, first order) against curvature on the
            # scale of the last node's 0.0115: 2e-3 of the column
            np.testing.assert_allclose(J[1][rows, th[k]], want[rows], rtol=0,
                                       atol=2e-3 * max(np.abs(want[rows]).max(), 1e-12))
    # the derivative of the rule in force (node 2, at the middle path point) is far from it: what the
    # columns were before, and what made SLSQP stall
    T = node_tangents(N.both_interp, z[1:, th], 0.4, 1.0)[0]
    P = N.npath
    rule = T[N.plan.tau.size + 3, 2]
    assert abs(rule - J[1][up[3], th[2]]) > 0.3 * abs(J[1][up[3], th[2]])
    # a segment without ties keeps the exact tangents: they match two-sided fourth-order differences
    h = 1e-5
    for k in (1, 3):
        e = np.zeros_like(z)
        e[0, th[k]] = h
        f = lambda v: MS.evaluate(N, z + v, pv)[0]  # noqa: E731
        want = (8 * (f(e) - f(-e)) - (f(2 * e) - f(-2 * e))) / (12 * h)
        np.testing.assert_allclose(J[0][:, th[k]], want, rtol=0, atol=1e-7 * np.abs(want).max())
    assert P == 6


@pytest.mark.slow
def test_ascent_with_exact_derivatives_converges_as_with_differences():
    """The ascent's NLP from the heuristic start (2 + 4 segments, SLSQP): with derivatives='exact' it
    converges, to m_p within 1 kg of the differences' 196 265.79 kg, in about as many iterations
    (before: no convergence in 300 iterations)."""
    from disciplines import ascent
    from mdo.study import build as B
    st = ascent.study()
    st.extra["phase_options"] = {"derivatives": "exact"}
    prob, traj = B.build_problem(st, "multiple", driver=True)
    traj.study = st
    r = ascent.solve(prob, traj)
    assert r["success"]
    assert r["m_p_nlp"] == pytest.approx(196265.79, abs=1.0)
    assert r["deriv_evals"] <= 150
