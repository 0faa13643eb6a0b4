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
Topic level, sim + controller launched together on sim time (5x real time).

cmd_accel at 20 +- 1 Hz; the paper's experiment settles (ground truth within 1 cm and
5 mm); a new setpoint moves the vehicle there; invalid parameters are refused; both
nodes take their inputs at the tick (issue 19), and their queues lose few samples.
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
    def test_topic_level_closed_loop():
        pytest.skip(UNAVAILABLE)
else:
    from ament_index_python.packages import get_package_share_directory
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import AccelStamped, PointStamped
    from launch import LaunchDescription
    from launch.actions import IncludeLaunchDescription
    from launch.launch_description_sources import PythonLaunchDescriptionSource
    import launch_testing.actions
    from nav_msgs.msg import Odometry
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

    NS = 'pvtol'
    RTF = 5.0

    @pytest.mark.launch_test
    def generate_test_description():
        launch_file = os.path.join(get_package_share_directory('pvtol_control'), 'launch',
                                   'pvtol.launch.py')
        return LaunchDescription([
            IncludeLaunchDescription(
                PythonLaunchDescriptionSource(launch_file),
                launch_arguments={'namespace': NS, 'use_sim_time': 'true',
                                  'realtime_factor': str(RTF)}.items()),
            launch_testing.actions.ReadyToTest(),
        ])

    class TestClosedLoop(unittest.TestCase):
        """Tests run in name order while the launched nodes live."""

        @classmethod
        def setUpClass(cls):
            rclpy.init()
            cls.node = rclpy.create_node('pvtol_closed_loop_probe')
            cls.cmds = []
            cls.truth = []
            # RELIABLE with a deep queue: the probe must not drop what it counts.
            cls.node.create_subscription(AccelStamped, f'/{NS}/cmd_accel', cls.cmds.append,
                                         QoSProfile(depth=1000,
                                                    reliability=ReliabilityPolicy.RELIABLE))
            cls.node.create_subscription(Odometry, f'/{NS}/ground_truth', cls.truth.append,
                                         qos_profile_sensor_data)
            cls.setpoint_pub = cls.node.create_publisher(PointStamped, f'/{NS}/setpoint', 10)
            cls.status = {}

            def on_diag(msg):
                for s in msg.status:
                    cls.status[s.name] = {kv.key: kv.value for kv in s.values}
            cls.node.create_subscription(DiagnosticArray, '/diagnostics', on_diag,
                                         QoSProfile(depth=100,
                                                    reliability=ReliabilityPolicy.RELIABLE))

        @classmethod
        def tearDownClass(cls):
            cls.node.destroy_node()
            rclpy.try_shutdown()

        def sim_time(self):
            return stamp_s(self.truth[-1]) if self.truth else 0.0

        def wait_sim_time(self, t, wall_timeout):
            ok = spin_until(self.node, lambda: self.sim_time() >= t, wall_timeout)
            self.assertTrue(ok, f'sim time reached only {self.sim_time():.2f} s of {t} s')

        def test_1_cmd_accel_at_20_hz(self):
            self.wait_sim_time(2.0, 30.0)
            start = len(self.cmds)
            t0 = self.sim_time()
            self.wait_sim_time(t0 + 10.0, 30.0)
            stamps = [stamp_s(m) for m in self.cmds[start:]]
            rate = (len(stamps) - 1) / (stamps[-1] - stamps[0])
            self.assertAlmostEqual(rate, 20.0, delta=1.0)
            for m in self.cmds:
                self.assertTrue(math.isfinite(m.accel.linear.z)
                                and math.isfinite(m.accel.angular.y))
                self.assertEqual(m.header.frame_id, 'base_link')

        def test_2_paper_experiment_settles(self):
            self.wait_sim_time(60.0, 60.0)
            p = self.truth[-1].pose.pose.position
            self.assertLessEqual(abs(p.x - 0.0), 0.01)
            self.assertLessEqual(abs(p.z - 0.15), 0.005)

        def test_3_new_setpoint_moves_the_vehicle(self):
            msg = PointStamped()
            msg.header.frame_id = 'world'
            msg.point.x, msg.point.z = 0.5, 0.4
            for _ in range(3):
                self.setpoint_pub.publish(msg)
                spin_until(self.node, lambda: False, 0.2)
            t0 = self.sim_time()
            self.wait_sim_time(t0 + 60.0, 60.0)
            p = self.truth[-1].pose.pose.position
            self.assertLessEqual(abs(p.x - 0.5), 0.01)
            self.assertLessEqual(abs(p.z - 0.4), 0.005)

        def test_4_invalid_parameters_are_refused(self):
            client = self.node.create_client(SetParameters,
                                             f'/{NS}/pvtol_controller/set_parameters')
            self.assertTrue(client.wait_for_service(timeout_sec=10.0))

            def set_double(name, value):
                param = Parameter(name=name, value=ParameterValue(
                    type=ParameterType.PARAMETER_DOUBLE, double_value=value))
                future = client.call_async(SetParameters.Request(parameters=[param]))
                rclpy.spin_until_future_complete(self.node, future, timeout_sec=10.0)
                return future.result().results[0]

            for name, value in (('a', -1.0), ('k11', math.nan), ('input_timeout', math.inf)):
                res = set_double(name, value)
                self.assertFalse(res.successful, f'{name} = {value} was accepted')
                self.assertTrue(res.reason)
            res = set_double('a', 0.26)
            self.assertTrue(res.successful, res.reason)

        def test_5_inputs_are_taken_at_the_tick_and_few_are_lost(self):
            ok = spin_until(self.node, lambda: 'pvtol_controller: control' in self.status
                            and 'pvtol_sim: plant' in self.status, 10.0)
            self.assertTrue(ok, f'no /diagnostics from both nodes: {sorted(self.status)}')
            controller = self.status['pvtol_controller: control']
            sim = self.status['pvtol_sim: plant']
            seconds = float(sim['sim_time_s'])
            print(f'\ncontroller: {controller["input_path"]}, lost pose '
                  f'{controller["pose_lost"]} of {50 * seconds:.0f}, imu '
                  f'{controller["imu_lost"]} of {100 * seconds:.0f}, setpoint '
                  f'{controller["setpoint_lost"]}; sim: {sim["cmd_accel_path"]}, lost '
                  f'cmd_accel {sim["cmd_accel_lost"]}')
            self.assertEqual(controller['input_path'], 'take')
            self.assertEqual(sim['cmd_accel_path'], 'take')
            # A queue holds input_timeout (0.25 s of sim time, 50 ms of wall time here at
            # 5x) at 200 Hz: only a stall of the controller's process longer than that
            # loses anything, and then samples too old to be used.  A queue that is not
            # emptied, or too small for a tick's samples, loses most of them.
            self.assertLessEqual(int(controller['pose_lost']), 0.05 * 50 * seconds)
            self.assertLessEqual(int(controller['imu_lost']), 0.05 * 100 * seconds)
            self.assertEqual(controller['setpoint_lost'], '0')
            self.assertLessEqual(int(sim['cmd_accel_lost']), 0.05 * 20 * seconds)
