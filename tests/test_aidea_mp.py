"""MP-AIDEA: each multi-population rule against a hand-computed case, and the presets on multimodal functions."""
import numpy as np
import pytest
from scipy.spatial.distance import cdist

from mdo.errors import InputError
from mdo.optimize import AIDEAOptions, aidea
from mdo.optimize.aidea import _Run
from mdo.optimize.penalty import PenaltyLayout


def sphere(x):
    return np.sum((x - 0.3) ** 2, axis=1)


def schwefel(x):
    return 418.9828872724338 * x.shape[1] - np.sum(x * np.sin(np.sqrt(np.abs(x))), axis=1)


def ackley(x):
    d = x.shape[1]
    return (-20 * np.exp(-0.2 * np.sqrt((x ** 2).sum(axis=1) / d)) - np.exp(np.cos(2 * np.pi * x).sum(axis=1) / d)
            + 20 + np.e)


def make_run(dim=2, preset="mp-aidea", lower=None, upper=None, **opts):
    lo = np.zeros(dim) if lower is None else np.asarray(lower, dtype=float)
    hi = np.ones(dim) if upper is None else np.asarray(upper, dtype=float)
    o = AIDEAOptions.from_any(opts, preset).resolved(dim)
    return _Run(sphere, lo, hi, o, np.random.default_rng(0), True, None, None, None)


# --- basin of attraction -------------------------------------------------------------------------

def test_same_minimum_merges_radius_and_counts():
    r = make_run()
    r._add_basin(np.array([0.5, 0.5]), 2.0, np.array([0.6, 0.5]), 1.0)  # radius 0.1
    # LM within 1e-3 * sqrt(2) of the first, |df_LM| = 1e-6 <= |df_BM| = 0.5: the same minimum
    r._add_basin(np.array([0.6, 0.55]), 1.5, np.array([0.6005, 0.5]), 1.000001)  # own radius ~0.0502
    a, b = r.basins
    assert a.count == b.count == 2
    assert a.radius == b.radius == pytest.approx(np.hypot(0.0005, 0.05))
    # far away: a new minimum, nothing merged
    r._add_basin(np.array([0.1, 0.1]), 3.0, np.array([0.1, 0.2]), 0.5)
    assert r.basins[2].count == 1 and a.count == 2
    # same point but the LM values differ more than the BMs' values: a different minimum
    r._add_basin(np.array([0.6, 0.52]), 2.0, np.array([0.6, 0.5]), 1.9)
    assert r.basins[3].count == 1 and a.count == 2


def test_known_basin_needs_four_visits_inside_the_radius_and_no_better_value():
    r = make_run()
    lm = np.array([0.6, 0.5])
    for k in range(3):
        r._add_basin(np.array([0.6, 0.4 - 0.01 * k]), 2.0 + k, lm, 1.0)
    assert max(b.count for b in r.basins) == 3
    inside = np.array([0.6, 0.45])  # 0.05 from LM, radius 0.1
    assert not r._in_known_basin(inside, 1.5)  # three visits are not enough
    r._add_basin(np.array([0.6, 0.4]), 2.5, lm, 1.0)
    assert max(b.count for b in r.basins) == 4
    assert r._in_known_basin(inside, 1.5)
    assert not r._in_known_basin(inside, 0.9)  # better than the known minimum: something new
    assert not r._in_known_basin(np.array([0.6, 0.75]), 1.5)  # outside the radius


def test_a_basin_hit_skips_the_local_search_and_restarts_globally():
    r = make_run()
    p = r.pops[0]
    lm = np.array([0.3, 0.3])
    for _ in range(4):
        r._add_basin(np.array([0.3, 0.5]), 1.0, lm, 0.0)
    p.bx, p.bf = np.array([0.3, 0.35]), 0.0025
    p.pop, p.fpop = np.array([p.bx] * 5), np.full(5, 0.0025)
    p.n_ls_round = 2
    r._after_contraction(p)
    assert p.go_global and r.n_basin_hits == 1 and r.n_ls == 0 and r.minima_u == []
    # the first two local searches after a global round skip the test
    q = r.pops[1]
    q.bx, q.bf = np.array([0.3, 0.35]), 0.0025
    q.pop, q.fpop = np.array([q.bx] * 5), np.full(5, 0.0025)
    r._after_contraction(q)
    assert not q.go_global and r.n_ls == 1 and len(r.minima_u) == 1
    assert r.minima_f[0] == pytest.approx(0.0, abs=1e-10)  # the local search found the minimum (0.3, 0.3)


# --- adaptive bubble ---------------------------------------------------------------------------------

def test_bubble_set_initialisation_from_the_populations_best_points():
    r = make_run(dim=2)
    pts = np.array([[0.0, 0.0], [0.3, 0.4], [0.0, 1.0]])  # distances 0.5, 1, sqrt(0.09 + 0.36)
    r._init_bubbles(pts)
    assert r.bubble_set[:, 0] == pytest.approx(np.linspace(0.5, 1.0 + 0.1 * np.sqrt(2), 3))
    assert np.all(r.bubble_set[:, 1] == 0)


