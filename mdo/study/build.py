"""Study -> OpenMDAO problem: the Trajectory of the study's phases, in multiple or single shooting.

The Trajectory is an ordinary OpenMDAO group, so `build_trajectory` can be used inside a user's own model;
`build_problem` wraps it in a Problem with the study's gradient driver (multiple shooting) or none.
"""
from __future__ import annotations

import numpy as np
import openmdao.api as om
from openmdao.core.driver import Driver

from mdo.optimize.gradient import BackoffScipyDriver
from mdo.study.spec import PhaseStudy, Study
from mdo.transcription.phase import Phase
from mdo.transcription.trajectory import Trajectory

MODES = ("multiple", "single")


def build_phase(study: Study, ph: PhaseStudy, first: bool, steps: int | None = None,
                fed: dict | None = None) -> Phase:
    """fed: {parameter: (value, units)} the vehicle group feeds (values at the start design): parameters
    with derivatives, as they move with the design variables."""
    fed = fed or {}
    steps = ph.steps_per_segment if steps is None else steps
    npath = ph.path_points if steps == ph.steps_per_segment else _path_points(ph, steps)
    phase = Phase(ph.ode_class, ph.ode_options, num_segments=ph.segments, num_control_nodes=ph.control_nodes,
                  steps_per_segment=steps, method=ph.method, control_interp=ph.control_interp,
                  num_path_points=npath, **study.extra.get("phase_options", {}))
    for s in ph.states:
        phase.add_state(s.name, lower=s.lower, upper=s.upper, ref=s.ref, defect_ref=s.defect_ref,
                        fix_initial=first)
    for c in ph.controls:
        phase.add_control(c.name, lower=c.lower, upper=c.upper, ref=c.ref)
    d = ph.duration
    phase.set_segment_duration_bounds(d.lower, d.upper, ref=d.ref)
    pd = ph.phase_duration
    if pd is not None:
        if pd.equals is not None:
            phase.set_time_options(fix_duration=True, duration_val=pd.equals, duration_ref=pd.ref)
        else:
            phase.set_time_options(duration_bounds=(pd.lower, pd.upper), duration_ref=pd.ref)
    for p in ph.parameters:
        if p in fed:
            value, units = fed[p]
            phase.add_parameter(p, value, units=units, derivs=bool(study.vehicle.design_variables))
            continue
        value, units = study.parameters[p]
        phase.add_parameter(p, value, units=units)
    for c in ph.path_constraints:
        phase.add_path_constraint(c.name, lower=c.lower, upper=c.upper, ref=c.ref, enforce=c.enforce)
    for c in ph.boundary_constraints:
        phase.add_boundary_constraint(c.name, loc=c.loc, lower=c.lower, upper=c.upper, equals=c.equals, ref=c.ref)
    for c in ph.validity:
        phase.add_validity_check(c.name, lower=c.lower, upper=c.upper)
    return phase


def _path_points(ph: PhaseStudy, steps: int) -> int:
    """The path points of a grown grid: as many as the study's, on step boundaries."""
    npath = ph.path_points
    while steps % (npath - 1):
        npath -= 1
    return npath


def grown_steps(study: Study, steps: tuple[int, ...], growth: float) -> tuple[int, ...]:
    """Steps per segment of the next certification round: x growth, kept a multiple of the path intervals."""
    return tuple(int(np.ceil(n * growth / (ph.path_points - 1))) * (ph.path_points - 1)
                 for n, ph in zip(steps, study.phases.values()))


def build_trajectory(study: Study, mode: str = "multiple", steps: tuple[int, ...] | None = None) -> Trajectory:
    """The study's Trajectory; with a vehicle group, a VehicleTrajectory (mdo.study.codesign) that feeds it."""
    o = study.objective
    kw = dict(transcription=mode, bounds_as_constraints=study.bounds_as_constraints)
    fed, extra = {}, {}
    if study.vehicle is not None:
        from mdo.study.codesign import VehicleTrajectory, start_parameters

        traj = VehicleTrajectory(study.vehicle, **kw)
        fed = start_parameters(study.vehicle)
        extra = dict(vehicle_terms=o.vehicle_terms, payload_lower=o.payload_lower)
    else:
        traj = Trajectory(**kw)
    steps = steps or tuple(ph.steps_per_segment for ph in study.phases.values())
    for i, (ph, st) in enumerate(zip(study.phases.values(), steps)):
        traj.add_phase(ph.name, build_phase(study, ph, i == 0, st, fed))
    for a, b in study.links:
        traj.link_phases(phases=[a, b])
    traj.set_objective(o.phase, o.name, loc=o.loc, scale=o.scale, offset=o.offset, ref=o.ref,
                       time_weight=o.time_weight, **extra)
    return traj


def gradient_driver(driver: Driver, recorder: str | None = None) -> Driver:
    """A study's gradient driver made ready: total colouring and, given a path, a recorder of the objective
    and the design variables."""
    driver.declare_coloring(show_summary=False, show_sparsity=False)
    if recorder is not None:
        driver.add_recorder(om.SqliteRecorder(recorder))
        driver.recording_options["includes"] = ["*objective*"]
        driver.recording_options["record_desvars"] = True
    return driver


def build_problem(study: Study, mode: str = "multiple", steps: tuple[int, ...] | None = None,
                  driver=True, recorder: str | None = None):
    """(Problem, Trajectory), set up, the study's initial state set. In multiple shooting with driver=True the
    study's gradient driver (SLSQP that backs off from failed trial points, with total colouring); a Driver
    instance is used as it is."""
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, found {mode!r}")
    traj = build_trajectory(study, mode, steps)
    prob = om.Problem(model=traj, reports=False)
    if isinstance(driver, Driver):
        prob.driver = driver
    elif driver and traj.transcription.gradient_nlp:
        n = study.nlp
        prob.driver = gradient_driver(BackoffScipyDriver(optimizer=n.optimizer, maxiter=n.maxiter, tol=n.tol,
                                                         restarts=n.restarts, disp=False), recorder)
    prob.setup()
    set_initial_state(prob, traj, study)
    return prob, traj


def set_initial_state(prob, traj, study: Study) -> None:
    first = next(iter(study.phases))
    pre = traj.pathname + "." if traj.pathname else ""
    traj.phases[first].transcription.set_initial_values(prob, pre, first, study.initial)
