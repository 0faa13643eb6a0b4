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
The sim node: model (2) on a steady timer, cmd_accel in, pose and imu out.

Plumbing only: parameters, message conversion, timers, publishing.  The physics lives
in ``plant``/``stepper``.  With ``publish_clock`` it publishes /clock and stamps every
message with sim time (run the other nodes with use_sim_time); its own timer is on the
steady clock, so it never waits for a clock it publishes itself.

Without commands for ``command_timeout`` the simulated motors stop and the vehicle
falls (onto the ground when ``ground_contact`` is on), as a vehicle whose autopilot
loses its input would; /diagnostics says so on the tick the motors stop (and again when
they start), besides its 1 Hz report.  ground_truth goes out at the pose rate, the rviz marker with
every fifth of them.

One wake-up per physics tick: one steady timer steps the plant and publishes pose, imu,
ground truth, the marker and the 1 Hz /diagnostics on their own divisions of it.  The
timer is a thread of its own (``ticker.SteadyTicker``), not an rclpy timer: each pass
through rclpy's executor costs about what each of a plain rclpy node's 170 wake-ups a
second costs, so a timer at the physics rate alone would cost more than half of such a
node, more than the physics and the publishing.  The executor thread wakes only for
parameters (a lock keeps it and the tick from the stepper at once).  cmd_accel waits in
its subscription's queue (``rosnode.TickInput``, deep enough for ``command_timeout``)
and each tick takes it before it steps, so a command takes effect at the sim time a
callback between the two ticks would have given it.  ``input_path: callbacks`` (or an
rclpy that cannot take) queues it from a callback instead.  cmd_accel comes, and pose,
imu, ground truth and /clock go, serialized (``cdr``): rclpy's conversion of an Imu or
an Odometry with their numpy covariance arrays cost more than the physics.  On wall time
the samples of one tick share one clock reading.
"""

import sys
import threading

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import AccelStamped, PoseStamped
from nav_msgs.msg import Odometry
from pvtol_control.core import frames
from pvtol_control.nodes import cdr
from pvtol_control.nodes.paramspec import ParamError
from pvtol_control.nodes.rosnode import changes, declare, publisher, result
from pvtol_control.nodes.rosnode import spin, steady_ticker, TickInput
from pvtol_control.nodes.tickinputs import queue_depth
from pvtol_sim.params import NODE_NAME, SIM_PARAMS
from pvtol_sim.plant import SimConfig
from pvtol_sim.stepper import SimStepper
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Imu
from visualization_msgs.msg import Marker

SENSOR_QOS = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT,
                        history=HistoryPolicy.KEEP_LAST, depth=5)
#: The rviz marker goes with every MARKER_EVERY-th ground truth (10 Hz at the 50 Hz
#: default pose rate): smooth to the eye, a fifth of the publishing cost.
MARKER_EVERY = 5


class SimNode(Node):
    """ROS adapter of the simulated PVTOL."""

    def __init__(self):
        super().__init__(NODE_NAME)
        self.values = declare(self, SIM_PARAMS)
        config = SimConfig.from_params(self.values)
        self.sim = SimStepper(config, self.values['realtime_factor'],
                              self.values['publish_clock'])
        self.publish_clock = self.values['publish_clock']
        if self.publish_clock and self.get_parameter('use_sim_time').value:
            raise ParamError('a node that publishes /clock must not use sim time itself')
        self._lock = threading.Lock()
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.cmd_in = TickInput(self, AccelStamped, 'cmd_accel', SENSOR_QOS,
                                queue_depth(self.values['command_timeout']),
                                cdr.stamp_or_nan, lambda: self.sim.t,
                                self.values['input_path'], raw=True)
        self.pose_pub = publisher(self, PoseStamped, 'pose', 10)
        self.imu_pub = publisher(self, Imu, 'imu', 10)
        self.truth_pub = publisher(self, Odometry, 'ground_truth', 10)
        self.marker_pub = publisher(self, Marker, 'marker', 10)
        self.diag_pub = publisher(self, DiagnosticArray, '/diagnostics', 10)
        self.clock_pub = publisher(self, ClockMsg, '/clock', 10) if self.publish_clock \
            else None
        self._motors_reported = None
        self._ticks_per_diagnostics = max(1, round(1.0 / self.sim.tick_period))
        self._ticks = 0
        self.refused_commands = 0
        self._truths = 0
        self._pose_cdr = cdr.PoseStampedEncoder('world')
        self._imu_cdr = cdr.ImuEncoder(                               # no acceleration
            'base_link', linear_acceleration_covariance=(-1.0,) + (0.0,) * 8)
        self._odom_cdr = cdr.OdometryEncoder('world', 'base_link')
        self.get_logger().info(
            f'physics {config.physics_rate_hz:g} Hz, {self.sim.steps_per_tick} step(s) per '
            f'{self.sim.tick_period * 1e3:.1f} ms tick, eps = {config.epsilon:g}, '
            f'clock: {"sim time on /clock" if self.publish_clock else "wall"}; cmd_accel: '
            f'{self.cmd_in.path} (a queue of {self.cmd_in.depth})')
        self.ticker = steady_ticker(self, self.sim.tick_period, self._tick, 'pvtol_sim_tick')

    def _on_set_parameters(self, params):
        with self._lock:
            ok, reason = self.sim.reconfigure(changes(params))
        if not ok:
            self.get_logger().warning(f'parameter change refused: {reason}')
        return result(ok, reason)

    def _stamp(self, t):
        """Return (sec, nanosec) for a sample taken at sim time ``t`` (wall: now)."""
        ns = int(round(t * 1e9)) if self.publish_clock else self.get_clock().now().nanoseconds
        return divmod(ns, 1_000_000_000)

    def _on_command(self, data):
        try:
            _, _, linear, angular = cdr.decode_accel_stamped(data)
            accel_z, pitch_accel = linear[2], angular[1]
        except cdr.CdrError:
            msg = deserialize_message(data, AccelStamped)
            accel_z, pitch_accel = msg.accel.linear.z, msg.accel.angular.y
        u1 = frames.u1_from_thrust_accel(accel_z)
        try:
            self.sim.command(u1, pitch_accel)
        except ValueError as error:
            self.refused_commands += 1
            self.get_logger().warning(str(error), throttle_duration_sec=2.0)

    def _tick(self):
        with self._lock:
            self._step()

    def _step(self):
        for msg, _ in self.cmd_in.take():
            self._on_command(msg)
        out = self.sim.tick()
        self._ticks += 1
        motors = self.sim.motors_on()
        if motors != self._motors_reported or self._ticks % self._ticks_per_diagnostics == 0:
            self._publish_diagnostics()           # a change at once, not at the next second
        wall = None if self.publish_clock else self._stamp(out.t)     # one reading a tick

        def stamp(t):
            return wall if wall is not None else self._stamp(t)
        if self.clock_pub is not None:
            self.clock_pub.publish(cdr.encode_clock(*stamp(out.t)))
        for t, x, z, pitch in out.poses:
            self.pose_pub.publish(self._pose_cdr.encode(
                *stamp(t), (x, 0.0, z), frames.pitch_quaternion(pitch)))
        for t, rate, pitch in out.imus:
            self.imu_pub.publish(self._imu_cdr.encode(
                *stamp(t), frames.pitch_quaternion(pitch), (0.0, rate, 0.0)))
        if out.poses:
            self._truths += 1
            self._publish_truth(stamp(out.t), out.truth, self._truths % MARKER_EVERY == 0)

    def _publish_truth(self, stamp, truth, marker):
        x, vx, z, vz, pitch, rate = truth
        q = frames.pitch_quaternion(pitch)
        self.truth_pub.publish(self._odom_cdr.encode(*stamp, (x, 0.0, z), q, (vx, 0.0, vz),
                                                     (0.0, rate, 0.0)))
        if not marker:
            return
        marker = Marker()
        marker.header.frame_id = 'world'
        marker.header.stamp.sec, marker.header.stamp.nanosec = stamp
        marker.ns, marker.id = 'pvtol', 0
        marker.type, marker.action = Marker.CUBE, Marker.ADD
        marker.pose.position.x, marker.pose.position.z = x, z
        o = marker.pose.orientation
        o.x, o.y, o.z, o.w = q
        marker.scale.x, marker.scale.y, marker.scale.z = 0.5, 0.5, 0.08
        marker.color.r, marker.color.g, marker.color.b, marker.color.a = 0.1, 0.5, 0.9, 1.0
        self.marker_pub.publish(marker)

    def _publish_diagnostics(self):
        motors = self.sim.motors_on()
        self._motors_reported = motors
        status = DiagnosticStatus(
            level=DiagnosticStatus.OK if motors else DiagnosticStatus.WARN,
            name=f'{self.get_name()}: plant', hardware_id='pvtol_sim',
            message='flying on commands' if motors else
            'no fresh command: motors stopped (the vehicle falls)')
        x, vx, z, vz, pitch, rate = self.sim.plant.ros_state()
        status.values = [KeyValue(key=k, value=v) for k, v in (
            ('sim_time_s', f'{self.sim.t:.3f}'), ('x', f'{x:.4f}'), ('z', f'{z:.4f}'),
            ('pitch', f'{pitch:.4f}'), ('motors_on', str(motors)),
            ('refused_commands', str(self.refused_commands)),
            ('cmd_accel_path', self.cmd_in.path), ('cmd_accel_lost', str(self.cmd_in.lost)))]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp.sec, msg.header.stamp.nanosec = self._stamp(self.sim.t)
        self.diag_pub.publish(msg)

    def destroy_node(self):
        """Stop the tick before the publishers it uses go."""
        ticker = getattr(self, 'ticker', None)
        if ticker is not None:
            ticker.stop()
        super().destroy_node()


def main(args=None):
    """Run the node until shutdown; return the exit status."""
    return spin(SimNode, args)


if __name__ == '__main__':
    sys.exit(main())