def test_bubble_adaptation_keeps_radii_that_moved_populations_further():
    r = make_run(dim=2)
    r.bubble_set = np.array([[0.1, 0.0], [0.2, 0.05], [0.3, 0.5]])
    a, b = r.pops[0], r.pops[1]
    a.bubble, a.own_minima = 0.25, [np.array([0.0, 0.0]), np.array([0.3, 0.4])]  # moved 0.5
    b.bubble, b.own_minima = 0.15, [np.array([0.0, 0.0]), np.array([0.0, 0.03])]  # moved 0.03
    r._adapt_bubbles([a, b])
    # a: the first row (by score) with score < 0.5 is [0.1, 0] -> [0.25, 0.5];
    # b: rows by score are now [0.2, 0.05], [0.3, 0.5], [0.25, 0.5]: none below 0.03, nothing changes
    got = sorted(map(tuple, r.bubble_set))
    assert got == sorted([(0.25, 0.5), (0.2, 0.05), (0.3, 0.5)])


def test_bubble_draws_stay_inside_the_unit_cube_diagonal():
    r = make_run(dim=3)
    r.bubble_set = np.column_stack([np.linspace(0.5, 1.7, 4), np.zeros(4)])
    draws = np.array([r._draw_bubble() for _ in range(2000)])
    assert draws.min() > 0 and draws.max() <= np.sqrt(3)
    assert abs(np.median(draws) - 1.1) < 0.2


def test_local_restart_box_is_radius_over_sqrt_d_per_unit_coordinate_in_raw_space():
    # raw coordinates with unequal ranges: the box is +- r/sqrt(D) * range_j around the centre
    r = make_run(dim=2, preset="reference", lower=[0.0, -100.0], upper=[10.0, 100.0])
    p = r.pops[0]
    r.minima_u, r.minima_f = [np.array([0.5, 0.5])], [0.0]
    r.bubble_set = np.array([[0.2, 0.0], [0.2, 0.0], [0.2, 0.0]])  # every draw is 0.2 (zero bandwidth)
    pop = r._local_restart(p)
    half = 0.2 / np.sqrt(2) * np.array([10.0, 200.0])
    centre = np.array([5.0, 0.0])
    assert p.bubble == pytest.approx(0.2)
    assert np.all(np.abs(pop - centre) <= half + 1e-12)
    assert np.all(np.ptp(pop, axis=0) > 0.5 * half)  # it fills the box, not a smaller one


# --- global restart ---------------------------------------------------------------------------------

def test_basin_exclusion_radii_are_the_basins_clipped():
    r = make_run(dim=4)  # mp-aidea: exclusion 'basin', delta_global 0.1 -> cap 0.2
    for lm, rad in (([0.1] * 4, 0.05), ([0.9] * 4, 0.5), ([0.5] * 4, 0.0)):
        r._add_basin(np.array(lm) + rad / 2, 1.0, np.array(lm), 0.0)
    centres, radii = r._exclusion()
    assert radii == pytest.approx([0.05, 0.2, 1e-3 * 2])
    pop = r._global_restart(r.pops[0])
    assert cdist(pop, centres).min(axis=1).min() >= 0 and np.all(cdist(pop, centres) >= radii)


def test_global_restart_distances_are_in_the_unit_cube_whatever_the_space():
    # raw space, ranges 1 and 1000: the exclusion radius 0.1*sqrt(2) applies to unit coordinates
    r = make_run(dim=2, preset="reference", lower=[0.0, 0.0], upper=[1.0, 1000.0], delta_global=0.3)
    r.minima_u, r.minima_f = [np.array([0.5, 0.5])], [0.0]
    pop = r._global_restart(r.pops[0])
    unit = (pop - r.lower) / (r.upper - r.lower)
    assert np.linalg.norm(unit - 0.5, axis=1).min() >= 0.3 * np.sqrt(2)
    assert pop[:, 1].max() > 1.0  # the population is in raw coordinates


def test_populations_wait_for_each_other_through_a_global_round():
    seen = []
    res = aidea(schwefel, [-500] * 3, [500] * 3, preset="mp-aidea", options={"max_evals": 30000}, seed=7,
                callback=lambda info: seen.append((info["population"], info["iglob"])))
    # the case needs two whole rounds of the 4 populations; how many rounds a run makes is the seed's luck
    # (0 to 15 global restarts over seeds 0-11 at this budget), so the seed is one that makes them
    assert res.n_global_restarts >= 8
    # once any population runs after its k-th global restart, no population runs before its k-th again
    levels = [k for _, k in seen]
    assert levels == sorted(levels) and max(levels) >= 2
    # and every population takes part in every round
    for k in range(max(levels)):
        assert {p for p, lv in seen if lv == k} == {0, 1, 2, 3}


