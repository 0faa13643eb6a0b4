# The MAVLink bridge for ArduCopter (RC_CHANNELS_OVERRIDE), and the vehicle simulator.
# Values mirror ArduCopter's defaults; set them to your autopilot's RCn_*, MOT_THST_HOVER.
# The signing key never goes here: give a file path or an environment variable name.
# Floats keep their decimal point: rclpy refuses 1 for a float parameter.
/**/pvtol_bridge:
  ros__parameters:
    url: udpin:127.0.0.1:14550
    profile: ardupilot
    source_system: 255          # = SYSID_MYGCS / MAV_GCS_SYSID
    target_system: 0            # 0: lock on the first vehicle heartbeat
    rate_hz: 20.0
    command_timeout: 0.15
    link_timeout: 2.5
    failsafe_action: land       # release only with a safety pilot on the sticks
    attitude_rate_hz: 50.0
    position_rate_hz: 50.0
    signing_key_file: ''
    signing_key_env: ''
    throttle_channel: 3
    pitch_channel: 2
    throttle_min: 1100
    throttle_max: 1900
    throttle_dead_zone: 30
    pitch_min: 1100
    pitch_trim: 1500
    pitch_max: 1900
    pitch_dead_zone: 20
    hover_throttle: 0.35
    throttle_curve: ardupilot
    pitch_mapping: direct
    pitch_accel_max: 1.0

/**/pvtol_mavlink_vehicle:
  ros__parameters:
    url: udpout:127.0.0.1:14550
    system_id: 1
    gcs_system_id: 255
    rc_override_time: 3.0
    rc_fs_timeout: 1.0
    yaw: 0.0
