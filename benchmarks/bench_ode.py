"""Cost of one SpaceplaneODE evaluation, in microseconds, at num_nodes = 1, 20, 120, 1000.

Measured four ways for each propulsion mode:
- run_model:  `Problem.run_model()` on the ODE group (framework overhead included);
- compute:    the components' `compute` methods called directly in execution order, with plain
              dicts keyed by the promoted names (what a batched propagator can do);
- partials:   the components' `compute_partials` called directly the same way;
- linearize:  `model.run_linearize()` (OpenMDAO assembling the partials).
The direct path is checked against run_model before it is timed, and at one node each
component's float-arithmetic path against its numpy path.

Then each component's own `compute` (and `compute_partials`) at num_nodes = 1, 20, 200: where the
direct path's time goes.

Last, the propagators' right-hand side (`FastODE.kernel`: states and controls in, state rates out)
with the point-kernel components compiled into fused loops (numba) and without (the generic
kernel, every component's compute), checked against each other first.

Prints a table, then as the last line one JSON object. Keys without a mode name are the
air-breathing mode (the SpaceplaneODE default), e.g. "ode_compute_us_n20"; the rocket mode's
keys carry "rocket", e.g. "ode_rocket_compute_us_n20". The per-component compute times carry the
component's name, e.g. "ode_compute_us_n20_gravity", "ode_rocket_compute_us_n1_eom". The kernels:
"ode_kernel_fused_us_n20", "ode_kernel_generic_us_n20", "ode_kernel_speedup_n20" (and rocket).
"""
from __future__ import annotations

import json
import time

import numpy as np

import openmdao.api as om

from mdo.blas_threads import limit_blas_threads
from mdo.workdir import use_temporary_workdir

use_temporary_workdir()  # OpenMDAO's <problem>_out folders out of the working tree
limit_blas_threads()  # one BLAS thread, as the platform's own runs have (mdo.blas_threads)

from disciplines.ode import PAPER_CONTROLS, PAPER_INITIAL_STATE, SpaceplaneODE
from mdo.fmu import FMUComponent

NODES = (1, 20, 120, 1000)
BREAKDOWN_NODES = (1, 20, 200)
MODES = ("airbreathing", "rocket")
MIN_BATCH_S = 0.05
REPEATS = 5


def best_time_us(fn) -> float:
    """Best of REPEATS batches (each at least MIN_BATCH_S long) of the time per call, in us."""
    fn()
    n = 1
    while True:
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        dt = time.perf_counter() - t0
        if dt >= MIN_BATCH_S:
            break
        n *= 4
    best = dt / n
    for _ in range(REPEATS - 1):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return best * 1e6


def build(mode: str, nn: int, rng: np.random.Generator) -> om.Problem:
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("ode", SpaceplaneODE(num_nodes=nn, mode=mode), promotes=["*"])
    prob.setup()
    # the paper's initial state and controls, spread a little so the nodes differ
    base = {**PAPER_INITIAL_STATE, **PAPER_CONTROLS}
    spread = {"r": 2e4, "v": 300.0, "gamma": 0.05, "m": 5e4, "alpha": 0.05, "lat": 0.05, "lon": 0.1}
    for name, val in base.items():
        prob.set_val(name, val + spread.get(name, 0.0) * rng.uniform(0.0, 1.0, nn))
    prob.run_model()
    return prob


def direct_evaluator(prob: om.Problem):
    """Closures calling each component's compute / compute_partials in execution order on plain dicts."""
    ode = prob.model.ode
    comps = []
    for comp in ode.system_iter(recurse=False, typ=om.ExplicitComponent):
        names = [abs_name.rsplit(".", 1)[-1] for abs_name, _ in comp.list_inputs(out_stream=None)]
        comps.append((comp, names))
    values = {}
    for comp, names in comps:
        for name in names:
            values[name] = np.array(prob.get_val(name))

    def compute():
        for comp, names in comps:
            outputs = {}
            comp.compute({n: values[n] for n in names}, outputs)
            values.update(outputs)
        return values

    def partials():
        jac = {}
        for comp, names in comps:
            comp.compute_partials({n: values[n] for n in names}, jac)
        return jac

    def per_component():
        """compute and compute_partials time of each component, us."""
        compute()
        rows = []
        for comp, names in comps:
            ins = {n: values[n] for n in names}
            rows.append((comp.name, best_time_us(lambda: comp.compute(ins, {})),
                         best_time_us(lambda: comp.compute_partials(ins, {}))))
        return rows

    compute.per_component = per_component
    return compute, partials


def check_one_node_path(prob: om.Problem) -> None:
    """At one node the components compute in float arithmetic; complex inputs (zero imaginary
    part) take their numpy path instead: the two must agree to round-off."""
    values = direct_evaluator(prob)[0]()
    for comp in prob.model.ode.system_iter(recurse=False, typ=om.ExplicitComponent):
        if isinstance(comp, FMUComponent):
            continue
        names = [abs_name.rsplit(".", 1)[-1] for abs_name, _ in comp.list_inputs(out_stream=None)]
        floats, arrays = {}, {}
        comp.compute({n: values[n] for n in names}, floats)
        comp.compute({n: values[n].astype(complex) for n in names}, arrays)
        for name, val in floats.items():
            np.testing.assert_allclose(val, arrays[name].real, rtol=1e-13, atol=1e-300,
                                       err_msg=f"{comp.name}.{name}: one-node float path vs array path")


