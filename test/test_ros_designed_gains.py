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
Topic level: the designed gains one argument away (issue 27), sim + controller on sim time.

``params_file:=.../designed_paper.yaml`` (installed in pvtol_control's share): the
controller takes them with ``strict_gains: true`` (the paper's constraints at the file's
|eps| checked as it starts), and the paper's scenario settles within 1 cm and 5 mm by
sim time 13 s, never further than 1.5 m from x = 0, where the paper's gains are still
metres away.
"""

import os
from pathlib import Path
import sys
import unittest

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ros_env import spin_until, stamp_s, UNAVAILABLE  # noqa: E402

if UNAVAILABLE:
    def test_topic_level_designed_gains():
        pytest.skip(UNAVAILABLE)
else:
    from ament_index_python.packages import get_package_share_directory
    from launch import LaunchDescription
    from launch.actions import IncludeLaunchDescription
    from launch.launch_description_sources import PythonLaunchDescriptionSource
    import launch_testing.actions
    from nav_msgs.msg import Odometry
    from rcl_interfaces.srv import GetParameters
    import rclpy
    from rclpy.qos import qos_profile_sensor_data

    NS = 'pvtol_designed'
    SHARE = get_package_share_directory('pvtol_control')

    @pytest.mark.launch_test
    def generate_test_description():
        return LaunchDescription([
            IncludeLaunchDescription(
                PythonLaunchDescriptionSource(os.path.join(SHARE, 'launch',
                                                           'pvtol.launch.py')),
                launch_arguments={
                    'namespace': NS, 'use_sim_time': 'true', 'realtime_factor': '5.0',
                    'params_file': os.path.join(SHARE, 'config', 'designed_paper.yaml'),
                }.items()),
            launch_testing.actions.ReadyToTest(),
        ])

    class TestDesignedGains(unittest.TestCase):
        """The designed file under ros2 launch."""

        @classmethod
        def setUpClass(cls):
            rclpy.init()
            cls.node = rclpy.create_node('pvtol_designed_probe')
            cls.truth = []
            cls.node.create_subscription(Odometry, f'/{NS}/ground_truth', cls.truth.append,
                                         qos_profile_sensor_data)

        @classmethod
        def tearDownClass(cls):
            cls.node.destroy_node()
            rclpy.try_shutdown()

        def sim_time(self):
            return stamp_s(self.truth[-1]) if self.truth else 0.0

        def test_1_the_controller_runs_the_designed_gains_strictly(self):
            client = self.node.create_client(GetParameters,
                                             f'/{NS}/pvtol_controller/get_parameters')
            self.assertTrue(client.wait_for_service(timeout_sec=20.0))
            future = client.call_async(GetParameters.Request(
                names=['a1', 'c', 'd', 'strict_gains', 'gain_check_epsilon']))
            rclpy.spin_until_future_complete(self.node, future, timeout_sec=10.0)
            a1, c, d, strict, eps = future.result().values
            import yaml
            with open(os.path.join(SHARE, 'config', 'designed_paper.yaml')) as stream:
                want = yaml.safe_load(stream)['/**/pvtol_controller']['ros__parameters']
            self.assertEqual((a1.double_value, c.double_value, d.double_value),
                             (want['a1'], want['c'], want['d']))
            self.assertTrue(strict.bool_value)
            self.assertGreaterEqual(eps.double_value, 0.02)

        def test_2_the_papers_scenario_settles_fast_and_in_the_room(self):
            ok = spin_until(self.node, lambda: self.sim_time() >= 25.0, 60.0)
            self.assertTrue(ok, f'sim time reached only {self.sim_time():.2f} s')
            after = [m for m in self.truth if stamp_s(m) >= 13.0]
            worst_x = max(abs(m.pose.pose.position.x) for m in after)
            worst_z = max(abs(m.pose.pose.position.z - 0.15) for m in self.truth
                          if stamp_s(m) >= 6.0)
            self.assertLessEqual(worst_x, 0.01)
            self.assertLessEqual(worst_z, 0.005)
            self.assertLessEqual(max(abs(m.pose.pose.position.x) for m in self.truth), 1.5)
