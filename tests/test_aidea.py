"""AIDEA as a whole: determinism, budget, global minima, archive, bad input, failing objectives."""
import numpy as np
import pytest

from mdo.errors import InputError
from mdo.optimize import AIDEAOptions, aidea

BRANIN_FSTAR = 0.397887357729738  # Dixon & Szego; three global minima


def rastrigin(x):
    return 10 * x.shape[1] + np.sum(x ** 2 - 10 * np.cos(2 * np.pi * x), axis=1)


def rastrigin_point(x):
    return 10 * x.size + sum(xi ** 2 - 10 * np.cos(2 * np.pi * xi) for xi in x)


def branin(x):
    a, b = x[:, 0], x[:, 1]
    return (b - 5.1 / (4 * np.pi ** 2) * a ** 2 + 5 / np.pi * a - 6) ** 2 + 10 * (1 - 1 / (8 * np.pi)) * np.cos(a) + 10


R_LO, R_HI = [-5.12, -5.12], [5.12, 5.12]
B_LO, B_HI = [-5.0, 0.0], [10.0, 15.0]


def test_same_seed_same_run_and_another_seed_another_run():
    a = aidea(rastrigin, R_LO, R_HI, options={"max_evals": 1500}, seed=11)
    b = aidea(rastrigin, R_LO, R_HI, options={"max_evals": 1500}, seed=11)
    c = aidea(rastrigin, R_LO, R_HI, options={"max_evals": 1500}, seed=12)
    assert np.array_equal(a.x, b.x) and a.fun == b.fun and a.nfev == b.nfev
    assert [h["best"] for h in a.history] == [h["best"] for h in b.history]
    assert np.array_equal(np.vstack(a.archive.x), np.vstack(b.archive.x))
    assert [h["best"] for h in a.history] != [h["best"] for h in c.history]


def test_batch_and_point_by_point_give_identical_runs():
    a = aidea(rastrigin, R_LO, R_HI, options={"max_evals": 1200}, seed=5, batch=True)
    b = aidea(rastrigin_point, R_LO, R_HI, options={"max_evals": 1200}, seed=5, batch=False)
    assert np.array_equal(a.x, b.x) and a.fun == b.fun and a.nfev == b.nfev
    assert [h["best"] for h in a.history] == [h["best"] for h in b.history]


@pytest.mark.parametrize("budget", [20, 21, 59, 137, 500, 1003])
@pytest.mark.parametrize("preset", ["maddock2018", "reference", "mp-aidea"])
def test_budget_is_never_exceeded(budget, preset):
    calls = []

    def f(x):
        calls.append(len(x))
        return rastrigin(x)

    r = aidea(f, R_LO, R_HI, options={"max_evals": budget, "n_pop": 20}, seed=1, preset=preset)
    assert sum(calls) == r.nfev <= budget


def test_budget_counts_the_local_search_in_10d():
    calls = []

    def f(x):
        calls.append(len(x))
        return np.sum((x - 0.1) ** 2, axis=1)

    r = aidea(f, [-1] * 10, [1] * 10, options={"max_evals": 3000}, seed=2)
    assert r.n_local_searches >= 1
    assert sum(calls) == r.nfev <= 3000
    assert r.fun < 1e-6


def _success_rate(fun, lo, hi, fstar, budget):
    wins = 0
    for seed in range(40):
        r = aidea(fun, lo, hi, options={"max_evals": budget}, seed=seed)
        wins += r.fun - fstar < 1e-5
    return wins / 40


def test_rastrigin_2d_global_minimum_in_95_percent_of_40_runs():
    assert _success_rate(rastrigin, R_LO, R_HI, 0.0, 2000) >= 0.95


def test_branin_global_minimum_in_95_percent_of_40_runs():
    assert _success_rate(branin, B_LO, B_HI, BRANIN_FSTAR, 2000) >= 0.95


@pytest.mark.slow
def test_rastrigin_and_branin_with_the_reference_preset_and_a_larger_budget():
    for fun, lo, hi, fs in ((rastrigin, R_LO, R_HI, 0.0), (branin, B_LO, B_HI, BRANIN_FSTAR)):
        wins = sum(aidea(fun, lo, hi, options={"max_evals": 5000}, seed=s, preset="reference").fun - fs < 1e-5
                   for s in range(40))
        assert wins >= 38


def test_result_archive_clusters_and_history():
    r = aidea(branin, B_LO, B_HI, options={"max_evals": 2000}, seed=3)
    kinds = r.archive.kind
    assert kinds.count("generation") == len(r.history)
    assert kinds.count("restart") == r.n_local_searches == len(r.local_minima)
    assert kinds.count("final") == 20 and kinds[-20:] == ["final"] * 20
    # clusters ranked by their best member; the first holds the overall best
    funs = [c.fun for c in r.clusters]
    assert funs == sorted(funs) and [c.rank for c in r.clusters] == list(range(1, len(funs) + 1))
    assert r.clusters[0].fun == r.fun
    assert sum(c.size for c in r.clusters) == len(r.archive)
    # Branin's three global minima are far apart in the unit cube: found more than one basin
    assert len(r.clusters) >= 2
    h = r.history_array
    assert np.all(np.diff(h("best_ever")) <= 0)
    assert np.all((h("cr_mean") >= 0.5) & (h("cr_mean") <= 0.99))
    assert np.all((h("f_mean") >= 0.1) & (h("f_mean") <= 1.0))
    assert np.all(h("spread_ratio") <= 1.0)
    # one global cycle = 1 + max_local_restarts DE runs
    assert 0 <= r.n_local_restarts - 5 * r.n_global_restarts <= 5


