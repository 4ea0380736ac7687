"""AIDEA options and the presets.

`maddock2018` is the setting of Maddock & Minisci (n_pop 20, one population,
5 local restarts, bubble 0.1, contraction 0.25, global-restart distance 0.1, CR
gate 3, DE/best/1/bin, CR in [0.5, 0.99], F in [0.1, 1], unit-cube coordinates).
`reference` follows the public MATLAB MP-AIDEA code as its CEC scripts run it:
4 populations of NP = max(5, D), current-to-best/1 or rand/1 with probability
0.5, CR in [0.1, 0.99], F in [-1, 1], DE in raw coordinates, rho 0.2, adaptive
bubble and restarts (the basin-of-attraction test decides between a local and a
global restart), restart distances measured in the unit cube.
`mp-aidea` is the multi-population algorithm of Di Carlo, Vasile & Minisci
(Soft Computing 2020) as this project runs it: the reference's adaptive rules,
in the unit cube, with each archived minimum excluding its own estimated basin
at a global restart instead of one fixed radius, the paper's F range, and
populations of max(20, D) (NP = D alone gives 5-member populations on small
problems, measured worse on Rastrigin 5-D: 2 of 6 runs at the global minimum
against 6 of 6 with 20, both at 2e4 evaluations).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from mdo.errors import InputError

STRATEGIES = ("best/1/bin", "rand/1/bin", "current-to-best/1/bin")
SPACES = ("unit", "raw")
BUBBLES = ("aidea", "idea")
RESTART_RULES = ("count", "stall")
EXCLUSIONS = ("cluster", "basin")
LOCAL_SEARCHES = (True, False, "slsqp", "nelder-mead")
PERSIST = (False, "local", True)


@dataclass
class AIDEAOptions:
    """Every knob of the algorithm; `from_any` builds one from a preset plus overrides.

    Keys named by the issue: max_evals, n_pop, max_local_restarts, delta_local,
    rho, delta_global, dd_crf, strategy, cr_range, f_range, local_search.
    The rest carry the choices where the paper and the reference code differ.
    """

    max_evals: int = 100_000
    n_pop: int | None = 20  # None: max(n_pop_min, D), the reference's NP = D with a floor
    n_pop_min: int = 5
    n_populations: int = 1
    max_local_restarts: int | None = 5  # None: adaptive (basin-of-attraction test; needs >= 2 populations)
    delta_local: float | None = 0.1  # None: adaptive bubble (needs >= 2 populations)
    rho: float = 0.25
    delta_global: float = 0.1
    dd_crf: float = 3.0
    strategy: str = "best/1/bin"
    cr_range: tuple[float, float] = (0.5, 0.99)
    f_range: tuple[float, float] = (0.1, 1.0)
    local_search: Any = True  # True == "slsqp", "nelder-mead", or False
    # where the paper and the reference code differ, or hidden constants of the code
    space: str = "unit"
    alt_strategy: str = "rand/1/bin"
    prob_strategy: float = 1.0  # probability of `strategy` (else `alt_strategy`) per generation
    n_kernels: int | None = None  # n_k; None: D, so (D + 1)^2 kernels as in the code
    max_generations: int | None = None  # hidden per-DE-run cap; None: 10 * D
    fixed_cr: float | None = None  # both fixed_cr and fixed_f given: no adaptation
    fixed_f: float | None = None
    dd_relative: bool = False  # CR gate on |df| / max(|f_parent|, tiny) instead of |df|
    persist_kernels: Any = False  # False (code), "local" (keep across local restarts), True
    bubble: str = "aidea"  # "aidea": +-delta_local*Delta_j; "idea": half that
    restart_rule: str = "count"  # "count": global restart after max_local_restarts restarts;
    #                              "stall": after that many restarts in a row without a better minimum
    local_search_max_evals: int | None = None  # None: 300 * D
    local_search_ftol: float = 1e-6
    lhs_candidates: int = 5  # maximin LHS keeps the best of this many designs
    global_restart_max_batches: int = 100
    cluster_radius: float | None = None  # archive clustering band in unit coords; None: delta_global*sqrt(D)
    exclusion: str = "cluster"  # global restart: "cluster" (mean-shift centres, radius delta_global*sqrt(D))
    #                            or "basin" (each minimum excludes its estimated basin, capped by that radius)
    basin_same_tol: float = 1e-3  # two minima closer than this times sqrt(D) (unit cube) are one minimum
    basin_min_count: int = 4  # a basin is trusted by the restart test once this many runs ended in it
    force_jrand: bool = False
    distinct_indices: bool = False  # draw r1, r2, r3 distinct from i instead of the rotation
    extra: dict = field(default_factory=dict)

    @classmethod
    def from_any(cls, options: "AIDEAOptions | Mapping[str, Any] | None", preset: str = "maddock2018"):
        """Return options from a preset name and a dict (or dataclass) of overrides."""
        if preset not in PRESETS:
            raise InputError(f"unknown preset {preset!r}; expected one of {sorted(PRESETS)}", key="preset")
        base = dict(PRESETS[preset])
        if options is None:
            overrides: dict[str, Any] = {}
        elif isinstance(options, AIDEAOptions):
            return dataclasses.replace(options)
        elif isinstance(options, Mapping):
            overrides = dict(options)
        else:
            raise InputError(f"options must be a dict or AIDEAOptions, found {type(options).__name__}",
                             key="options")
        if "preset" in overrides:
            name = overrides.pop("preset")
            if name not in PRESETS:
                raise InputError(f"unknown preset {name!r}; expected one of {sorted(PRESETS)}", key="preset")
            base = dict(PRESETS[name])
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(overrides) - known)
        if unknown:
            raise InputError(f"unknown AIDEA option(s) {unknown}; known options are {sorted(known)}",
                             key=unknown[0])
        base.update(overrides)
        return cls(**base)

    def resolved(self, dim: int) -> "AIDEAOptions":
        """Fill the dimension-dependent defaults and check consistency; raises InputError."""
        o = dataclasses.replace(self)
        if o.n_pop is None:
            o.n_pop = max(int(o.n_pop_min), dim)
        if o.n_kernels is None:
            o.n_kernels = dim
        if o.max_generations is None:
            o.max_generations = 10 * dim
        if o.local_search_max_evals is None:
            o.local_search_max_evals = 300 * dim
        if o.cluster_radius is None:
            o.cluster_radius = o.delta_global * np.sqrt(dim)
        if o.local_search == "slsqp":
            o.local_search = True
        o.cr_range = tuple(float(v) for v in o.cr_range)
        o.f_range = tuple(float(v) for v in o.f_range)
        _check(o)
        return o


def _need(cond: bool, key: str, expected: str, found: Any) -> None:
    if not cond:
        raise InputError(f"expected {expected}, found {found!r}", key=key)


def _check(o: AIDEAOptions) -> None:
    _need(isinstance(o.n_pop_min, (int, np.integer)) and o.n_pop_min >= 5, "n_pop_min", "an integer >= 5",
          o.n_pop_min)
    _need(isinstance(o.n_pop, (int, np.integer)) and o.n_pop >= 5, "n_pop",
          "an integer >= 5 (the DE index rotation needs 5 members)", o.n_pop)
    _need(isinstance(o.max_evals, (int, np.integer)) and o.max_evals >= o.n_pop, "max_evals",
          f"an integer budget of at least one generation (n_pop = {o.n_pop})", o.max_evals)
    _need(o.max_local_restarts is None or (isinstance(o.max_local_restarts, (int, np.integer))
                                            and o.max_local_restarts >= 0),
          "max_local_restarts", "an integer >= 0 or None (adaptive)", o.max_local_restarts)
    _need(isinstance(o.n_populations, (int, np.integer)) and o.n_populations >= 1, "n_populations",
          "an integer >= 1", o.n_populations)
    _need(o.delta_local is None or 0 < o.delta_local <= 1, "delta_local",
          "a bubble size in (0, 1] (fraction of each range) or None (adaptive)", o.delta_local)
    for key in ("delta_local", "max_local_restarts"):
        _need(getattr(o, key) is not None or o.n_populations >= 2, key,
              "a value with one population (the adaptive rule compares populations: n_populations >= 2)",
              getattr(o, key))
    _need(0 < o.rho < 1, "rho", "a contraction ratio in (0, 1)", o.rho)
    _need(o.delta_global >= 0, "delta_global", "a distance >= 0", o.delta_global)
    _need(o.dd_crf >= 0, "dd_crf", "a threshold >= 0", o.dd_crf)
    _need(o.strategy in STRATEGIES, "strategy", f"one of {STRATEGIES}", o.strategy)
    _need(o.alt_strategy in STRATEGIES, "alt_strategy", f"one of {STRATEGIES}", o.alt_strategy)
    _need(0 <= o.prob_strategy <= 1, "prob_strategy", "a probability in [0, 1]", o.prob_strategy)
    for key, (lo, hi), outer in (("cr_range", o.cr_range, (0.0, 1.0)), ("f_range", o.f_range, (-1.0, 2.0))):
        _need(len((lo, hi)) == 2 and outer[0] <= lo < hi <= outer[1], key,
              f"(low, high) with {outer[0]} <= low < high <= {outer[1]}", (lo, hi))
    _need(o.space in SPACES, "space", f"one of {SPACES}", o.space)
    _need(o.bubble in BUBBLES, "bubble", f"one of {BUBBLES}", o.bubble)
    _need(o.restart_rule in RESTART_RULES, "restart_rule", f"one of {RESTART_RULES}", o.restart_rule)
    _need(o.persist_kernels in PERSIST, "persist_kernels", "False, 'local' or True", o.persist_kernels)
    _need(isinstance(o.n_kernels, (int, np.integer)) and o.n_kernels >= 1, "n_kernels", "an integer >= 1",
          o.n_kernels)
    _need(isinstance(o.max_generations, (int, np.integer)) and o.max_generations >= 1, "max_generations",
          "an integer >= 1", o.max_generations)
    _need((o.fixed_cr is None) == (o.fixed_f is None), "fixed_cr",
          "fixed_cr and fixed_f both given (no adaptation) or both None", (o.fixed_cr, o.fixed_f))
    if o.fixed_cr is not None:
        _need(0 <= o.fixed_cr <= 1, "fixed_cr", "a crossover probability in [0, 1]", o.fixed_cr)
    _need(isinstance(o.lhs_candidates, (int, np.integer)) and o.lhs_candidates >= 1, "lhs_candidates",
          "an integer >= 1", o.lhs_candidates)
    _need(o.global_restart_max_batches >= 1, "global_restart_max_batches", "an integer >= 1",
          o.global_restart_max_batches)
    _need(o.local_search_max_evals >= 1, "local_search_max_evals", "an integer >= 1", o.local_search_max_evals)
    _need(o.cluster_radius > 0, "cluster_radius", "a distance > 0", o.cluster_radius)
    _need(isinstance(o.local_search, bool) or (isinstance(o.local_search, str) and o.local_search in
                                               LOCAL_SEARCHES), "local_search",
          "True (== 'slsqp'), False or 'nelder-mead'", o.local_search)
    _need(o.exclusion in EXCLUSIONS, "exclusion", f"one of {EXCLUSIONS}", o.exclusion)
    _need(o.basin_same_tol > 0, "basin_same_tol", "a distance > 0", o.basin_same_tol)
    _need(isinstance(o.basin_min_count, (int, np.integer)) and o.basin_min_count >= 1, "basin_min_count",
          "an integer >= 1", o.basin_min_count)


MADDOCK2018: dict[str, Any] = dict(
    max_evals=100_000, n_pop=20, max_local_restarts=5, delta_local=0.1, rho=0.25, delta_global=0.1,
    dd_crf=3.0, strategy="best/1/bin", prob_strategy=1.0, cr_range=(0.5, 0.99), f_range=(0.1, 1.0),
    space="unit", bubble="aidea", local_search=True,
)
REFERENCE: dict[str, Any] = dict(
    max_evals=100_000, n_pop=None, n_populations=4, max_local_restarts=None, delta_local=None, rho=0.2,
    delta_global=0.1, dd_crf=3.0, strategy="current-to-best/1/bin", alt_strategy="rand/1/bin",
    prob_strategy=0.5, cr_range=(0.1, 0.99), f_range=(-1.0, 1.0), space="raw", bubble="aidea",
    local_search=True, exclusion="cluster",
)
MP_AIDEA: dict[str, Any] = dict(
    max_evals=100_000, n_pop=None, n_pop_min=20, n_populations=4, max_local_restarts=None, delta_local=None, rho=0.2,
    delta_global=0.1, dd_crf=3.0, strategy="current-to-best/1/bin", alt_strategy="rand/1/bin",
    prob_strategy=0.5, cr_range=(0.1, 0.99), f_range=(0.1, 1.0), space="unit", bubble="aidea",
    local_search=True, exclusion="basin",
)
PRESETS: dict[str, dict[str, Any]] = {"maddock2018": MADDOCK2018, "reference": REFERENCE, "mp-aidea": MP_AIDEA}
