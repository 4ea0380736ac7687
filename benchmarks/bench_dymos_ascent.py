"""dymos's own solve of the paper's ascent against the platform's, in the same run, from the same first guess.

The ascent is studies/ssto_ascent.yaml (the strict reading of the phase-1 speed bound). dymos gets it as a
two-phase `dymos.Trajectory` (airbreathing, then rocket) whose phases use the project's
`disciplines.ode.SpaceplaneODE` unchanged (its `mode` option per phase), with everything read from the study:

- states r, lon, lat, v, gamma, chi, m with the study's bounds, `ref` and `defect_ref`; the first phase's
  initial state fixed to the study's; the phases linked in time and every state (linkage refs: the states'
  defect refs, 100 s for time);
- controls alpha and throttle with the study's bounds and refs (dymos's default control continuity and rate
  continuity inside a phase; the controls are free to jump between the phases, as in the study);
- the static parameters (S_ref, m_dry; F_vac, Isp, A_e for the rocket) at the study's values;
- path constraints: the altitude bounds of each phase at every node. The phase-1 speed bound v <= 1000 m/s
  along the path is the state's upper bound, which dymos applies at every state node of the phase (so along
  the whole discretised path, as the study's interval path constraint does for the shooting transcription);
- final conditions: h = 100 km, v = v_f, gamma = 0, m >= m_dry (the study's refs); objective: minimum
  propellant, i.e. maximum final mass, scaled by the study's 1 t;
- phase durations bounded by the study's segment bounds times the study's segment count ([20, 400] s and
  [200, 2000] s), refs likewise.

Both start from the project's heuristic solution (studies/ssto_ascent.yaml `heuristic:` laws: constant controls,
the phases flown until their events): the platform's solve takes it as the study does (segment initial states,
control nodes and segment durations on its 2+4 grid); dymos gets the platform's first iterate itself: each of
those segments flown from its own initial state with its own controls (DOP853, 1e-9), interpolated linearly in
time onto dymos's state and control nodes, and the same phase durations (heuristic_start). The heuristic's cost
is counted in the wall time of every row; flying its segments for dymos's start is counted in none (it is
printed). An untimed warm-up (compiled kernels, dymos's first set-up) comes first unless --no-warmup.

Rows: the platform (multiple shooting 2+4, the study's SLSQP `BackoffScipyDriver`, and `IpoptDriver`), dymos
Radau (order 3) on each grid of --grids (default 10+10 and 20+20 segments) with `IpoptDriver`, and with
--slsqp GRIDS also with `om.ScipyOptimizeDriver` (SLSQP with the study's tol and maxiter, as ours) on those
grids. Every driver has total colouring; every IPOPT has the same tol. Printed per row: converged, iterations,
model and derivative evaluations, wall time (set-up + guess + solve; the solve alone in brackets), m_p and its
difference from the platform's IPOPT answer, the wall-time ratios to the platform's IPOPT and SLSQP rows;
for dymos also its final-condition errors, the largest phase-1 speed at its nodes, and its answer flown by
its own simulate() (DOP853, rtol 1e-9; untimed; --no-simulate skips it): m_p and final-condition errors.
A row that does not converge says so and why (the driver's status). The last line is one JSON object.
Times vary with the machine's load; iteration and evaluation counts do not.

    python benchmarks/bench_dymos_ascent.py [--grids 10+10,20+20] [--slsqp 10+10] [--tol 1e-6] [--max-iter 500]
                                            [--print-level 0] [--no-ours] [--no-warmup] [--no-simulate] [--order 3]
"""
from __future__ import annotations

import argparse
import contextlib
import io
import json
import logging
import os
import sys
import time
import warnings

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
os.environ.setdefault("OPENMDAO_REPORTS", "0")

import numpy as np  # noqa: E402
import openmdao.api as om  # noqa: E402

from mdo.blas_threads import limit_blas_threads  # noqa: E402
from mdo.workdir import use_temporary_workdir  # noqa: E402