# --- options, presets, budgets, determinism ---------------------------------------------------------

def test_presets_resolve_to_several_populations():
    ref = AIDEAOptions.from_any(None, "reference").resolved(12)
    mp = AIDEAOptions.from_any(None, "mp-aidea").resolved(12)
    md = AIDEAOptions.from_any(None, "maddock2018").resolved(12)
    assert ref.n_populations == mp.n_populations == 4 and md.n_populations == 1
    assert ref.n_pop == 12 and mp.n_pop == 20 and md.n_pop == 20
    assert AIDEAOptions.from_any(None, "mp-aidea").resolved(30).n_pop == 30
    assert ref.delta_local is None and ref.max_local_restarts is None and md.delta_local == 0.1


@pytest.mark.parametrize("key", ["delta_local", "max_local_restarts"])
def test_adaptive_rules_need_two_populations(key):
    with pytest.raises(InputError) as err:
        aidea(sphere, [0, 0], [1, 1], options={key: None, "n_populations": 1})
    assert err.value.key == key


@pytest.mark.parametrize("budget", [20, 21, 99, 433, 2001])
@pytest.mark.parametrize("preset,extra", [("mp-aidea", {}), ("reference", {}),
                                          ("mp-aidea", {"local_search": "nelder-mead"}),
                                          ("maddock2018", {"n_populations": 3})])
def test_budget_is_never_exceeded_with_several_populations(budget, preset, extra):
    calls = []

    def f(x):
        calls.append(len(x))
        return schwefel(x * 100)

    r = aidea(f, [-5] * 3, [5] * 3, preset=preset, options={"max_evals": budget, **extra}, seed=1)
    assert sum(calls) == r.nfev <= budget


def test_budget_is_never_exceeded_with_constraints():
    lay = PenaltyLayout(["c"], [slice(0, 1)], np.array([-np.inf]), np.array([0.0]), np.array([np.nan]),
                        np.array([False]), 0.0, 100.0)
    for budget in (37, 555, 1500):
        calls = []

        def f(x):
            calls.append(len(x))
            return ackley(x), (1.0 - x[:, :1])  # x0 >= 1

        r = aidea(f, [-5] * 2, [5] * 2, preset="mp-aidea", constraints=lay, options={"max_evals": budget}, seed=2)
        assert sum(calls) == r.nfev <= budget


@pytest.mark.parametrize("preset", ["mp-aidea", "reference"])
def test_same_seed_same_bits_with_several_populations(preset):
    a = aidea(schwefel, [-500] * 3, [500] * 3, preset=preset, options={"max_evals": 6000}, seed=8)
    b = aidea(schwefel, [-500] * 3, [500] * 3, preset=preset, options={"max_evals": 6000}, seed=8)
    c = aidea(schwefel, [-500] * 3, [500] * 3, preset=preset, options={"max_evals": 6000}, seed=9)
    assert np.array_equal(a.x, b.x) and a.fun == b.fun and a.bubbles == b.bubbles
    assert np.array_equal(np.vstack(a.archive.x), np.vstack(b.archive.x))
    assert [h["best"] for h in a.history] != [h["best"] for h in c.history]


def test_initial_points_are_members_of_the_first_population():
    x0 = np.array([[0.3, 0.3], [0.1, 0.9]])
    seen = []

    def f(x):
        seen.append(x.copy())
        return sphere(x)

    r = aidea(f, [0, 0], [1, 1], preset="mp-aidea", options={"max_evals": 300}, seed=0, x0=x0)
    assert np.allclose(seen[0][:2], x0) and r.fun == 0.0
    with pytest.raises(InputError) as err:
        aidea(sphere, [0, 0], [1, 1], x0=[[0.5, 1.5]])
    assert err.value.key == "x0"


# --- the algorithm on multimodal functions ------------------------------------------------------

def test_mp_aidea_finds_the_schwefel_minimum_where_one_population_often_does_not():
    lo, hi = [-500] * 5, [500] * 5
    # measured over seeds 0-11 at this budget: mp-aidea 12/12, maddock2018 4/12
    mp = [aidea(schwefel, lo, hi, preset="mp-aidea", options={"max_evals": 15000}, seed=s).fun for s in range(6)]
    md = [aidea(schwefel, lo, hi, preset="maddock2018", options={"max_evals": 15000}, seed=s).fun for s in range(6)]
    assert sum(f < 1e-3 for f in mp) >= 5
    assert sum(f < 1e-3 for f in mp) > sum(f < 1e-3 for f in md)


def test_mp_aidea_on_ackley_10d():
    lo, hi = [-32] * 10, [32] * 10
    runs = [aidea(ackley, lo, hi, preset="mp-aidea", options={"max_evals": 20000}, seed=s) for s in range(6)]
    assert all(r.fun < 1e-3 for r in runs)
    assert all(r.n_local_searches >= 4 for r in runs)
