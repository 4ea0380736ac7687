"""The paper's ascent case (DESIGN.md section 5, Table I) as a two-phase Trajectory.

Phase "airbreathing" (2 segments) then phase "rocket" (4 segments), 5 control
nodes each, states r, lon, lat, v, gamma, chi, m; controls alpha and throttle
(bank fixed at 0: the ODE's default). Final conditions: h = 100 km,
v = 7377.9 m/s (the value consistent with WGS-84 + J2-J4, physics-models.md
section 7), gamma = 0. Objective: propellant m_p = m0 - m_final.

Table I bounds are applied to the segment initial-state design variables, to
the final mass (m >= m_dry at burnout), as path constraints at the path points
for altitude (an ODE output, both phases), and over the whole path for the
phase-1 speed, by one constraint per interval between path points on the
speed's dense-output maximum (`strict_phase1_speed=False` drops the latter,
leaving v <= 1000 m/s on the segment initial states only; physics-models.md
section 6). The refinement checks every state bound along the flown path.
"""
from __future__ import annotations

import logging
import time

import numpy as np
import openmdao.api as om

from disciplines.environment import WGS84_A
from disciplines.ode import SpaceplaneODE
from mdo.optimize.gradient import BackoffScipyDriver
from mdo.propagation.adaptive import Event
from mdo.transcription.guess import get_guess, set_guess, single_to_multiple
from mdo.transcription.heuristic import PhaseLaw, heuristic_guess
from mdo.transcription.phase import Phase
from mdo.transcription.refine import certify, refine
from mdo.transcription.trajectory import Trajectory

_log = logging.getLogger(__name__)

DEG = np.pi / 180.0
M0 = 2.47e5
M_GTOW = 2.6e5
M_DRY = 50.1e3  # VehicleMass defaults (S_ref 300 m^2, F_vac 4 MN, 50 kg/s)
V_F = 7377.9
H_F = 100e3
INITIAL = {"r": WGS84_A + 5000.0, "lon": 0.0, "lat": 0.0, "v": 400.0, "gamma": 6.0 * DEG,
           "chi": 90.0 * DEG, "m": M0}

# (lower, upper, ref, defect_ref)
_STATE_SCALING = {"r": (1e4, 1e3), "lon": (0.1, 1e-2), "lat": (0.01, 1e-3), "v": (1e3, 10.0),
                  "gamma": (0.1, 1e-2), "chi": (0.1, 1e-2), "m": (1e4, 100.0)}

PHASES = {
    "airbreathing": dict(mode="airbreathing", nseg=2, h=(4e3, 30e3), v=(200.0, 1000.0),
                         alpha=(0.0, 40.0 * DEG), throttle=(0.8, 1.0), dt=(10.0, 200.0)),
    "rocket": dict(mode="rocket", nseg=4, h=(5e3, 120e3), v=(200.0, 2 * V_F),
                   alpha=(0.0, 60.0 * DEG), throttle=(0.4, 1.0), dt=(50.0, 500.0)),
}


def _phase(name, cfg, steps, npath, method, interp, strict_speed, v_f, fd_in_compute, speed_enforce,
           altitude_enforce):
    ph = Phase(SpaceplaneODE, {"mode": cfg["mode"]}, num_segments=cfg["nseg"], num_control_nodes=5,
               steps_per_segment=steps, method=method, control_interp=interp, num_path_points=npath,
               fd_in_compute=fd_in_compute)
    hb, vb = cfg["h"], cfg["v"]
    if name == "rocket":
        vb = (vb[0], 2 * v_f)
    bounds = {"r": (WGS84_A + hb[0], WGS84_A + hb[1]), "lon": (-np.pi, np.pi), "lat": (-45 * DEG, 45 * DEG),
              "v": vb, "gamma": (-90 * DEG, 90 * DEG), "chi": (-np.pi, np.pi), "m": (M_DRY, M_GTOW)}
    for s, (lo, hi) in bounds.items():
        ref, dref = _STATE_SCALING[s]
        ph.add_state(s, lower=lo, upper=hi, ref=ref, defect_ref=dref, fix_initial=(name == "airbreathing"))
    ph.add_control("alpha", lower=cfg["alpha"][0], upper=cfg["alpha"][1], ref=0.1)
    ph.add_control("throttle", lower=cfg["throttle"][0], upper=cfg["throttle"][1], ref=1.0)
    ph.set_duration_bounds(cfg["dt"][0], cfg["dt"][1], ref=100.0)
    ph.add_parameter("S_ref", 300.0, units="m**2")
    # thrust and propellant flow fade to zero at the dry mass (propellant depletion)
    ph.add_parameter("m_dry", M_DRY, units="kg")
    if cfg["mode"] == "rocket":
        ph.add_parameter("F_vac", 4.0e6, units="N")
        ph.add_parameter("Isp", 450.0, units="s")
        ph.add_parameter("A_e", 7.0, units="m**2")
    ph.add_path_constraint("h", lower=hb[0], upper=hb[1], ref=1e3,
                           enforce=altitude_enforce if name == "airbreathing" else "points")
    if name == "airbreathing" and strict_speed:
        # the rocket phase's speed bounds are far from active; its segment initial states carry
        # them and the refinement checks them along the flown path
        ph.add_path_constraint("v", lower=vb[0], upper=vb[1], ref=1e2, enforce=speed_enforce)
    ph.add_validity_check("h", lower=-10e3, upper=1000e3)
    ph.add_validity_check("m", lower=1.0)
    return ph


