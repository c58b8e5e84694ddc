# Mock autopilot plant: an X650-class quadrotor with PX4-like inner loops.
#
# Airframe: PX4's Gazebo x500 as the stand-in (DESIGN §7), from
#   PX4-Autopilot Tools/simulation/gz/models/x500/model.sdf
# Inner loops: PX4 src/lib/rate_control, mc_att_control, control_allocator.
# Frames NED / body FRD, SI units; degrees only where a key says _deg.
#
# What real SITL shows an offboard client (DESIGN §7), and what this file gives
# (identified, not asserted: tests/sim/test_physics_identification.py fits a
# first-order-plus-delay model to simulated rate steps from hover, 0.4 s window
# for roll/pitch, 2 s for yaw):
#   roll/pitch rate   SITL: tau 0.046-0.051 s behind 36-44 ms, PX4 overshoots ~20 %
#                     mock: tau 0.049 s behind 37.5-39.4 ms (rate-loop phase), peak +10 %
#                     (+ telemetry.latency_s 2 ms on the MAVLink side: ~40 ms seen by a client)
#   yaw rate          SITL: acceleration-limited; first-order fit tau ~0.3 s, delay ~0.14 s
#                     mock: 0.5 rad/s step -> tau 0.304 s, delay 0.139-0.141 s
#                     (acceleration-limited, so bigger steps fit slower: 1 rad/s -> 0.35 / 0.21)
#   hover thrust      SITL: true value differs from the parameter (PX4 0.486 vs 0.5)
#                     mock: true 0.574, reported_hover_thrust 0.55
#   ATTITUDE gaps     SITL: up to ~170 ms on a loaded machine
#                     mock: scenario `default`, telemetry.gap_max_s 0.17
plant:
  physics_rate_hz: 500

  airframe:
    mass_kg: 2.0
    inertia_kg_m2: [0.02166666666666667, 0.02166666666666667, 0.04]
    # PX4 quad-X motor order (CA_ROTOR0..3 of airframe 4001_gz_x500); positions
    # from the x500 SDF (Gazebo FLU y flipped to FRD).
    rotors:
      - {position_m: [0.174, 0.174], direction: ccw}    # 0 front right
      - {position_m: [-0.174, -0.174], direction: ccw}  # 1 rear left
      - {position_m: [0.174, -0.174], direction: cw}    # 2 front left
      - {position_m: [-0.174, 0.174], direction: cw}    # 3 rear right
    # SDF motorConstant 8.54858e-06 N/(rad/s)^2 x maxRotVelocity 1000 rad/s squared:
    # 4 x 8.549 N = 34.19 N for 19.61 N of weight -> true hover thrust 0.574.
    max_thrust_per_motor_n: 8.54858
    moment_constant_m: 0.016         # SDF momentConstant: yaw drag torque per newton
    # SDF rotorDragCoefficient 8.06e-5 x ~760 rad/s at hover x 4 rotors ~ 0.25 N/(m/s)
    # in the rotor plane; a little along body z.
    linear_drag_n_per_m_s: [0.25, 0.25, 0.10]

  motors:
    time_constant_up_s: 0.0125       # SDF timeConstantUp
    time_constant_down_s: 0.025      # SDF timeConstantDown

  # What MPC_THR_HOVER / MOT_THST_HOVER report: deliberately not the true 0.574,
  # as on SITL (PX4 0.486 vs 0.5, ArduPilot 0.367 vs 0.39).
  reported_hover_thrust: 0.55

  inner_loop:
    rate_hz: 250                     # must divide physics_rate_hz
    setpoint_delay_s: 0.027          # MAVLink -> uORB -> rate loop transport; tuned, see top
    torque_input_delay_s: 0.0        # in-process torque input (the paper's interface)

  # PX4 MC_ROLLRATE_* / MC_PITCHRATE_* / MC_YAWRATE_* form. PX4's defaults are
  # P 0.15/0.15/0.2, I 0.2/0.2/0.1; P and I tuned here to land on the SITL figures.
  rate_control:
    p: [0.135, 0.135, 0.24]
    i: [0.3, 0.3, 0.1]
    d: [0.003, 0.003, 0.0]
    ff: [0.0, 0.0, 0.0]
    integrator_limit: [0.3, 0.3, 0.3]  # MC_RR_INT_LIM, MC_PR_INT_LIM, MC_YR_INT_LIM
    gyro_cutoff_hz: 40.0             # IMU_GYRO_CUTOFF (first order here)
    dterm_cutoff_hz: 30.0            # IMU_DGYRO_CUTOFF (first order here)
    rate_limit_deg_s: [220.0, 220.0, 200.0]  # MC_ROLLRATE_MAX, MC_PITCHRATE_MAX, MC_YAWRATE_MAX
    # Setpoint shaping (ArduPilot ATC_ACCEL_*_MAX style), 0 = off: 150 deg/s^2 on yaw
    # is what makes the yaw fit land on the SITL figure.
    accel_limit_deg_s2: [0.0, 0.0, 150.0]

  attitude_control:                  # PX4 MC_ROLL_P, MC_PITCH_P, MC_YAW_P, MC_YAW_WEIGHT
    p: [6.5, 6.5, 2.8]
    yaw_weight: 0.4
    rate_limit_deg_s: [220.0, 220.0, 200.0]

  allocation:
    yaw_margin: 0.15                 # PX4 ControlAllocationSequentialDesaturation MINIMUM_YAW_MARGIN

  angle_boost:                       # ArduPilot AC_AttitudeControl_Multi::get_throttle_boosted
    enabled: false                   # the ArduPilot face turns it on (GUID_OPTIONS bit 3)
    min_cos_tilt: 0.1
    inverted_gain: 10.0

