# Copyright 2026 The PVTOL node suite authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
The simulator's parameters (node ``pvtol_sim``): defaults, ranges and meaning, in one place.

Shared by the sim node, the embedded runner, the MAVLink vehicle's plant and the batch
simulator.  Defaults are the paper's scenario: the vehicle starts at rest at the origin
with pitch -6 degrees and no coupling.  The validation machinery is pvtol_control's
(``pvtol_control.nodes.paramspec``), as for every node's table.
"""

import math

from pvtol_control.nodes.paramspec import ParamSpec
from pvtol_control.nodes.tickinputs import INPUT_PATHS

NODE_NAME = 'pvtol_sim'

SIM_PARAMS = (
    ParamSpec('epsilon', 0.0, 'coupling eps of model (2) (normalized, eps0 J / (m g))',
              -1.0, 1.0),
    ParamSpec('x0', 0.0, 'initial x in world [m]', -1.0e4, 1.0e4),
    ParamSpec('z0', 0.0, 'initial z in world [m]', -1.0e4, 1.0e4),
    ParamSpec('vx0', 0.0, 'initial x velocity [m/s]', -100.0, 100.0),
    ParamSpec('vz0', 0.0, 'initial z velocity [m/s]', -100.0, 100.0),
    ParamSpec('pitch0', math.radians(-6.0), 'initial pitch [rad] (paper: -6 deg)', -1.5, 1.5),
    ParamSpec('pitch_rate0', 0.0, 'initial pitch rate [rad/s]', -10.0, 10.0),
    ParamSpec('physics_rate_hz', 100.0,
              'RK4 rate [Hz]; a whole multiple of the controller and sensor rates',
              1.0, 100000.0, read_only=True),
    ParamSpec('pose_rate_hz', 50.0, 'pose publication rate [Hz]', 1.0, 10000.0,
              read_only=True),
    ParamSpec('imu_rate_hz', 100.0, 'imu publication rate [Hz]', 1.0, 10000.0,
              read_only=True),
    ParamSpec('ground_contact', True, 'the ground z = 0 stops a falling vehicle'),
    ParamSpec('pose_noise_m', 0.0, 'std of the position noise [m]', 0.0, 10.0),
    ParamSpec('pitch_noise_rad', 0.0, 'std of the pitch noise [rad]', 0.0, 1.0),
    ParamSpec('gyro_noise_rad_s', 0.0, 'std of the pitch-rate noise [rad/s]', 0.0, 10.0),
    ParamSpec('sensor_delay_s', 0.0, 'age of every measurement when it is seen [s]', 0.0, 1.0),
    ParamSpec('seed', 0, 'seed of the noise generator (runs are deterministic)', 0, 2**31 - 1),
    ParamSpec('disturbance_ax', 0.0, 'constant disturbance acceleration along x [m/s^2]',
              -100.0, 100.0),
    ParamSpec('disturbance_az', 0.0, 'constant disturbance acceleration along z [m/s^2]',
              -100.0, 100.0),
    ParamSpec('gust_ax', 0.0, 'peak of a 1-cos gust along x [m/s^2]', -100.0, 100.0),
    ParamSpec('gust_start', 0.0, 'start time of the gust [s]', 0.0, 1.0e6),
    ParamSpec('gust_duration', 0.0, 'duration of the gust [s] (0: no gust)', 0.0, 1.0e6),
    ParamSpec('command_timeout', 0.5,
              'commands older than this count as lost: the motors stop, the vehicle falls [s]',
              0.01, 10.0),
    ParamSpec('publish_clock', False, 'publish /clock (sim time) at the physics rate'),
    ParamSpec('realtime_factor', 1.0, 'simulated seconds per wall second', 0.01, 100.0,
              read_only=True),
    ParamSpec('input_path', 'take',
              'how cmd_accel reaches the physics tick: take (queued, taken at the tick) or '
              'callbacks (one wake-up per message; the fallback where rclpy cannot take)',
              read_only=True, choices=INPUT_PATHS),
)
