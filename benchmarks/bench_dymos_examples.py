"""dymos's own examples solved by this platform's multiple shooting and by dymos, in the same run.

Each problem is built twice from the dymos example's own ODE class, unchanged (no wrapper): once as a dymos
Radau phase, once as an `mdo.transcription` Phase (multiple shooting, RK segments, exact propagation
derivatives by default), with the example's bounds, constraints and refs. Both start from the same
dymos-style linear guess (states given at the phase's ends and interpolated in time, the controls likewise,
the example's duration) and are solved by the same driver: SLSQP (`om.ScipyOptimizeDriver` for dymos,
`BackoffScipyDriver`, the same SLSQP with the platform's back-off, for ours) and IPOPT
(`mdo.optimize.ipopt.IpoptDriver` for both), all with total colouring.

Problems (--problems):
  min_time_climb   dymos.examples.min_time_climb, MinTimeClimbODE: minimum time to 20 km, Mach 1, level
  brachistochrone  dymos.examples.brachistochrone, BrachistochroneODE: minimum time to (10, 5) m
  goddard          dymos.examples.goddard_rocket_problem, RocketODE (a bare component): maximum final
                   altitude of a vertical rocket with drag, thrust in [0, 200] lbf, 2 slug of propellant

Printed per problem and driver: converged (ours and dymos's), the objective (t_f or h_f) ours and dymos's,
their relative difference, the wall time of each (problem set-up, guess and solve; the solve alone in
brackets), the ratio ours/dymos, iterations and model/derivative evaluations. Times depend on the machine's
load; evaluation counts do not. The last line is one JSON object.

    python benchmarks/bench_dymos_examples.py [--problems min_time_climb,brachistochrone,goddard]
        [--drivers slsqp,ipopt] [--quick] [--derivatives exact|fd] [--grid PROBLEM=NSEG/NC/STEPS ...]
        [--interp pchip|linear] [--segments equal|free]

Our segments are equal fractions of the phase, as dymos's are (Phase.set_segment_spacing: a linear equality
on the segment durations); --segments free leaves every segment's duration free, the platform's default, with
which the climb does not converge (docs/dymos-examples.md).
"""
from __future__ import annotations

import argparse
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
from mdo.transcription.guess import set_linear_guess  # noqa: E402
from mdo.workdir import use_temporary_workdir  # noqa: E402

use_temporary_workdir()  # OpenMDAO's <problem>_out folders (colouring files) out of the working tree
limit_blas_threads()  # one BLAS thread, as the platform's own runs have (mdo.blas_threads), dymos's solves too


# ------------------------------------------------------------------------------------------- the guess
def _driver(kind, tol, max_iter, ours):
    from mdo.optimize.gradient import BackoffScipyDriver
    from mdo.optimize.ipopt import IpoptDriver
    if kind == "slsqp":
        cls = BackoffScipyDriver if ours else om.ScipyOptimizeDriver
        d = cls(optimizer="SLSQP", tol=tol, maxiter=max_iter, disp=False)
    else:
        d = IpoptDriver(tol=tol, max_iter=max_iter, print_level=0)
    d.declare_coloring(show_summary=False, show_sparsity=False)
    return d


def _iterations(driver):
    if hasattr(driver, "nlp_iterations"):
        return int(driver.nlp_iterations)
    r = getattr(driver, "_scipy_optimize_result", None)
    return int(r.nit) if r is not None and hasattr(r, "nit") else -1


def _duration_bounds(ph, nseg, bounds, ref, segments):
    """dymos's duration_bounds (s) and duration_ref. dymos's segments are fixed fractions of the phase (its
    segment_ends, evenly spaced by default) and the phase has one time variable, its duration; here every
    segment's duration is a design variable, and left free the n - 1 ways of moving the segment boundaries
    change the objective only through the discretisation error (neither IPOPT nor SLSQP converges on the
    climb, docs/dymos-examples.md). So the benchmark poses dymos's problem: Phase.set_segment_spacing("equal").
    With equal segments the duration bounds are each segment's bounds divided by n (the same set; a constraint on the sum as well would be the same rows twice). With free
    segments: the sum's bounds (set_time_options), each segment within (0, upper]."""
    lo, hi = bounds
    if segments == "equal":
        ph.set_segment_duration_bounds(lo / nseg, hi / nseg, ref=ref / nseg)
        ph.set_segment_spacing("equal")
    else:
        ph.set_time_options(duration_bounds=bounds, duration_ref=ref)
        ph.set_segment_duration_bounds(lo / nseg / 10.0, hi, ref=ref / nseg)


