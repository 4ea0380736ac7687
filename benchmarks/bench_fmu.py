"""Cost of one `compute` (and `compute_partials`) of the engine surrogate: FMI 3 arrays vs FMI 2
loop vs numpy. FMI 3 takes FMUComponent's generated fast compute; "FMI 3 general" is the same FMU
through the general compute path (fast_path=False), for comparison.

Each component is set up in its own Problem, then `compute` is called directly on plain
dicts of numpy arrays, as the platform's fast ODE evaluator does. The figure is the best
of several repeats of the mean over a batch of calls, in microseconds. The numpy reference is
the same formula in numpy (tests/engine_oracle.py), measured in the same run.

The last line printed is one JSON object of the figures (keys carry the unit, us = microseconds).
"""
from __future__ import annotations

import json
import sys
import timeit
from pathlib import Path

import numpy as np

import openmdao.api as om

from mdo.blas_threads import limit_blas_threads
from mdo.workdir import use_temporary_workdir

use_temporary_workdir()  # OpenMDAO's <problem>_out folders out of the working tree
limit_blas_threads()  # one BLAS thread, as the platform's own runs have (mdo.blas_threads)

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from engine_oracle import AirbreathingEngine as NumpyEngine  # noqa: E402
from disciplines.propulsion import AirbreathingEngine  # noqa: E402

NODES = (1, 20, 100, 1000)
REPEATS = 7


def _component(kind: str, nn: int):
    if kind == "numpy":
        comp = NumpyEngine(nn)
    elif kind == "3.0-general":
        comp = AirbreathingEngine(nn, fmi_version="3.0", fast_path=False)
    else:
        comp = AirbreathingEngine(nn, fmi_version=kind)
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("engine", comp)
    prob.setup(check=False)
    prob.final_setup()
    return prob, comp


def _time_us(fn, target_s: float = 0.05) -> float:
    n = max(1, int(target_s / max(timeit.timeit(fn, number=3) / 3, 1e-7)))
    return min(timeit.repeat(fn, number=n, repeat=REPEATS)) / n * 1e6


def main() -> dict:
    rng = np.random.default_rng(2026)
    results = {}
    rows = []
    for nn in NODES:
        inputs = {"h": rng.uniform(4e3, 30e3, nn), "mach": rng.uniform(0.5, 6.0, nn),
                  "throttle": rng.uniform(0.8, 1.0, nn)}
        row = {}
        ref = None
        for kind, key in (("3.0", "fmu3"), ("3.0-general", "fmu3_general"), ("2.0", "fmu2"), ("numpy", "numpy")):
            prob, comp = _component(kind, nn)
            outputs: dict = {}
            comp.compute(inputs, outputs)
            if ref is None:
                ref = outputs
            else:  # the three must agree, or the timing compares different work
                for name in ("thrust", "mdot", "isp"):
                    np.testing.assert_allclose(outputs[name], ref[name], rtol=1e-12)
            us = _time_us(lambda: comp.compute(inputs, outputs))
            row[key] = us
            results[f"{key}_compute_us_n{nn}"] = round(us, 3)
            if key.startswith("fmu3"):
                # The fast ODE evaluator passes new arrays each call (rows of its state): the same
                # compute on new views of the same values, less the cost of making them.
                stack = np.stack([inputs[name] for name in ("h", "mach", "throttle")])

                def fresh():
                    return {"h": stack[0], "mach": stack[1], "throttle": stack[2]}

                us = _time_us(lambda: comp.compute(fresh(), outputs)) - _time_us(fresh)
                row[key + "_fresh"] = us
                results[f"{key}_compute_fresh_input_views_us_n{nn}"] = round(us, 3)
            partials: dict = {}
            comp.compute_partials(inputs, partials)
            # a new point each time: compute then partials (the FMU caches its Jacobian per point)
            us = _time_us(lambda: (comp.compute(inputs, outputs), comp.compute_partials(inputs, partials)))
            row[key + "_partials"] = us
            results[f"{key}_compute_and_partials_us_n{nn}"] = round(us, 3)
            prob.cleanup()
        rows.append((nn, row))
    head = f"{'N':>6} {'FMI 3 arrays':>14} {'FMI 3 general':>14} {'FMI 2 loop':>12} {'numpy':>10}"
    print(head + "   (us per compute)")
    for nn, row in rows:
        print(f"{nn:>6} {row['fmu3']:>14.2f} {row['fmu3_general']:>14.2f} {row['fmu2']:>12.2f} {row['numpy']:>10.2f}")
    print(f"{'N':>6} {'FMI 3 arrays':>14} {'FMI 3 general':>14}   (us per compute on new input arrays each call)")
    for nn, row in rows:
        print(f"{nn:>6} {row['fmu3_fresh']:>14.2f} {row['fmu3_general_fresh']:>14.2f}")
    print(head + "   (us per compute + compute_partials: directional derivatives vs analytic numpy)")
    for nn, row in rows:
        print(f"{nn:>6} {row['fmu3_partials']:>14.2f} {row['fmu3_general_partials']:>14.2f} "
              f"{row['fmu2_partials']:>12.2f} {row['numpy_partials']:>10.2f}")
    ratio = results["fmu3_compute_us_n100"] / results["numpy_compute_us_n100"]
    results["fmu3_over_numpy_n100"] = round(ratio, 3)
    print(f"FMI 3 / numpy at N=100: {ratio:.2f} (required <= 2)")
    print(json.dumps(results))
    return results


if __name__ == "__main__":
    main()
