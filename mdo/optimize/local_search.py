"""AIDEA's local search, with a counted evaluation budget, in three forms.

- `slsqp` on a constrained problem (the reference AIDEA hands the problem with its
  constraints to MATLAB's fmincon/SQP after each contraction, rather than the
  penalty): SciPy SLSQP on the objective with the constraint vector as SLSQP
  constraints, both in driver-scaled units. Why not the penalty: the L1 penalty of
  eq. 5 is not differentiable where a constraint becomes active, so SLSQP on it stops
  at the first kink ("Inequality constraints incompatible" or a zero step).
- `slsqp` on an unconstrained objective (no constraint layout given): the same solver
  on the function itself.
- `nelder-mead` on the penalty: SciPy's bounded Nelder-Mead, derivative free, for
  problems whose finite-difference gradients are not usable.

Every evaluation counts, including the finite-difference ones; the search stops
before a call would exceed `max_evals` (SLSQP has no evaluation limit, so a
wrapper enforces it) and returns the best point seen, judged by the penalty. The
gradient is a central difference (second-order one-sided at a bound, first-order
one-sided where one stencil point fails); the whole stencil -- objective and
every constraint at 2*D points -- is one call of the evaluator, so a batched model
pays one call per gradient. A trial point whose evaluation fails (non-finite) is
shown to SLSQP as the last good point's constraints and a much worse objective,
so its line search backs off instead of stopping.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.optimize import minimize

from mdo.errors import InputError

log = logging.getLogger(__name__)

METHODS = ("slsqp", "nelder-mead")
# SLSQP cannot take inf or NaN; an infeasible point of an unconstrained objective is shown as this value.
_INFEASIBLE = 1e30
_STEP = np.finfo(float).eps ** (1.0 / 3.0)


class _BudgetSpent(Exception):
    pass


@dataclass
class LocalSearchResult:
    x: np.ndarray
    fun: float  # the penalised value of x (the objective itself when unconstrained)
    nfev: int
    message: str
    n_calls: int = 0  # calls of the evaluator (a gradient stencil is one call)


def method_name(option) -> str | None:
    """The local-search option as a method name: True -> 'slsqp', False/None -> None; raises InputError."""
    if option is True:
        return "slsqp"
    if option is False or option is None:
        return None
    if isinstance(option, str) and option.lower() in METHODS:
        return option.lower()
    raise InputError(f"expected one of True, False, {METHODS}, found {option!r}", key="local_search")


def fd_points(x: np.ndarray, lower: np.ndarray, upper: np.ndarray, step: float = _STEP
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The 2*D points of the gradient stencil, the steps, and per coordinate the scheme (0 central, +1, -1)."""
    d = x.size
    h = step * np.maximum(1.0, np.abs(x))
    scheme = np.zeros(d, dtype=int)
    scheme[x + h > upper] = -1
    scheme[x - h < lower] = 1
    pts = np.repeat(x[None, :], 2 * d, axis=0)
    for j in range(d):
        if scheme[j] == 0:
            pts[2 * j, j] += h[j]
            pts[2 * j + 1, j] -= h[j]
        else:
            pts[2 * j, j] += scheme[j] * h[j]
            pts[2 * j + 1, j] += 2 * scheme[j] * h[j]
    return pts, h, scheme


def fd_gradient(f0, fvals, h: np.ndarray, scheme: np.ndarray) -> np.ndarray:
    """Gradient (D,) or Jacobian (D, m) from the stencil values (2D,) or (2D, m).

    Central, or the second-order one-sided formula at a bound; where a stencil value is
    non-finite, the first-order difference with the other finite point; zero if none is.
    """
    fvals = np.asarray(fvals, dtype=float)
    f0 = np.asarray(f0, dtype=float)
    a, b = fvals[0::2], fvals[1::2]
    hh = h.reshape((-1,) + (1,) * (fvals.ndim - 1))
    sc = scheme.reshape(hh.shape)
    with np.errstate(invalid="ignore", over="ignore"):
        central = (a - b) / (2 * hh)
        one_sided = sc * (-3 * f0 + 4 * a - b) / (2 * hh)
        g = np.where(sc == 0, central, one_sided)
        # fall-backs where a point failed: forward/backward differences from the centre
        step_a = np.where(sc == 0, 1.0, sc) * hh
        step_b = np.where(sc == 0, -1.0, 2.0 * sc) * hh
        fa = (a - f0) / step_a
        fb = (b - f0) / step_b
    ok_a, ok_b = np.isfinite(a), np.isfinite(b)
    g = np.where(ok_a & ok_b, g, np.where(ok_a, fa, np.where(ok_b, fb, 0.0)))
    return np.where(np.isfinite(g), g, 0.0)