# ------------------------------------------------------------------------------------------- problems
class MinTimeClimb:
    """dymos's min-time-to-climb (its test_ex_min_time_climb settings: the same bounds, refs, boundary and
    path constraints; the guess of its set_state_val calls)."""
    name = "min_time_climb"
    objective = "t_f_s"
    grid_dymos = (15, 3)         # Radau segments, order (dymos's own example)
    grid_ours = (8, 3, 4)        # segments, control nodes a segment, RK4 steps a segment
    grid_quick = (8, 3, 4)
    # linear, not pchip: pchip's slopes are not differentiable functions of the node values (harmonic
    # means, zero at sign changes); on the climb IPOPT needed 135 iterations with pchip, 74-85 with linear
    control_interp = "linear"
    objective_ref = 100.0
    STATES = {"r": ((0.0, 111319.54), "m"), "h": ((100.0, 20000.0), "m"), "v": ((135.964, 283.159), "m/s"),
              "gam": ((0.0, 0.0), "rad"), "m": ((19030.468, 16841.431), "kg")}
    CONTROLS = {"alpha": ((0.0, 0.0), "deg")}
    DURATION = 350.0

    @staticmethod
    def ode():
        from dymos.examples.min_time_climb.min_time_climb_ode import MinTimeClimbODE
        return MinTimeClimbODE

    # state: units, rate source, lower, upper, ref (= defect ref)
    STATE_OPTS = {"r": ("m", "flight_dynamics.r_dot", 0.0, 1.0e6, 1.0e3),
                  "h": ("m", "flight_dynamics.h_dot", 0.0, 2.0e4, 2.0e4),
                  "v": ("m/s", "flight_dynamics.v_dot", 10.0, None, 1.0e2),
                  "gam": ("rad", "flight_dynamics.gam_dot", -1.5, 1.5, 1.0),
                  "m": ("kg", "prop.m_dot", 10.0, 1.0e5, 1.0e4)}

    def dymos(self, driver, nseg, order):
        import dymos as dm
        p = om.Problem(reports=False)
        p.driver = driver
        traj = p.model.add_subsystem("traj", dm.Trajectory())
        ph = traj.add_phase("phase0", dm.Phase(ode_class=self.ode(), transcription=dm.Radau(num_segments=nseg,
                                                                                              order=order)))
        ph.set_time_options(fix_initial=True, duration_bounds=(50, 400), duration_ref=100.0)
        for s, (u, src, lo, hi, ref) in self.STATE_OPTS.items():
            ph.add_state(s, fix_initial=True, lower=lo, upper=hi, ref=ref, defect_ref=ref, units=u, rate_source=src,
                         **({} if s == "r" else {"targets": [s]}))
        ph.add_control("alpha", units="deg", lower=-8.0, upper=8.0, scaler=1.0, rate_continuity=True,
                       rate_continuity_scaler=100.0, rate2_continuity=False, targets=["alpha"])
        ph.add_parameter("S", val=49.2386, units="m**2", opt=False, targets=["S"])
        ph.add_parameter("Isp", val=1600.0, units="s", opt=False, targets=["Isp"])
        ph.add_parameter("throttle", val=1.0, opt=False, targets=["throttle"])
        ph.add_boundary_constraint("h", loc="final", equals=20000, scaler=1.0e-3)
        ph.add_boundary_constraint("aero.mach", loc="final", equals=1.0)
        ph.add_boundary_constraint("gam", loc="final", equals=0.0)
        ph.add_path_constraint(name="h", lower=100.0, upper=20000, ref=20000)
        ph.add_path_constraint(name="aero.mach", lower=0.1, upper=1.8)
        ph.add_objective("time", loc="final", ref=1.0)
        p.model.linear_solver = om.DirectSolver()
        p.setup()
        ph.set_time_val(initial=0.0, duration=self.DURATION)
        for s, ((a, b), u) in self.STATES.items():
            ph.set_state_val(s, [a, b], units=u)
        ph.set_control_val("alpha", [0.0, 0.0], units="deg")
        return p, lambda: float(p.get_val("traj.phase0.timeseries.time")[-1, 0])

    def ours(self, driver, nseg, nc, steps, derivatives, control_interp="pchip", segments="equal"):
        from mdo.transcription.phase import Phase
        from mdo.transcription.trajectory import Trajectory
        traj = Trajectory(transcription="multiple")
        ph = Phase(self.ode(), num_segments=nseg, num_control_nodes=nc, steps_per_segment=steps, method="rk4",
                   derivatives=derivatives, control_interp=control_interp)
        for s, (u, src, lo, hi, ref) in self.STATE_OPTS.items():
            ph.add_state(s, units=u, rate_source=src, fix_initial=True, lower=lo, upper=hi, ref=ref)
        ph.add_control("alpha", units="deg", lower=-8.0, upper=8.0, ref=1.0)
        ph.add_parameter("S", 49.2386, units="m**2")
        ph.add_parameter("Isp", 1600.0, units="s")
        ph.add_parameter("throttle", 1.0)
        _duration_bounds(ph, nseg, (50.0, 400.0), 100.0, segments)
        ph.add_boundary_constraint("h", loc="final", equals=20000, ref=1.0e3, units="m")
        ph.add_boundary_constraint("aero.mach", loc="final", equals=1.0)
        ph.add_boundary_constraint("gam", loc="final", equals=0.0)
        ph.add_path_constraint("h", lower=100.0, upper=20000, ref=20000, units="m")
        ph.add_path_constraint("aero.mach", lower=0.1, upper=1.8)
        # dymos's ref is 1 s; here the objective is scaled like the duration (ref 100 s)
        ph.add_objective("time", loc="final", ref=self.objective_ref)
        traj.add_phase("phase0", ph)
        p = om.Problem(model=traj, reports=False)
        p.driver = driver
        p.setup()
        set_linear_guess(p, traj, "phase0", self.DURATION, self.STATES, self.CONTROLS)
        return p, lambda: float(np.sum(p.get_val("phase0.design.t_duration")))


