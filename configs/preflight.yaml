# What `mavdq preflight` (and `mavdq fly` before arming) calls "go".
#
# The loop rate, the telemetry timeout and the link's own timeouts come from the
# controller config (--config, default configs/x650.yaml): preflight asks for
# ATTITUDE and LOCAL_POSITION_NED at that config's loop_rate_hz and judges the gaps
# against its failsafe.telemetry_timeout_s. This file holds only what preflight adds.
preflight:
  measure_s: 2.0                # telemetry arrival rates are measured over this window
  min_rate_fraction: 0.8        # no-go below this fraction of the requested rate
  estimator_wait_s: 10.0        # wait this long for the estimator and the pre-arm checks
                                # (ArduPilot SITL needs ~40 s after boot: pass --wait 60)
  poll_period_s: 0.5            # while waiting, SYS_STATUS and the estimator flags are asked this often
  # wait this long for a message preflight asks for (AUTOPILOT_VERSION, SYS_STATUS, the
  # estimator flags), asking again every link.command.timeout_s until it comes: on a lossy
  # link the request or the reply may be lost, and PX4 SITL may not answer in its first seconds
  reply_timeout_s: 4.0
  serial_max_utilisation: 0.8   # a serial link may be loaded to this fraction of baud/10 bytes/s
  # false: a telemetry radio (SiK and most others) shares its air time between both
  # directions, so uplink and downlink bytes add up; true: a wired full-duplex UART,
  # where the busier direction alone must fit.
  serial_full_duplex: false
