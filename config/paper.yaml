# The paper's experiment (Section 4): gains of its table, hover at (x, z) = (0, 0.15 m)
# from pitch -6 degrees, all else zero.  Read by the ROS 2 nodes (--params-file, or the
# launch file's params_file argument) and by the embedded runner (python -m pvtol_sim).
# Floats keep their decimal point: rclpy refuses 1 for a float parameter.
/**/pvtol_controller:
  ros__parameters:
    rate_hz: 20.0
    a1: 0.4
    a2: 0.04
    a: 0.25
    b: 0.12
    c: 0.6
    d: 0.03
    k11: 4.0
    k12: 2.0
    k21: 4.0
    k22: 2.0
    setpoint_x: 0.0
    setpoint_z: 0.15
    input_timeout: 0.25
    strict_gains: false
    gain_check_delta: 0.001
    gain_check_epsilon: 0.0

/**/pvtol_sim:
  ros__parameters:
    epsilon: 0.0
    x0: 0.0
    z0: 0.0
    pitch0: -0.10471975511965977  # -6 degrees
    physics_rate_hz: 100.0
    pose_rate_hz: 50.0
    imu_rate_hz: 100.0
    ground_contact: true
    command_timeout: 0.5
