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
Topic level, backend:=mavlink with ``command_interface: attitude_target``.

The flight of ``ros_mavlink_flight``: armed in STABILIZE, the bridge asks for
GUIDED_NOGPS on enable and streams SET_ATTITUDE_TARGET (the vehicle simulator of
config/mavlink_ardupilot.yaml has GUID_OPTIONS 8 and FS_OPTIONS 4).
"""

import math
from pathlib import Path
import sys
import unittest

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ros_env import UNAVAILABLE  # noqa: E402

if UNAVAILABLE:
    def test_topic_level_attitude_targets():
        pytest.skip(UNAVAILABLE)
else:
    from ros_mavlink_flight import FlightChecks, launch_description

    @pytest.mark.launch_test
    def generate_test_description():
        return launch_description(command_interface='attitude_target')

    class TestAttitudeTargets(FlightChecks, unittest.TestCase):
        """SET_ATTITUDE_TARGET in GUIDED_NOGPS."""

        INTERFACE = 'attitude_target'
        DRIVE_MODE = 'GUIDED_NOGPS'

        def test_4_the_targets_were_quaternions_near_level_at_the_hover(self):
            flown = [m.data for m in self.targets if m.data[0] == 7]   # attitude, no rates
            self.assertGreater(len(flown), 20 * 20)
            for mask, w, x, y, z, *_, thrust in flown[-200:]:
                self.assertAlmostEqual(w * w + x * x + y * y + z * z, 1.0, places=6)
                self.assertLess(math.degrees(2.0 * math.asin(min(1.0, abs(y)))), 5.0)
                self.assertLess(abs(thrust - 0.361), 0.05)