class _Counted:
    """Budget, best penalised point, and the last point's values, around an evaluator of rows."""

    def __init__(self, evaluate, x0, phi0, max_evals, constrained):
        self.evaluate = evaluate
        self.max_evals = int(max_evals)
        self.constrained = constrained
        self.n = self.calls = 0
        self.best_x, self.best_phi = np.array(x0, dtype=float), float(phi0)

    def __call__(self, points: np.ndarray):
        if self.n + len(points) > self.max_evals:
            raise _BudgetSpent
        out = self.evaluate(points)
        self.n += len(points)
        self.calls += 1
        if self.constrained:
            phi, f, g = out
        else:
            phi = np.asarray(out, dtype=float).reshape(-1)
            f, g = phi, np.empty((len(points), 0))
        phi = np.where(np.isnan(phi), np.inf, phi)
        k = int(np.argmin(phi))
        if phi[k] < self.best_phi:
            self.best_x, self.best_phi = points[k].copy(), float(phi[k])
        return phi, np.asarray(f, dtype=float).reshape(-1), np.asarray(g, dtype=float).reshape(len(points), -1)


def local_search(evaluate: Callable, x0: np.ndarray, f0: float, lower: np.ndarray, upper: np.ndarray,
                 max_evals: int, ftol: float = 1e-6, method: str = "slsqp", layout=None) -> LocalSearchResult:
    """Local search from (x0, f0) with at most `max_evals` evaluations.

    evaluate: rows of points (n, D) -> values (n,) when `layout` is None (the function is
    minimised as it is); with a `PenaltyLayout`, rows -> (phi (n,), f (n,), g (n, m)): the
    penalised value, the objective and the constraint vector, driver-scaled. f0 is the
    penalised value at x0. Returns the best point seen, judged by phi.
    """
    method = method_name(method) if not isinstance(method, str) else method.lower()
    if method not in METHODS:
        raise InputError(f"expected one of {METHODS}, found {method!r}", key="local_search")
    counted = _Counted(evaluate, x0, f0, max_evals, layout is not None)
    message = "converged"
    try:
        if method == "nelder-mead":
            message = _nelder_mead(counted, x0, lower, upper, max_evals)
        elif layout is None or layout.size == 0:
            message = _slsqp_unconstrained(counted, x0, lower, upper, ftol)
        else:
            # a solve that ends on a failed QP or line search (its quasi-Newton model gone bad) starts
            # again from the best point with a fresh model, while that still gains
            cache: dict = {}  # the last point and gradient stencil, shared by the solves
            for _ in range(_MAX_SOLVES):
                before = counted.best_phi
                message = _slsqp_constrained(counted, layout, counted.best_x.copy(), lower, upper, ftol, cache)
                gained = before - counted.best_phi
                if not message.startswith(_RETRY) or gained <= _RETRY_GAIN * max(1.0, abs(before)):
                    break
    except _BudgetSpent:
        message = "evaluation budget of the local search spent"
    log.debug("local search (%s): %d evaluations in %d calls, phi %.6g -> %.6g (%s)", method, counted.n,
              counted.calls, f0, counted.best_phi, message)
    return LocalSearchResult(counted.best_x, counted.best_phi, counted.n, message, counted.calls)


