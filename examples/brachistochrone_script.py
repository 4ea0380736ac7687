"""An OpenMDAO problem script built on a user's own ODE (docs/tutorial.md, part 2).

The brachistochrone from (0, 10) m to (10, 5) m in the least time, with the platform's Phase and
Trajectory groups: a heuristic first guess (a constant control law flown until x = 10 m), the
multiple-shooting NLP with OpenMDAO's SLSQP, then an adaptive re-propagation that checks the
answer. The exact minimum time is the cycloid's, 1.8016 s.

Run from the repository root:  .venv/bin/python examples/brachistochrone_script.py
OpenMDAO's own files (the total-derivative colouring) go to a temporary folder.
"""
import tempfile
import warnings

import numpy as np
import openmdao.api as om
from openmdao.utils.om_warnings import OpenMDAOWarning

from brachistochrone_ode import BrachistochroneODE
from mdo.propagation.adaptive import Event
from mdo.transcription.guess import get_guess, set_guess
from mdo.transcription.heuristic import PhaseLaw, heuristic_guess
from mdo.transcription.phase import Phase
from mdo.transcription.refine import certify, refine
from mdo.transcription.trajectory import Trajectory

# --- the phase: one ODE over 4 segments, 3 control nodes each, 8 RK4 steps a segment -----------
phase = Phase(BrachistochroneODE, {}, num_segments=4, num_control_nodes=3, steps_per_segment=8,
              method="rk4", num_path_points=3)
phase.add_state("x", fix_initial=True, upper=20.0, ref=10.0)   # model units: m, m/s, rad, s
phase.add_state("y", fix_initial=True, ref=10.0)
phase.add_state("v", fix_initial=True, ref=10.0)
phase.add_control("theta", lower=0.01, upper=np.radians(178.0), ref=1.0)
phase.set_segment_duration_bounds(0.05, 2.0, ref=1.0)          # each segment's duration, s
phase.add_parameter("g", 9.80665, units="m/s**2")
phase.add_boundary_constraint("x", loc="final", equals=10.0, ref=10.0)
phase.add_boundary_constraint("y", loc="final", equals=5.0, ref=10.0)

# --- the trajectory: phases, links between them, the objective ---------------------------------
traj = Trajectory(transcription="multiple")
traj.add_phase("descent", phase)
traj.set_objective(time_weight=1.0)                             # J = total time

# OpenMDAO's notices about its own internals (deprecations, solver relevance) are not for this script
warnings.filterwarnings("ignore", category=OpenMDAOWarning)
warnings.filterwarnings("ignore", category=DeprecationWarning)

# The trajectory is an ordinary group: here it sits in the user's own model next to an ExecComp.
workdir = tempfile.TemporaryDirectory()
prob = om.Problem(reports=False, work_dir=workdir.name)
prob.model.add_subsystem("traj", traj)
prob.model.add_subsystem("mean_speed", om.ExecComp("u = 10.0 / T"))  # J has no units: nor has this
prob.model.connect("traj.objective.J", "mean_speed.T")
prob.driver = om.ScipyOptimizeDriver(optimizer="SLSQP", tol=1e-8, maxiter=200, disp=False)
prob.driver.declare_coloring(show_summary=False, show_sparsity=False)
prob.setup()

# --- a first guess: theta = 60 deg, flown until x reaches 10 m ----------------------------------
law = PhaseLaw({"theta": np.radians(60.0)}, max_duration=3.0,
               events=[Event("x >= 10 m", lambda t, x, out: out["x"] - 10.0, 1.0)])
start = heuristic_guess(traj, {"descent": law}, initial={"x": 0.0, "y": 10.0, "v": 0.0},
                        parameters={"g": np.array([9.80665])})
print(f"first guess: {start.phases[0]['duration']:.4f} s, stopped by {start.phases[0]['event']}")
set_guess(prob, traj, start.guess)

# --- the NLP ------------------------------------------------------------------------------------
prob.run_driver()
T = float(prob.get_val("traj.objective.J")[0])
print(f"NLP converged: {bool(prob.driver.result.success)}")
print(f"minimum time: {T:.5f} s (cycloid: 1.8016 s)")
print(f"mean speed along x: {float(prob.get_val('mean_speed.u')[0]):.4f} m/s")

# --- check the answer with an adaptive re-propagation (DOP853, rtol 1e-9) ------------------------
report = refine(traj, get_guess(prob, traj))
problems = certify(report, {"final:x": 1e-3, "final:y": 1e-3}, max_violation=1e-3)
print("certified" if not problems else "not certified: " + "; ".join(problems))
prob.cleanup()
workdir.cleanup()