def measure_breakdown(mode: str, nn: int, rng: np.random.Generator) -> list:
    """(mode, nn, component, compute us, compute_partials us) of each component."""
    prob = build(mode, nn, rng)
    if nn == 1:
        check_one_node_path(prob)
    compute, _ = direct_evaluator(prob)
    return [(mode, nn) + row for row in compute.per_component()]


def measure(mode: str, nn: int, rng: np.random.Generator) -> dict:
    prob = build(mode, nn, rng)
    compute, partials = direct_evaluator(prob)
    direct = compute()
    for name in ("r_dot", "v_dot", "gamma_dot", "chi_dot", "m_dot"):
        np.testing.assert_allclose(direct[name], prob.get_val(name), rtol=1e-14, atol=1e-300)
    return {
        "run_model": best_time_us(prob.run_model),
        "compute": best_time_us(compute),
        "partials": best_time_us(partials),
        "linearize": best_time_us(prob.model.run_linearize),
    }


def measure_kernels(mode: str, nn: int, rng: np.random.Generator) -> dict:
    from mdo.propagation.fast_ode import FastODE
    from disciplines.ode import CONTROLS, STATES
    ev = FastODE(SpaceplaneODE, {"mode": mode}, nn)
    rates = [f"{s}_dot" for s in STATES]
    controls = [c for c in CONTROLS if c != "bank"]
    x = np.array([np.full(nn, PAPER_INITIAL_STATE[s]) for s in STATES]) * (1 + 1e-3 * rng.uniform(-1, 1, (7, nn)))
    # controls up to 1 % below the paper's: above them the full throttle would leave the engine's domain
    u = np.array([np.full(nn, PAPER_CONTROLS[c]) for c in controls]) * (1 - 1e-2 * rng.uniform(0, 1, (2, nn)))
    kernels = {"fused": ev.kernel(list(STATES), controls, rates),
               "generic": ev.kernel(list(STATES), controls, rates, fused=False)}
    if not hasattr(kernels["fused"], "fused_runs"):
        raise SystemExit("numba is not available (or MDO_JIT=0): no fused kernel to measure")
    outs = {k: f(x, u, None, np.empty((7, nn))).copy() for k, f in kernels.items()}
    # the same formulas; libm and numpy's vector exp/sin differ in the last bit, which the
    # cancellation in gamma_dot (terms ~1e-2, sum ~1e-4) lifts to ~1e-14 relative
    np.testing.assert_allclose(outs["fused"], outs["generic"], rtol=1e-12, atol=1e-300)
    buf = np.empty((7, nn))
    return {k: best_time_us(lambda f=f: f(x, u, None, buf)) for k, f in kernels.items()}


def main() -> None:
    rng = np.random.default_rng(12345)
    figures = {}
    breakdown = []
    print(f"{'mode':13s} {'nodes':>6s} {'run_model':>11s} {'compute':>11s} {'partials':>11s} {'linearize':>11s}"
          "   [us per call]")
    for mode in MODES:
        for nn in NODES:
            res = measure(mode, nn, rng)
            print(f"{mode:13s} {nn:6d} {res['run_model']:11.1f} {res['compute']:11.1f} {res['partials']:11.1f} "
                  f"{res['linearize']:11.1f}")
            prefix = "ode" if mode == "airbreathing" else f"ode_{mode}"
            for kind, val in res.items():
                figures[f"{prefix}_{kind}_us_n{nn}"] = round(val, 2)
    for mode in MODES:
        for nn in BREAKDOWN_NODES:
            breakdown.extend(measure_breakdown(mode, nn, rng))
    print(f"\nper component {'mode':>13s} {'nodes':>6s} {'compute':>9s} {'partials':>9s}   [us per call]")
    for mode, nn, name, t_c, t_p in breakdown:
        print(f"{name:>13s} {mode:>13s} {nn:6d} {t_c:9.1f} {t_p:9.1f}")
        prefix = "ode" if mode == "airbreathing" else f"ode_{mode}"
        figures[f"{prefix}_compute_us_n{nn}_{name}"] = round(t_c, 2)
    print(f"\nright-hand side kernel {'mode':>13s} {'nodes':>6s} {'fused':>9s} {'generic':>9s} {'ratio':>7s}"
          "   [us per call]")
    for mode in MODES:
        prefix = "ode" if mode == "airbreathing" else f"ode_{mode}"
        for nn in NODES:
            k = measure_kernels(mode, nn, rng)
            ratio = k["generic"] / k["fused"]
            print(f"{'':>22s} {mode:>13s} {nn:6d} {k['fused']:9.1f} {k['generic']:9.1f} {ratio:7.1f}")
            figures[f"{prefix}_kernel_fused_us_n{nn}"] = round(k["fused"], 2)
            figures[f"{prefix}_kernel_generic_us_n{nn}"] = round(k["generic"], 2)
            figures[f"{prefix}_kernel_speedup_n{nn}"] = round(ratio, 2)
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
