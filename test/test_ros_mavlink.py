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

"""Topic level, backend:=mavlink with RC override: the flight of ``ros_mavlink_flight``."""

from pathlib import Path
import sys
import unittest

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ros_env import UNAVAILABLE  # noqa: E402

if UNAVAILABLE:
    def test_topic_level_mavlink_backend():
        pytest.skip(UNAVAILABLE)
else:
    from ros_mavlink_flight import FlightChecks, launch_description

    @pytest.mark.launch_test
    def generate_test_description():
        return launch_description()

    class TestMavlinkBackend(FlightChecks, unittest.TestCase):
        """RC_CHANNELS_OVERRIDE in STABILIZE."""

        def test_4_the_sticks_went_as_overrides(self):
            self.assertEqual(self.targets, [])
