# Seabotix LBV150, the seed paper's vehicle: its Table 1 (mass plus added mass, linear and quadratic damping,
# Fossen's signs), the paper's thrust of 20-30 N per axis, and MANUAL_CONTROL's full stick at that thrust
# (what the project's stand-in autopilot, python -m auv_sim.mavsim, maps a stick onto).
name: lbv150
source: "Seed paper, Robust Formation Control for Multiple Underwater Vehicles, Table 1 (Seabotix LBV150)"
model:
  m_x: 9.7532        # kg, m + X_udot
  m_y: 8.6636        # kg, m + Y_vdot
  m_z: 10.898        # kg, m + Z_wdot
  I_z: 0.1589        # kg m^2, I_z + N_rdot
  X_u: -8.6040       # N s/m
  Y_v: -18.1106
  Z_w: -17.1828
  N_r: -1.4146       # N m s/rad
  X_uu: -17.8534     # N s^2/m^2
  Y_vv: -1.0594
  Z_ww: -3.6482
  N_rr: -10.3483     # N m s^2/rad^2
  W_minus_B: -1.1881 # N; negative: positively buoyant
thrusters:
  max_force_n: [30.0, 30.0, 30.0]   # surge, sway, heave
  max_torque_nm: 5.0
sticks:              # the force (torque) at full MANUAL_CONTROL stick, per axis
  max_force_n: [30.0, 30.0, 30.0]
  max_torque_nm: 5.0