use_temporary_workdir()  # OpenMDAO's <problem>_out folders (colouring files) out of the working tree
limit_blas_threads()  # one BLAS thread, as the platform's own runs have (mdo.blas_threads), dymos's solves too

#: the linkage constraint's reference for time (s)
TIME_LINK_REF = 100.0


# ------------------------------------------------------------------------------------------- the first guess
def heuristic_start(points_per_segment=60):
    """The study's heuristic start: (study, guess on the study's grid, {phase: {"t": times, name: values}},
    seconds of the heuristic, seconds of the histories' propagation).

    The per-phase histories are the platform's first iterate itself: every segment of the guess flown from its
    own initial state with its own control nodes for its own duration (DOP853, 1e-9), its last point dropped
    except at the phase's end (the next segment's start is the guess's value there). Where the heuristic's
    segment durations were clipped to the study's bounds (the rocket phase: the flown 130 s cut into four
    segments of 32.6 s, clipped to 50 s), the guess's later segments start from the flown end state, and so does
    this history."""
    from disciplines import ascent as A
    from mdo.study import build as B
    from mdo.transcription.history import simulate

    t0 = time.perf_counter()
    st = A.study()
    traj = B.build_trajectory(st, "multiple")
    guess = A._heuristic_start(st, traj, None)
    t_heuristic = time.perf_counter() - t0
    segs = simulate(traj, guess, points_per_segment=points_per_segment, chain=False)
    per_phase = {}
    for pn, ph in st.phases.items():
        mine = [sg for sg in segs if sg["phase"] == pn]
        cols = {"t": []}
        for k, sg in enumerate(mine):
            keep = slice(None) if k == len(mine) - 1 else slice(None, -1)
            if sg["status"] < 0:
                raise RuntimeError(f"the heuristic guess's segment {pn}[{sg['segment']}] could not be flown")
            cols["t"].append(sg["t"][keep])
            for j, s in enumerate(ph.states):
                cols.setdefault(s.name, []).append(sg["x"][j][keep])
            u = np.array([sg["controls"](t) for t in sg["t"][keep]])
            for j, c in enumerate(ph.controls):
                cols.setdefault(c.name, []).append(u[:, j])
        per_phase[pn] = {k: np.concatenate(v) for k, v in cols.items()}
    return st, guess, per_phase, t_heuristic, time.perf_counter() - t0 - t_heuristic


