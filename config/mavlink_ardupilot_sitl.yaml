# The bridge calibrated by python -m pvtol_bridge.calibrate on 2026-12-14.
# Floats keep their decimal point (rclpy refuses 1 for a float parameter).
# STABILIZE: gain 1.017 (1: ANGLE_MAX right), tau 0.150 s and 0.011 s, delay 0.040 s, residual 0.061 deg -> lead1 0.201 s, lead2 0.0089 s^2
# horizontal: drag 0.297 /s (residual 0.024 m/s^2 over the tests); hover attitude pitch +0.032 deg, roll +0.047 deg (residual 0.003 and 0.004 m/s^2, 778 samples before the tests)
# vertical: hover throttle output 0.3603, drag 0.243 /s, thrust delay 0.00 s, residual 0.023 m/s^2 (1290 samples)
# quadratic_drag 0.0154 /m is not fitted: with horizontal_drag it matches SITL's quad's own drag (SIM_Frame: 0.241 v + 0.0336 v^2 m/s^2) at 3 m/s; it only turns the wind estimate into m/s
# ACRO: gain 1.034 (1: ACRO_RP_RATE and expo right), levelling 1.041 /s (level_gain 1 in force), lag 0.044 s, delay 0.010 s, residual 0.089 deg -> rate_lead 0.054 s
/**/pvtol_bridge:
  ros__parameters:
    url: tcp:127.0.0.1:5760
    throttle_min: 1000
    throttle_max: 2000
    throttle_dead_zone: 30
    throttle_reversed: false
    pitch_min: 1000
    pitch_trim: 1500
    pitch_max: 2000
    pitch_dead_zone: 20
    pitch_reversed: false
    roll_min: 1000
    roll_trim: 1500
    roll_max: 2000
    roll_dead_zone: 20
    roll_reversed: false
    hover_throttle: 0.39
    angle_max: 0.5235987755982988
    angle_boost: true
    rate_max: 6.283185307179586
    rate_expo: 0.3
    level_gain: 1.0
    profile: ardupilot
    horizontal_drag: 0.29676
    quadratic_drag: 0.0154
    hover_pitch: 0.00056413
    hover_roll: 0.00082628
    hover_seed: 0.36035
    vertical_drag: 0.24279
    thrust_delay: 0.0
    angle_lead1: 0.20092
    angle_lead2: 0.0089269
    rate_lead: 0.054153
