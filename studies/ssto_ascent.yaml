# The paper's test case (Maddock & Minisci, Table I): a single-stage spaceplane from 5 km and 400 m/s to a
# 100 km circular equatorial orbit, an air-breathing phase then a rocket phase; minimum propellant.
# This file uses the strict reading of the phase-1 speed bound: v <= 1000 m/s along the whole flown path.
# studies/ssto_ascent_paper.yaml is the same case with the bound on the segment initial states only.
study: ssto_ascent
description: SSTO ascent to a 100 km orbit, minimum propellant (v <= 1000 m/s along the phase-1 path)

constants:
  R_e: 6378.137 km          # WGS-84 equatorial radius: the states hold the radius r, the bounds speak of h
  v_f: 7377.9 m/s           # circular speed at 100 km relative to the rotating Earth (WGS-84 + J2-J4)
  m0: 2.47e5 kg             # mass at the start of the ascent
  m_gtow: 2.6e5 kg
  m_dry: 50.1e3 kg          # the vehicle model's dry mass at S_ref 300 m^2, F_vac 4 MN, 50 kg/s

vehicle:
  parameters:
    S_ref: 300 m**2
    F_vac: 4 MN
    Isp: 450 s
    A_e: 7 m**2
    m_dry: m_dry            # thrust and propellant flow fade to zero below it (propellant depletion)

initial: {r: R_e + 5 km, lon: 0 deg, lat: 0 deg, v: 400 m/s, gamma: 6 deg, chi: 90 deg, m: m0}

phases:
  airbreathing:
    ode: disciplines.ode:SpaceplaneODE
    ode_options: {mode: airbreathing}
    segments: 2
    control_nodes: 5
    steps_per_segment: 20
    path_points: 11
    method: rk4
    states:
      r:     {lower: R_e + 4 km, upper: R_e + 30 km, ref: 10 km, defect_ref: 1 km}
      lon:   {lower: -180 deg, upper: 180 deg, ref: 0.1 rad, defect_ref: 0.01 rad}
      lat:   {lower: -45 deg, upper: 45 deg, ref: 0.01 rad, defect_ref: 0.001 rad}
      v:     {lower: 200 m/s, upper: 1000 m/s, ref: 1000 m/s, defect_ref: 10 m/s}
      gamma: {lower: -90 deg, upper: 90 deg, ref: 0.1 rad, defect_ref: 0.01 rad}
      chi:   {lower: -180 deg, upper: 180 deg, ref: 0.1 rad, defect_ref: 0.01 rad}
      m:     {lower: m_dry, upper: m_gtow, ref: 10 t, defect_ref: 100 kg}
    controls:
      alpha:    {lower: 0 deg, upper: 40 deg, ref: 0.1 rad}
      throttle: {lower: 0.8, upper: 1}
    segment_duration: {lower: 10 s, upper: 200 s, ref: 100 s}
    path_constraints:
      h: {lower: 4 km, upper: 30 km, ref: 1 km}
      # the optimum rides this bound at the end of the phase: enforced over each interval between path
      # points, so that it holds between them too
      v: {lower: 200 m/s, upper: 1000 m/s, ref: 100 m/s, enforce: intervals}
    validity:
      h: {lower: -10 km, upper: 1000 km}
      m: {lower: 1 kg}
      # the point-mass equations divide by the speed: through v = 0 the flight-path and heading rates
      # are meaningless (candidates looped at v < 0 and were graded on their final conditions)
      v: {lower: 1 m/s}

  rocket:
    ode: disciplines.ode:SpaceplaneODE
    ode_options: {mode: rocket}
    segments: 4
    control_nodes: 5
    steps_per_segment: 15
    path_points: 6
    method: rk4
    states:
      r:     {lower: R_e + 5 km, upper: R_e + 120 km, ref: 10 km, defect_ref: 1 km}
      lon:   {lower: -180 deg, upper: 180 deg, ref: 0.1 rad, defect_ref: 0.01 rad}
      lat:   {lower: -45 deg, upper: 45 deg, ref: 0.01 rad, defect_ref: 0.001 rad}
      v:     {lower: 200 m/s, upper: 2 * v_f, ref: 1000 m/s, defect_ref: 10 m/s}
      gamma: {lower: -90 deg, upper: 90 deg, ref: 0.1 rad, defect_ref: 0.01 rad}
      chi:   {lower: -180 deg, upper: 180 deg, ref: 0.1 rad, defect_ref: 0.01 rad}
      m:     {lower: m_dry, upper: m_gtow, ref: 10 t, defect_ref: 100 kg}
    controls:
      alpha:    {lower: 0 deg, upper: 60 deg, ref: 0.1 rad}
      throttle: {lower: 0.4, upper: 1}
    segment_duration: {lower: 50 s, upper: 500 s, ref: 100 s}
    path_constraints:
      h: {lower: 5 km, upper: 120 km, ref: 1 km}
    validity:
      h: {lower: -10 km, upper: 1000 km}
      m: {lower: 1 kg}
      v: {lower: 1 m/s}
    final_constraints:
      h:     {equals: 100 km, ref: 1 km}
      v:     {equals: v_f, ref: 10 m/s}
      gamma: {equals: 0 deg, ref: 0.01 rad}
      m:     {lower: m_dry, ref: 1 t}     # the burnout mass is at least the dry mass

links: [[airbreathing, rocket]]

objective:
  label: propellant m_p
  phase: rocket
  name: m
  loc: final
  scale: -1          # m_p = m0 - m_final
  offset: m0
  # the optimum lies in a long, nearly flat valley; with a 1 t reference SLSQP's first steps along it are
  # the right length (10 t made it creep, much smaller makes its |df| test finer than the derivatives)
  ref: 1 t

heuristic:
  laws:
    airbreathing:
      controls: {alpha: 5 deg, throttle: 1}
      max_duration: 400 s
    rocket:
      controls: {alpha: 20 deg, throttle: 1}
      max_duration: 2000 s
      stop_when: {v: ">= v_f"}

aidea:
  runs: 10
  seed: 1
  max_evals: 120000
  preset: maddock2018
  n_c: 3

random:
  runs: 20
  seed: 1000

nlp:
  optimizer: SLSQP
  maxiter: 300
  tol: 1e-3          # 1 kg of propellant at the 1 t objective reference: finer than the RK4 grid's own error
  # far-from-feasible first guesses (segments stopped at the model's domain edge, the final mass at the
  # depletion floor) stall SLSQP; IPOPT converges most of them (docs/study-format.md, nlp)
  fallback: ipopt
  fallback_tol: 1e-3

certification:
  final_tolerances: {h: 50 m, v: 0.5 m/s, gamma: 0.01 deg}
  max_violation: 0.1 %
  max_rounds: 3
  growth: 1.5

outputs:
  dir: results/ssto_ascent
  plot: {altitude: h, speed: v, flight_path_angle: gamma, mass: m, downrange_radius: R_e}
