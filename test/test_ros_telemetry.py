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
Topic level: the bridge node publishes telemetry as it arrives, stamped when it was taken.

backend:=mavlink with the vehicle simulator streaming ATTITUDE and LOCAL_POSITION_NED
at 50 Hz, its ``time_boot_ms`` on this host's monotonic clock (``--monotonic-boot``, so
the true offset between the clocks is 0) and a simulated reboot of that clock after
20 s (``--reboot-after``).  Measured at this test's subscriber: the inter-arrival
spread of pose and imu, each sample's age when it arrives (receive time less its header
stamp, which must never be in the future), the bridge's offset estimate against the
truth, and how soon after the reboot the stamps are right again.

The bounds on age and spread are ones only a fault breaks: a reader stuck behind the
bridge's 20 Hz tick delivers in bursts, its samples up to 50 ms old (p50 near 25 ms,
p99 near 50 ms, an inter-arrival spread near 20 ms).  How young the samples are on a
given machine is a figure of ``make bench-ros`` (mavlink backend), not a bound here:
on this loaded 2-core machine the p99 went from 1.4-1.7 ms to 5.1 ms with nothing
broken.
"""

import os
from pathlib import Path
import statistics
import sys
import tempfile
import time
import unittest

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ros_env import (on_bridge_diagnostics, private_mavlink_file, spin_until,  # noqa: E402
                     stamp_s, UNAVAILABLE)

if UNAVAILABLE:
    def test_topic_level_telemetry_timing():
        pytest.skip(UNAVAILABLE)
else:
    from ament_index_python.packages import get_package_share_directory
    from geometry_msgs.msg import PoseStamped
    from launch import LaunchDescription
    from launch.actions import IncludeLaunchDescription
    from launch.launch_description_sources import PythonLaunchDescriptionSource
    import launch_testing.actions
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Imu

    NS = 'pvtol'
    SHARE = get_package_share_directory('pvtol_control')
    REBOOT_AFTER = 20.0
    AGE_P50_BOUND = 0.010        # [s] a stuck reader: about 0.025
    AGE_P99_BOUND = 0.030        # [s] a stuck reader: about 0.050
    SPREAD_BOUND = 0.010         # [s] inter-arrival std; a stuck reader: about 0.020

    def mavlink_file():
        return private_mavlink_file(tempfile.mkdtemp(prefix='pvtol_telemetry_test_'), SHARE)

    @pytest.mark.launch_test
    def generate_test_description():
        return LaunchDescription([
            IncludeLaunchDescription(
                PythonLaunchDescriptionSource(os.path.join(SHARE, 'launch', 'pvtol.launch.py')),
                launch_arguments={
                    'namespace': NS, 'backend': 'mavlink',
                    'mavlink_params_file': mavlink_file(),
                    'vehicle_args': f'--monotonic-boot --reboot-after {REBOOT_AFTER}'}.items()),
            launch_testing.actions.ReadyToTest(),
        ])

    def p99(values):
        ordered = sorted(values)
        return ordered[min(len(ordered) - 1, int(0.99 * len(ordered)))]

    class TestTelemetryTiming(unittest.TestCase):
        """Tests run in name order while the launched processes live."""

        @classmethod
        def setUpClass(cls):
            rclpy.init()
            cls.node = rclpy.create_node('pvtol_telemetry_probe')
            reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
            cls.poses, cls.imus, cls.bridge = [], [], []
            cls.started = time.monotonic()
            cls.node.create_subscription(PoseStamped, f'/{NS}/pose',
                                         lambda m: cls.poses.append((time.time(), m)),
                                         reliable)
            cls.node.create_subscription(Imu, f'/{NS}/imu',
                                         lambda m: cls.imus.append((time.time(), m)), reliable)

            on_bridge_diagnostics(cls.node, cls.bridge, reliable)

        @classmethod
        def tearDownClass(cls):
            cls.node.destroy_node()
            rclpy.try_shutdown()

        def window(self, samples, start, end):
            return [(rx, stamp_s(m)) for rx, m in samples if start <= rx <= end]

        def test_1_samples_flow_at_50_hz_evenly_and_young(self):
            ok = spin_until(self.node, lambda: len(self.poses) > 100 and len(self.imus) > 100,
                            15.0)
            self.assertTrue(ok, 'no telemetry from the bridge')
            start = time.time()
            spin_until(self.node, lambda: False, 8.0)
            for name, samples in (('pose', self.poses), ('imu', self.imus)):
                got = self.window(samples, start, start + 8.0)
                gaps = [b[0] - a[0] for a, b in zip(got, got[1:])]
                ages = [rx - stamp for rx, stamp in got]
                rate = (len(got) - 1) / (got[-1][0] - got[0][0])
                print(f'{name}: {rate:.1f} Hz, inter-arrival std '
                      f'{1e3 * statistics.pstdev(gaps):.2f} ms, age p50 '
                      f'{1e3 * statistics.median(ages):.2f} ms p99 {1e3 * p99(ages):.2f} ms')
                self.assertAlmostEqual(rate, 50.0, delta=2.0)
                self.assertLessEqual(statistics.pstdev(gaps), SPREAD_BOUND, name)
                self.assertLessEqual(statistics.median(ages), AGE_P50_BOUND, name)
                self.assertLessEqual(p99(ages), AGE_P99_BOUND, name)
                self.assertGreaterEqual(min(ages), -0.0005, f'{name} stamped in the future')
            offset = float(self.bridge[-1]['boot_clock_offset'])
            print(f'boot clock offset {1e3 * offset:.3f} ms (true: 0)')
            self.assertLess(abs(offset), 0.002)

        def test_2_after_a_reboot_the_stamps_are_right_again_within_2_s(self):
            reboot_wall = time.time() + (self.started + REBOOT_AFTER + 2.0 - time.monotonic())
            spin_until(self.node, lambda: False,
                       max(0.0, self.started + REBOOT_AFTER + 8.0 - time.monotonic()))
            for name, samples in (('pose', self.poses), ('imu', self.imus)):
                after = self.window(samples, reboot_wall - 4.0, time.time())
                ages = [rx - stamp for rx, stamp in after]
                self.assertGreaterEqual(min(ages), -0.0005, f'{name} stamped in the future')
                settled = [rx - stamp for rx, stamp in after if rx >= reboot_wall]
                self.assertLessEqual(p99(settled), AGE_P99_BOUND, name)
            status = self.bridge[-1]
            self.assertGreaterEqual(int(status['boot_clock_reboots']), 1)
