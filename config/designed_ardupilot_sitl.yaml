# Designed by the gain designer (python -m pvtol_control.core.design); do not edit
# by hand, rerun it:
#   python -m pvtol_control.core.design --step 1.0 1.5 --tilt-deg 0 --room 0.15 --climb 1.5 --max-pitch-deg 10 --vehicle mavlink_ardupilot_sitl.yaml --out config/designed_ardupilot_sitl.yaml
# Designed for:
#   vehicle: mavlink_ardupilot_sitl.yaml (fly with --mavlink-params mavlink_ardupilot_sitl.yaml)
#   coupling |eps| <= 0.02 (every constraint at this |eps|, margins >= delta = 0.001)
#   largest |pitch| 10 deg, thrust/weight in [0.8, 1.2] (also on a 1.5 m climb)
#   room: |x| excursion <= 0.15 m from a level start and a setpoint step of (1, 1.5) m
# Achieved (batch simulator, model (2), the runner's settle bands):
#   nominal (eps 0, pitch0 0 deg): settle x 10.15 s, z 7.30 s, |x| excursion 0.00 m, largest |pitch| 0.8 deg
#   worst over the envelope: settle x 10.25 s, z 7.30 s, excursion 0.00 m, |pitch| 0.8 deg, u1 0.974-1.185
#   every constraint holds up to |eps| = 0.0231 ((64) alone: 0.0388); python -m pvtol_control.core.gains FILE --strict
#   robustness map: settles on 2625 of 3969 cells, every cell the paper's gains settle (1309)
# Floats keep their decimal point: rclpy refuses 1 for a float parameter.
/**/pvtol_controller:
  ros__parameters:
    rate_hz: 20.0
    a1: 2.2
    a2: 1.21
    a: 0.6923
    b: 0.3451
    c: 0.1715
    d: 0.0682
    k11: 4.0
    k12: 2.0
    k21: 4.0
    k22: 2.0
    setpoint_x: 0.0
    setpoint_z: 1.5
    input_timeout: 0.25
    strict_gains: true
    gain_check_delta: 0.001
    gain_check_epsilon: 0.02

/**/pvtol_sim:
  ros__parameters:
    epsilon: 0.0
    x0: 0.0
    z0: 0.0
    pitch0: 0.0
    physics_rate_hz: 100.0
    pose_rate_hz: 50.0
    imu_rate_hz: 100.0
    ground_contact: true
    command_timeout: 0.5
