# The bridge calibrated by python -m pvtol_bridge.calibrate on 2026-12-14.
# Floats keep their decimal point (rclpy refuses 1 for a float parameter).
# STABILIZE: gain 1.015 (1: ANGLE_MAX right), tau 0.150 s and 0.005 s, delay 0.040 s, residual 0.054 deg -> lead1 0.196 s, lead2 0.0078 s^2
# hover attitude: pitch +0.071 deg, roll +0.081 deg (horizontal drag -0.002 and 0.000 /s, residual 0.003 and 0.004 m/s^2, 694 samples)
# vertical: hover throttle output 0.3603, drag 0.308 /s, thrust delay 0.02 s, residual 0.027 m/s^2 (1204 samples)
# ACRO: gain 1.048 (1: ACRO_RP_RATE and expo right), levelling 1.045 /s (level_gain 1 in force), lag 0.044 s, delay 0.005 s, residual 0.059 deg -> rate_lead 0.049 s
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
    hover_pitch: 0.0012445
    hover_roll: 0.0014207
    hover_seed: 0.36034
    vertical_drag: 0.30816
    thrust_delay: 0.02
    angle_lead1: 0.19564
    angle_lead2: 0.0077989
    rate_lead: 0.048588