def _slsqp_unconstrained(counted: _Counted, x0, lower, upper, ftol) -> str:
    """SLSQP on f in rounds from the best point, while a round still gains.

    Each round divides f by its gradient's size at the start point (times the box's width), so that
    SLSQP's bounded least-squares subproblem sees an O(1) problem: on f of 1e9 with gradients of 1e10
    it ends at its first step on "Inequality constraints incompatible" (CEC 2014 f1 from a DE point).
    Each later round also takes a 10 times shorter difference step: a central difference wider than
    the distance to a kink (Ackley's cone at its minimum) hides the way down, and SLSQP stops about
    one step from the kink."""
    d = x0.size
    width = float(np.max(upper - lower)) if np.all(np.isfinite(upper - lower)) else 1.0
    last = {"x": None, "f": None}
    stencil = {"x": None, "g": None, "step": None}

    def safe(v):
        return np.where(np.isfinite(v), v, _INFEASIBLE)

    def value(x):
        x = np.clip(x, lower, upper)
        if last["x"] is None or not np.array_equal(x, last["x"]):
            f = counted.best_phi if np.array_equal(x, counted.best_x) else float(counted(x[None, :])[0][0])
            last["x"], last["f"] = x.copy(), f
        return float(safe(last["f"]))

    def gradient(x, step):
        x = np.clip(x, lower, upper)
        if stencil["x"] is None or stencil["step"] != step or not np.array_equal(x, stencil["x"]):
            f_here = value(x)
            pts, h, scheme = fd_points(x, lower, upper, step)
            pts = np.clip(pts, lower, upper)
            stencil.update(x=x.copy(), step=step, g=fd_gradient(f_here, safe(counted(pts)[0]), h, scheme))
        return stencil["g"]

    message, step = "converged", _STEP
    for _ in range(_POLISH_ROUNDS):
        start, before = counted.best_x.copy(), counted.best_phi
        if not np.isfinite(before):
            scale = 1.0
        else:
            scale = 1.0 / max(1.0, float(np.max(np.abs(gradient(start, step)))) * width)
        res = minimize(lambda x: scale * value(x), start, jac=lambda x: scale * gradient(x, step), method="SLSQP",
                       bounds=list(zip(lower, upper)),
                       options={"ftol": max(ftol * scale, _FTOL_FLOOR), "maxiter": 100 * max(d, 10)})
        message = str(res.message)
        gained = before - counted.best_phi
        if not gained > _POLISH_GAIN * max(1.0, abs(counted.best_phi)):
            break
        step = max(step * 0.1, _STEP * 1e-3)
    return message


_POLISH_ROUNDS = 6
_POLISH_GAIN = 1e-12  # relative gain of a round for another one to follow (round-off level)
_FTOL_FLOOR = 1e-14  # SLSQP's tolerance on the scaled f: ftol on f itself, but not below round-off