# Disturbance scenarios. Every field is off unless set; `base: NAME` merges a
# scenario underneath (its keys first, this one's on top).
scenarios:
  calm:
    description: everything off - a perfect vehicle on a still day

  default:
    description: what PX4/ArduPilot SITL shows an offboard client
    sensors:                         # EKF-like output noise, small
      position_noise_m: 0.005
      velocity_noise_m_s: 0.01
      attitude_noise_rad: 0.001
      rate_noise_rad_s: 0.003
    telemetry:
      latency_s: 0.002               # local UDP
      gap_probability: 0.05          # per second
      gap_max_s: 0.17                # ATTITUDE gaps up to ~170 ms

  wind:
    description: steady 1.0 N north + 0.5 N east wind force
    wind: {force_ned_n: [1.0, 0.5, 0.0]}

  gust:
    description: 1-cosine gust, 3 N east peak, 1.5 s long, 12 s after arming
    gust: {start_s: 12.0, duration_s: 1.5, peak_force_ned_n: [0.0, 3.0, 0.0]}

  turbulence:
    description: Dryden-style turbulence, moderate, carried past at 5 m/s (no steady wind; that is `wind`)
    turbulence:
      sigma_m_s: [1.5, 1.5, 0.7]
      length_scale_m: [30.0, 30.0, 10.0]
      mean_wind_m_s: 5.0  # sets the gusts' time scale (L / V): no steady wind is applied

  mass_error:
    description: payload 20 % heavier, inertia 15 % larger than the nominal model
    model_error: {mass_factor: 1.2, inertia_factor: [1.15, 1.15, 1.15]}

  cg_offset:
    description: centre of gravity 2 cm forward, 1 cm left of the rotor centre
    cg_offset_m: [0.02, -0.01, 0.0]

  motor_loss:
    description: motor 0 (front right) delivers 85 % of its thrust
    motor_efficiency: [0.85, 1.0, 1.0, 1.0]

  noisy:
    description: default, with much noisier and biased sensors
    base: default
    sensors:
      position_noise_m: 0.05
      position_bias_m: [0.1, -0.05, 0.02]
      velocity_noise_m_s: 0.05
      attitude_noise_rad: 0.01
      attitude_bias_rad: [0.005, -0.005, 0.01]
      rate_noise_rad_s: 0.02
      rate_bias_rad_s: [0.005, 0.0, -0.005]

  estimator:
    description: >-
      a navigation estimate like PX4 SIH's: position wandering 0.15 m RMS from the
      truth, an independent 0.15 m/s velocity error, a 0.2-0.5 m position reset every
      15 s on average
    base: default
    estimator:
      position_wander_m: 0.15
      position_wander_tau_s: 20.0
      velocity_error_m_s: 0.15
      velocity_error_tau_s: 3.0
      reset_interval_s: 15.0
      reset_step_m: [0.2, 0.5]

  estimator_reset:
    description: default, with one 0.5 m north reset of the position estimate 12 s after arming
    base: default
    estimator:
      scheduled: [{at_s: 12.0, step_m: [0.5, 0.0, 0.0]}]

  attitude_bias:
    description: >-
      default, with the attitude estimate 0.3 deg off in roll and pitch (a trim or
      estimate bias: the acceleration-level offset ArduPilot SITL shows in calm air)
    base: default
    sensors:
      attitude_bias_rad: [0.005236, 0.005236, 0.0]

  estimate_tilt:
    description: >-
      default, with the attitude estimate tilted 0.3 deg about north and east, fixed in
      NED (an inertial attitude error keeps its direction while the body yaws; one from
      an accelerometer bias turns with the body, as attitude_bias): attitude_bias's calm
      offset at heading north, and the yaw-turn transients ArduPilot SITL shows on the
      waypoints mission, which the body-frame bias does not make
    base: default
    sensors:
      attitude_tilt_ned_rad: [0.005236, 0.005236]

  combined:
    description: wind + turbulence + mass_error + motor_loss + noisy + estimator at once
    base: noisy
    wind: {force_ned_n: [1.0, 0.5, 0.0]}
    turbulence:
      sigma_m_s: [1.5, 1.5, 0.7]
      length_scale_m: [30.0, 30.0, 10.0]
      mean_wind_m_s: 5.0  # sets the gusts' time scale (L / V): no steady wind is applied
    model_error: {mass_factor: 1.2, inertia_factor: [1.15, 1.15, 1.15]}
    motor_efficiency: [0.85, 1.0, 1.0, 1.0]
    estimator:
      position_wander_m: 0.15
      position_wander_tau_s: 20.0
      velocity_error_m_s: 0.15
      velocity_error_tau_s: 3.0
      reset_interval_s: 15.0
      reset_step_m: [0.2, 0.5]