def test_contraction_ends_each_de_run():
    r = aidea(branin, B_LO, B_HI, options={"max_evals": 2000}, seed=4)
    by_run = {}
    for h in r.history:
        by_run.setdefault(h["run"], []).append(h)
    for hs in list(by_run.values())[:-1]:  # the last run may be cut by the budget
        last = hs[-1]
        assert last["spread_ratio"] <= 0.25 or last["run_generation"] == 20  # cap 10*D
        assert all(h["spread_ratio"] > 0.25 for h in hs[:-1])


def test_fixed_cr_f_and_the_generation_cap_options():
    r = aidea(branin, B_LO, B_HI, options={"max_evals": 600, "fixed_cr": 0.9, "fixed_f": 0.5,
                                           "max_generations": 3}, seed=0)
    assert all(h["cr_mean"] == pytest.approx(0.9) and h["cr_std"] < 1e-12 and h["f_mean"] == 0.5 for h in r.history)
    assert max(h["run_generation"] for h in r.history) <= 3


def test_options_dataclass_accepts_the_same_keys():
    o = AIDEAOptions.from_any({"max_evals": 800, "rho": 0.3})
    a = aidea(branin, B_LO, B_HI, options=o, seed=1)
    b = aidea(branin, B_LO, B_HI, options={"max_evals": 800, "rho": 0.3}, seed=1)
    assert a.fun == b.fun and a.nfev == b.nfev == 800


def test_failing_points_are_infeasible_and_counted():
    def f(x):
        if x[0] > 3.0:
            raise RuntimeError("model failure")
        if x[1] > 3.0:
            return float("nan")
        return rastrigin_point(x)

    r = aidea(f, R_LO, R_HI, options={"max_evals": 1500}, seed=0, batch=False)
    assert r.nfev == 1500 and r.n_failed > 0
    assert np.isfinite(r.fun) and r.x[0] <= 3.0 and r.x[1] <= 3.0


def test_a_failing_batch_is_retried_point_by_point():
    def f(x):
        if np.any(x[:, 0] > 3.0):
            raise RuntimeError("one bad member")
        return rastrigin(x)

    def g(x):
        return rastrigin_point(x) if x[0] <= 3.0 else np.inf

    a = aidea(f, R_LO, R_HI, options={"max_evals": 800}, seed=7)
    b = aidea(g, R_LO, R_HI, options={"max_evals": 800}, seed=7, batch=False)
    assert a.fun == b.fun and np.array_equal(a.x, b.x) and a.n_failed == b.n_failed > 0


BAD = [
    (dict(lower=[0, 1], upper=[1, 1]), "lower"),
    (dict(lower=[0, 2], upper=[1, 1]), "lower"),
    (dict(lower=[0, -np.inf], upper=[1, 1]), "lower"),
    (dict(lower=[0, 0], upper=[1, np.nan]), "upper"),
    (dict(options={"n_pop": 4}), "n_pop"),
    (dict(options={"max_evals": 19}), "max_evals"),
    (dict(options={"fixed_cr": 0.5}), "fixed_cr"),
    (dict(options={"cr_range": (0.9, 0.5)}), "cr_range"),
    (dict(options={"strategy": "best/2/exp"}), "strategy"),
    (dict(options={"rho": 1.5}), "rho"),
    (dict(options={"no_such_option": 1}), "no_such_option"),
    (dict(preset="no_such_preset"), "preset"),
    (dict(options={"n_populations": 0}), "n_populations"),
    (dict(options={"n_pop": None, "n_pop_min": 3}), "n_pop_min"),
    (dict(options={"local_search": "bfgs"}), "local_search"),
    (dict(options={"exclusion": "sphere"}), "exclusion"),
    (dict(options={"delta_local": None}), "delta_local"),
    (dict(preset="mp-aidea", options={"basin_min_count": 0}), "basin_min_count"),
]


@pytest.mark.parametrize("kwargs,key", BAD)
def test_bad_input_raises_before_any_evaluation(kwargs, key):
    calls = []

    def f(x):
        calls.append(1)
        return rastrigin(x)

    args = dict(lower=[-1, -1], upper=[1, 1])
    args.update(kwargs)
    lower, upper = args.pop("lower"), args.pop("upper")
    with pytest.raises(ValueError) as err:
        aidea(f, lower, upper, seed=0, **args)
    assert isinstance(err.value, InputError) and err.value.key == key
    assert calls == []


@pytest.mark.parametrize("variant", [
    {"restart_rule": "stall"}, {"persist_kernels": "local"}, {"persist_kernels": True}, {"bubble": "idea"},
    {"dd_relative": True, "dd_crf": 0.01}, {"space": "raw"}, {"strategy": "rand/1/bin"},
    {"strategy": "current-to-best/1/bin", "prob_strategy": 0.5}, {"distinct_indices": True},
    {"force_jrand": True}, {"local_search": False}, {"n_kernels": 4},
])
def test_every_variant_runs_within_budget_and_changes_the_run(variant):
    base = aidea(branin, B_LO, B_HI, options={"max_evals": 1500}, seed=9)
    r = aidea(branin, B_LO, B_HI, options={"max_evals": 1500, **variant}, seed=9)
    assert r.nfev == 1500 and np.isfinite(r.fun)
    assert [h["best"] for h in r.history] != [h["best"] for h in base.history]
    if variant.get("local_search") is False:
        # the best before each restart is archived all the same, as the contracted population's best
        assert r.n_local_searches == 0 and r.archive.kind.count("restart") == len(r.local_minima) > 0
