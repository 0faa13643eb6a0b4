# The MAVLink bridge for PX4: MANUAL_CONTROL in STABILIZED or ACRO, or SET_ATTITUDE_TARGET
# in OFFBOARD (command_interface: attitude_target).  Flown on PX4 SITL with SIH (main of
# 2026-03-02; docs/px4.md).  The bridge reads PX4's parameters at connect (MPC_THR_HOVER,
# MPC_MAN_TILT_MAX, MPC_THR_CURVE, MPC_MANTHR_MIN, MC_ACRO_*, COM_RC_IN_MODE, the loss
# rules); calibrate the rest with python -m pvtol_bridge.calibrate (config/
# mavlink_px4_sih.yaml is SIH's).  The signing key never goes here.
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
    hover_throttle: 0.5         # MPC_THR_HOVER (read from PX4)
    throttle_curve: px4
    pitch_mapping: auto
    angle_boost: false          # PX4 never divides the thrust by cos(tilt)
    level_gain: 0.0             # no ACRO trainer in PX4
    rate_expo: 0.0              # MC_ACRO_EXPO 0: linear rates
    # PX4's position estimate on the ground with the motors turning wanders (SIH: up to
    # 0.9 m in 10 s once PX4 has "detected" the take-off), so the take-off search starts
    # near the hover parameter and rises fast; PX4's velocity is noisier than SITL's
    # (SIH: 0.09 m/s rms vertically), so the hover estimate walks slower
    # PX4 SIH's EKF2 velocity was off by 0.3 m/s rms (against SIH's ground truth), its
    # position's slope over 0.5 s by 0.07: the wind estimate and the out-of-plane hold
    # use that slope (velocity_window).  On a tracker (pose_source: tracker) EKF2 on vision
    # was off by 0.05 m/s rms, yet its slow error still made the hold wander (SIH: x std
    # 0.26-0.30 m on it, 0.07-0.09 on the tracker's slope): the slope (tracker_velocity)
    tracker_velocity: slope
    # SIH's gyro pitch rate was 0.035 rad/s rms off the truth, mostly above 2 Hz; with the
    # paper's d = 0.03 it clipped (65)'s outer saturation 56-59 % of the time and x wandered
    # (on the tracker, x 0.09-0.29 m off): low-passed at 2 Hz, 19 %, x 0.04-0.06 m
    pitch_rate_cutoff_hz: 2.0
    hover_search_start: 0.9
    hover_search_rate: 0.05
    hover_drift: 0.01
    wind_drift: 0.5
    velocity_window: 0.5

# The vehicle simulator as PX4 on SIH's quad (ros2 launch ... backend:=mavlink,
# python -m pvtol_sim.mavlink_vehicle): PX4's rules from its source (pvtol_sim.px4),
# SIH's airframe (px4.SIH_AIRFRAME) unless set here.
/**/pvtol_mavlink_vehicle:
  ros__parameters:
    url: udpout:127.0.0.1:14550
    autopilot: px4
    mpc_thr_hover: 0.5          # MPC_THR_HOVER; SIH's quad really hovers at 0.490
    com_of_loss_t: 1.0
