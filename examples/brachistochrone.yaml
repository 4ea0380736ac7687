# The tutorial's study (docs/tutorial.md): the brachistochrone from (0, 10) m to (10, 5) m in the least time.
# The exact answer is the cycloid's, 1.8016 s. Run it from the repository root with the examples folder on
# the Python path, so that the ODE's module imports:
#   PYTHONPATH=examples .venv/bin/mdo run examples/brachistochrone.yaml
study: brachistochrone
description: brachistochrone, minimum time (the tutorial's study)

vehicle:
  parameters:
    g: 9.80665 m/s**2               # an input of the ODE, held fixed

initial: {x: 0 m, y: 10 m, v: 0 m/s}

phases:
  descent:
    ode: brachistochrone_ode:BrachistochroneODE
    segments: 4
    control_nodes: 3
    steps_per_segment: 8
    path_points: 3
    method: rk4
    states:
      x: {upper: 20 m, ref: 10 m}
      y: {ref: 10 m}
      v: {ref: 10 m/s}
    controls:
      theta: {lower: 0.01 rad, upper: 178 deg, ref: 1 rad}
    segment_duration: {lower: 0.05 s, upper: 2 s, ref: 1 s}
    final_constraints:
      x: {equals: 10 m, ref: 10 m}
      y: {equals: 5 m, ref: 10 m}

objective: {time_weight: 1, label: time of flight}

heuristic:
  laws:
    descent:
      controls: {theta: 60 deg}
      max_duration: 3 s
      stop_when: {x: ">= 10 m"}

aidea: {runs: 2, seed: 1, max_evals: 1500, n_c: 2}
random: {runs: 2, seed: 100}

nlp: {maxiter: 200, tol: 1e-8}

certification:
  final_tolerances: {x: 1 mm, y: 1 mm}
  max_violation: 0.1 %

outputs:
  dir: results/brachistochrone
  figures: [png]
  plot: {altitude: y, speed: v, flight_path_angle: theta, mass: v}
