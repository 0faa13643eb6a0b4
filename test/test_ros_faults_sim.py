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
Node kills, backend:=sim: ``kill -9`` of the controller while the sim flies on it.

The suite is launched without its controller (``controller:=false``); the test starts
the controller as a process of its own, lets the paper's experiment fly for a few
seconds, and kills it.  The sim's motors must stop within its ``command_timeout`` (0.5 s
in paper.yaml) of the last command, /diagnostics must say so on that tick (WARN, "motors
stopped"), and the vehicle must fall to the ground.
"""

from pathlib import Path
import sys
import unittest

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ros_env import UNAVAILABLE  # noqa: E402

if UNAVAILABLE:
    def test_topic_level_node_kills_sim():
        pytest.skip(UNAVAILABLE)
else:
    import os

    from ament_index_python.packages import get_package_share_directory
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from geometry_msgs.msg import AccelStamped
    from launch import LaunchDescription
    from launch.actions import IncludeLaunchDescription
    from launch.launch_description_sources import PythonLaunchDescriptionSource
    import launch_testing.actions
    from nav_msgs.msg import Odometry
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from ros_env import kill9, spin_until, stamp_s, start_controller

    NS = 'pvtol'
    SHARE = get_package_share_directory('pvtol_control')
    PARAMS = os.path.join(SHARE, 'config', 'paper.yaml')
    COMMAND_TIMEOUT = 0.5                    # paper.yaml, pvtol_sim

    @pytest.mark.launch_test
    def generate_test_description():
        return LaunchDescription([
            IncludeLaunchDescription(
                PythonLaunchDescriptionSource(os.path.join(SHARE, 'launch', 'pvtol.launch.py')),
                launch_arguments={'namespace': NS, 'backend': 'sim', 'params_file': PARAMS,
                                  'controller': 'false'}.items()),
            launch_testing.actions.ReadyToTest(),
        ])

    class TestControllerKillWithTheSim(unittest.TestCase):
        """One kill; the sim's own watchdog is what is measured."""

        @classmethod
        def setUpClass(cls):
            rclpy.init()
            cls.node = rclpy.create_node('pvtol_sim_fault_probe')
            reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
            cls.cmds, cls.truth, cls.plant = [], [], []
            cls.node.create_subscription(AccelStamped, f'/{NS}/cmd_accel', cls.cmds.append,
                                         reliable)
            cls.node.create_subscription(Odometry, f'/{NS}/ground_truth', cls.truth.append,
                                         reliable)

            def on_diag(msg):
                for s in msg.status:
                    if s.name.endswith('pvtol_sim: plant'):
                        cls.plant.append((stamp_s(msg), s))
            cls.node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, reliable)

        @classmethod
        def tearDownClass(cls):
            cls.node.destroy_node()
            rclpy.try_shutdown()

        def test_motors_stop_within_command_timeout_and_the_vehicle_falls(self):
            controller = start_controller(PARAMS)
            try:
                ok = spin_until(self.node, lambda: len(self.cmds) > 100 and self.plant
                                and self.plant[-1][1].level == DiagnosticStatus.OK, 40.0)
                self.assertTrue(ok, 'the sim never flew on the controller')
                spin_until(self.node, lambda: False, 3.0)
                flying = self.truth[-1].pose.pose.position.z
                self.assertGreater(flying, 0.05)
                kill9(controller)
            finally:
                if controller.poll() is None:
                    controller.kill()
            stopped = spin_until(self.node, lambda: self.plant[-1][1].level
                                 == DiagnosticStatus.WARN, 3.0)
            self.assertTrue(stopped, 'the sim did not report its motors stopped')
            spin_until(self.node, lambda: False, 2.5)
            last = max(stamp_s(m) for m in self.cmds)
            when, status = next((t, s) for t, s in self.plant
                                if t > last and s.level == DiagnosticStatus.WARN)
            values = {kv.key: kv.value for kv in status.values}
            print(f'\nsim: motors stopped {(when - last) * 1e3:.0f} ms after the last command '
                  f'(command_timeout {COMMAND_TIMEOUT:g} s); z {flying:.3f} m -> '
                  f'{self.truth[-1].pose.pose.position.z:.3f} m')
            self.assertIn('motors stopped', status.message)
            self.assertEqual(values['motors_on'], 'False')
            # the sim judges the age from the tick that took the command (the sim time of
            # the step before, as a callback's), by its 10 ms ticks; transport and
            # scheduling delays on this loaded 2-core machine come on top
            self.assertGreaterEqual(when - last, COMMAND_TIMEOUT - 0.02)
            self.assertLessEqual(when - last, COMMAND_TIMEOUT + 0.08)
            self.assertLess(self.truth[-1].pose.pose.position.z, 0.005)   # on the ground
            self.assertLess(abs(self.truth[-1].twist.twist.linear.z), 0.01)
