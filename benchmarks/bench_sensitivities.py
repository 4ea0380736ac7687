"""Exact propagation derivatives against finite differences on the ascent's NLP.

The ascent (studies/ssto_ascent.yaml, 2 + 4 segments, RK4) from the heuristic start, solved by the
study's SLSQP with the propagation's partials by forward sensitivities of the RK map
(derivatives='exact') and by batched central differences ('fd'): NLP iterations, model and
derivative evaluations, wall time and m_p; and the cost of one propagation Jacobian of each phase
at the start. The last line is JSON.

    python benchmarks/bench_sensitivities.py
"""
from __future__ import annotations

import json
import logging
import sys
import time

import numpy as np

from disciplines import ascent
from mdo.study import build as B
from mdo.transcription.guess import set_guess, single_to_multiple


def _problem(derivatives):
    st = ascent.study()
    st.extra["phase_options"] = {"derivatives": derivatives}
    prob, traj = B.build_problem(st, "multiple", driver=True)
    traj.study = st
    return prob, traj


def _jacobian_ms(prob, traj, derivatives, repeat=5):
    """Milliseconds per propagation Jacobian of each phase at the heuristic start."""
    st = traj.study
    set_guess(prob, traj, single_to_multiple(traj, ascent._heuristic_start(st, traj, None)))
    prob.run_model()
    out = {}
    for name, ph in traj.phases.items():
        comp = ph._get_subsystem("propagate")
        N = comp.options["numerics"]
        z, pv = comp._z(comp._inputs), comp._pvals(comp._inputs)
        f = N.ms_jacobian_exact if derivatives == "exact" else N.ms_jacobian
        f(z, pv, comp._derivs)
        t = time.perf_counter()
        for _ in range(repeat):
            f(z, pv, comp._derivs)
        out[name] = (time.perf_counter() - t) / repeat * 1e3
    return out


def main(argv=None) -> int:
    logging.basicConfig(level=logging.WARNING)
    figures = {}
    for deriv in ("exact", "fd"):
        prob, traj = _problem(deriv)
        jac = _jacobian_ms(prob, traj, deriv)
        prob, traj = _problem(deriv)
        try:
            r = ascent.solve(prob, traj)
        except Exception as exc:  # a failed solve is a figure too
            figures[deriv] = {"error": f"{type(exc).__name__}: {exc}"[:300]}
            print(deriv, "failed:", exc, flush=True)
            continue
        it = getattr(prob.driver, "iter_count", None)
        figures[deriv] = {"success": bool(r["success"]), "m_p_kg": round(float(r["m_p_nlp"]), 2),
                          "nlp_iterations": it, "model_evals": int(r["model_evals"]),
                          "deriv_evals": int(r["deriv_evals"]), "wall_s": round(float(r["wall_s"]), 3),
                          "jacobian_ms": {k: round(v, 2) for k, v in jac.items()}}
        print(deriv, figures[deriv], flush=True)
    if all("m_p_kg" in figures.get(k, {}) for k in ("exact", "fd")):
        figures["m_p_diff_kg"] = round(figures["exact"]["m_p_kg"] - figures["fd"]["m_p_kg"], 2)
        figures["wall_ratio_exact_over_fd"] = round(figures["exact"]["wall_s"] / figures["fd"]["wall_s"], 3)
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
