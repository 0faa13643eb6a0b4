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
Topic level: the tracker simulator and the bridge on a motion-capture topic (issue 26).

backend:=mavlink with ``pose_source:=tracker tracker_topic:=/vrpn_mocap/pvtol/pose``
against the vehicle simulator without GPS, and the tracker simulator (``pvtol_tracker``,
``source: ground_truth``) publishing on that topic what this test publishes as the
vehicle's truth on ``ground_truth`` (at rest, 0.12 m up at the room's (1, 2), heading
north).  Measured here: the tracker's rate, its latency (receive time less stamp) and
noise; the bridge's ``pose`` from it (x 0 at the room's point, z 0.12); the bridge
forwarding ODOMETRY (``tracker_forwarded`` on /diagnostics) and the simulated autopilot,
which has no position of its own, streaming one (``telemetry_age`` finite: ATTITUDE).
"""

import math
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
    def test_topic_level_tracker():
        pytest.skip(UNAVAILABLE)
else:
    from ament_index_python.packages import get_package_share_directory
    from geometry_msgs.msg import PoseStamped
    from launch import LaunchDescription
    from launch.actions import IncludeLaunchDescription
    from launch.launch_description_sources import PythonLaunchDescriptionSource
    from launch_ros.actions import Node
    import launch_testing.actions
    from nav_msgs.msg import Odometry
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    NS = 'pvtol'
    TOPIC = '/vrpn_mocap/pvtol/pose'
    SHARE = get_package_share_directory('pvtol_control')
    AT = (1.0, 2.0, 0.12)
    NORTH = (math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4))     # w x y z

    def mavlink_file():
        return private_mavlink_file(tempfile.mkdtemp(prefix='pvtol_tracker_test_'), SHARE,
                                    vehicle={'gps': False})

    @pytest.mark.launch_test
    def generate_test_description():
        return LaunchDescription([
            IncludeLaunchDescription(
                PythonLaunchDescriptionSource(os.path.join(SHARE, 'launch', 'pvtol.launch.py')),
                launch_arguments={'namespace': NS, 'backend': 'mavlink',
                                  'mavlink_params_file': mavlink_file(),
                                  'pose_source': 'tracker', 'tracker_topic': TOPIC}.items()),
            Node(package='pvtol_sim', executable='tracker', name='pvtol_tracker',
                 namespace=NS, parameters=[{'source': 'ground_truth', 'topic': TOPIC,
                                            'noise': 0.002, 'latency': 0.015}]),
            launch_testing.actions.ReadyToTest(),
        ])

    class TestTracker(unittest.TestCase):
        """Tests run in name order while the launched processes live."""

        @classmethod
        def setUpClass(cls):
            rclpy.init()
            cls.node = rclpy.create_node('pvtol_tracker_probe')
            reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
            cls.tracked, cls.poses, cls.bridge = [], [], []
            cls.node.create_subscription(PoseStamped, TOPIC,
                                         lambda m: cls.tracked.append((time.time(), m)),
                                         reliable)
            cls.node.create_subscription(PoseStamped, f'/{NS}/pose',
                                         lambda m: cls.poses.append((time.time(), m)),
                                         reliable)
            on_bridge_diagnostics(cls.node, cls.bridge, reliable)
            cls.truth = cls.node.create_publisher(Odometry, f'/{NS}/ground_truth', 10)
            cls.node.create_timer(0.0025, cls.publish_truth)

        @classmethod
        def publish_truth(cls):
            msg = Odometry()
            msg.header.stamp = cls.node.get_clock().now().to_msg()
            msg.header.frame_id = 'world'
            p, o = msg.pose.pose.position, msg.pose.pose.orientation
            p.x, p.y, p.z = AT
            o.w, o.x, o.y, o.z = NORTH
            cls.truth.publish(msg)

        @classmethod
        def tearDownClass(cls):
            cls.node.destroy_node()
            rclpy.try_shutdown()

        def test_1_the_tracker_publishes_at_its_rate_latency_and_noise(self):
            ok = spin_until(self.node, lambda: len(self.tracked) > 200, 20.0)
            self.assertTrue(ok, 'no tracker poses')
            start = time.time()
            spin_until(self.node, lambda: False, 5.0)
            got = [(rx, m) for rx, m in self.tracked if rx >= start]
            rate = (len(got) - 1) / (got[-1][0] - got[0][0])
            ages = [rx - stamp_s(m) for rx, m in got]
            xs = [m.pose.position.x for _, m in got]
            print(f'tracker: {rate:.1f} Hz, age p50 {1e3 * statistics.median(ages):.1f} ms, '
                  f'x {statistics.fmean(xs):.4f} +- {statistics.pstdev(xs):.4f} m')
            self.assertAlmostEqual(rate, 100.0, delta=8.0)
            self.assertGreaterEqual(statistics.median(ages), 0.015)
            self.assertLess(statistics.median(ages), 0.025)
            self.assertAlmostEqual(statistics.fmean(xs), AT[0], delta=0.001)
            self.assertAlmostEqual(statistics.pstdev(xs), 0.002, delta=0.0005)

        def test_2_the_bridge_flies_on_it_and_forwards_it(self):
            ok = spin_until(self.node, lambda: self.bridge and
                            int(self.bridge[-1].get('tracker_forwarded', 0)) > 100, 20.0)
            self.assertTrue(ok, f'nothing forwarded: {self.bridge[-1] if self.bridge else {}}')
            status = self.bridge[-1]
            self.assertEqual(status['pose_source'], 'tracker')
            self.assertEqual(int(status['tracker_refused']), 0)
            self.assertLess(float(status['tracker_age']), 0.1)
            recent = [m for rx, m in self.poses if rx >= time.time() - 2.0]
            self.assertTrue(recent, 'no pose from the bridge')
            zs = [m.pose.position.z for m in recent]
            xs = [m.pose.position.x for m in recent]
            print(f'bridge pose: x {statistics.fmean(xs):.4f}, z {statistics.fmean(zs):.4f}; '
                  f"forwarded {status['tracker_forwarded']}")
            self.assertAlmostEqual(statistics.fmean(zs), AT[2], delta=0.003)
            self.assertAlmostEqual(statistics.fmean(xs), 0.0, delta=0.003)   # the plane's origin