def _slsqp_constrained(counted: _Counted, layout, x0, lower, upper, ftol, cache=None) -> str:
    """SLSQP on f with layout's constraints: ineq rows g - lower >= 0, upper - g >= 0 (those `_Screen` keeps, and
    its guard for the others); eq rows g - equals = 0.

    cache: a dict kept between calls, so that a solve restarted at the last point does not evaluate it
    (and its gradient stencil) again."""
    d = x0.size
    eq = layout.is_equality
    eq_rows = np.flatnonzero(eq)
    cache = {} if cache is None else cache
    point = cache.setdefault("point", {"x": None})
    grad = cache.setdefault("grad", {"x": None})
    good = cache.setdefault("good", {"f": None, "g": None})

    def at(x):
        x = np.clip(x, lower, upper)
        if point["x"] is None or not np.array_equal(x, point["x"]):
            phi, f, g = counted(x[None, :])
            f, g = float(f[0]), g[0]
            if np.isfinite(f) and np.all(np.isfinite(g)):
                good["f"], good["g"] = f, g.copy()
                shown_f, shown_g = f, g
            elif good["f"] is not None:  # a failed trial point: a worse copy of the last good one
                shown_f, shown_g = good["f"] + 1e6 * (1.0 + abs(good["f"])), good["g"]
            else:
                shown_f, shown_g = _INFEASIBLE, np.where(np.isfinite(g), g, 0.0)
            point.update(x=x.copy(), f=f, g=g, shown_f=shown_f, shown_g=shown_g)
        return point

    def jacobians(x):
        p = at(x)
        if grad["x"] is None or not np.array_equal(p["x"], grad["x"]):
            pts, h, scheme = fd_points(p["x"], lower, upper)
            pts = np.clip(pts, lower, upper)
            _, fs, gs = counted(pts)
            grad.update(x=p["x"].copy(), df=fd_gradient(p["f"], fs, h, scheme),
                        dg=fd_gradient(p["g"], gs, h, scheme))  # (D,), (D, m)
        return grad

    screen = _Screen(layout, at(x0)["shown_g"], ~eq)
    lo_rows, hi_rows = screen.lo, screen.hi

    def cons_ineq(x):
        g = at(x)["shown_g"]
        return np.concatenate([g[lo_rows] - layout.lower[lo_rows], layout.upper[hi_rows] - g[hi_rows],
                               screen.guard(g)])

    def cons_ineq_jac(x):
        p, dg = at(x), jacobians(x)["dg"]
        return np.vstack([dg[:, lo_rows].T, -dg[:, hi_rows].T, screen.guard_jac(p["shown_g"], dg)])

    def cons_eq(x):
        return at(x)["shown_g"][eq_rows] - layout.equals[eq_rows]

    constraints = []
    if lo_rows.size + hi_rows.size + screen.n_guards:
        constraints.append({"type": "ineq", "fun": cons_ineq, "jac": cons_ineq_jac})
    if eq_rows.size:
        constraints.append({"type": "eq", "fun": cons_eq, "jac": lambda x: jacobians(x)["dg"][:, eq_rows].T})
    res = minimize(lambda x: float(at(x)["shown_f"]), x0, jac=lambda x: jacobians(x)["df"], method="SLSQP",
                   bounds=list(zip(lower, upper)), constraints=constraints,
                   options={"ftol": ftol, "maxiter": 100 * max(d, 10)})
    if res.status not in _QP_FAILURES:
        return str(res.message)
    # the linearised constraints have no solution in the box (far from the feasible set): go on with the
    # elastic form of the same problem from the best point so far
    log.debug("constrained SLSQP: %s after %d evaluations; elastic mode", res.message, counted.n)
    return f"{res.message}; elastic mode: " + _slsqp_elastic(counted, layout, counted.best_x.copy(), lower,
                                                              upper, ftol, at, jacobians)


class _Screen:
    """The inequality rows a solve hands to SLSQP: those near their bound at its start point, and one guard.

    SLSQP's subproblem is dense, its cost grows with the number of rows, and most of a path-bounded
    problem's rows are nowhere near their bounds: on the ascent, 780 inequality rows of which the state
    bounds (seven states at every node, both sides) are 630, and longitude, latitude and heading never come
    within half their range. As in the active-set strategy of Schittkowski's NLPQL (only the rows with
    g_j(x_k) <= eps enter the subproblem), a two-sided row's side enters when its slack at the solve's start
    is under `_SCREEN_FRACTION` of the row's range; one-sided rows always enter. The rows left out are not
    dropped: one guard row, the smallest of their slacks over their ranges, must stay >= 0, so a step that
    would cross one of them is cut short by the guard (whose linearisation is then that row's). The best
    point is still judged by eq. 5 on every row.
    """

    def __init__(self, layout, g0, candidates):
        lo = candidates & np.isfinite(layout.lower)
        hi = candidates & np.isfinite(layout.upper)
        width = layout.upper - layout.lower
        two_sided = lo & hi & (width > 0)
        with np.errstate(invalid="ignore"):
            far_lo = two_sided & (g0 - layout.lower > _SCREEN_FRACTION * width)
            far_hi = two_sided & (layout.upper - g0 > _SCREEN_FRACTION * width)
        self.lo, self.hi = np.flatnonzero(lo & ~far_lo), np.flatnonzero(hi & ~far_hi)
        self._out_lo, self._out_hi = np.flatnonzero(far_lo), np.flatnonzero(far_hi)
        self._lower, self._upper = layout.lower, layout.upper
        self._width = width
        self.n_guards = int(self._out_lo.size + self._out_hi.size > 0)

    def _slacks(self, g):
        return np.concatenate([(g[self._out_lo] - self._lower[self._out_lo]) / self._width[self._out_lo],
                               (self._upper[self._out_hi] - g[self._out_hi]) / self._width[self._out_hi]])

    def guard(self, g) -> np.ndarray:
        """(n_guards,): the smallest relative slack of the rows left out."""
        return self._slacks(g).min(keepdims=True) if self.n_guards else np.empty(0)

    def guard_jac(self, g, dg) -> np.ndarray:
        """(n_guards, D): the gradient of the row that sets the guard, from dg (D, m)."""
        if not self.n_guards:
            return np.empty((0, dg.shape[0]))
        k = int(np.argmin(self._slacks(g)))
        n_lo = self._out_lo.size
        j, sign = (self._out_lo[k], 1.0) if k < n_lo else (self._out_hi[k - n_lo], -1.0)
        return (sign / self._width[j]) * dg[:, j][None, :]


