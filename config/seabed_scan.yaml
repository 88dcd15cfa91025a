# The seed paper's simulation study (section 5): five Seabotix LBV150 vehicles
# scan the seabed along a compass-box search, holding a 1 m square with the
# leader at its centre, in a 0.1-0.3 m/s current of slowly varying direction.
name: seabed_scan
seed: 7
duration_s: 190          # formation forms (0-20 s), then the whole search (143 s on schedule, ~21 s more: turns at 25 deg/s)
vehicle: lbv150          # the vehicle class: auv_formation/vehicles/lbv150.yaml (Table 1), bluerov2, or a vehicle file
settle_time_s: 25        # steady-state spec checked after exp(-t/5) has decayed
physics_rate_hz: 25      # RK4 step; a whole multiple of controller.rate_hz

fleet:
  vehicles: 5
  leader: 0
  formation: {kind: square, side_m: 1.0}
  edges: [[0, 1], [0, 2], [0, 3], [1, 2], [1, 4], [2, 3], [3, 4]]   # Figure 5

initial:                 # start near the formation, at rest
  depth_m: 10.0
  depth_jitter_m: 0.1
  position_jitter_m: 0.1
  heading_deg: 0.0
  heading_jitter_deg: 20.0

controller:
  law: ppc               # ppc (this project's), paper (eqs. 10-17 alone), gradient (-k_G R^T e): docs/control.md
  dims: 2                # formation in the horizontal plane, depth by PID
  rate_hz: 25
  funnel:                # the paper's performance specification
    safety_distance_m: 0.4
    sensing_range_m: 4.0
    steady_state_error_m: 0.1
    decay_rate_per_s: 0.2
    give_up_after_s: 3.0     # an edge measured outside its funnel this long leaves the law (a dead neighbour)
    recovery_speed_mps: 0.1  # ...but still pulls towards d* at up to this speed; rejoins within half its funnel
  gains: {k_E: 0.005, k_E_neighbours: 0, k_E_leader: 0.7, k_P: 1.0, k_I: 2.0, k_F: 1.0}   # one rule for every mission (k_V: from the vehicle's mass): docs/control.md
  velocity_funnel: {rho_inf_mps: [0.4, 0.4, 0.4], decay_rate_per_s: 0.5, initial_margin: 2.0, initial_min_mps: 0.6}
  yaw: {k_psi: 1.0, k_r: 0.6, blend_speed_mps: 0.1}
  depth: {target_m: 10.0, k_p: 40.0, k_i: 8.0, k_d: 30.0, integral_limit_n: 5.0}
  limits: {max_speed_mps: 1.0}   # force and torque: the vehicle's thrusters
  predictor:             # latency compensation of the velocity loop from the vehicle's own commands (docs/control.md)
    horizon_s: 0.08          # real time: commands may act up to two periods late
    lockstep_horizon_s: 0.0  # lockstep (and in process): the simulator waits for every command
    # its model (mass_kg, damping_n_s_per_m, quadratic_damping_n_s2_per_m2): the vehicle file's

trajectory:
  kind: compass_box
  leg_m: 3.0
  legs: 8
  corner_cut_m: 1.2
  speed_mps: 0.5
  start_time_s: 20.0     # hold station while the formation forms
  ramp_time_s: 8.0
  origin_m: [0.0, 0.0]
  heading_deg: 0.0
  depth_m: 10.0

current:
  min_speed_mps: 0.1
  max_speed_mps: 0.3
  direction_swing_deg: 60.0
  period_s: [60.0, 400.0]
  mean_direction_deg: null   # drawn from the seed

thrusters:               # what the thrusters give, whatever is asked: max_force_n, max_torque_nm from the vehicle file
  latency_s: 0.0         # a command acts this long after the step it answers (whole control periods);
                         # the plain loop keeps its spec at 0.04 and breaks at 0.08, the predictor
                         # (controller.predictor) keeps it at 0.08 (docs/control.md, "Late commands")
  jitter_s: 0.0          # ...and this much later still (whole periods) for a share of the steps:
  jitter_share: 0.0      # what a loaded machine does to a real-time mission
