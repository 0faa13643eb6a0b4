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

One wake-up per period: pose (50 Hz), imu (100 Hz) and setpoint wait in their
subscriptions' queues (``rosnode.TickInput``, deep enough for ``input_timeout`` at
``tickinputs.MAX_INPUT_RATE_HZ``) and the tick takes them, applies them in stamp order
(``ControllerSupervisor.take``), then runs the law; /diagnostics goes out with every
``rate_hz``-th tick.  ``input_path: callbacks`` (or an rclpy that cannot take) queues
them from one callback per message instead, with the same result.
"""

import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import AccelStamped, PointStamped, PoseStamped, TwistStamped
from pvtol_control.core import frames
from pvtol_control.nodes.params import CONTROLLER_PARAMS, NODE_NAME
from pvtol_control.nodes.rosnode import changes, declare, header_stamp, publisher, result
from pvtol_control.nodes.rosnode import spin, TickInput
from pvtol_control.nodes.supervisor import ControllerSupervisor
from pvtol_control.nodes.tickinputs import IMU, MAX_INPUT_RATE_HZ, POSE, queue_depth, Sample
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu

#: Streaming inputs: BEST_EFFORT keep-last, so they match any publisher.  The depth is
#: the callbacks path's; a taken subscription's history is ``queue_depth`` deep.
SENSOR_QOS = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT,
                        history=HistoryPolicy.KEEP_LAST, depth=5)
LEVELS = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR)
#: Setpoints are few: the last ten since the previous tick are plenty.
SETPOINT_DEPTH = 10


def pose_sample(msg, received=None):
    """Return the supervisor's Sample of a PoseStamped: x, z and pitch at its stamp."""
    q = msg.pose.orientation
    p = msg.pose.position
    return Sample(header_stamp(msg), POSE,
                  (p.x, p.z, frames.pitch_from_quaternion(q.x, q.y, q.z, q.w)), received)


def imu_sample(msg, received=None):
    """Return the supervisor's Sample of an Imu: the pitch rate at its stamp."""
    return Sample(header_stamp(msg), IMU, (msg.angular_velocity.y,), received)


class ControllerNode(Node):
    """ROS adapter of the paper's controller."""

    def __init__(self):
        super().__init__(NODE_NAME)
        values = declare(self, CONTROLLER_PARAMS)
        self.supervisor = ControllerSupervisor(values)
        if not self.supervisor.gains_ok:
            self.get_logger().warning(f'gains: {self.supervisor.gains_text}')
        self.add_on_set_parameters_callback(self._on_set_parameters)
        path = values['input_path']
        depth = queue_depth(values['input_timeout'])
        self.pose_in = TickInput(self, PoseStamped, 'pose', SENSOR_QOS, depth, header_stamp,
                                 self._now, path)
        self.imu_in = TickInput(self, Imu, 'imu', SENSOR_QOS, depth, header_stamp,
                                self._now, path)
        self.setpoint_in = TickInput(self, PointStamped, 'setpoint', 10, SETPOINT_DEPTH,
                                     header_stamp, self._now, path)
        self.cmd_pub = publisher(self, AccelStamped, 'cmd_accel', 10)
        self.vel_pub = publisher(self, TwistStamped, 'velocity_estimate', 10)
        self.diag_pub = publisher(self, DiagnosticArray, '/diagnostics', 10)
        self.create_timer(1.0 / values['rate_hz'], self._tick)
        self._ticks_per_diagnostics = max(1, round(values['rate_hz']))
        self._ticks = 0
        self._last_state = None
        self.get_logger().info(
            f'pose, imu, setpoint: {self.pose_in.path}, {self.imu_in.path}, '
            f'{self.setpoint_in.path} (queues of {depth}: input_timeout '
            f'{values["input_timeout"]:g} s at {MAX_INPUT_RATE_HZ:g} Hz)')

    def _now(self):
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_set_parameters(self, params):
        ok, reason = self.supervisor.propose(changes(params))
        if not ok:
            self.get_logger().warning(f'parameter change refused: {reason}')
        elif reason:
            self.get_logger().warning(reason)
        return result(ok, reason)

    def _on_setpoint(self, msg):
        if msg.header.frame_id not in ('', 'world'):
            self.get_logger().warning(
                f'setpoint in frame {msg.header.frame_id!r} ignored: it must be in world',
                throttle_duration_sec=2.0)
            return
        ok, reason = self.supervisor.set_setpoint(msg.point.x, msg.point.z)
        if not ok:
            self.get_logger().warning(reason, throttle_duration_sec=2.0)

    def _take_inputs(self, now):
        """Apply what queued since the last tick: setpoints, then pose and imu by stamp."""
        for msg, _ in self.setpoint_in.take():
            self._on_setpoint(msg)
        samples = [pose_sample(m, t) for m, t in self.pose_in.take()]
        samples += [imu_sample(m, t) for m, t in self.imu_in.take()]
        for reason in self.supervisor.take(now, samples):
            self.get_logger().warning(reason, throttle_duration_sec=2.0)

    def _tick(self):
        stamp = self.get_clock().now()
        now = stamp.nanoseconds * 1e-9
        self._take_inputs(now)
        out = self.supervisor.tick(now)
        self._ticks += 1
        if self._ticks % self._ticks_per_diagnostics == 0:
            self._publish_diagnostics()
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
        values['input_path'] = self.pose_in.path
        for name, tick_input in (('pose', self.pose_in), ('imu', self.imu_in),
                                 ('setpoint', self.setpoint_in)):
            values[f'{name}_lost'] = str(tick_input.lost)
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
