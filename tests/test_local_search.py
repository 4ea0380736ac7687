"""The constrained local search against the penalty version, on Hock-Schittkowski 71 and a 2-D problem.

HS71: min x1 x4 (x1 + x2 + x3) + x3, x1 x2 x3 x4 >= 25, x1^2 + x2^2 + x3^2 + x4^2 = 40, 1 <= x <= 5;
f* = 17.0140173 at (1, 4.7429994, 3.8211503, 1.3794082) (Hock & Schittkowski 1981, problem 71).
"""
import numpy as np
import pytest

from mdo.errors import InputError
from mdo.optimize import aidea
from mdo.optimize.local_search import fd_gradient, fd_points, local_search, method_name
from mdo.optimize.penalty import PenaltyLayout

HS71_F = 17.0140173
HS71_X = np.array([1.0, 4.7429994, 3.8211503, 1.3794082])
LO, HI = np.ones(4), 5 * np.ones(4)


def hs71_layout(w=100.0):
    return PenaltyLayout(["prod", "sumsq"], [slice(0, 1), slice(1, 2)], np.array([25.0, -np.inf]),
                         np.array([np.inf, np.inf]), np.array([np.nan, 40.0]), np.array([False, False]), 0.0, w)


def hs71(x):
    f = x[:, 0] * x[:, 3] * (x[:, 0] + x[:, 1] + x[:, 2]) + x[:, 2]
    g = np.column_stack([np.prod(x, axis=1), np.sum(x ** 2, axis=1)])
    return f, g


def counted(layout, calls):
    def full(x):
        calls.append(len(x))
        f, g = hs71(x)
        return layout(f, g), f, g
    return full


@pytest.mark.parametrize("x0", [[1.0, 5.0, 5.0, 1.0], [2.0, 2.0, 2.0, 2.0], [4.0, 1.5, 3.0, 2.0]])
def test_constrained_slsqp_converges_on_hs71_where_slsqp_on_the_penalty_does_not(x0):
    lay = hs71_layout()
    x0 = np.array(x0)
    calls = []
    full = counted(lay, calls)
    phi0 = full(x0[None])[0][0]
    calls.clear()
    con = local_search(full, x0, phi0, LO, HI, 2000, layout=lay)
    assert con.nfev == sum(calls) <= 2000
    f, g = hs71(con.x[None])
    assert f[0] == pytest.approx(HS71_F, abs=2e-5)
    assert g[0, 0] >= 25 - 1e-5 and g[0, 1] == pytest.approx(40.0, abs=1e-5)
    assert np.allclose(con.x, HS71_X, atol=1e-3)
    # the result is judged by the penalty: con.fun is phi at con.x
    assert con.fun == pytest.approx(lay(f, g)[0], abs=0)
    # the same solver on the (non-smooth) penalty stops far from the optimum from the same start
    pen = local_search(lambda x: full(x)[0], x0, phi0, LO, HI, 2000)
    assert pen.fun > HS71_F + 0.3


def test_gradient_stencil_is_one_call_and_the_budget_is_never_exceeded():
    lay = hs71_layout()
    for budget in (1, 5, 9, 10, 30, 77):
        calls = []
        full = counted(lay, calls)
        res = local_search(full, np.array([2.0, 2.0, 2.0, 2.0]), 1e9, LO, HI, budget, layout=lay)
        assert res.nfev == sum(calls) <= budget and res.n_calls == len(calls)
        # every call is a single point (line search) or a whole stencil of 2 D = 8 points
        assert set(calls) <= {1, 8}


def test_nelder_mead_on_the_penalty_is_derivative_free_and_counted():
    lay = hs71_layout()
    calls = []
    full = counted(lay, calls)
    x0 = np.array([1.0, 5.0, 5.0, 1.0])
    phi0 = full(x0[None])[0][0]
    calls.clear()
    res = local_search(lambda x: full(x)[0], x0, phi0, LO, HI, 3000, method="nelder-mead")
    assert set(calls) == {1} and res.nfev == sum(calls) <= 3000
    assert res.fun < phi0 and np.all(res.x >= LO) and np.all(res.x <= HI)


