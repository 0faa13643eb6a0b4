# The MAVLink bridge for PX4 (MANUAL_CONTROL in STABILIZED).  Untested against PX4:
# only the frames are unit-tested.  The signing key never goes here.
/**/pvtol_bridge:
  ros__parameters:
    url: udpin:127.0.0.1:14550
    profile: px4
    source_system: 255
    target_system: 0
    rate_hz: 20.0
    command_timeout: 0.15
    link_timeout: 2.5
    failsafe_action: land
    attitude_rate_hz: 50.0
    position_rate_hz: 50.0
    hover_throttle: 0.5         # MPC_THR_HOVER
    throttle_curve: px4
    pitch_mapping: direct
    pitch_accel_max: 1.0
