# X650-class quadrotor flown through the autopilot's rate loop (DESIGN §2).
#
# Models: the rate loop is a first-order lag with tau (measured on PX4 and
# ArduPilot SITL through an offboard client: 0.046-0.051 s behind 36-44 ms of
# delay; yaw fits tau ≈ 0.3 s). Height input is normalised thrust above hover,
# b_z = g / hover_thrust; hover_thrust is the autopilot's parameter, not the
# truth (PX4 SITL hovers at 0.486 with MPC_THR_HOVER 0.5): the height
# compensator absorbs the difference.
#
# Gains: pole placement on A_i - B_i K_i (scipy.signal.place_poles), see
# docs/gain-design.md, which reproduces every number below:
#   x, y : poles -1.2 ± 0.9j (position, ω_n 1.5 rad/s, ζ 0.8), -5 (attitude), -20
#          (the rate loop's own pole, left where it is so K puts little gain on e_4
#          and the 40 ms delay is not amplified)
#   yaw  : poles -2, -1/tau   (left the rate-loop pole in place)
#   z    : poles -2, -3
# Filter bandwidths f (Eq. 8): the largest f whose loop keeps a delay margin of
# 4x the rate loop's measured 40 ms (x, y, z: >= 160 ms) or 2x yaw's 140 ms
# (>= 280 ms); `mavdq analyze` prints the margins (docs/gain-design.md).
name: x650
description: X650-class quadrotor, rate-level inputs through PX4/ArduPilot offboard
input: rate
loop_rate_hz: 100
reference_feedforward: true
channels:
  x:
    model: {a0: 0.0, a1: 0.0, b1: 9.81, tau: 0.05}
    K: [1.1468, 1.5099, 8.1125, 0.37]
    f: 4.0
  y:
    model: {a0: 0.0, a1: 0.0, b1: 9.81, tau: 0.05}
    K: [1.1468, 1.5099, 8.1125, 0.37]
    f: 4.0
  yaw:
    model: {a0: 0.0, tau: 0.3}
    K: [1.998, 0.599]
    f: 3.0
  z:
    model: {a0: 0.0, a1: 0.0, hover_thrust: 0.55}
    K: [0.3364, 0.2803]
    f: 4.0
limits:
  tilt_deg: 30.0
  tilt_rate_gain: 5.0         # 1/s: the rate command that pulls the angle back inside the limit
  roll_pitch_rate_dps: 120.0
  yaw_rate_dps: 60.0
  thrust_min: 0.08
  thrust_max: 0.95
  # Vertical speed, as PX4's position controller limits it (mc_pos_control params:
  # MPC_Z_VEL_MAX_UP 3 m/s, MPC_Z_VEL_MAX_DN 1 m/s, MPC_Z_VEL_P_ACC 4 (m/s²)/(m/s)).
  climb_speed_max_m_s: 3.0
  descent_speed_max_m_s: 1.0
  vertical_speed_gain: 4.0    # 1/s: near a limit the height command is held to gain·(limit − speed)
failsafe:
  telemetry_timeout_s: 0.2
  stale_land_after_s: 1.0
  link_loss_s: 3.0              # no autopilot HEARTBEAT this long: stop commanding
  link_resume_wait_s: 30.0      # with --resume: wait this long for the link to return
samples:                        # telemetry beyond these is rejected, counted, never flown on
  max_position_m: 10000.0       # |x|, |y|, |z| of LOCAL_POSITION_NED
  max_speed_m_s: 100.0          # |vx|, |vy|, |vz|
  max_body_rate_dps: 2000.0     # |p|, |q|, |r| of ATTITUDE (≈ 35 rad/s, beyond any gyro range in use)
  max_angle_deg: 180.0          # |roll|, |pitch|, |yaw|
  reboot_time_drop_s: 1.0       # time_boot_ms falling further than this is a reboot
geofence:                       # relative to the take-off point; a mission may override it
  shape: cylinder
  radius_m: 30.0
  height_max_m: 20.0
  margin_m: 1.0                 # the reference stays this far inside
  land_after_s: 3.0             # the mission pushing out this long -> land
fence_brake:                    # the geofence's brake; its lag and decelerations come from the
                                # channels' A_H and the limits above (mavdq.service.geofence)
  response_delay_s: 0.04        # setpoint -> rate loop: 36-44 ms on PX4 and ArduPilot SITL (DESIGN §7)
flight:
  estimate_timeout_s: 60.0      # ArduPilot SITL takes ~40 s after boot, PX4 SIH ~3 s
  liftoff_height_m: 0.08
  hold_before_land_s: 2.0
  land_timeout_s: 30.0
  log_flush_period_s: 0.5
link:
  heartbeat_period_s: 1.0       # GCS HEARTBEAT, MAVLink's 1 Hz
  connect_timeout_s: 5.0
  target_timeout_s: 10.0        # wait for the autopilot's HEARTBEAT
  mode_change_timeout_s: 3.0
  setpoint_stream_timeout_s: 2.0
  tlog_flush_period_s: 0.5
  # A request is sent again every timeout_s until its answer comes (COMMAND_ACK; for
  # MAV_CMD_REQUEST_MESSAGE the message itself; PARAM_VALUE), at most retries times more:
  # short and many, so a lossy radio link loses time, not the request (4 s in all).
  command: {timeout_s: 0.25, retries: 15, in_progress_timeout_s: 10.0}
  params: {timeout_s: 0.25, retries: 15}
  # COM_OF_LOSS_T accepted range: PX4 default 1.0 s (commander_params.c)
  px4: {offboard_loss_timeout_min_s: 0.2, offboard_loss_timeout_max_s: 2.0}
  # GUID_TIMEOUT accepted range: ArduPilot default 3 s (ArduCopter/Parameters.cpp), too
  # long to keep flying the last body rates: set to 1 s by --set-params
  ardupilot: {guided_mode: GUIDED, guided_timeout_min_s: 0.2, guided_timeout_max_s: 1.0}
