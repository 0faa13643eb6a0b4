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
Topic level, the controller alone, fed by this test on sim time it publishes itself.

When pose and imu stop, cmd_accel stops within input_timeout; a non-finite pose never
becomes a command (and none is sent while it is all there is); good inputs bring the
commands back by themselves; /diagnostics says why.  Two controllers hear the same
inputs: ``pvtol_controller`` takes them at its tick (``input_path: take``, the default,
which must be the path in force under this rclpy) and ``pvtol_controller_callbacks``
with a callback per message (the fallback), on ``cmd_accel_callbacks``; each is held to
every rule, and neither loses a sample.
"""

import math
import os
from pathlib import Path
import sys
import unittest

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ros_env import spin_until, stamp_s, UNAVAILABLE  # noqa: E402

if UNAVAILABLE:
    def test_topic_level_controller_safety():
        pytest.skip(UNAVAILABLE)
else:
    from ament_index_python.packages import get_package_share_directory
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import AccelStamped, PoseStamped
    from launch import LaunchDescription
    from launch_ros.actions import Node
    import launch_testing.actions
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.time import Time
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu

    NS = 'pvtol'
    TIMEOUT = 0.25     # input_timeout of config/paper.yaml
    #: node name -> (its input_path, the topic it commands on)
    CONTROLLERS = {'pvtol_controller': ('take', 'cmd_accel'),
                   'pvtol_controller_callbacks': ('callbacks', 'cmd_accel_callbacks')}

    @pytest.mark.launch_test
    def generate_test_description():
        params = os.path.join(get_package_share_directory('pvtol_control'), 'config',
                              'paper.yaml')
        return LaunchDescription([
            Node(package='pvtol_control', executable='controller', name=name, namespace=NS,
                 parameters=[params, {'use_sim_time': True, 'input_path': path}],
                 remappings=[('cmd_accel', topic),
                             ('velocity_estimate', f'velocity_estimate_{path}')])
            for name, (path, topic) in CONTROLLERS.items()
        ] + [launch_testing.actions.ReadyToTest()])

    class TestControllerSafety(unittest.TestCase):
        """The test node plays the simulator: it owns /clock, pose and imu."""

        @classmethod
        def setUpClass(cls):
            rclpy.init()
            cls.node = rclpy.create_node('pvtol_safety_probe')
            reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
            cls.cmds = {name: [] for name in CONTROLLERS}
            cls.diags = []
            for name, (_, topic) in CONTROLLERS.items():
                cls.node.create_subscription(AccelStamped, f'/{NS}/{topic}',
                                             cls.cmds[name].append, reliable)
            cls.node.create_subscription(DiagnosticArray, '/diagnostics', cls.diags.append,
                                         reliable)
            cls.clock_pub = cls.node.create_publisher(Clock, '/clock', 10)
            cls.pose_pub = cls.node.create_publisher(PoseStamped, f'/{NS}/pose', 10)
            cls.imu_pub = cls.node.create_publisher(Imu, f'/{NS}/imu', 10)
            cls.t = 0.0

        @classmethod
        def tearDownClass(cls):
            cls.node.destroy_node()
            rclpy.try_shutdown()

        def run_for(self, seconds, pose=(0.0, 0.15), send=True):
            """Advance sim time in 10 ms steps, sending pose/imu at 50 Hz if ``send``."""
            steps = int(round(seconds / 0.01))
            cls = type(self)        # sim time is shared by the test methods, which run in order
            for _ in range(steps):
                cls.t = round(cls.t + 0.01, 6)
                stamp = Time(nanoseconds=int(self.t * 1e9)).to_msg()
                self.clock_pub.publish(Clock(clock=stamp))
                if send and int(round(self.t * 100)) % 2 == 0:
                    msg = PoseStamped()
                    msg.header.stamp = stamp
                    msg.header.frame_id = 'world'
                    msg.pose.position.x, msg.pose.position.z = pose
                    msg.pose.orientation.w = 1.0
                    self.pose_pub.publish(msg)
                    imu = Imu()
                    imu.header.stamp = stamp
                    imu.orientation.w = 1.0
                    self.imu_pub.publish(imu)
                spin_until(self.node, lambda: False, 0.004)

        def commands_between(self, name, t0, t1):
            return [m for m in self.cmds[name] if t0 < stamp_s(m) <= t1]

        def diagnostics(self, name):
            """Return the key/values of the newest /diagnostics status of ``name``."""
            values = {}
            for m in self.diags:
                for s in m.status:
                    if s.name == f'{name}: control':
                        values = {kv.key: kv.value for kv in s.values}
            return values

        def test_1_commands_flow_then_stop_within_the_input_timeout(self):
            ok = spin_until(self.node, lambda: self.pose_pub.get_subscription_count() > 1
                            and self.clock_pub.get_subscription_count() > 1, 20.0)
            self.assertTrue(ok, 'the controllers did not subscribe')
            self.run_for(2.0)
            for name in CONTROLLERS:
                flowing = self.commands_between(name, 1.0, 2.0)
                self.assertGreaterEqual(len(flowing), 18, name)
            last_input = self.t - (self.t * 100 % 2) / 100.0
            self.run_for(1.0, send=False)
            spin_until(self.node, lambda: False, 0.5)
            for name in CONTROLLERS:
                after = [stamp_s(m) for m in self.commands_between(name, last_input, self.t)]
                self.assertTrue(after, f'{name}: commands stopped before the timeout')
                self.assertLessEqual(max(after) - last_input, TIMEOUT + 1e-6, name)
                self.assertEqual(
                    self.commands_between(name, last_input + TIMEOUT + 1e-6, 1e9), [], name)

        def test_2_stale_is_reported_and_good_inputs_resume(self):
            self.diags.clear()
            self.run_for(1.2, send=False)     # diagnostics are published at 1 Hz (sim time)
            for name, (path, _) in CONTROLLERS.items():
                values = self.diagnostics(name)
                self.assertEqual(values.get('state'), 'stale', name)
                self.assertEqual(values.get('input_path'), path, name)
                self.assertEqual([values.get(f'{k}_lost') for k in ('pose', 'imu')],
                                 ['0', '0'], name)
            t0 = self.t
            self.run_for(1.0)
            for name in CONTROLLERS:
                self.assertGreaterEqual(len(self.commands_between(name, t0 + 0.1, self.t)),
                                        15, name)

        def test_3_non_finite_pose_never_becomes_a_command(self):
            t0 = self.t
            self.run_for(1.0, pose=(math.nan, 0.15))
            self.run_for(0.5, pose=(0.0, math.inf))
            spin_until(self.node, lambda: False, 0.5)
            for name in CONTROLLERS:
                sent = self.commands_between(name, t0 + 0.05, self.t)
                self.assertEqual([round(stamp_s(m) - t0, 3) for m in sent], [],
                                 f'{name}: a command was sent from a non-finite pose')
                for m in self.cmds[name]:
                    self.assertTrue(math.isfinite(m.accel.linear.z)
                                    and math.isfinite(m.accel.angular.y))
            t1 = self.t
            self.run_for(1.0)
            for name in CONTROLLERS:
                self.assertGreaterEqual(len(self.commands_between(name, t1 + 0.1, self.t)),
                                        15, name)