def build_ascent(transcription="multiple", steps=(20, 15), num_path_points=(11, 6), method="rk4",
                 control_interp="pchip", strict_phase1_speed=True, v_f=V_F, h_f=H_F, objective_ref=1e3,
                 fd_in_compute=False, bounds_as_constraints=True, speed_enforce="intervals",
                 altitude_enforce="points"):
    """The ascent Trajectory (not yet set up).

    speed_enforce, altitude_enforce: how the phase-1 path constraints on v and h are enforced
    (Phase.add_path_constraint). The optimum rides v = 1000 m/s at the end of phase 1: checked
    at the path points only, SLSQP pushed the speed past it between them (1003.8 m/s from a
    5.2 deg start) and spent hundreds of iterations trading those hidden peaks; over the
    intervals between path points the bound holds along the path. The 30 km ceiling is not
    active at the optimum (phase 1 ends near 28 km); over intervals it also made the first,
    wild SLSQP steps from the (5.2, 20) deg start end in an infeasible point, so it stays at
    the path points and the refinement reports it along the flown path.
    """
    traj = Trajectory(transcription=transcription, bounds_as_constraints=bounds_as_constraints)
    for (name, cfg), st, npp in zip(PHASES.items(), steps, num_path_points):
        traj.add_phase(name, _phase(name, cfg, st, npp, method, control_interp, strict_phase1_speed, v_f,
                                    fd_in_compute, speed_enforce, altitude_enforce))
    traj.link_phases("airbreathing", "rocket")
    rk = traj.phases["rocket"]
    rk.add_boundary_constraint("h", loc="final", equals=h_f, ref=1e3)
    rk.add_boundary_constraint("v", loc="final", equals=v_f, ref=10.0)
    rk.add_boundary_constraint("gamma", loc="final", equals=0.0, ref=0.01)
    # the mass bound of Table I holds at the end too: the segment-state bounds stop at the last
    # segment's start, and without this the (5, 19) deg start converged to m_p = 201.2 t with a
    # burnout mass of 45.8 t, 4.3 t below the dry mass
    rk.add_boundary_constraint("m", loc="final", lower=M_DRY, ref=objective_ref)
    # ref 1e3 kg: the optimum lies in a long, nearly flat valley (trajectory shapes that differ by
    # less than a kilogram of propellant). SLSQP starts from an identity Hessian, so its tangential
    # steps scale with the objective gradient: with ref 1e4 they were ten times too short and it
    # crept along the valley with the defects never settling below the tolerance. Much smaller refs
    # make the |df| < tol test (tol * ref kg) finer than the propagation's FD derivatives support.
    traj.set_objective("rocket", "m", loc="final", scale=-1.0, offset=M0, ref=objective_ref)
    return traj


def build_problem(transcription="multiple", driver=True, maxiter=300, tol=1e-3, **kw):
    """The ascent Problem with an SLSQP driver.

    tol 1e-3 (SLSQP's test on |df| and on the scaled constraint violations): 1 kg of
    propellant at objective_ref 1e3 kg, and violations of 1 m in final altitude, 1e-2 m/s in
    final speed, 6e-4 deg in final flight-path angle, 1 m / 1e-2 m/s / 1e-5 rad / 0.1 kg in
    the defects. That is finer than the transcription itself: the refined m_p differs from
    the NLP's by 1-5 kg and the refined final altitude by 10-20 m (RK4 error). At 1e-5 (10 g)
    SLSQP kept going along directions on which only that discretisation error changes the
    objective -- the boundary between two rocket segments flown at minimum throttle and zero
    alpha moves without changing the trajectory -- gaining ~6 g per iteration while each long
    tangential step re-opened the defects (to 3e-3 scaled): the default start ran into a
    1000-iteration limit. At 1e-3 it takes 87 iterations, and 43-266 from six perturbed
    starts (phase-1/phase-2 alpha 4.5-5.5 / 19-21 deg).
    """
    traj = build_ascent(transcription, **kw)
    prob = om.Problem(model=traj, reports=False)
    if driver:
        # a line-search trial that makes a propagation diverge is a failed point, not the end of the solve
        prob.driver = BackoffScipyDriver(optimizer="SLSQP", maxiter=maxiter, tol=tol, disp=False)
        prob.driver.declare_coloring()
    prob.setup()
    return prob, traj


