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

One wake-up per period, and none of them the executor's: the tick is a steady thread
(``ticker.SteadyTicker``; on sim time an rclpy timer, which follows /clock), because a
pass through rclpy's executor costs more than the tick's own work.  The executor
thread serves only parameters (a lock keeps it and the tick from the supervisor at
once).  Pose (50 Hz), imu (100 Hz) and setpoint wait in their subscriptions' queues
(``rosnode.TickInput``, deep enough for ``input_timeout`` at
``tickinputs.MAX_INPUT_RATE_HZ``) and the tick takes them, applies them in stamp order
(``ControllerSupervisor.take``), then runs the law; /diagnostics goes out with every
``rate_hz``-th tick.  Pose and imu are taken serialized and read by ``cdr`` (rclpy's
conversion of an Imu into Python objects cost more than the rest of the tick), and
cmd_accel and velocity_estimate go serialized; what ``cdr`` cannot read for sure goes
through rclpy's ``deserialize_message``.
``input_path: callbacks`` (or an rclpy that cannot take) queues them from one callback
per message instead, with the same result.
"""

import sys
import threading

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import AccelStamped, PointStamped, PoseStamped, TwistStamped
from pvtol_control.core import frames
from pvtol_control.nodes import cdr
from pvtol_control.nodes.params import CONTROLLER_PARAMS, NODE_NAME
from pvtol_control.nodes.rosnode import changes, declare, header_stamp, publisher, result
from pvtol_control.nodes.rosnode import spin, steady_ticker, TickInput
from pvtol_control.nodes.supervisor import ControllerSupervisor
from pvtol_control.nodes.tickinputs import IMU, MAX_INPUT_RATE_HZ, POSE, queue_depth, Sample
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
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


def pose_sample_cdr(data, received=None):
    """Return the Sample of a serialized PoseStamped (through rclpy where cdr cannot)."""
    try:
        stamp, _, p, q = cdr.decode_pose_stamped(data)
    except cdr.CdrError:
        return pose_sample(deserialize_message(data, PoseStamped), received)
    return Sample(stamp, POSE, (p[0], p[2], frames.pitch_from_quaternion(*q)), received)


def imu_sample_cdr(data, received=None):
    """Return the Sample of a serialized Imu (through rclpy where cdr cannot)."""
    try:
        stamp, _, _, rate = cdr.decode_imu(data)
    except cdr.CdrError:
        return imu_sample(deserialize_message(data, Imu), received)
    return Sample(stamp, IMU, (rate[1],), received)


class ControllerNode(Node):
    """ROS adapter of the paper's controller."""

    def __init__(self):
        super().__init__(NODE_NAME)
        values = declare(self, CONTROLLER_PARAMS)
        self.supervisor = ControllerSupervisor(values)
        if not self.supervisor.gains_ok:
            self.get_logger().warning(f'gains: {self.supervisor.gains_text}')
        self._lock = threading.Lock()
        self._sim_time = bool(self.get_parameter('use_sim_time').value)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        path = values['input_path']
        depth = queue_depth(values['input_timeout'])
        self.pose_in = TickInput(self, PoseStamped, 'pose', SENSOR_QOS, depth,
                                 cdr.stamp_or_nan, self._now, path, raw=True)
        self.imu_in = TickInput(self, Imu, 'imu', SENSOR_QOS, depth, cdr.stamp_or_nan,
                                self._now, path, raw=True)
        self.setpoint_in = TickInput(self, PointStamped, 'setpoint', 10, SETPOINT_DEPTH,
                                     header_stamp, self._now, path)
        self.cmd_pub = publisher(self, AccelStamped, 'cmd_accel', 10)
        self.vel_pub = publisher(self, TwistStamped, 'velocity_estimate', 10)
        self.diag_pub = publisher(self, DiagnosticArray, '/diagnostics', 10)
        self._cmd_cdr = cdr.TwistLikeEncoder('base_link')
        self._vel_cdr = cdr.TwistLikeEncoder('world')
        self._ticks_per_diagnostics = max(1, round(values['rate_hz']))
        self._ticks = 0
        self._last_state = None
        self.ticker = None
        if self._sim_time:
            self.create_timer(1.0 / values['rate_hz'], self._tick)
        else:
            self.ticker = steady_ticker(self, 1.0 / values['rate_hz'], self._tick,
                                        'pvtol_controller_tick')
        self.get_logger().info(
            f'pose, imu, setpoint: {self.pose_in.path}, {self.imu_in.path}, '
            f'{self.setpoint_in.path} (queues of {depth}: input_timeout '
            f'{values["input_timeout"]:g} s at {MAX_INPUT_RATE_HZ:g} Hz)')

    def _now(self):
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_set_parameters(self, params):
        for p in params:
            if p.name == 'use_sim_time' and bool(p.value) != self._sim_time:
                return result(False, 'use_sim_time applies at start-up only (it chooses '
                              'the tick: a steady thread or a timer on /clock): restart '
                              'the node')
        with self._lock:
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
        samples = [pose_sample_cdr(m, t) for m, t in self.pose_in.take()]
        samples += [imu_sample_cdr(m, t) for m, t in self.imu_in.take()]
        hold = self.get_clock().ros_time_is_active      # sim time: the clock lags
        for reason in self.supervisor.take(now, samples, hold):
            self.get_logger().warning(reason, throttle_duration_sec=2.0)

    def _tick(self):
        with self._lock:
            self._step()

    def _step(self):
        stamp_ns = self.get_clock().now().nanoseconds
        now = stamp_ns * 1e-9
        self._take_inputs(now)
        out = self.supervisor.tick(now)
        if out is not None:         # the command first: what comes after waits for it
            sec_ns = divmod(stamp_ns, 1_000_000_000)
            self.cmd_pub.publish(self._cmd_cdr.encode(
                *sec_ns, (0.0, 0.0, out.accel_z), (0.0, out.pitch_accel, 0.0)))
            self.vel_pub.publish(self._vel_cdr.encode(
                *sec_ns, (out.vx_est, 0.0, out.vz_est), (0.0, 0.0, 0.0)))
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
        if out is None and state != 'waiting':
            self.get_logger().warning(self.supervisor.reason, throttle_duration_sec=2.0)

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

    def destroy_node(self):
        """Stop the tick before the publishers it uses go."""
        if getattr(self, 'ticker', None) is not None:
            self.ticker.stop()
        super().destroy_node()


def main(args=None):
    """Run the node until shutdown; return the exit status."""
    return spin(ControllerNode, args)


if __name__ == '__main__':
    sys.exit(main())