def test_failed_points_do_not_stop_the_constrained_search():
    # 2-D: min x + y s.t. x^2 + y^2 <= 1 -> (-1/sqrt2, -1/sqrt2); the model fails for x > 0.5
    lay = PenaltyLayout(["c"], [slice(0, 1)], np.array([-np.inf]), np.array([1.0]), np.array([np.nan]),
                        np.array([False]), 0.0, 10.0)

    def full(x):
        f = x[:, 0] + x[:, 1]
        g = (x ** 2).sum(axis=1, keepdims=True)
        f = np.where(x[:, 0] > 0.5, np.nan, f)
        g = np.where(x[:, :1] > 0.5, np.nan, g)
        return lay(f, g), f, g

    x0 = np.array([0.45, 0.3])
    res = local_search(full, x0, full(x0[None])[0][0], -2 * np.ones(2), 2 * np.ones(2), 500, layout=lay)
    assert res.x == pytest.approx([-2 ** -0.5, -2 ** -0.5], abs=1e-4)


def test_fd_gradient_falls_back_to_one_sided_where_a_point_fails():
    x = np.array([0.3, 0.5])
    lo, hi = np.zeros(2), np.ones(2)
    pts, h, scheme = fd_points(x, lo, hi)
    vals = np.sin(pts[:, 0]) + pts[:, 1] ** 2
    vals[1] = np.nan  # the backward point of x0 failed
    g = fd_gradient(np.sin(0.3) + 0.25, vals, h, scheme)
    assert g[0] == pytest.approx(np.cos(0.3), rel=1e-4)  # forward difference, first order
    assert g[1] == pytest.approx(1.0, rel=1e-7)


def test_local_search_option_values():
    assert method_name(True) == "slsqp" and method_name(False) is None
    assert method_name("Nelder-Mead") == "nelder-mead"
    with pytest.raises(InputError) as err:
        method_name("bfgs")
    assert err.value.key == "local_search"
    with pytest.raises(InputError):
        aidea(lambda x: x.sum(axis=1), [0, 0], [1, 1], options={"local_search": "bfgs"})


def test_aidea_with_constraints_solves_hs71():
    lay = hs71_layout()

    def fun(x):
        return hs71(x)

    res = aidea(fun, LO, HI, constraints=lay, options={"max_evals": 4000}, seed=0)
    f, g = hs71(res.x[None])
    assert res.nfev <= 4000
    assert f[0] == pytest.approx(HS71_F, abs=1e-4) and g[0, 0] >= 25 - 1e-4
    assert abs(g[0, 1] - 40) < 1e-4
    # the same run on the penalty alone (no constraint information for the local search) ends worse
    pen = aidea(lambda x: lay(*hs71(x)), LO, HI, options={"max_evals": 4000}, seed=0)
    assert pen.fun > res.fun + 1e-3


def test_elastic_mode_minimises_the_exact_penalty_when_the_constraints_are_incompatible():
    # min x s.t. x >= 2 and x <= 1 in [-5, 5]: no feasible point, SLSQP's QP is infeasible at once.
    # phi = x + 10 (max(0, 2 - x) + max(0, x - 1)) is 20 - 9x below 1, x + 10 on [1, 2], 11x - 10
    # above 2: its minimum is x = 1, phi = 11 (y: a second variable, (y - 0.5)^2 in the objective)
    lay = PenaltyLayout(["lo", "hi"], [slice(0, 1), slice(1, 2)], np.array([2.0, -np.inf]),
                        np.array([np.inf, 1.0]), np.array([np.nan, np.nan]), np.array([False, False]), 0.0, 10.0)

    def full(x):
        f = x[:, 0] + (x[:, 1] - 0.5) ** 2
        g = np.column_stack([x[:, 0], x[:, 0]])
        return lay(f, g), f, g

    x0 = np.array([-3.0, 2.0])
    res = local_search(full, x0, full(x0[None])[0][0], -5 * np.ones(2), 5 * np.ones(2), 1000, layout=lay)
    assert "elastic mode" in res.message
    assert res.x == pytest.approx([1.0, 0.5], abs=1e-5)
    assert res.fun == pytest.approx(11.0, abs=1e-5)


def test_elastic_mode_keeps_the_control_continuity_rows_hard():
    # min 0 s.t. x1 - x0 >= 1.5 (a w_beta row) and x0 - x1 == 0 (a control jump: a w_alpha row), x in
    # [-1, 1]^2: incompatible. Relaxing both with w_alpha = 1 < w_beta = 10, the cheapest point jumps
    # (x1 - x0 = 1.5, phi = 1.5); the continuity row held hard, x0 = x1 and phi = 10 * 1.5 = 15.
    lay = PenaltyLayout(["path", "jump"], [slice(0, 1), slice(1, 2)], np.array([1.5, -np.inf]),
                        np.array([np.inf, np.inf]), np.array([np.nan, 0.0]), np.array([False, True]), 1.0, 10.0)

    def full(x):
        f = np.zeros(len(x))
        g = np.column_stack([x[:, 1] - x[:, 0], x[:, 0] - x[:, 1]])
        return lay(f, g), f, g

    x0 = np.array([0.3, -0.2])
    res = local_search(full, x0, full(x0[None])[0][0], -np.ones(2), np.ones(2), 1000, layout=lay)
    assert "elastic mode" in res.message
    # (the best point seen may be a gradient-stencil point, a few steps of 6e-6 off the solution)
    assert abs(res.x[0] - res.x[1]) < 1e-4
    assert res.fun == pytest.approx(15.0, abs=1e-3)


