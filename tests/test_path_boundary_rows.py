"""A path constraint leaves out the end point that a boundary constraint on the same variable holds (dymos's
rule): for ODE outputs and controls the two were one output's entry already; for a state, the final value is
the propagation's x_final and the path's last point is the same number, so the path row there was a second
constraint of the same gradient. dymos's min-time-to-climb with SLSQP converged only without it
(docs/dymos-examples.md)."""
from __future__ import annotations

import os
import sys

import numpy as np
import openmdao.api as om

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from brachistochrone_ode import BrachistochroneODE  # noqa: E402


def _problem(final=True, initial=False, nseg=3, npath=4):
    from mdo.transcription.phase import Phase
    from mdo.transcription.trajectory import Trajectory
    traj = Trajectory(transcription="multiple")
    ph = Phase(BrachistochroneODE, {}, num_segments=nseg, num_control_nodes=3, steps_per_segment=3,
               method="rk4", num_path_points=npath, control_interp="linear")
    ph.add_state("x", fix_initial=True, ref=10)
    ph.add_state("y", fix_initial=True, ref=10)
    ph.add_state("v", fix_initial=True, ref=10)
    ph.add_control("theta", lower=0.01, upper=3.1, ref=1)
    ph.set_segment_duration_bounds(0.05, 2.0)
    ph.add_parameter("g", 9.80665, units="m/s**2")
    ph.add_path_constraint("y", lower=0.0, upper=12.0, ref=10)
    ph.add_path_constraint("v", lower=0.0, upper=20.0, ref=10)
    if final:
        ph.add_boundary_constraint("y", loc="final", equals=5.0, ref=10)
    if initial:
        ph.add_boundary_constraint("v", loc="initial", lower=0.0, ref=10)
    ph.add_boundary_constraint("x", loc="final", equals=10.0, ref=10)
    ph.add_objective("time")
    traj.add_phase("p0", ph)
    p = om.Problem(model=traj, reports=False)
    p.driver = om.ScipyOptimizeDriver(optimizer="SLSQP")
    p.setup()
    p.final_setup()
    return p


def _indices(p, alias):
    meta = p.driver._cons[alias]
    idx = meta["indices"]
    return None if idx is None else list(idx.as_array())


def test_a_states_final_boundary_constraint_takes_the_last_path_point():
    p = _problem(final=True)
    npts = 3 * 4
    assert _indices(p, "p0.path:y") == list(range(npts - 1))
    assert _indices(p, "p0.path:v") is None  # no boundary constraint on v: every point
    # the row left out is the boundary's own value: x_final is the path's last point
    p.set_val("p0.design.t_duration", [0.5, 0.6, 0.7])
    p.set_val("p0.design.controls:theta", np.array([[0.3, 0.8, 1.2], [1.2, 1.5, 1.7], [1.7, 1.9, 2.0]]))
    p.run_model()
    assert p.get_val("p0.propagate.x_final:y")[-1] == p.get_val("p0.propagate.path:states:y")[-1]


def test_without_the_boundary_constraint_the_path_keeps_every_point_and_initial_ones_take_the_first():
    p = _problem(final=False, initial=True)
    assert _indices(p, "p0.path:y") is None
    assert _indices(p, "p0.path:v") == list(range(1, 3 * 4))
