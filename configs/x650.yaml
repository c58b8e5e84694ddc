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
  tilt_deg: 30.0              # the vehicle's tilt, not each angle (PX4 MPC_TILTMAX_AIR)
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
# --controller extended (docs/extended.md): these channels, plus a robust compensator of
# Eq. 8's form on the translational sub-chain ξ'' = b1 (θ + Δθ), in NED, driven by the
# position and the applied attitude; its output shifts the x/y channels' attitude
# reference. It rejects what enters at the acceleration level (wind, a trim or attitude
# bias, a CG offset), which the channels' own compensators cannot (DESIGN §3).
extended:
  f_o: 1.5              # rad/s; delay margin and noise bound it (mavdq analyze, docs/extended.md)
# mavdq identify (without --log): the identification flight. Per channel a doublet train,
# a rest, a multisine, a rest, added to that channel's input while the controller holds the
# hover (docs/identify.md). Amplitudes in the channel's input: rad/s of pitch/roll rate for
# x/y, rad/s of yaw rate, normalised thrust for z. Flown on the mock they stay within 6°
# of tilt and 0.2 m of the hover point; the limits end the excitation (plain hover) if not.
excitation:
  hover_height_m: 1.5
  takeoff_s: 3.0
  settle_s: 3.0
  rest_s: 2.0
  doublets: 4
  doublet_gap_s: 1.0
  multisine_s: 10.0
  multisine_band_hz: [0.3, 4.0]
  multisine_tones: 12
  multisine_fade_s: 1.0
  channels:
    x:   {doublet_amplitude: 0.6, doublet_width_s: 0.15, multisine_amplitude: 0.5}
    y:   {doublet_amplitude: 0.6, doublet_width_s: 0.15, multisine_amplitude: 0.5}
    yaw: {doublet_amplitude: 0.6, doublet_width_s: 0.5, multisine_amplitude: 0.6}
    z:   {doublet_amplitude: 0.06, doublet_width_s: 0.3, multisine_amplitude: 0.05}
  limits: {tilt_deg: 10.0, offset_m: 0.5, yaw_offset_deg: 30.0}
# --controller cascade: a PX4-style baseline (docs/cascade.md), position P -> velocity PID
# -> thrust vector and tilt -> attitude P -> body rates. Every gain is PX4's default
# (PX4-Autopilot src/modules/mc_pos_control/multicopter_position_control_gain_params.yaml,
# multicopter_position_control_limits_params.yaml, multicopter_position_control_params.yaml,
# src/modules/mc_att_control/mc_att_control_params.yaml). Its other limits are the ones
# above, shared with the paper's controller: limits.tilt_deg (PX4 MPC_TILTMAX_AIR, 45°
# there), climb/descent_speed_max_m_s (MPC_Z_VEL_MAX_UP 3 / MPC_Z_VEL_MAX_DN 1.5 m/s),
# thrust_min/max (MPC_THR_MIN 0.12 / MPC_THR_MAX 1), roll_pitch/yaw_rate_dps
# (MC_ROLLRATE_MAX 220 / MC_YAWRATE_MAX 200 °/s), channels.z.model.hover_thrust
# (MPC_THR_HOVER).
cascade:
  xy_p: 0.95             # MPC_XY_P, (m/s)/m
  z_p: 1.0               # MPC_Z_P, (m/s)/m
  xy_vel_p_acc: 1.8      # MPC_XY_VEL_P_ACC, (m/s²)/(m/s)
  xy_vel_i_acc: 0.4      # MPC_XY_VEL_I_ACC, (m/s²)/m
  xy_vel_d_acc: 0.2      # MPC_XY_VEL_D_ACC, (m/s²)/(m/s²)
  z_vel_p_acc: 4.0       # MPC_Z_VEL_P_ACC
  z_vel_i_acc: 2.0       # MPC_Z_VEL_I_ACC
  z_vel_d_acc: 0.0       # MPC_Z_VEL_D_ACC
  veld_lp_hz: 5.0        # MPC_VELD_LP: low-pass on the velocity derivative the D terms use
  xy_vel_max_m_s: 12.0   # MPC_XY_VEL_MAX
  thr_xy_marg: 0.3       # MPC_THR_XY_MARG: thrust kept for horizontal control in vertical saturation
  roll_p: 4.0            # MC_ROLL_P, (rad/s)/rad
  pitch_p: 4.0           # MC_PITCH_P
  yaw_p: 2.8             # MC_YAW_P
  yaw_weight: 0.4        # MC_YAW_WEIGHT: tilt first, yaw at this share of the attitude error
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
estimate:                       # an estimate that resets or disagrees with itself (DESIGN §7)
  reset_min_step_m: 0.1         # a position jump the velocity does not explain, this long or more,
  reset_gate_sigmas: 6.0        # and this many sigmas of the usual innovation: a reset, not noise
  innovation_tau_s: 2.0         # the innovation's sigma is averaged over this long
  velocity_consistency_rad_s: 4.0  # below this, velocity follows the position's own rate of change
  max_gap_s: 0.5                # no reset is inferred across a telemetry gap longer than this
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
  # mavdq's own identity on the link. 255/190 is QGroundControl's and MAVProxy's, and the
  # system ArduPilot takes for its ground station by default (SYSID_MYGCS, MAV_GCS_SYSID
  # from 4.7: with SYSID_ENFORCE=1 it drops every other system's packets). Beside a ground
  # station on the same link, or on a companion computer, give mavdq an id of its own
  # (here, or --source-system and --source-component): the vehicle's system id with
  # component 191 (MAV_COMP_ID_ONBOARD_COMPUTER), which ArduPilot also takes under
  # SYSID_ENFORCE, beats as MAV_TYPE_ONBOARD_CONTROLLER and hides no ground-station loss.
  system_id: 255
  component_id: 190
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
  # arming_delay_s: ArduCopter/config.h ARMING_DELAY_SEC (motors.cpp: no motor output
  # this long after arming), waited out before the mission's take-off starts.
  ardupilot: {guided_mode: GUIDED, guided_timeout_min_s: 0.2, guided_timeout_max_s: 1.0,
              arming_delay_s: 2.0}
  # In flight, ATTITUDE and LOCAL_POSITION_NED are asked for again (at most once per
  # reassert_period_s) when the autopilot sends them below low_rate_fraction of the loop
  # rate over that period, or leaves one silent for silence_share of
  # failsafe.telemetry_timeout_s while its other packets arrive without a sequence gap:
  # another ground station lowered it (autopilots keep one rate per message per link).
  # After max_fruitless_reasserts in a row that did not bring the rates back, it stops.
  streams: {reassert_period_s: 1.0, low_rate_fraction: 0.5, silence_share: 0.75,
            max_fruitless_reasserts: 5}
