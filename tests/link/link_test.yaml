# Link settings for the link layer's tests: short timeouts so failures show fast.
name: link-tests
link:
  system_id: 255
  component_id: 190
  heartbeat_period_s: 0.2
  connect_timeout_s: 1.0
  target_timeout_s: 1.0
  mode_change_timeout_s: 1.0
  setpoint_stream_timeout_s: 0.3
  tlog_flush_period_s: 0.05
  command:
    timeout_s: 0.15
    retries: 2
    in_progress_timeout_s: 0.5
  params:
    timeout_s: 0.15
    retries: 1
  px4:
    offboard_loss_timeout_min_s: 0.3
    offboard_loss_timeout_max_s: 5.0
  ardupilot:
    guided_mode: GUIDED
    guided_timeout_min_s: 0.2
    guided_timeout_max_s: 1.0
    arming_delay_s: 0.1          # the mock runs faster than real time here
  streams:
    reassert_period_s: 1.0
    low_rate_fraction: 0.5
    silence_share: 0.75
    max_fruitless_reasserts: 5