def test_elastic_mode_has_one_slack_per_constraint_and_side():
    # constraint a: 3 elements with both bounds (two slacks); b: 2 equality elements (one slack); c: a
    # control jump (hard, no slack); d: 1 element, lower only. Weights: w_beta for a, b, d.
    lay = PenaltyLayout(["a", "b", "c", "d"], [slice(0, 3), slice(3, 5), slice(5, 6), slice(6, 7)],
                        np.array([0.0, 0.0, 0.0, -np.inf, -np.inf, -np.inf, 1.0]),
                        np.array([1.0, 1.0, 1.0, np.inf, np.inf, np.inf, np.inf]),
                        np.array([np.nan, np.nan, np.nan, 2.0, 2.0, 0.0, np.nan]),
                        np.array([False] * 5 + [True, False]), 5.0, 7.0)
    from mdo.optimize.local_search import _elastic_groups
    lo, hi, eq = np.array([0, 1, 2, 6]), np.array([0, 1, 2]), np.array([3, 4])
    (s_lo, s_hi, s_eq), m, w = _elastic_groups(lay, lo, hi, eq)
    assert m == 4  # a-lower, d-lower, a-upper, b
    assert s_lo.tolist() == [0, 0, 0, 1] and s_hi.tolist() == [2, 2, 2] and s_eq.tolist() == [3, 3]
    assert w.tolist() == [7.0] * 4


def test_elastic_mode_with_a_300_element_path_constraint():
    # min x0 s.t. x0 - a_i x1 >= 1 for 300 a_i in [-1, 1] (x0 >= 1 + |x1|) and x1^2 >= 4 in the box
    # x1 in [-1.5, 1.5]: no feasible point. phi = x0 + 10 (path violations) + 10 (4 - x1^2): the ring's
    # violation falls by 30 per unit of |x1| at the bound while x0 rises by 1, and undercutting the path
    # costs 10 per unit, so the minimum is x = (2.5, 1.5), phi = 2.5 + 10 * 1.75 = 20.
    a = np.linspace(-1.0, 1.0, 300)
    lay = PenaltyLayout(["path", "ring"], [slice(0, 300), slice(300, 301)], np.r_[np.ones(300), 4.0],
                        np.full(301, np.inf), np.full(301, np.nan), np.zeros(301, bool), 0.0, 10.0)

    def full(x):
        f = x[:, 0].copy()
        g = np.column_stack([x[:, :1] - a[None, :] * x[:, 1:2], x[:, 1:2] ** 2])
        return lay(f, g), f, g

    lo, hi = np.array([-5.0, -1.5]), np.array([5.0, 1.5])
    x0 = np.array([3.0, 0.2])
    res = local_search(full, x0, full(x0[None])[0][0], lo, hi, 2000, layout=lay)
    assert "elastic mode" in res.message
    assert res.x == pytest.approx([2.5, 1.5], abs=1e-4)
    assert res.fun == pytest.approx(20.0, abs=1e-3)
    assert res.nfev <= 2000


# --- the rows a solve hands to SLSQP: the near ones and one guard for the rest --------------------

