"""Each AIDEA rule against hand-computed cases (spec sections 1.3-1.11)."""
import numpy as np
import pytest

from mdo.optimize import de
from mdo.optimize import parzen_adaptation as kern
from mdo.optimize.local_search import fd_gradient, fd_points, local_search
from mdo.optimize.sampling import bubble_box, global_restart_population, lhs, maximin_lhs


# --- kernels ------------------------------------------------------------------------------------

def test_initial_mesh_is_regular_over_the_paper_ranges():
    k = kern.initial_kernels(2, (0.5, 0.99), (0.1, 1.0))
    assert k.shape == (9, 4)
    assert sorted(set(k[:, 0])) == pytest.approx([0.5, 0.745, 0.99])
    assert sorted(set(k[:, 1])) == pytest.approx([0.1, 0.55, 1.0])
    assert np.all(k[:, 2:] == 0)
    # every (CR, F) pair once
    assert len({(a, b) for a, b in k[:, :2]}) == 9


def test_bandwidth_is_covariance_times_n_to_minus_quarter():
    centres = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    # covariance normalised by N: 0.25 I; N^(-1/4) = 4^(-1/4) = 1/sqrt(2)
    assert kern.bandwidth(centres) == pytest.approx(0.25 / np.sqrt(2) * np.eye(2))


def test_folding_into_unit_interval():
    out = kern.fold_unit(np.array([-0.2, 1.3, 0.4]), np.array([0.6, 0.8, 0.5]))
    assert out == pytest.approx([0.3, 0.9, 0.4])


def test_parzen_samples_have_the_mixture_moments():
    # centres well inside [0, 1] so folding almost never happens (> 4.7 sigma away)
    centres = np.array([[0.4, 0.4], [0.6, 0.4], [0.4, 0.6], [0.6, 0.6]])
    rng = np.random.default_rng(0)
    s, _ = kern.sample_parzen(centres, 40000, rng)
    # mixture variance = variance of the centres (0.01) + kernel variance (0.01 / sqrt(2))
    var = 0.01 + 0.01 / np.sqrt(2)
    assert s.mean(axis=0) == pytest.approx([0.5, 0.5], abs=0.003)
    assert s.var(axis=0) == pytest.approx([var, var], rel=0.03)
    assert abs(np.corrcoef(s.T)[0, 1]) < 0.02


def test_parzen_keeps_the_cr_f_correlation_of_the_centres():
    t = np.linspace(0.3, 0.7, 9)
    centres = np.column_stack([t, t])  # perfectly correlated, singular covariance
    s, _ = kern.sample_parzen(centres, 2000, np.random.default_rng(1))
    assert np.allclose(s[:, 0], s[:, 1])


def test_cr_f_samples_are_clipped_to_the_ranges():
    k = kern.initial_kernels(4, (0.5, 0.99), (0.1, 1.0))
    cr, f = kern.sample_cr_f(k, 5000, np.random.default_rng(2), (0.5, 0.99), (0.1, 1.0))
    assert cr.min() >= 0.5 and cr.max() <= 0.99 and f.min() >= 0.1 and f.max() <= 1.0


def _rows(dd, it):
    k = np.zeros((len(dd), 4))
    k[:, 0] = np.linspace(0.5, 0.9, len(dd))
    k[:, 1] = np.linspace(0.2, 0.8, len(dd))
    k[:, 2], k[:, 3] = dd, it
    return k


def test_sort_for_update_orders_by_dd_then_older_iteration():
    k = _rows([0.5, 0.0, 0.0, 2.0], [1, 4, 2, 0])
    s = kern.sort_for_update(k)
    assert s[:, 2].tolist() == [0.0, 0.0, 0.5, 2.0]
    assert s[:, 3].tolist() == [2, 4, 1, 0]


