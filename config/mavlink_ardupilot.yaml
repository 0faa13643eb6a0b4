# The MAVLink bridge for ArduCopter (RC_CHANNELS_OVERRIDE) on a vehicle of yours, and the
# vehicle simulator.  With autopilot_params: read the bridge reads the RC setup,
# MOT_THST_HOVER, ANGLE_MAX and the ACRO parameters from the autopilot at connect and uses
# those: the values below are only what it starts from.  What must come from your vehicle
# is its calibration: run python -m pvtol_bridge.calibrate (see the README) and fly with
# the file it writes; mavlink_ardupilot_sitl.yaml is that file for ArduCopter SITL.
# The signing key never goes here: give a file path or an environment variable name.
# Floats keep their decimal point: rclpy refuses 1 for a float parameter.
/**/pvtol_bridge:
  ros__parameters:
    url: udpin:127.0.0.1:14550
    profile: ardupilot
    command_interface: rc_override   # or attitude_target: GUIDED_NOGPS, needs GUID_OPTIONS 8
    source_system: 255          # = MAV_GCS_SYSID (SYSID_MYGCS before 4.7)
    target_system: 0            # 0: lock on the first vehicle heartbeat
    rate_hz: 20.0
    command_timeout: 0.15
    link_timeout: 2.5
    telemetry_timeout: 0.5
    failsafe_action: land       # release only with a safety pilot on the sticks
    attitude_rate_hz: 50.0
    position_rate_hz: 50.0
    autopilot_params: read
    signing_key_file: ''
    signing_key_env: ''
    pitch_mapping: auto         # angle in STABILIZE, rate in ACRO
    hover_estimation: true
    out_of_plane_hold: true
    # a real gyro is noisier than SITL's: its pitch rate clips (65)'s outer saturation
    # (docs/hardware.md, the gyro's noise); 2 Hz flew ArduCopter SITL on a tracker within
    # 0.013 m (STABILIZE) and 0.012 m (ACRO), against 0.015 and 0.019 m without
    pitch_rate_cutoff_hz: 2.0

/**/pvtol_mavlink_vehicle:
  ros__parameters:
    url: udpout:127.0.0.1:14550
    system_id: 1
    gcs_system_id: 255
    mode: stabilize
    rc_override_time: 3.0
    rc_fs_timeout: 1.0
    mot_thst_hover: 0.39        # copter.parm's; the quad really hovers at 0.361
    guid_options: 8             # set up for attitude_target too (firmware default 0)
    fs_options: 4               # no receiver here: let GUIDED_NOGPS go on (default 0)
    yaw: 0.0