class Brachistochrone:
    """dymos's brachistochrone (its doc example: x, y, v from (0, 10, 0) to x = 10, y = 5, theta in
    [0.01, 179.9] deg, g = 9.80665)."""
    name = "brachistochrone"
    objective = "t_f_s"
    grid_dymos = (10, 3)
    grid_ours = (10, 3, 4)
    grid_quick = (4, 3, 4)
    # linear, as on the climb: with pchip IPOPT needed 29 iterations (1.07-1.09 of dymos's time), with
    # linear 19 (0.77), the same t_f to 5e-9
    control_interp = "linear"
    STATES = {"x": ((0.0, 10.0), "m"), "y": ((10.0, 5.0), "m"), "v": ((0.0, 9.9), "m/s")}
    CONTROLS = {"theta": ((5.0, 100.5), "deg")}
    DURATION = 2.0

    @staticmethod
    def ode():
        from dymos.examples.brachistochrone.brachistochrone_ode import BrachistochroneODE
        return BrachistochroneODE

    def dymos(self, driver, nseg, order):
        import dymos as dm
        p = om.Problem(reports=False)
        p.driver = driver
        traj = p.model.add_subsystem("traj", dm.Trajectory())
        ph = traj.add_phase("phase0", dm.Phase(ode_class=self.ode(), transcription=dm.Radau(num_segments=nseg,
                                                                                              order=order)))
        ph.set_time_options(fix_initial=True, duration_bounds=(0.5, 10))
        ph.add_state("x", fix_initial=True, fix_final=True)
        ph.add_state("y", fix_initial=True, fix_final=True)
        ph.add_state("v", fix_initial=True, fix_final=False)
        ph.add_control("theta", continuity=True, rate_continuity=True, units="deg", lower=0.01, upper=179.9)
        ph.add_parameter("g", units="m/s**2", val=9.80665, opt=False)
        ph.add_objective("time", loc="final", scaler=10)
        p.model.linear_solver = om.DirectSolver()
        p.setup()
        ph.set_time_val(initial=0.0, duration=self.DURATION)
        for s, ((a, b), u) in self.STATES.items():
            ph.set_state_val(s, [a, b], units=u)
        ph.set_control_val("theta", [5.0, 100.5], units="deg")
        return p, lambda: float(p.get_val("traj.phase0.timeseries.time")[-1, 0])

    def ours(self, driver, nseg, nc, steps, derivatives, control_interp="pchip", segments="equal"):
        from mdo.transcription.phase import Phase
        from mdo.transcription.trajectory import Trajectory
        traj = Trajectory(transcription="multiple")
        ph = Phase(self.ode(), num_segments=nseg, num_control_nodes=nc, steps_per_segment=steps, method="rk4",
                   derivatives=derivatives, control_interp=control_interp)
        ph.add_state("x", fix_initial=True, ref=10.0)
        ph.add_state("y", fix_initial=True, ref=10.0)
        ph.add_state("v", fix_initial=True, ref=10.0)
        ph.add_control("theta", units="deg", lower=0.01, upper=179.9, ref=100.0)
        ph.add_parameter("g", 9.80665, units="m/s**2")
        _duration_bounds(ph, nseg, (0.5, 10.0), 1.0, segments)
        ph.add_boundary_constraint("x", loc="final", equals=10.0, ref=10.0)
        ph.add_boundary_constraint("y", loc="final", equals=5.0, ref=10.0)
        ph.add_objective("time", loc="final", scaler=10)
        traj.add_phase("phase0", ph)
        p = om.Problem(model=traj, reports=False)
        p.driver = driver
        p.setup()
        set_linear_guess(p, traj, "phase0", self.DURATION, self.STATES, self.CONTROLS)
        return p, lambda: float(np.sum(p.get_val("phase0.design.t_duration")))