# ------------------------------------------------------------------------------------------- dymos
def dymos_problem(st, hist, grid, order, driver):
    """The study as a dymos Trajectory of Radau phases (grid: segments per phase), set up, the heuristic set."""
    import dymos as dm

    p = om.Problem(reports=False)
    if driver is not None:
        p.driver = driver
    traj = p.model.add_subsystem("traj", dm.Trajectory())
    phases = {}
    for k, (pn, ph) in enumerate(st.phases.items()):
        P = dm.Phase(ode_class=ph.ode_class, ode_init_kwargs=dict(ph.ode_options),
                     transcription=dm.Radau(num_segments=int(grid[k]), order=order))
        traj.add_phase(pn, P)
        phases[pn] = P
        d, n = ph.duration, ph.segments
        if k == 0:
            P.set_time_options(fix_initial=True, duration_bounds=(n * d.lower, n * d.upper), duration_ref=n * d.ref,
                               units="s")
        else:
            prev = list(st.phases.values())[k - 1]
            pd, pnseg = prev.duration, prev.segments
            P.set_time_options(initial_bounds=(pnseg * pd.lower, pnseg * pd.upper), initial_ref=pnseg * pd.ref,
                               duration_bounds=(n * d.lower, n * d.upper), duration_ref=n * d.ref, units="s")
        state_names = [s.name for s in ph.states]
        for s in ph.states:
            P.add_state(s.name, units=s.units, rate_source=f"{s.name}_dot", targets=[s.name], fix_initial=(k == 0),
                        lower=s.lower, upper=s.upper, ref=s.ref, defect_ref=s.defect_ref)
        for c in ph.controls:
            P.add_control(c.name, units=c.units, lower=c.lower, upper=c.upper, ref=c.ref, targets=[c.name])
        for name in ph.parameters:
            val, units = st.parameters[name]
            P.add_parameter(name, val=val, units=units, opt=False, static_target=True, targets=[name])
        for pc in ph.path_constraints:
            if pc.name in state_names:  # a state's bounds hold at every node already (see the module's text)
                continue
            P.add_path_constraint(pc.name, lower=pc.lower, upper=pc.upper, equals=pc.equals, ref=pc.ref,
                                  units=pc.units)
        for bc in ph.boundary_constraints:
            P.add_boundary_constraint(bc.name, loc=bc.loc, lower=bc.lower, upper=bc.upper, equals=bc.equals,
                                      ref=bc.ref, units=bc.units)
    obj = st.objective
    # m_p = offset + scale * m_final (scale -1): minimising scale * m_final, scaled by the study's ref
    phases[obj.phase].add_objective(obj.name, loc=obj.loc, scaler=float(obj.scale) / float(obj.ref))
    names = list(st.phases)
    for a, b in st.links:
        traj.link_phases([a, b], vars=["time"], ref=TIME_LINK_REF)
        for s in st.phases[a].states:
            traj.link_phases([a, b], vars=[s.name], ref=s.defect_ref or s.ref)
    p.setup()
    for pn in names:
        h, P = hist[pn], phases[pn]
        P.set_time_val(initial=float(h["t"][0]), duration=float(h["t"][-1] - h["t"][0]), units="s")
        for s in st.phases[pn].states:
            P.set_state_val(s.name, h[s.name], time_vals=h["t"], units=s.units)
        for c in st.phases[pn].controls:
            P.set_control_val(c.name, h[c.name], time_vals=h["t"], units=c.units)
    return p


def _iterations(driver):
    if hasattr(driver, "nlp_iterations"):
        return int(driver.nlp_iterations)
    r = getattr(driver, "_scipy_optimize_result", None)
    return int(r.nit) if r is not None and hasattr(r, "nit") else -1


def dymos_flown(st, p):
    """dymos's answer flown by its own simulate() (solve_ivp DOP853, rtol 1e-9; each phase from its own initial
    state, the controls interpolated): {"m_p_kg", "final_errors": {name: error}, "s"} or {"error": message}."""
    t0 = time.perf_counter()
    last = list(st.phases)[-1]
    obj = st.objective
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            sim = p.model.traj.simulate(method="DOP853", rtol=1e-9, atol=1e-6, times_per_seg=None)
        m_f = float(sim.get_val(f"traj.{last}.timeseries.m", units="kg")[-1, 0])
        final = {bc.name: float(sim.get_val(f"traj.{last}.timeseries.{bc.name}", units=bc.units)[-1, 0]) - bc.equals
                 for bc in st.phases[last].boundary_constraints if bc.equals is not None}
        sim.cleanup()
    except Exception as exc:  # a failed check is a figure too
        return {"error": f"{type(exc).__name__}: {exc}"[:300], "s": time.perf_counter() - t0}
    return {"m_p_kg": float(obj.offset + obj.scale * m_f), "final_errors": final, "s": time.perf_counter() - t0}


