# The MAVLink bridge for PX4 (MANUAL_CONTROL in STABILIZED or ACRO).  Untested against
# PX4: its SITL cannot be built here.  The bridge reads MPC_THR_HOVER and
# MPC_MAN_TILT_MAX from the autopilot; calibrate the rest with python -m
# pvtol_bridge.calibrate.  The signing key never goes here.
/**/pvtol_bridge:
  ros__parameters:
    url: udpin:127.0.0.1:14550
    profile: px4
    command_interface: rc_override   # MANUAL_CONTROL; attitude_target: OFFBOARD
    source_system: 255
    target_system: 0
    rate_hz: 20.0
    command_timeout: 0.15
    link_timeout: 2.5
    failsafe_action: land
    attitude_rate_hz: 50.0
    position_rate_hz: 50.0
    autopilot_params: read
    hover_throttle: 0.5         # MPC_THR_HOVER
    throttle_curve: px4
    pitch_mapping: auto
    angle_boost: false          # STABILIZED does not divide the throttle by cos(tilt)
    level_gain: 0.0             # no ACRO trainer in PX4

# The vehicle simulator as a PX4 (ros2 launch ... backend:=mavlink): only PX4's OFFBOARD
# rules are modelled (facts.md), so fly it with command_interface: attitude_target;
# MANUAL_CONTROL is not simulated.  Its attitude loop is ArduCopter's model.
/**/pvtol_mavlink_vehicle:
  ros__parameters:
    url: udpout:127.0.0.1:14550
    autopilot: px4
    mot_thst_hover: 0.5         # MPC_THR_HOVER; the quad really hovers at 0.361
    com_of_loss_t: 1.0