class Goddard:
    """dymos's Goddard rocket (its test's settings: h, v from 0, m from 3 to 1 slug, thrust in [0, 200] lbf,
    duration in [20, 80] s, maximum final altitude; the guess of its set_state_val calls). RocketODE is a
    bare component with US units (ft, slug, lbf)."""
    name = "goddard"
    objective = "h_f_ft"
    grid_dymos = (20, 3)
    grid_ours = (15, 3, 2)       # both drivers within the time of dymos's 20 x 3 (docs/dymos-examples.md)
    grid_quick = (10, 3, 4)
    # linear, not pchip: with pchip neither SLSQP nor IPOPT converged (IPOPT 500 iterations, 2.2e-4 off);
    # with linear both do
    control_interp = "linear"
    STATES = {"h": ((0.0, 10000.0), "ft"), "v": ((0.0, 0.0), "ft/s"), "m": ((3.0, 1.0), "slug")}
    CONTROLS = {"T": ((0.0, 0.0), "lbf")}
    DURATION = 40.0

    @staticmethod
    def ode():
        from dymos.examples.goddard_rocket_problem.rocket_ode import RocketODE
        return RocketODE

    def dymos(self, driver, nseg, order):
        import dymos as dm
        p = om.Problem(reports=False)
        p.driver = driver
        traj = p.model.add_subsystem("traj", dm.Trajectory())
        ph = traj.add_phase("phase0", dm.Phase(ode_class=self.ode(), transcription=dm.Radau(num_segments=nseg,
                                                                                              order=order)))
        ph.set_time_options(fix_initial=True, duration_bounds=(20, 80), units="s", duration_ref=100)
        ph.add_state("h", fix_initial=True, rate_source="h_dot", units="ft", lower=0, ref=20000)
        ph.add_state("v", fix_initial=True, rate_source="v_dot", units="ft/s", ref=1000, lower=0)
        ph.add_state("m", fix_initial=True, fix_final=True, rate_source="m_dot", units="slug", lower=1e-3, ref=3,
                     upper=3.0)
        ph.add_control("T", units="lbf", lower=0, upper=200, ref=200)
        ph.add_objective("h", loc="final", scaler=-1)
        p.model.linear_solver = om.DirectSolver()
        p.setup()
        ph.set_time_val(initial=0.0, duration=self.DURATION)
        for s, ((a, b), u) in self.STATES.items():
            ph.set_state_val(s, [a, b], units=u)
        ph.set_control_val("T", [0.0, 0.0], units="lbf")
        return p, lambda: float(p.get_val("traj.phase0.timeseries.h", units="ft")[-1, 0])

    def ours(self, driver, nseg, nc, steps, derivatives, control_interp="pchip", segments="equal"):
        from mdo.transcription.phase import Phase
        from mdo.transcription.trajectory import Trajectory
        traj = Trajectory(transcription="multiple")
        ph = Phase(self.ode(), num_segments=nseg, num_control_nodes=nc, steps_per_segment=steps, method="rk4",
                   derivatives=derivatives, control_interp=control_interp)
        ph.add_state("h", units="ft", rate_source="h_dot", fix_initial=True, lower=0, ref=20000)
        ph.add_state("v", units="ft/s", rate_source="v_dot", fix_initial=True, lower=0, ref=1000)
        ph.add_state("m", units="slug", rate_source="m_dot", fix_initial=True, lower=1e-3, upper=3.0, ref=3)
        ph.add_control("T", units="lbf", lower=0, upper=200, ref=200)
        _duration_bounds(ph, nseg, (20.0, 80.0), 100.0, segments)
        # dymos's fix_final m (a fixed design variable there) as the equality it amounts to
        ph.add_boundary_constraint("m", loc="final", equals=1.0, ref=3, units="slug")
        traj.add_phase("phase0", ph)
        # dymos's add_objective("h", scaler=-1) maximises h; Phase.add_objective takes positive scalers only
        traj.set_objective("phase0", "h", loc="final", scale=-1.0)
        p = om.Problem(model=traj, reports=False)
        p.driver = driver
        p.setup()
        set_linear_guess(p, traj, "phase0", self.DURATION, self.STATES, self.CONTROLS)
        return p, lambda: float(p.get_val("phase0.propagate.x_final:h", units="ft")[-1])