def test_dd_rule_replaces_first_weaker_row_and_gates_cr():
    k = kern.sort_for_update(_rows([0.0, 0.0, 0.5, 2.0], [0, 0, 1, 1]))
    before = k.copy()
    j = kern.update_kernel(k, cr=0.77, f=0.33, dd=1.0, generation=7, dd_crf=3.0)
    assert j == 0
    assert k[0, 1] == 0.33 and k[0, 2] == 1.0 and k[0, 3] == 7
    assert k[0, 0] == before[0, 0]  # 1.0 <= CRC = 3: CR is not replaced
    assert np.array_equal(k[1:], before[1:])
    # an improvement above the gate also replaces CR; the first row with stored dd < 5 is row 0 again
    j = kern.update_kernel(k, cr=0.66, f=0.44, dd=5.0, generation=8, dd_crf=3.0)
    assert j == 0 and k[0, 0] == 0.66 and k[0, 1] == 0.44 and k[0, 2] == 5.0


def test_dd_rule_gate_is_strict_and_ties_change_nothing():
    k = _rows([0.0, 0.0], [0, 0])
    kern.update_kernel(k, cr=0.9, f=0.5, dd=3.0, generation=1, dd_crf=3.0)
    assert k[0, 0] == 0.5  # dd == CRC: not greater, CR kept
    before = k.copy()
    assert kern.update_kernel(k, cr=0.9, f=0.5, dd=0.0, generation=2, dd_crf=3.0) == -1
    assert np.array_equal(k, before)
    # no row below: nothing to replace
    k2 = _rows([4.0, 6.0], [0, 0])
    assert kern.update_kernel(k2, cr=0.9, f=0.5, dd=3.5, generation=2, dd_crf=3.0) == -1


# --- DE operators ------------------------------------------------------------------------------

def test_rotation_indices_differ_from_each_other():
    for seed in range(50):
        r1, r2, r3 = de.rotation_indices(5, np.random.default_rng(seed))
        for r in (r1, r2, r3):
            assert sorted(r) == list(range(5))
        assert np.all(r1 != r2) and np.all(r1 != r3) and np.all(r2 != r3)


def test_best_1_mutation_and_strategies_by_hand():
    pop = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [0.5, 0.5]])
    best = np.array([0.5, 0.5])
    f = np.full(5, 0.5)
    r1, r2, r3 = np.array([1, 2, 3, 4, 0]), np.array([2, 3, 4, 0, 1]), np.array([3, 4, 0, 1, 2])
    v = de.mutate("best/1/bin", pop, best, f, r1, r2, r3)
    assert v[0] == pytest.approx([0.5 + 0.5 * (1 - 0), 0.5 + 0.5 * (0 - 1)])
    v = de.mutate("rand/1/bin", pop, best, f, r1, r2, r3)
    assert v[0] == pytest.approx(pop[3] + 0.5 * (pop[1] - pop[2]))
    v = de.mutate("current-to-best/1/bin", pop, best, f, r1, r2, r3)
    assert v[0] == pytest.approx(pop[0] + 0.5 * (best - pop[0]) + 0.5 * (pop[1] - pop[2]))


def test_crossover_has_no_forced_component():
    rng = np.random.default_rng(3)
    pop, donor = np.zeros((4, 3)), np.ones((4, 3))
    assert np.array_equal(de.crossover(pop, donor, np.zeros(4), rng), pop)  # CR = 0: the parent
    assert np.array_equal(de.crossover(pop, donor, np.ones(4), rng), donor)
    forced = de.crossover(pop, donor, np.zeros(4), rng, force_jrand=True)
    assert np.all(forced.sum(axis=1) == 1)


def test_midpoint_bounce_back():
    out = de.bounce_back(np.array([1.2, -0.4, 0.5]), np.array([0.8, 0.2, 0.3]), np.zeros(3), np.ones(3))
    assert out == pytest.approx([0.9, 0.1, 0.5])


def test_spread_and_contraction_against_the_largest_spread():
    pop = np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 3.0]])  # barycentre (1, 1): distances sqrt2, sqrt2, 2
    assert de.spread(pop) == pytest.approx(2.0)
    assert de.contracted([1.0, 2.0, 0.5], 0.25)  # 0.5 / 2 = 0.25 <= rho
    assert not de.contracted([1.0, 2.0, 0.51], 0.25)
    # the reference is the largest spread of the run, not the first: 0.9/4 contracts, 0.9/2 would not
    assert de.contracted([2.0, 4.0, 0.9], 0.25)


# --- sampling ----------------------------------------------------------------------------------

