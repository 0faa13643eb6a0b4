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
The baseline of ``make bench-ros``: the controller node's rclpy shape with no work.

The same subscriptions (pose, imu, setpoint with the same QoS), the same timers (the tick
at ``rate_hz`` and the 1 Hz diagnostics) and the same executor; each tick publishes an
empty AccelStamped stamped with the tick time on ``bare_cmd_accel``.  What it costs is
what rclpy costs; the controller's figure above it is ours.

With ``--telemetry-hz`` it is instead the bridge's baseline: a plain rclpy publisher of
an Imu and a PoseStamped (``bare_imu``, ``bare_pose``) at that rate from a timer, each
stamped as it is published, so their age at a subscriber is what ROS alone adds.
"""

import argparse
import sys

from geometry_msgs.msg import AccelStamped, PointStamped, PoseStamped
from pvtol_control.nodes.controller_node import SENSOR_QOS
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from sensor_msgs.msg import Imu


class BareNode(Node):
    """Subscriptions and timers of the controller node; callbacks that do nothing."""

    def __init__(self, rate_hz):
        super().__init__('pvtol_bare')
        self.create_subscription(PoseStamped, 'pose', self._ignore, SENSOR_QOS)
        self.create_subscription(Imu, 'imu', self._ignore, SENSOR_QOS)
        self.create_subscription(PointStamped, 'setpoint', self._ignore, 10)
        self.pub = self.create_publisher(AccelStamped, 'bare_cmd_accel', 10)
        self.create_timer(1.0 / rate_hz, self._tick)
        self.create_timer(1.0, self._noop)

    def _ignore(self, msg):
        pass

    def _noop(self):
        pass

    def _tick(self):
        msg = AccelStamped()
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub.publish(msg)


class BareTelemetry(Node):
    """Publishes an Imu, then a PoseStamped, each stamped at its publish, at a rate."""

    def __init__(self, rate_hz):
        super().__init__('pvtol_bare_telemetry')
        self.imu_pub = self.create_publisher(Imu, 'bare_imu', 10)
        self.pose_pub = self.create_publisher(PoseStamped, 'bare_pose', 10)
        self.imu, self.pose = Imu(), PoseStamped()
        self.create_timer(1.0 / rate_hz, self._tick)

    def _tick(self):
        for msg, pub in ((self.imu, self.imu_pub), (self.pose, self.pose_pub)):
            msg.header.stamp = self.get_clock().now().to_msg()
            pub.publish(msg)


def main(args=None):
    """Run the bare node (``--rate-hz``, ROS arguments such as ``-r __ns:=/bench``)."""
    argv = rclpy.utilities.remove_ros_args(sys.argv if args is None else args)
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--rate-hz', type=float, default=20.0, help='tick rate [Hz]')
    parser.add_argument('--telemetry-hz', type=float, default=None,
                        help='be the telemetry baseline instead, publishing at this rate [Hz]')
    options = parser.parse_args(argv[1:])
    rclpy.init(args=args)
    node = (BareNode(options.rate_hz) if options.telemetry_hz is None
            else BareTelemetry(options.telemetry_hz))
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