def dymos_row(st, hist, grid, order, kind, tol, max_iter, print_level, heuristic_s, fly=True):
    from mdo.optimize.ipopt import IpoptDriver

    if kind == "ipopt":
        driver = IpoptDriver(tol=tol, max_iter=max_iter, print_level=print_level)
    else:  # the study's SLSQP settings, as the platform's own SLSQP row has them
        driver = om.ScipyOptimizeDriver(optimizer="SLSQP", tol=st.nlp.tol, maxiter=st.nlp.maxiter, disp=False)
    driver.declare_coloring(show_summary=False, show_sparsity=False)
    t0 = time.perf_counter()
    p = dymos_problem(st, hist, grid, order, driver)
    t1 = time.perf_counter()
    error = None
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            p.run_driver()
    except Exception as exc:  # a failed solve is a figure too
        error = f"{type(exc).__name__}: {exc}"[:300]
    t2 = time.perf_counter()
    r = driver.result
    first, last = list(st.phases)
    m_f = float(p.get_val(f"traj.{last}.timeseries.m", units="kg")[-1, 0])
    obj = st.objective
    final = {}
    for bc in st.phases[last].boundary_constraints:
        if bc.equals is not None:
            val = float(p.get_val(f"traj.{last}.timeseries.{bc.name}", units=bc.units)[-1, 0])
            final[bc.name] = val - bc.equals
    v1 = np.asarray(p.get_val(f"traj.{first}.timeseries.v", units="m/s")).ravel()
    n_dv = sum(int(m["size"]) for m in driver._designvars.values())
    n_con = sum(int(m["size"]) for m in driver._cons.values())
    out = {"converged": bool(r.success) and error is None, "status": error or str(r.exit_status),
           "iterations": _iterations(driver), "model_evals": int(r.model_evals), "deriv_evals": int(r.deriv_evals),
           "wall_s": heuristic_s + (t2 - t0), "solve_s": t2 - t1, "m_p_kg": float(obj.offset + obj.scale * m_f),
           "final_errors": final, "phase1_v_max_m_s": float(v1.max()), "n_design_vars": n_dv,
           "n_constraints": n_con, "failed_trials": int(getattr(driver, "failed_evaluations", 0))}
    if fly:
        out["flown"] = dymos_flown(st, p)
    p.cleanup()
    return out


# ------------------------------------------------------------------------------------------- the platform
def ours_row(kind, guess, tol, max_iter, print_level, heuristic_s):
    """The platform's solve of the study (its 2+4 multiple shooting) from the same heuristic guess."""
    from disciplines import ascent as A
    from mdo.optimize.ipopt import IpoptDriver

    t0 = time.perf_counter()
    if kind == "ipopt":
        driver = IpoptDriver(tol=tol, max_iter=max_iter, print_level=print_level)
        driver.declare_coloring(show_summary=False, show_sparsity=False)
        prob, traj = A.build_problem("multiple", driver=driver)
    else:  # the study's own driver: BackoffScipyDriver (SLSQP, the study's maxiter and tol)
        prob, traj = A.build_problem("multiple")
    t1 = time.perf_counter()
    r = A.solve(prob, traj, guess=guess)  # the guess given: solve's wall_s is the NLP's (no heuristic inside)
    d = prob.driver
    out = {"converged": bool(r["success"]), "status": str(d.result.exit_status), "iterations": _iterations(d),
           "model_evals": int(r["model_evals"]), "deriv_evals": int(r["deriv_evals"]),
           "wall_s": heuristic_s + (t1 - t0) + float(r["wall_s"]), "solve_s": float(r["wall_s"]),
           "m_p_kg": float(r["m_p_nlp"]), "m_p_refined_kg": float(r["m_p_refined"]),
           "n_design_vars": sum(int(m["size"]) for m in d._designvars.values()),
           "n_constraints": sum(int(m["size"]) for m in d._cons.values()),
           "failed_trials": int(getattr(d, "failed_evaluations", 0))}
    prob.cleanup()
    return out


def warm_up():
    """Untimed: the heuristic (compiled kernels), one model run and total derivatives of the platform's problem,
    one dymos set-up and model run on a small grid."""
    from disciplines import ascent as A
    from mdo.transcription.guess import set_guess

    st, guess, hist, _, _ = heuristic_start(points_per_segment=10)
    prob, traj = A.build_problem("multiple")
    set_guess(prob, traj, traj.transcription.complete_guess(traj, guess))
    prob.run_model()
    prob.compute_totals()
    prob.cleanup()
    p = dymos_problem(st, hist, (2, 2), 3, None)
    p.run_model()
    p.cleanup()