_SCREEN_FRACTION = 0.25
_MAX_SOLVES = 10
_RETRY_GAIN = 1e-3  # relative gain of the penalty a solve must make for another one to follow
# messages (of the first solve) after which a fresh solve from the best point may still gain
_RETRY = ("Inequality constraints incompatible", "Positive directional derivative", "Singular matrix",
          "More than 3*n iterations", "Iteration limit")

# SLSQP exit modes whose QP subproblem failed: constraints incompatible, singular matrices,
# rank-deficient equality subproblem, positive directional derivative in the line search
_QP_FAILURES = (4, 5, 6, 7, 8)


def _elastic_groups(layout, rows_lo, rows_hi, rows_eq):
    """One slack per constraint and side: the slack index of each relaxed row (lower, upper, equality), the
    number of slacks and their weights (the largest weight among their rows)."""
    owner = np.empty(layout.size, dtype=int)
    for k, sl in enumerate(layout.slices):
        owner[sl] = k
    keys, index = {}, []
    for side, rows in (("lo", rows_lo), ("hi", rows_hi), ("eq", rows_eq)):
        index.append(np.array([keys.setdefault((int(owner[j]), side), len(keys)) for j in rows], dtype=int))
    w = np.zeros(len(keys))
    for rows, idx in zip((rows_lo, rows_hi, rows_eq), index):
        np.maximum.at(w, idx, layout.weights[rows])
    return index, len(keys), w


