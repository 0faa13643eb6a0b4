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
The controller node: pose and imu in, cmd_accel out at 20 Hz on the node clock.

Plumbing only: parameters, message conversion, timers, publishing.  What may be sent
and why not is decided by ``supervisor.ControllerSupervisor``, which takes each input's
header stamp as the time it was sampled.
"""

import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import AccelStamped, PointStamped, PoseStamped, TwistStamped
from pvtol_control.core import frames
from pvtol_control.nodes.params import CONTROLLER_PARAMS, NODE_NAME
from pvtol_control.nodes.rosnode import changes, declare, publisher, result, spin
from pvtol_control.nodes.supervisor import ControllerSupervisor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu

#: Streaming inputs: BEST_EFFORT keep-last, so they match any publisher.
SENSOR_QOS = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT,
                        history=HistoryPolicy.KEEP_LAST, depth=5)
LEVELS = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR)


def _stamp(msg):
    """Return the header stamp of ``msg`` in seconds (when the sample was taken)."""
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


class ControllerNode(Node):
    """ROS adapter of the paper's controller."""

    def __init__(self):
        super().__init__(NODE_NAME)
        values = declare(self, CONTROLLER_PARAMS)
        self.supervisor = ControllerSupervisor(values)
        if not self.supervisor.gains_ok:
            self.get_logger().warning(f'gains: {self.supervisor.gains_text}')
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.create_subscription(PoseStamped, 'pose', self._on_pose, SENSOR_QOS)
        self.create_subscription(Imu, 'imu', self._on_imu, SENSOR_QOS)
        self.create_subscription(PointStamped, 'setpoint', self._on_setpoint, 10)
        self.cmd_pub = publisher(self, AccelStamped, 'cmd_accel', 10)
        self.vel_pub = publisher(self, TwistStamped, 'velocity_estimate', 10)
        self.diag_pub = publisher(self, DiagnosticArray, '/diagnostics', 10)
        self.create_timer(1.0 / values['rate_hz'], self._tick)
        self.create_timer(1.0, self._publish_diagnostics)
        self._last_state = None

    def _now(self):
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_set_parameters(self, params):
        ok, reason = self.supervisor.propose(changes(params))
        if not ok:
            self.get_logger().warning(f'parameter change refused: {reason}')
        elif reason:
            self.get_logger().warning(reason)
        return result(ok, reason)

    def _on_pose(self, msg):
        q = msg.pose.orientation
        pitch = frames.pitch_from_quaternion(q.x, q.y, q.z, q.w)
        p = msg.pose.position
        if not self.supervisor.on_pose(self._now(), p.x, p.z, pitch, _stamp(msg)):
            self.get_logger().warning(self.supervisor.reason, throttle_duration_sec=2.0)

    def _on_imu(self, msg):
        if not self.supervisor.on_imu(self._now(), msg.angular_velocity.y, _stamp(msg)):
            self.get_logger().warning(self.supervisor.reason, throttle_duration_sec=2.0)

    def _on_setpoint(self, msg):
        if msg.header.frame_id not in ('', 'world'):
            self.get_logger().warning(
                f'setpoint in frame {msg.header.frame_id!r} ignored: it must be in world',
                throttle_duration_sec=2.0)
            return
        ok, reason = self.supervisor.set_setpoint(msg.point.x, msg.point.z)
        if not ok:
            self.get_logger().warning(reason, throttle_duration_sec=2.0)

    def _tick(self):
        stamp = self.get_clock().now()
        out = self.supervisor.tick(stamp.nanoseconds * 1e-9)
        state = self.supervisor.state
        if state != self._last_state:
            # one call site per severity: rclpy refuses to change it between calls
            if state == 'active':
                self.get_logger().info(f'{state}: {self.supervisor.reason}')
            else:
                self.get_logger().warning(f'{state}: {self.supervisor.reason}')
            self._last_state = state
        if out is None:
            if state != 'waiting':
                self.get_logger().warning(self.supervisor.reason, throttle_duration_sec=2.0)
            return
        cmd = AccelStamped()
        cmd.header.stamp = stamp.to_msg()
        cmd.header.frame_id = 'base_link'
        cmd.accel.linear.z = out.accel_z
        cmd.accel.angular.y = out.pitch_accel
        self.cmd_pub.publish(cmd)
        vel = TwistStamped()
        vel.header.stamp = cmd.header.stamp
        vel.header.frame_id = 'world'
        vel.twist.linear.x = out.vx_est
        vel.twist.linear.z = out.vz_est
        self.vel_pub.publish(vel)

    def _publish_diagnostics(self):
        level, values = self.supervisor.diagnostics(self._now())
        status = DiagnosticStatus(level=LEVELS[level], name=f'{self.get_name()}: control',
                                  message=values['reason'], hardware_id='pvtol')
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(msg)


def main(args=None):
    """Run the node until shutdown; return the exit status."""
    return spin(ControllerNode, args)


if __name__ == '__main__':
    sys.exit(main())
