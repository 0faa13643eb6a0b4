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
The controller's parameters: defaults, ranges and meaning, in one place.

Defaults are the paper's table (Section 4): a1 0.4, a2 0.04, a 0.25, b 0.12, c 0.6,
d 0.03, T = 1/20 s, k11 4, k12 2, k21 4, k22 2, and its scenario's hover target
(x, z) = (0, 0.15 m).
"""

import math

from pvtol_control.nodes.paramspec import ParamSpec
from pvtol_control.nodes.tickinputs import INPUT_PATHS

NODE_NAME = 'pvtol_controller'

GAIN_NAMES = ('a1', 'a2', 'a', 'b', 'c', 'd', 'k11', 'k12', 'k21', 'k22')

CONTROLLER_PARAMS = (
    ParamSpec('rate_hz', 20.0, 'controller rate 1/T [Hz] (paper: 20)', 1.0, 500.0,
              read_only=True),
    ParamSpec('a1', 0.4, 'altitude law (5): gain on the vertical velocity', 1e-6, 100.0),
    ParamSpec('a2', 0.04, 'altitude law (5): gain on the altitude error', 1e-6, 100.0),
    ParamSpec('a', 0.25, 'saturation level a of (65): bound on u2 [rad/s^2]', 1e-6, 100.0),
    ParamSpec('b', 0.12, 'saturation level b of (65)', 1e-6, 100.0),
    ParamSpec('c', 0.6, 'saturation level c of (65)', 1e-6, 100.0),
    ParamSpec('d', 0.03, 'saturation level d of (65)', 1e-6, 100.0),
    ParamSpec('k11', 4.0, 'observer (66) gain k11', 1e-6, 1000.0),
    ParamSpec('k12', 2.0, 'observer (66) gain k12', 1e-6, 1000.0),
    ParamSpec('k21', 4.0, 'observer (66) gain k21', 1e-6, 1000.0),
    ParamSpec('k22', 2.0, 'observer (66) gain k22', 1e-6, 1000.0),
    ParamSpec('setpoint_x', 0.0, 'hover target x in world [m] (until a setpoint message)',
              -1.0e4, 1.0e4),
    ParamSpec('setpoint_z', 0.15, 'hover target z in world [m] (until a setpoint message)',
              -1.0e4, 1.0e4),
    ParamSpec('input_timeout', 0.25, 'pose/imu older than this stop the commands [s]',
              0.01, 10.0),
    ParamSpec('stamp_tolerance', 0.05,
              'a pose/imu stamped further than this in the future is refused (clocks of '
              'two computers not synchronized?) [s]', 0.0, 10.0),
    ParamSpec('max_tilt', math.pi / 3.0,
              'u1 = (r+1)/cos(pitch) uses cos(max_tilt) beyond this |pitch| [rad]', 0.1, 1.5),
    ParamSpec('u1_min', 0.1, 'lower clamp of u1 = thrust/weight', 0.01, 1.0),
    ParamSpec('u1_max', 2.0, 'upper clamp of u1 = thrust/weight', 1.0, 10.0),
    ParamSpec('strict_gains', False,
              "refuse gain sets that break the paper's constraints (56), (31), (64)"),
    ParamSpec('gain_check_delta', 1.0e-3, 'the small delta of (56) used by the gain checker',
              1e-9, 1.0),
    ParamSpec('gain_check_epsilon', 0.0,
              'the |epsilon| the gain checker assumes for M of (43) and (64)', 0.0, 10.0),
    ParamSpec('input_path', 'take',
              'how pose, imu and setpoint reach the tick: take (queued, taken at the tick: '
              'one wake-up per period) or callbacks (one wake-up per message; the fallback '
              'where rclpy cannot take)', read_only=True, choices=INPUT_PATHS),
)
