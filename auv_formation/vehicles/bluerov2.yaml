# Blue Robotics BlueROV2 Heavy (eight T200 thrusters, four of them vectored in the horizontal plane).
# Model: the published identification of von Benzon, Sorensen, Uth, Jouffroy, Liniger and Pedersen, "An
# Open-Source Benchmark Simulator: Control of a BlueROV2 Underwater Robot", J. Mar. Sci. Eng. 10(12) 1898
# (2022), its parameter table: m = 13.5 kg, I_z = 0.37 kg m^2, added mass 6.36 / 7.12 / 18.68 kg and 0.222
# kg m^2, linear damping 13.7 / 0 / 33 / 0, quadratic 141 / 217 / 190 / 1.5. Net buoyancy from its volume
# 0.0134 m^3 in sea water (1028 kg/m^3): W - B = 9.82 (13.5 - 1028 * 0.0134) = -2.70 N (rises slowly).
# Thrust: a T200 at 16 V gives 4.1 kgf in reverse, its weaker direction (Blue Robotics' datasheet), 40 N;
# alone on an axis the four vectored thrusters at 45 deg give 4 * 40 * cos 45 = 113 N in surge and sway, the
# four vertical ones 160 N in heave, and yaw 4 * 40 * 0.19 m (their lever arm) = 30 N m: each axis alone, as
# the simulator's per-axis limits model it (in a turn an axis shares its thrusters with yaw).
name: bluerov2
source: "von Benzon et al., An Open-Source Benchmark Simulator: Control of a BlueROV2 Underwater Robot, J. Mar. Sci. Eng. 10(12):1898, 2022 (BlueROV2 Heavy)"
model:
  m_x: 19.86         # 13.5 + 6.36
  m_y: 20.62         # 13.5 + 7.12
  m_z: 32.18         # 13.5 + 18.68
  I_z: 0.592         # 0.37 + 0.222
  X_u: -13.7
  Y_v: 0.0
  Z_w: -33.0
  N_r: 0.0
  X_uu: -141.0
  Y_vv: -217.0
  Z_ww: -190.0
  N_rr: -1.5
  W_minus_B: -2.70
thrusters:
  max_force_n: [113.0, 113.0, 160.0]
  max_torque_nm: 30.0
sticks:              # full stick at the same forces: ArduSub's pilot gain at 1 (JS_GAIN_DEFAULT); measure it
  max_force_n: [113.0, 113.0, 160.0]   # with python -m auv_sim.identify --autopilot ardusub:PATH
  max_torque_nm: 30.0
