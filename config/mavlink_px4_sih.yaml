# The bridge calibrated by python -m pvtol_bridge.calibrate on 2026-12-18.
# Floats keep their decimal point (rclpy refuses 1 for a float parameter).
# STABILIZE: gain 0.995 (1: ANGLE_MAX right), tau 0.100 s and 0.080 s, delay 0.075 s, residual 0.139 deg -> lead1 0.255 s, lead2 0.0243 s^2
# horizontal: drag 0.775 /s (residual 0.118 m/s^2 over the tests); hover attitude pitch -1.480 deg, roll -0.104 deg (residual 0.117 and 0.249 m/s^2, 771 samples before the tests)
# vertical: hover throttle output 0.4910, drag 0.568 /s, thrust delay 0.02 s, residual 0.284 m/s^2 (1283 samples)
# ACRO: gain 1.031 (1: ACRO_RP_RATE and expo right), levelling 0.059 /s (level_gain 0 in force), lag 0.051 s, delay 0.046 s, residual 0.115 deg -> rate_lead 0.097 s
/**/pvtol_bridge:
  ros__parameters:
    url: udpin:127.0.0.1:14550
    profile: px4
    command_interface: rc_override
    source_system: 255
    target_system: 0
    rate_hz: 20.0
    command_timeout: 0.15
    link_timeout: 2.5
    failsafe_action: land
    attitude_rate_hz: 50.0
    position_rate_hz: 50.0
    autopilot_params: read
    hover_throttle: 0.5
    throttle_curve: px4
    pitch_mapping: auto
    angle_boost: false
    level_gain: 0.0
    rate_expo: 0.0
    hover_search_start: 0.9
    hover_search_rate: 0.05
    hover_drift: 0.01
    wind_drift: 0.5
    velocity_window: 0.5
    tracker_velocity: slope       # on a tracker: EKF2's velocity made SIH's hold wander
    pitch_rate_cutoff_hz: 2.0     # the gyro's noise clipped (65)'s outer saturation
    throttle_min: 1100
    throttle_max: 1900
    throttle_dead_zone: 30
    throttle_reversed: false
    pitch_min: 1100
    pitch_trim: 1500
    pitch_max: 1900
    pitch_dead_zone: 20
    pitch_reversed: false
    roll_min: 1100
    roll_trim: 1500
    roll_max: 1900
    roll_dead_zone: 20
    roll_reversed: false
    angle_max: 0.6108652381980153
    rate_max: 1.7453292519943295
    horizontal_drag: 0.77544
    hover_pitch: -0.025827
    hover_roll: -0.0018162
    hover_seed: 0.49099
    vertical_drag: 0.56793
    thrust_delay: 0.02
    angle_lead1: 0.25516
    angle_lead2: 0.024331
    rate_lead: 0.097338
