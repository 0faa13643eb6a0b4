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

TRACKER_NODE = 'pvtol_tracker'
TRACKER_SOURCES = ('mavlink', 'ground_truth')

#: The tracker simulator node's parameters (``tracker_node``, ``mocap.Tracker``).
TRACKER_PARAMS = (
    ParamSpec('source', 'mavlink', "mavlink: a simulator's truth on truth_url (SIM_STATE, "
              "HIL_STATE_QUATERNION); ground_truth: the sim node's topic", read_only=True,
              choices=TRACKER_SOURCES),
    ParamSpec('truth_url', 'tcp:127.0.0.1:5762',
              "the simulator's truth link (ArduCopter SITL's second port; PX4 SIH: "
              'udpin:127.0.0.1:14540)', read_only=True),
    ParamSpec('truth_rate_hz', 200.0, 'the truth asked for at this rate [Hz]', 1.0, 1000.0,
              read_only=True),
    ParamSpec('topic', 'tracker/pose', "the PoseStamped topic (a mocap driver's: "
              '/vrpn_mocap/<body>/pose)', read_only=True),
    ParamSpec('frame_id', 'world', "the room's ENU frame", read_only=True),
    ParamSpec('rate_hz', 100.0, 'samples per second [Hz]', 1.0, 1000.0, read_only=True),
    ParamSpec('latency', 0.015, 'from taken to published [s]', 0.0, 1.0, read_only=True),
    ParamSpec('noise', 0.002, 'position noise std [m]', 0.0, 1.0, read_only=True),
    ParamSpec('angle_noise', 0.002, 'attitude noise std [rad]', 0.0, 1.0, read_only=True),
    ParamSpec('drop_probability', 0.0, 'each sample lost with this probability', 0.0, 0.99,
              read_only=True),
    ParamSpec('seed', 7, 'seed of the noise and the drops', 0, 2**31 - 1, read_only=True),
)