def heuristic_laws(v_f=V_F, h_f=H_F, alpha=(5 * DEG, 20 * DEG)):
    """DESIGN.md section 5: phase 1 alpha 5 deg, throttle 1; phase 2 alpha 20 deg, throttle 1
    (alpha: the two phases' angles of attack, rad)."""
    return {
        "airbreathing": PhaseLaw({"alpha": float(alpha[0]), "throttle": 1.0}, max_duration=400.0),
        "rocket": PhaseLaw({"alpha": float(alpha[1]), "throttle": 1.0}, max_duration=2000.0,
                           events=[Event("v = v_f", lambda t, x, v: v["v"] - v_f, 1.0)]),
    }


#: The certification of a refined solution (the transcription issue's acceptance): final-condition
#: errors and the largest relative bound violation along the flown path.
FINAL_TOLERANCES = {"final:h": 50.0, "final:v": 0.5, "final:gamma": 0.01 * DEG}
MAX_VIOLATION = 1e-3


def solve_certified(laws=None, steps=(20, 15), max_rounds=3, growth=1.5, final_tolerances=None,
                    max_violation=MAX_VIOLATION, **build_kw):
    """solve() until the refinement certifies the solution (final_tolerances, default
    FINAL_TOLERANCES, and max_violation).

    A solution the adaptive re-propagation does not certify is mostly the fixed-step grid's
    error (a start that converges to long segments leaves 60 m of RK4 error in the final
    altitude at 20/15 steps). Each further round multiplies every phase's steps per segment
    by `growth` (rounded up to a multiple of its path intervals) and re-solves from the last
    solution, which is grid-independent (segment
    states, control nodes, durations). An NLP that does not converge ends the rounds: a finer
    grid does not mend a diverged iterate. Returns the last round's result with 'rounds':
    [(steps, reasons not certified)] and 'certified'.
    """
    tolerances = FINAL_TOLERANCES if final_tolerances is None else final_tolerances
    rounds, guess, res = [], None, None
    for _ in range(max_rounds):
        prob, traj = build_problem("multiple", steps=steps, **build_kw)
        res = solve(prob, traj, guess=guess, laws=laws)
        if not res["success"]:
            rounds.append((steps, ["the NLP did not converge"]))
            break
        reasons = certify(res["report"], tolerances, max_violation)
        rounds.append((steps, reasons))
        if not reasons:
            break
        _log.info("steps %s not certified: %s", steps, "; ".join(reasons))
        guess = res["solution"]
        # path points sit on step boundaries: keep the steps a multiple of the path intervals
        npp = build_kw.get("num_path_points", (11, 6))
        steps = tuple(int(np.ceil(n * growth / (p - 1))) * (p - 1) for n, p in zip(steps, npp))
    res.update(rounds=rounds, certified=not rounds[-1][1])
    return res


def solve(prob, traj, guess=None, refine_method="DOP853", laws=None):
    """Heuristic start (from `laws`, default heuristic_laws(), unless a guess is given), SLSQP,
    refinement. Returns a result dict."""
    t0 = time.perf_counter()
    if guess is None:
        hr = heuristic_guess(traj, laws or heuristic_laws(), INITIAL)
        guess = hr.guess
    if traj.transcription == "multiple":
        guess = single_to_multiple(traj, guess)
    set_guess(prob, traj, guess)
    t_h = time.perf_counter() - t0
    prob.run_driver()
    t_nlp = time.perf_counter() - t0
    sol = get_guess(prob, traj)
    rep = refine(traj, sol, method=refine_method)
    res = prob.driver.result
    m_f = rep.final_state["rocket"]["m"]
    return {"m_p_nlp": float(prob.get_val("objective.J")[0]), "m_p_refined": float(M0 - m_f),
            "success": bool(res.success), "model_evals": int(getattr(res, "model_evals", -1)),
            "deriv_evals": int(getattr(res, "deriv_evals", -1)), "wall_s": t_nlp,
            "heuristic_s": t_h, "report": rep, "solution": sol}
