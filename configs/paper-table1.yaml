# The paper's own controller: Table 1 parameters and the gains of Section 5, f_i = 1.
#
# Torque level (the paper's u_1..u_4), flown on the mock plant through its
# in-process torque input. Kept exactly as printed, including K_z = [2.5 45],
# which puts a height pole at about -0.056 rad/s (an 18 s time constant);
# `mavdq analyze` warns about it (DESIGN §3).
name: paper-table1
description: the paper's Table 1 and Section 5 gains (X650, torque-level inputs)
input: torque
# The paper does not state its loop rate. K_z's fast pole (-441 rad/s) makes the
# discretised loop unstable below about 220 Hz (spectral radius 1.21 at 200 Hz,
# 0.99978 at 250 Hz); 500 Hz, the mock plant's physics rate, keeps it at 0.99989
# with |p|·dt = 0.88. `mavdq analyze` shows it.
loop_rate_hz: 500
reference_feedforward: false
channels:
  x:
    model: {a0: 0.0, a1: 0.0, b1: 9.81, a2: 0.0, a3: 0.0, b2: 9.7}
    K: [1.0, 3.0, 6.0, 2.0]
    f: 1.0
  y:
    model: {a0: 0.0, a1: 0.0, b1: 9.81, a2: 0.0, a3: 0.0, b2: 9.2}
    K: [1.0, 3.0, 6.0, 2.0]
    f: 1.0
  yaw:
    model: {a0: 0.0, a1: 0.0, b: 9.81}
    K: [5.0, 3.0]
    f: 1.0
  z:
    model: {a0: 0.0, a1: 0.0, b: 9.81}
    K: [2.5, 45.0]
    f: 1.0
limits:
  tilt_deg: 35.0
  # The tilt limit at torque level, where the channels command angular acceleration: each
  # angle, and the tilt itself (cos T = cos φ cos θ), may turn toward the limit at
  # tilt_rate_gain·(limit − angle, or limit − T) at most, and the acceleration is held to
  # tilt_accel_gain·(that rate − the angle's or T's rate). 5 and 20 1/s put
  # the pull-back at ω_n = 10 rad/s, critically damped (20 = 4·5), and leave the level
  # vehicle its whole angular_accel_max on one axis (20·5·0.61 rad ≈ 61 rad/s² along the
  # tilt: a diagonal gets 43 per axis).
  tilt_rate_gain: 5.0       # 1/s
  tilt_accel_gain: 20.0     # 1/s
  angular_accel_max: 60.0   # rad/s², per axis
  thrust_min_n: 0.0
  thrust_max_n: 34.4        # x500 stand-in: 2 kg hovering at 0.57 of full thrust
  # Vertical speed, as PX4's position controller limits it (mc_pos_control params:
  # MPC_Z_VEL_MAX_UP 3 m/s, MPC_Z_VEL_MAX_DN 1 m/s, MPC_Z_VEL_P_ACC 4 (m/s²)/(m/s)).
  climb_speed_max_m_s: 3.0
  descent_speed_max_m_s: 1.0
  vertical_speed_gain: 4.0    # 1/s: near a limit the height command is held to gain·(limit − speed)
# Nominal rigid body that turns u_1..u_4 into torques and lift (DESIGN §7 stand-in).
torque_output:
  mass_kg: 2.0
  inertia_kg_m2: [0.0217, 0.0217, 0.04]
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
  velocity_consistency_rad_s: 1.0  # below this, velocity follows the position's own rate of change
  max_gap_s: 0.5                # no reset is inferred across a telemetry gap longer than this
geofence:                       # relative to the take-off point; a mission may override it
  shape: cylinder
  radius_m: 30.0
  height_max_m: 20.0
  margin_m: 1.0                 # the reference stays this far inside
  land_after_s: 3.0             # the mission pushing out this long -> land
fence_brake:                    # the geofence's brake; its lag and decelerations come from the
                                # channels' A_H and the limits above (mavdq.service.geofence)
  response_delay_s: 0.025       # the in-process torque input has none; the motors' 25 ms spin-down
                                # lag (x500 stand-in, DESIGN §7) is in no channel model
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