def test_screen_keeps_the_sides_near_their_bounds_and_guards_the_rest():
    from mdo.optimize.local_search import _Screen
    # a: 3 elements in [0, 10] (a quarter of the range is 2.5); b: one-sided, g >= 0; c: an equality
    lay = PenaltyLayout(["a", "b", "c"], [slice(0, 3), slice(3, 4), slice(4, 5)],
                        np.array([0.0, 0.0, 0.0, 0.0, -np.inf]), np.array([10.0, 10.0, 10.0, np.inf, np.inf]),
                        np.array([np.nan, np.nan, np.nan, np.nan, 1.0]), np.zeros(5, bool), 0.0, 10.0)
    g0 = np.array([1.0, 5.0, 9.5, 100.0, 3.0])
    sc = _Screen(lay, g0, ~lay.is_equality)
    # lower sides: slacks 1, 5, 9.5 -> only element 0; b is one-sided and always kept
    assert sc.lo.tolist() == [0, 3]
    # upper sides: slacks 9, 5, 0.5 -> only element 2
    assert sc.hi.tolist() == [2]
    # the guard: the least of the left-out slacks over the range, 5/10 (element 1's lower side first)
    assert sc.n_guards == 1
    assert sc.guard(g0).tolist() == [0.5]
    dg = np.arange(10.0).reshape(2, 5)  # (D, m)
    assert sc.guard_jac(g0, dg) == pytest.approx(np.array([[0.1, 0.6]]))
    # moved: element 0's upper side (slack 1.5 of 10) is now the least and sets the guard
    g1 = np.array([8.5, 5.0, 9.5, 100.0, 3.0])
    assert sc.guard(g1).tolist() == [pytest.approx(0.15)]
    assert sc.guard_jac(g1, dg) == pytest.approx(np.array([[0.0, -0.5]]))
    # one-sided rows only: all kept, no guard
    one = PenaltyLayout(["b"], [slice(0, 2)], np.array([0.0, -np.inf]), np.array([np.inf, 1.0]),
                        np.full(2, np.nan), np.zeros(2, bool), 0.0, 10.0)
    none = _Screen(one, np.array([50.0, -50.0]), np.ones(2, bool))
    assert none.lo.tolist() == [0] and none.hi.tolist() == [1]
    assert none.n_guards == 0 and none.guard(g0).size == 0 and none.guard_jac(g0, dg).shape == (0, 2)


def test_a_side_left_out_of_the_subproblem_still_stops_the_search_at_its_bound():
    # min (x - 3)^2 + y^2 with 2 >= x >= -5 in [-10, 10]^2 from (-4, 1): the lower side (slack 1) goes to
    # SLSQP, the upper (slack 6, over a quarter of the range 7) only through the guard. The optimum is
    # on the left-out side, (2, 0); without the guard SLSQP would step past it to x = 3.
    lay = PenaltyLayout(["x"], [slice(0, 1)], np.array([-5.0]), np.array([2.0]), np.array([np.nan]),
                        np.zeros(1, bool), 0.0, 100.0)
    seen = []

    def full(x):
        f = (x[:, 0] - 3.0) ** 2 + x[:, 1] ** 2
        g = x[:, :1].copy()
        seen.append(g.max())
        return lay(f, g), f, g

    x0 = np.array([-4.0, 1.0])
    res = local_search(full, x0, full(x0[None])[0][0], -10 * np.ones(2), 10 * np.ones(2), 1000, layout=lay)
    assert res.x == pytest.approx([2.0, 0.0], abs=1e-5)
    assert res.fun == pytest.approx(1.0, abs=1e-5)
    # no trial point crossed the bound by more than a difference step
    assert max(seen) <= 2.0 + 1e-4


# --- the unconstrained search's rounds: scaled objective, shorter difference steps ----------------

def test_unconstrained_search_descends_a_badly_scaled_quadratic():
    # f = 1e6 * sum 10^(6 (i-1)/(D-1)) (x_i - 0.3)^2 on [0, 1]^10: minimum 0 at x = 0.3 (by construction).
    # Unscaled, SLSQP's first bounded subproblem fails on gradients of 1e12 ("Inequality constraints
    # incompatible") and the search ends where it started.
    d = 10
    w = 1e6 * 10.0 ** (6 * np.arange(d) / (d - 1))

    def f(x):
        return np.sum(w * (x - 0.3) ** 2, axis=1)

    x0 = np.linspace(0.05, 0.95, d)
    res = local_search(f, x0, f(x0[None])[0], np.zeros(d), np.ones(d), 5000)
    assert res.nfev <= 5000
    assert res.fun < 1e-6 * f(x0[None])[0] and res.fun < 1e-3
    assert np.allclose(res.x, 0.3, atol=1e-4)


def test_unconstrained_search_reaches_a_cone_tip_below_the_difference_step():
    # f = |x - c| (Euclidean) on [0, 1]^10: minimum 0 at c. A central difference of step 6e-6 is flat
    # near the tip, so a single SLSQP solve stops at 1.6e-5 from this start; the later rounds' shorter
    # steps go on.
    d = 10
    c = np.full(d, 0.4)

    def f(x):
        return np.linalg.norm(x - c, axis=1)

    x0 = np.linspace(0.1, 0.9, d)
    res = local_search(f, x0, f(x0[None])[0], np.zeros(d), np.ones(d), 5000)
    assert res.nfev <= 5000
    assert res.fun < 1e-6
