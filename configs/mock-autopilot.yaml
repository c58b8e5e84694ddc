# The mock autopilot's MAVLink face (src/mavdq/sim/autopilot/): what a PX4 or ArduPilot
# Copter SITL shows an offboard client. The airframe and its disturbances live in
# configs/mock-x650.yaml; this file holds the autopilot's own behaviour: boot timing,
# stream rates, parameter defaults and the mock's own outer loops (hold, land, take-off).
# Units SI unless a parameter's own autopilot unit is named (ArduPilot's cm/s).

common:
  # Rate of the mock autopilot's own loops: mode logic, failsafe timers and the
  # position/velocity loops it flies by itself (hold, land, take-off, climb-rate thrust).
  control_rate_hz: 100.0
  # Home = origin of LOCAL_POSITION_NED; PX4 SITL's default home (Zurich).
  home:
    latitude_deg: 47.397742
    longitude_deg: 8.545594
    altitude_m: 488.0
  # The mock's own outer loops. These are not PX4's or ArduPilot's tuning, only
  # enough to hold, land and take off convincingly.
  guidance:
    position_p: 1.0          # 1/s, position error -> velocity demand
    velocity_p: 2.0          # 1/s, horizontal velocity error -> acceleration
    velocity_z_p: 4.0        # 1/s, vertical velocity error -> acceleration
    velocity_z_i: 2.0        # 1/s^2, integral on vertical velocity (absorbs hover-thrust error)
    max_speed_xy: 5.0        # m/s
    max_accel_xy: 4.0        # m/s^2
    max_tilt_deg: 30.0
    yaw_p: 2.0               # 1/s, used only in the attitude loops the mock flies itself
  landed_disarm_hysteresis_s: 1.0   # ArduPilot LAND_DETECTOR_TRIGGER_SEC = 1 s

px4:
  # PX4 SIH refuses arming for about 3 s after boot while EKF2 aligns (DESIGN §7).
  estimator_ready_s: 3.0
  arming_delay_s: 0.0            # offboard rate setpoints reach the motors once armed
  # MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN (refused while armed, as PX4 does) or ArduPilot's
  # watchdog test: silent this long, then a fresh boot with time_boot_ms from 0.
  reboot_s: 2.0
  # PX4 SITL acknowledges DO_SET_MODE twice (DESIGN §7): clients must match acks by command.
  set_mode_acks: 2
  # Manual control (RC or a MAVLink joystick) connected: SYS_STATUS then reports the RC
  # receiver present and healthy. SITL has none, so it is absent by default.
  rc_present: false
  version: {major: 1, minor: 15, patch: 0}
  # Default onboard-link streams, Hz (PX4 src/modules/mavlink/mavlink_main.cpp,
  # MAVLINK_MODE_ONBOARD). 0 = off until requested.
  streams_hz:
    HEARTBEAT: 1.0
    SYS_STATUS: 1.0
    ATTITUDE: 100.0
    ATTITUDE_QUATERNION: 50.0
    LOCAL_POSITION_NED: 30.0
    GLOBAL_POSITION_INT: 50.0
    ODOMETRY: 30.0               # EKF2's estimate, with its reset_counter
    ESTIMATOR_STATUS: 1.0
    EXTENDED_SYS_STATE: 5.0
    HOME_POSITION: 0.5
    CURRENT_MODE: 0.5
  # Parameter table (PX4 names, types and defaults from src/modules/commander/commander_params.c,
  # src/modules/mc_pos_control/multicopter_*_params.c, src/modules/navigator/*_params.c).
  params:
    COM_OF_LOSS_T: {type: REAL32, value: 1.0}      # s, offboard setpoint timeout
    COM_OBL_RC_ACT: {type: INT32, value: 0}        # 0 Position,1 Altitude,2 Stabilized,3 Return,4 Land,5 Hold,6 Terminate,7 Disarm
    COM_DISARM_PRFLT: {type: REAL32, value: 10.0}  # s, disarm if no take-off after arming
    COM_DISARM_LAND: {type: REAL32, value: 2.0}    # s, disarm after landing
    COM_RCL_EXCEPT: {type: INT32, value: 0}        # bitmask, bit 2: ignore RC loss in offboard (PX4 default 0)
    NAV_RCL_ACT: {type: INT32, value: 2}
    NAV_DLL_ACT: {type: INT32, value: 0}           # ground station lost: 0 off,1 Hold,2 Return,3 Land,5 Terminate,6 Disarm
    COM_DL_LOSS_T: {type: INT32, value: 10}        # s after Commander last saw a GCS (its HEARTBEAT + ~2.25 s)
    COM_DLL_EXCEPT: {type: INT32, value: 0}        # bitmask, bit 1: not in auto modes, bit 2: not in offboard
    COM_ARM_WO_GPS: {type: INT32, value: 1}
    MPC_THR_HOVER: {type: REAL32, value: null}     # from mock-x650.yaml plant.reported_hover_thrust
    MPC_Z_VEL_MAX_UP: {type: REAL32, value: 3.0}   # m/s
    MPC_Z_VEL_MAX_DN: {type: REAL32, value: 1.5}   # m/s
    MPC_LAND_SPEED: {type: REAL32, value: 0.7}     # m/s
    MPC_TKO_SPEED: {type: REAL32, value: 1.5}      # m/s
    MIS_TAKEOFF_ALT: {type: REAL32, value: 2.5}    # m
    MC_ROLLRATE_P: {type: REAL32, value: 0.15}
    MC_ROLLRATE_I: {type: REAL32, value: 0.2}
    MC_ROLLRATE_D: {type: REAL32, value: 0.003}
    MC_PITCHRATE_P: {type: REAL32, value: 0.15}
    MC_PITCHRATE_I: {type: REAL32, value: 0.2}
    MC_PITCHRATE_D: {type: REAL32, value: 0.003}
    SYS_AUTOSTART: {type: INT32, value: 10040}     # SIH quadcopter X airframe