def _grid(spec):
    parts = tuple(int(x) for x in spec.split("+"))
    if len(parts) != 2 or min(parts) < 1:
        raise SystemExit(f"--grids: expected N1+N2 segments (e.g. 10+10), found {spec!r}")
    return parts


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grids", default="10+10,20+20", help="dymos Radau segments per phase, comma-separated")
    ap.add_argument("--order", type=int, default=3, help="Radau order (default 3)")
    ap.add_argument("--slsqp", default="", metavar="GRIDS",
                    help="dymos with om.ScipyOptimizeDriver (SLSQP) as well on these grids (e.g. 10+10; slow: "
                         "minutes on 10+10, far longer on 20+20)")
    ap.add_argument("--tol", type=float, default=1e-6, help="IPOPT's tol for every IPOPT row (default 1e-6)")
    ap.add_argument("--max-iter", type=int, default=500)
    ap.add_argument("--print-level", type=int, default=0)
    ap.add_argument("--no-ours", action="store_true", help="dymos rows only (no ratios)")
    ap.add_argument("--no-simulate", action="store_true",
                    help="do not fly dymos's answers with its simulate() (DOP853, rtol 1e-9; untimed)")
    ap.add_argument("--no-warmup", action="store_true",
                    help="no untimed warm-up (compiled kernels, dymos's first set-up) before the timed rows")
    args = ap.parse_args(argv)
    warnings.filterwarnings("ignore")
    logging.basicConfig(level=logging.WARNING)
    import dymos

    grids = [_grid(g) for g in filter(None, args.grids.split(","))]
    slsqp_grids = [_grid(g) for g in filter(None, args.slsqp.split(","))]
    n_ipopt = len(grids)
    grids += [g for g in slsqp_grids if g not in grids]
    if not args.no_warmup:
        warm_up()
    st, guess, hist, heuristic_s, history_s = heuristic_start()
    rows = []  # (label, figures)
    if not args.no_ours:
        for kind in ("slsqp", "ipopt"):
            rows.append((f"ours 2+4 {kind}", ours_row(kind, guess, args.tol, args.max_iter, args.print_level,
                                                     heuristic_s)))
            print(rows[-1][0], rows[-1][1], flush=True)
    for grid in grids:
        for kind in (("ipopt",) if grid in grids[:n_ipopt] else ()) + (("slsqp",) if grid in slsqp_grids else ()):
            r = dymos_row(st, hist, grid, args.order, kind, args.tol, args.max_iter, args.print_level, heuristic_s,
                          fly=not args.no_simulate)
            rows.append((f"dymos {grid[0]}+{grid[1]} {kind}", r))
            print(rows[-1][0], r, flush=True)

    ours = dict(rows).get("ours 2+4 ipopt")
    ours_s = dict(rows).get("ours 2+4 slsqp")
    print(f"\nthe ascent from the heuristic start (heuristic {heuristic_s:.2f} s, counted in every wall time; "
          f"flying it for dymos's start {history_s:.2f} s, counted in none); "
          f"dymos {dymos.__version__}, Radau order {args.order}; IPOPT tol {args.tol:g}")
    print(f"{'row':22s} {'conv.':>5s} {'iter':>5s} {'model':>6s} {'deriv':>6s} {'wall s':>8s} {'(solve)':>8s} "
          f"{'m_p kg':>10s} {'- ours IPOPT':>12s} {'rel.':>9s} {'wall/ours IPOPT':>15s} {'wall/ours SLSQP':>15s}")
    figures = {"dymos_version": dymos.__version__, "radau_order": args.order, "ipopt_tol": args.tol,
               "heuristic_s": round(heuristic_s, 3), "dymos_start_history_s": round(history_s, 3)}
    for label, r in rows:
        dm_ = r["m_p_kg"] - ours["m_p_kg"] if ours else float("nan")
        rel = dm_ / ours["m_p_kg"] if ours else float("nan")
        ratio = r["wall_s"] / ours["wall_s"] if ours else float("nan")
        ratio_s = r["wall_s"] / ours_s["wall_s"] if ours_s else float("nan")
        print(f"{label:22s} {'yes' if r['converged'] else 'NO':>5s} {r['iterations']:5d} {r['model_evals']:6d} "
              f"{r['deriv_evals']:6d} {r['wall_s']:8.1f} {r['solve_s']:8.1f} {r['m_p_kg']:10.1f} {dm_:12.1f} "
              f"{rel:9.2e} {ratio:15.2f} {ratio_s:15.2f}")
        key = label.replace(" ", "_").replace("+", "_")
        figures.update({f"{key}_converged": r["converged"], f"{key}_iterations": r["iterations"],
                        f"{key}_model_evals": r["model_evals"], f"{key}_deriv_evals": r["deriv_evals"],
                        f"{key}_wall_s": round(r["wall_s"], 2), f"{key}_solve_s": round(r["solve_s"], 2),
                        f"{key}_m_p_kg": round(r["m_p_kg"], 1), f"{key}_n_design_vars": r["n_design_vars"],
                        f"{key}_n_constraints": r["n_constraints"], f"{key}_failed_trials": r["failed_trials"]})
        if ours:
            figures[f"{key}_m_p_minus_ours_ipopt_kg"] = round(dm_, 1)
            figures[f"{key}_m_p_rel_diff_vs_ours_ipopt"] = float(f"{rel:.3e}")
            figures[f"{key}_wall_ratio_over_ours_ipopt"] = round(ratio, 3)
        if ours_s:
            figures[f"{key}_wall_ratio_over_ours_slsqp"] = round(ratio_s, 3)
        if "m_p_refined_kg" in r:
            figures[f"{key}_m_p_refined_kg"] = round(r["m_p_refined_kg"], 1)
        if "final_errors" in r:
            for name, err in r["final_errors"].items():
                unit = {"h": "m", "v": "m_s", "gamma": "rad"}.get(name, "si")
                figures[f"{key}_final_error_{name}_{unit}"] = float(f"{err:.3e}")
            figures[f"{key}_phase1_v_max_m_s"] = round(r["phase1_v_max_m_s"], 3)
        fl = r.get("flown")
        if fl and "error" not in fl:
            figures[f"{key}_simulated_m_p_kg"] = round(fl["m_p_kg"], 1)
            for name, err in fl["final_errors"].items():
                unit = {"h": "m", "v": "m_s", "gamma": "rad"}.get(name, "si")
                figures[f"{key}_simulated_final_error_{name}_{unit}"] = float(f"{err:.3e}")
        elif fl:
            figures[f"{key}_simulated_error"] = fl["error"]
    for label, r in rows:
        if "final_errors" in r:
            errs = ", ".join(f"{k} {v:+.3g}" for k, v in r["final_errors"].items())
            print(f"{label}: final-condition errors (SI) {errs}; phase-1 max v {r['phase1_v_max_m_s']:.3f} m/s")
            fl = r.get("flown")
            if fl and "error" not in fl:
                errs = ", ".join(f"{k} {v:+.3g}" for k, v in fl["final_errors"].items())
                print(f"{label}: flown by dymos's simulate (DOP853, rtol 1e-9, {fl['s']:.1f} s): m_p "
                      f"{fl['m_p_kg']:.1f} kg, final-condition errors (SI) {errs}")
            elif fl:
                print(f"{label}: dymos's simulate failed: {fl['error']}")
    for label, r in rows:
        if not r["converged"]:
            print(f"{label} did NOT converge: {r['status']}")
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