PROBLEMS = {c.name: c for c in (MinTimeClimb, Brachistochrone, Goddard)}


# ------------------------------------------------------------------------------------------- solving
def solve(build, driver):
    """Build (set-up and guess included) and solve; the figures of one solve."""
    t0 = time.perf_counter()
    prob, value = build(driver)
    t1 = time.perf_counter()
    error = None
    try:
        prob.run_driver()
    except Exception as exc:  # a failed solve is a figure too
        error = f"{type(exc).__name__}: {exc}"[:300]
    t2 = time.perf_counter()
    d = prob.driver
    r = d.result
    out = {"converged": bool(r.success) and error is None, "value": value(), "iterations": _iterations(d),
           "model_evals": int(r.model_evals), "deriv_evals": int(r.deriv_evals), "wall_s": t2 - t0,
           "solve_s": t2 - t1, "failed_trials": int(getattr(d, "failed_evaluations", 0)),
           "status": error or str(getattr(r, "exit_status", ""))}
    prob.cleanup()
    return out


def run(problem, drivers=("slsqp", "ipopt"), grid_ours=None, grid_dymos=None, derivatives="exact", tol=1e-6,
        max_iter=500, control_interp=None, segments="equal"):
    """{driver: {"ours": figures, "dymos": figures}} for one problem (a PROBLEMS class or its name)."""
    P = PROBLEMS[problem]() if isinstance(problem, str) else problem()
    go = grid_ours or P.grid_ours
    gd = grid_dymos or P.grid_dymos
    interp = control_interp or P.control_interp
    res = {}
    for kind in drivers:
        res[kind] = {
            "dymos": solve(lambda d: P.dymos(d, *gd), _driver(kind, tol, max_iter, ours=False)),
            "ours": solve(lambda d: P.ours(d, *go, derivatives, interp, segments),
                          _driver(kind, tol, max_iter, ours=True)),
            "grid_ours": "/".join(map(str, go)) + f" {interp}" + ("" if segments == "equal" else " free"),
            "grid_dymos": f"{gd[0]}x{gd[1]}"}
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problems", default=",".join(PROBLEMS))
    ap.add_argument("--drivers", default="slsqp,ipopt")
    ap.add_argument("--quick", action="store_true", help="the coarse grids (the tests' problems)")
    ap.add_argument("--derivatives", default="exact", choices=("exact", "fd"))
    ap.add_argument("--grid", action="append", default=[],
                    help="PROBLEM=NSEG/NC/STEPS: our grid for that problem (segments, control nodes, RK4 steps)")
    ap.add_argument("--interp", choices=("pchip", "linear"), default=None,
                    help="our controls' interpolation between nodes (default: each problem's)")
    ap.add_argument("--segments", choices=("equal", "free"), default="equal",
                    help="our segment durations: equal (dymos's fixed segment spacing, the default) or each one a "
                         "free design variable (the platform's own default, which does not converge on the climb)")
    ap.add_argument("--no-warmup", action="store_true",
                    help="no untimed warm-up solve (imports, compiled kernels, dymos's first set-up) first")
    ap.add_argument("--tol", type=float, default=1e-6)
    ap.add_argument("--max-iter", type=int, default=500)
    args = ap.parse_args(argv)
    warnings.filterwarnings("ignore")
    logging.basicConfig(level=logging.WARNING)
    grids = {}
    for g in args.grid:
        k, _, v = g.partition("=")
        grids[k] = tuple(int(x) for x in v.split("/"))
    drivers = tuple(filter(None, args.drivers.split(",")))
    if not args.no_warmup:
        run("brachistochrone", drivers[:1], Brachistochrone.grid_quick, (4, 3))
    rows = []
    for name in filter(None, args.problems.split(",")):
        P = PROBLEMS[name]
        go = grids.get(name, P.grid_quick if args.quick else P.grid_ours)
        res = run(name, drivers, go, None, args.derivatives, args.tol, args.max_iter, args.interp, args.segments)
        for kind, r in res.items():
            rows.append((name, kind, r))
            print(name, kind, {k: r[k] for k in ("grid_ours", "grid_dymos")}, r["ours"], r["dymos"], flush=True)

    print(f"\n{'problem':16s} {'driver':6s} {'grid ours':>18s} {'dymos':>6s} {'conv.':>7s} {'objective ours':>15s} "
          f"{'dymos':>12s} {'rel. diff':>9s} {'wall s ours':>15s} {'dymos':>13s} {'ratio':>6s} "
          f"{'iter':>9s} {'model evals':>11s} {'deriv evals':>11s}")
    figures = {"derivatives": args.derivatives, "tol": args.tol}
    for name, kind, r in rows:
        o, d = r["ours"], r["dymos"]
        rel = (o["value"] - d["value"]) / abs(d["value"])
        ratio = o["wall_s"] / d["wall_s"]
        print(f"{name:16s} {kind:6s} {r['grid_ours']:>18s} {r['grid_dymos']:>6s} "
              f"{('yes' if o['converged'] else 'NO') + '/' + ('yes' if d['converged'] else 'NO'):>7s} "
              f"{o['value']:15.4f} {d['value']:12.4f} {rel:9.2e} {o['wall_s']:6.1f} ({o['solve_s']:6.1f}) "
              f"{d['wall_s']:5.1f} ({d['solve_s']:5.1f}) {ratio:6.2f} {o['iterations']:4d}/{d['iterations']:<4d} "
              f"{o['model_evals']:5d}/{d['model_evals']:<5d} {o['deriv_evals']:5d}/{d['deriv_evals']:<5d}")
        key = f"{name}_{kind}"
        unit = PROBLEMS[name].objective
        figures.update({
            f"{key}_grid_ours_seg_nodes_steps": r["grid_ours"], f"{key}_grid_dymos_radau_seg_x_order": r["grid_dymos"],
            f"{key}_ours_converged": o["converged"], f"{key}_dymos_converged": d["converged"],
            f"{key}_ours_{unit}": round(o["value"], 5), f"{key}_dymos_{unit}": round(d["value"], 5),
            f"{key}_rel_diff": float(f"{rel:.3e}"), f"{key}_within_0.5_percent": bool(abs(rel) <= 5e-3),
            f"{key}_ours_wall_s": round(o["wall_s"], 2), f"{key}_dymos_wall_s": round(d["wall_s"], 2),
            f"{key}_ours_solve_s": round(o["solve_s"], 2), f"{key}_dymos_solve_s": round(d["solve_s"], 2),
            f"{key}_wall_ratio_ours_over_dymos": round(ratio, 3),
            f"{key}_ours_iterations": o["iterations"], f"{key}_dymos_iterations": d["iterations"],
            f"{key}_ours_model_evals": o["model_evals"], f"{key}_dymos_model_evals": d["model_evals"],
            f"{key}_ours_deriv_evals": o["deriv_evals"], f"{key}_dymos_deriv_evals": d["deriv_evals"]})
    for name, kind, r in rows:
        for who in ("ours", "dymos"):
            if not r[who]["converged"]:
                print(f"{name} {kind} {who}: NOT converged: {r[who]['status']}")
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
