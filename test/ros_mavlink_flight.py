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
The flight the backend:=mavlink launch tests share: controller -> bridge -> vehicle simulator.

Real time (the vehicle simulator keeps wall time).  Nothing flies before ~/arm and
~/enable; then the bridge reads the simulated autopilot's parameters, takes off with its
hover search and the vehicle climbs from the ground to the setpoint (1 m: the paper's
0.15 m is within the ground zone a real quad creeps through); disabling runs the
failsafe (LAND by default) and the vehicle reports LAND.  ``test_ros_mavlink.py`` flies
it with RC override, ``test_ros_attitude_target.py`` with attitude targets; each is a
launch test of a few lines around ``launch_description`` and ``FlightChecks``.  Only
imported where ``ros_env.UNAVAILABLE`` is None.
"""

import os
import tempfile

from ament_index_python.packages import get_package_share_directory
from geometry_msgs.msg import AccelStamped, PoseStamped
from launch import LaunchDescription
from launch.actions import IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
import launch_testing.actions
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_env import on_bridge_diagnostics, private_mavlink_file, spin_until
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool
import yaml

NS = 'pvtol'
SHARE = get_package_share_directory('pvtol_control')


def test_files(vehicle=None, **bridge):
    """Paper's gains, a 1 m target, the vehicle level on the ground; a private UDP port."""
    folder = tempfile.mkdtemp(prefix='pvtol_mavlink_test_')
    with open(os.path.join(SHARE, 'config', 'paper.yaml')) as stream:
        doc = yaml.safe_load(stream)
    doc['/**/pvtol_sim']['ros__parameters']['pitch0'] = 0.0
    doc['/**/pvtol_controller']['ros__parameters']['setpoint_z'] = 1.0
    scenario = os.path.join(folder, 'level.yaml')
    with open(scenario, 'w') as stream:
        yaml.safe_dump(doc, stream)
    # Here the launch, this probe and three nodes share 2 cores: commands reach the
    # bridge up to 0.13 s apart (its command_gap_max), near the 0.15 s default meant
    # for a computer that does nothing else.  The watchdog itself is test_core's.
    bridge.setdefault('command_timeout', 0.3)
    return scenario, private_mavlink_file(folder, SHARE, vehicle, **bridge)


def launch_description(vehicle=None, launch_arguments=None, files=None, **bridge):
    """
    Return the launch of the suite with ``backend:=mavlink`` and these bridge values.

    ``vehicle``: vehicle simulator parameters; ``launch_arguments``: more of them (e.g.
    controller:=false); ``files``: a dict that gets the 'scenario' and 'mavlink' paths.
    """
    scenario, mavlink = test_files(vehicle, **bridge)
    if files is not None:
        files.update(scenario=scenario, mavlink=mavlink)
    arguments = {'namespace': NS, 'backend': 'mavlink', 'params_file': scenario,
                 'mavlink_params_file': mavlink}
    arguments.update(launch_arguments or {})
    return LaunchDescription([
        IncludeLaunchDescription(
            PythonLaunchDescriptionSource(os.path.join(SHARE, 'launch', 'pvtol.launch.py')),
            launch_arguments=arguments.items()),
        launch_testing.actions.ReadyToTest(),
    ])


class Probe:
    """A probe node on the suite's topics and the bridge's services (a test mixin)."""

    @classmethod
    def setUpClass(cls):
        rclpy.init()
        cls.node = rclpy.create_node('pvtol_mavlink_probe')
        reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        cls.poses, cls.cmds, cls.bridge, cls.targets = [], [], [], []
        cls.node.create_subscription(PoseStamped, f'/{NS}/pose', cls.poses.append, reliable)
        cls.node.create_subscription(AccelStamped, f'/{NS}/cmd_accel', cls.cmds.append,
                                     reliable)
        cls.node.create_subscription(Float64MultiArray,
                                     f'/{NS}/pvtol_bridge/attitude_target_out',
                                     cls.targets.append, reliable)

        on_bridge_diagnostics(cls.node, cls.bridge, reliable)

    @classmethod
    def tearDownClass(cls):
        cls.node.destroy_node()
        rclpy.try_shutdown()

    def call(self, service, value):
        client = self.node.create_client(SetBool, f'/{NS}/pvtol_bridge/{service}')
        self.assertTrue(client.wait_for_service(timeout_sec=20.0), service)
        future = client.call_async(SetBool.Request(data=value))
        rclpy.spin_until_future_complete(self.node, future, timeout_sec=10.0)
        return future.result()


class FlightChecks(Probe):
    """The checks, run in name order while the launched processes live (a mixin)."""

    INTERFACE = 'rc_override'
    DRIVE_MODE = 'STABILIZE'

    def test_1_nothing_flies_before_arm_and_enable(self):
        ok = spin_until(self.node, lambda: self.bridge and self.bridge[-1]['link'] == 'up'
                        and len(self.poses) > 20, 40.0)
        self.assertTrue(ok, f'no link or telemetry: {self.bridge[-1:]}')
        self.assertEqual(self.bridge[-1]['armed'], 'False')
        self.assertEqual(self.bridge[-1]['enabled'], 'False')
        self.assertEqual(self.bridge[-1]['command_interface'], self.INTERFACE)
        refused = self.call('enable', True)
        self.assertFalse(refused.success)
        self.assertIn('not armed', refused.message)
        self.assertLess(abs(self.poses[-1].pose.position.z), 0.01)   # still on the ground

    def test_2_arm_enable_and_climb_to_the_setpoint(self):
        self.assertTrue(self.call('arm', True).success)
        armed = spin_until(self.node, lambda: self.bridge[-1]['armed'] == 'True', 15.0)
        self.assertTrue(armed, f'not armed: {self.bridge[-1]}')
        res = self.call('enable', True)
        self.assertTrue(res.success, res.message)
        spin_until(self.node, lambda: abs(self.poses[-1].pose.position.z - 1.0) < 0.03
                   and abs(self.poses[-1].pose.position.x) < 0.05, 70.0)
        spin_until(self.node, lambda: False, 3.0)
        p, status = self.poses[-1].pose.position, self.bridge[-1]
        self.assertLess(abs(p.z - 1.0), 0.05, f'z = {p.z}; bridge: {status}')
        self.assertLess(abs(p.x), 0.1, f'x = {p.x}')
        self.assertLess(max(abs(s.pose.position.z) for s in self.poses), 1.5)
        self.assertEqual(status['state'], 'driving')
        self.assertEqual(status['mode'], self.DRIVE_MODE)
        self.assertEqual(status['autopilot_params'], 'in force')
        self.assertEqual(status['hover_phase'], 'air')
        self.assertLess(abs(float(status['hover_estimate']) - 0.361), 0.002)

    def test_3_disable_runs_the_failsafe_and_the_vehicle_lands(self):
        res = self.call('enable', False)
        self.assertTrue(res.success)
        landed = spin_until(self.node, lambda: self.bridge[-1]['mode'] == 'LAND', 5.0)
        self.assertTrue(landed, f'no LAND: {self.bridge[-1]}')
        self.assertIn('disabled', self.bridge[-1]['failsafe'])