def _slsqp_elastic(counted: _Counted, layout, x0, lower, upper, ftol, at, jacobians) -> str:
    """SLSQP on the elastic problem: min f + sum_k w_k t_k over (x, t >= 0), where every element of
    constraint k on one side is relaxed by the same slack t_k (g - lower + t_k >= 0, upper - g + t_k >= 0,
    |g - equals| <= t_k).

    Always feasible (t_k = the worst violation of its rows), smooth, and an exact penalty like eq. 5's L1
    sum (the same feasible minima; per constraint the worst element is charged instead of the sum), so it
    minimises the violations with the gradient information of the constraints: the elastic mode of SQP
    codes (as in SNOPT) for starts where the linearised constraints cannot be met. One slack per
    constraint rather than per element: a path constraint has one element per path point, and with a
    slack each the ascent's ~400 rows made SLSQP's dense subproblem (cubic in the variables) the largest
    cost of an AIDEA run. The slacks' derivatives are exact; the stencil is over x alone, so it costs what
    the plain problem's does. The best point is still judged by eq. 5.

    The control-continuity equalities (the layout's w_alpha rows: control jumps and control links) stay
    hard, as SNOPT keeps linear constraints out of its elastic mode: they are linear in the control nodes
    and can be met inside the bounds (where the bounds of linked controls overlap). Relaxed, the search
    trades them for the other violations (a 25 deg jump in alpha for a few m/s of final speed on the
    ascent) and ends far from any feasible point.
    """
    eq = layout.is_equality
    hard_r = np.flatnonzero(eq & layout.continuity)
    soft = ~(eq & layout.continuity)
    screen = _Screen(layout, at(x0)["shown_g"], soft & ~eq)
    lo_r, hi_r = screen.lo, screen.hi
    eq_r = np.flatnonzero(soft & eq)
    (slack_lo, slack_hi, slack_eq), m, w = _elastic_groups(layout, lo_r, hi_r, eq_r)
    d = x0.size

    def split(z):
        return z[:d], z[d:]

    def cons(z):
        x, t = split(z)
        g = at(x)["shown_g"]
        return np.concatenate([g[lo_r] - layout.lower[lo_r] + t[slack_lo], layout.upper[hi_r] - g[hi_r] + t[slack_hi],
                               g[eq_r] - layout.equals[eq_r] + t[slack_eq], layout.equals[eq_r] - g[eq_r] + t[slack_eq],
                               screen.guard(g)])

    def cons_hard(z):
        x, _ = split(z)
        return at(x)["shown_g"][hard_r] - layout.equals[hard_r]

    def cons_hard_jac(z):
        x, _ = split(z)
        return np.hstack([jacobians(x)["dg"][:, hard_r].T, np.zeros((hard_r.size, m))])

    def cons_jac(z):
        x, _ = split(z)
        dg = jacobians(x)["dg"]  # (d, m_all)
        blocks = []
        for sign, el, sl in ((1.0, lo_r, slack_lo), (-1.0, hi_r, slack_hi), (1.0, eq_r, slack_eq),
                             (-1.0, eq_r, slack_eq)):
            jt = np.zeros((el.size, m))
            jt[np.arange(el.size), sl] = 1.0
            blocks.append(np.hstack([sign * dg[:, el].T, jt]))
        blocks.append(np.hstack([screen.guard_jac(at(x)["shown_g"], dg), np.zeros((screen.n_guards, m))]))
        return np.vstack(blocks)

    # the objective over the largest weight: same minimum, but SLSQP's first quasi-Newton steps (identity
    # Hessian) and its ftol then see O(1) slack gradients instead of O(w)
    k = 1.0 / max(float(w.max()) if w.size else 1.0, 1.0)

    def fun(z):
        x, t = split(z)
        return k * float(at(x)["shown_f"] + w @ t)

    def grad(z):
        x, _ = split(z)
        return k * np.concatenate([jacobians(x)["df"], w])

    p = at(x0)
    viol = layout.violations(p["shown_g"][None, :])[0]
    viol = np.where(np.isfinite(viol), viol, 0.0)
    t0 = np.zeros(m)
    for rows, idx in ((lo_r, slack_lo), (hi_r, slack_hi), (eq_r, slack_eq)):
        np.maximum.at(t0, idx, viol[rows])
    bounds = list(zip(lower, upper)) + [(0.0, None)] * m
    res = minimize(fun, np.concatenate([x0, t0]), jac=grad, method="SLSQP", bounds=bounds,
                   constraints=[{"type": "ineq", "fun": cons, "jac": cons_jac}] +
                   ([{"type": "eq", "fun": cons_hard, "jac": cons_hard_jac}] if hard_r.size else []),
                   options={"ftol": ftol, "maxiter": 100 * max(d, 10)})
    return str(res.message)


def _nelder_mead(counted: _Counted, x0, lower, upper, max_evals) -> str:
    d = x0.size
    width = 0.05 * (upper - lower)
    simplex = np.repeat(x0[None, :], d + 1, axis=0)
    for j in range(d):
        # step inward from a bound so that every vertex is inside the box
        simplex[j + 1, j] += width[j] if x0[j] + width[j] <= upper[j] else -width[j]

    def fun(x):
        v = counted(np.clip(x, lower, upper)[None, :])[0][0]
        return float(v) if np.isfinite(v) else _INFEASIBLE

    res = minimize(fun, x0, method="Nelder-Mead", bounds=list(zip(lower, upper)),
                   options={"maxfev": int(max_evals), "initial_simplex": simplex, "xatol": 1e-8, "fatol": 1e-10})
    return str(res.message)