ardupilot:
  # Real ArduPilot SITL takes about 40 s before EKF3 is ready to arm (DESIGN §7);
  # the mock is shorter by default so tests stay fast. Set 40 to feel the real thing.
  estimator_ready_s: 5.0
  # ArduCopter/config.h ARMING_DELAY_SEC 2.0: motors.cpp keeps the motor interlock off
  # this long after arming; then GUIDED gives zero throttle until the spool-up from the
  # first positive thrust (MOT_SPOOL_TIME) reaches full range (mode_guided.cpp
  # angle_control_run).
  arming_delay_s: 2.0
  reboot_s: 3.0                  # silent this long after a reboot (see px4.reboot_s)
  version: {major: 4, minor: 5, patch: 7}
  # ArduPilot streams nothing but HEARTBEAT until asked (DESIGN §7).
  streams_hz:
    HEARTBEAT: 1.0
  # Parameter table (ArduPilot names, types and defaults: ArduCopter/Parameters.cpp,
  # libraries/AC_WPNav/AC_WPNav.cpp, libraries/AP_Motors/AP_MotorsMulticopter.cpp).
  params:
    GUID_OPTIONS: {type: INT32, value: 0}          # bit 3 (8): SET_ATTITUDE_TARGET thrust is thrust
    GUID_TIMEOUT: {type: REAL32, value: 3.0}       # s, then level and hold altitude
    MOT_THST_HOVER: {type: REAL32, value: null}    # from mock-x650.yaml plant.reported_hover_thrust
    WPNAV_SPEED_UP: {type: REAL32, value: 250.0}   # cm/s, climb rate at thrust 1.0
    WPNAV_SPEED_DN: {type: REAL32, value: 150.0}   # cm/s, descent rate at thrust 0.0
    LAND_SPEED: {type: INT16, value: 50}           # cm/s
    MOT_SPOOL_TIME: {type: REAL32, value: 0.5}     # s, ground idle to full range
    DISARM_DELAY: {type: INT8, value: 10}          # s, disarm when landed
    ARMING_CHECK: {type: INT32, value: 1}
    ANGLE_MAX: {type: INT16, value: 3000}          # cdeg
    FS_GCS_ENABLE: {type: INT8, value: 0}          # GCS lost: 0 off, 1 RTL, 5 Land, ... (events.cpp)
    FS_GCS_TIMEOUT: {type: REAL32, value: 5.0}     # s without a HEARTBEAT from SYSID_MYGCS
    FS_OPTIONS: {type: INT32, value: 16}           # bit 3: continue landing, bit 4: continue pilot modes
    SYSID_THISMAV: {type: INT16, value: 1}
    SYSID_MYGCS: {type: INT16, value: 255}         # the ground station's system id
    SYSID_ENFORCE: {type: INT8, value: 0}          # 1: packets from SYSID_MYGCS (and own id) only