def test_lhs_has_one_point_per_stratum():
    x = lhs(8, np.array([0.0, -1.0]), np.array([1.0, 1.0]), np.random.default_rng(4))
    assert sorted(np.floor(x[:, 0] * 8).astype(int)) == list(range(8))
    assert sorted(np.floor((x[:, 1] + 1) / 2 * 8).astype(int)) == list(range(8))


def test_maximin_lhs_beats_a_typical_single_design():
    from scipy.spatial.distance import pdist

    lo, hi = np.zeros(3), np.ones(3)
    single = np.median([pdist(lhs(10, lo, hi, np.random.default_rng(s))).min() for s in range(200)])
    best5 = np.median([pdist(maximin_lhs(10, lo, hi, np.random.default_rng(s), 5)).min() for s in range(200)])
    assert best5 > single


def test_bubble_box_conventions_and_clipping():
    lo, hi = bubble_box(np.array([0.95, 0.5]), np.zeros(2), np.ones(2), 0.1)
    assert lo == pytest.approx([0.85, 0.4]) and hi == pytest.approx([1.0, 0.6])
    lo, hi = bubble_box(np.array([0.95, 0.5]), np.zeros(2), np.ones(2), 0.1, "idea")
    assert lo == pytest.approx([0.9, 0.45]) and hi == pytest.approx([1.0, 0.55])
    # raw coordinates: +-delta * range per coordinate
    lo, hi = bubble_box(np.array([5.0, 9.0]), np.array([0.0, -10.0]), np.array([10.0, 10.0]), 0.1)
    assert lo == pytest.approx([4.0, 7.0]) and hi == pytest.approx([6.0, 10.0])


def test_global_restart_rejects_points_near_cluster_centres():
    centres = np.array([[0.5, 0.5], [0.1, 0.9]])
    pop, rejected = global_restart_population(20, np.zeros(2), np.ones(2), centres, 0.3,
                                              np.random.default_rng(5))
    from scipy.spatial.distance import cdist

    assert pop.shape == (20, 2)
    assert cdist(pop, centres).min() >= 0.3
    # area within 0.3 of the centres is about 0.28 + 0.11 of the square: some must have been rejected
    assert rejected > 0


def test_global_restart_fills_with_plain_lhs_when_everything_is_excluded():
    pop, rejected = global_restart_population(10, np.zeros(2), np.ones(2), np.array([[0.5, 0.5]]), 10.0,
                                              np.random.default_rng(6), max_batches=3)
    assert pop.shape == (10, 2) and rejected == 30
    assert np.all((pop >= 0) & (pop <= 1))


# --- local search --------------------------------------------------------------------------------

def test_fd_gradient_central_and_at_the_bounds():
    def f(x):
        return np.sin(x[:, 0]) + x[:, 1] ** 3

    lo, hi = np.array([0.0, -1.0]), np.array([1.0, 2.0])
    for x in (np.array([0.3, 0.5]), np.array([1.0, -1.0]), np.array([0.0, 2.0])):
        pts, h, scheme = fd_points(x, lo, hi)
        assert np.all(pts >= lo) and np.all(pts <= hi)
        g = fd_gradient(f(x[None])[0], f(pts), h, scheme)
        assert g == pytest.approx([np.cos(x[0]), 3 * x[1] ** 2], rel=1e-7)


def test_local_search_counts_every_evaluation_and_respects_its_budget():
    calls = []

    def f(x):
        calls.append(len(x))
        return ((x - 0.3) ** 2).sum(axis=1)

    lo, hi = np.zeros(3), np.ones(3)
    x0 = np.array([0.9, 0.1, 0.5])
    res = local_search(f, x0, float(f(x0[None])[0]), lo, hi, max_evals=1000)
    calls.pop(0)
    assert res.nfev == sum(calls)
    # SLSQP stops once f changes by less than ftol = 1e-6 (MATLAB's default, as the spec says)
    assert res.fun < 1e-6 and res.fun == pytest.approx(f(res.x[None])[0], abs=0)
    calls.clear()
    res = local_search(f, x0, 0.81, lo, hi, max_evals=10)
    assert res.nfev == sum(calls) <= 10
