# Designed by the gain designer (python -m pvtol_control.core.design); do not edit
# by hand, rerun it:
#   python -m pvtol_control.core.design --out config/designed_paper.yaml
# Designed for:
#   coupling |eps| <= 0.02 (every constraint at this |eps|, margins >= delta = 0.001)
#   largest |pitch| 15 deg, thrust/weight in [0.8, 1.2] (also on a 1 m climb)
#   room: |x| excursion <= 1.5 m from initial pitch +-6 deg and a setpoint step of (0, 0.15) m
# Achieved (batch simulator, model (2), the runner's settle bands):
#   nominal (eps 0, pitch0 -6 deg): settle x 12.25 s, z 3.70 s, |x| excursion 1.33 m, largest |pitch| 6.0 deg
#   worst over the envelope: settle x 12.35 s, z 4.00 s, excursion 1.35 m, |pitch| 6.0 deg, u1 0.995-1.036
#   every constraint holds up to |eps| = 0.0203 ((64) alone: 0.0239); python -m pvtol_control.core.gains FILE --strict
#   robustness map: settles on 3035 of 3969 cells, every cell the paper's gains settle (1309)
# Floats keep their decimal point: rclpy refuses 1 for a float parameter.
/**/pvtol_controller:
  ros__parameters:
    rate_hz: 20.0
    a1: 2.8
    a2: 1.96
    a: 0.9967
    b: 0.4973
    c: 0.2476
    d: 0.1055
    k11: 4.0
    k12: 2.0
    k21: 4.0
    k22: 2.0
    setpoint_x: 0.0
    setpoint_z: 0.15
    input_timeout: 0.25
    strict_gains: true
    gain_check_delta: 0.001
    gain_check_epsilon: 0.02

/**/pvtol_sim:
  ros__parameters:
    epsilon: 0.0
    x0: 0.0
    z0: 0.0
    pitch0: -0.10471975511965978
    physics_rate_hz: 100.0
    pose_rate_hz: 50.0
    imu_rate_hz: 100.0
    ground_contact: true
    command_timeout: 0.5
