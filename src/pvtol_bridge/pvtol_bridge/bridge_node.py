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
The bridge node ``pvtol_bridge``: plumbing between ROS topics and ``core.Bridge``.

Subscribes ``cmd_accel``; publishes ``pose``, ``imu``, ``~/mavlink_out`` (what it sends:
the 18 override values, MANUAL_CONTROL x, y, z, r, or the custom mode it asks for),
``~/attitude_target_out`` (with ``command_interface: attitude_target``: type_mask, the
quaternion w x y z, body roll, pitch, yaw rates, thrust) and ``/diagnostics``; services
``~/enable`` and ``~/arm`` (std_srvs/SetBool).  One thread of its own
(``ticker.SteadyTicker``) ticks the core (the override stream) at ``rate_hz`` with
``time.monotonic()`` and, between ticks, sleeps on the link and publishes each
ATTITUDE / LOCAL_POSITION_NED sample as it arrives, its header stamped with the moment
the autopilot took it (``time_boot_ms`` mapped to ROS time by the core's
``BootClock``).  The executor serves only the services and parameters (a pass through
it per tick cost more than the tick), under a lock that keeps them and the thread from
the core at once; every decision is the core's.  On shutdown the thread stops and the
core's failsafe runs before the link closes; a failure in the thread ends the node the
same way.

With ``pose_source: tracker`` it also subscribes ``tracker_topic`` (a motion-capture
driver's ``geometry_msgs/PoseStamped`` in the room's ENU frame; sensor-data QoS, which
hears reliable and best-effort publishers): each pose goes to the core with the time it
was taken on our clock (its stamp's age on the ROS clock, taken off ``time.monotonic()``),
and the pose the core makes of it is published on ``pose`` at once.

cmd_accel wakes nobody: it waits in its subscription's queue (``rosnode.TickInput``,
deep enough for ``command_timeout``) and the tick takes it just before it ticks the
core, which sends it.  Each taken command is given to the core with the time it most
likely arrived (``tickinputs.arrival_estimate``: its stamp's age where the clocks
agree, never before the previous tick nor after this one), so its freshness is judged
as a callback at its arrival would have judged it.  Where rclpy cannot take, a
callback queues it with its arrival time instead.  cmd_accel comes, and pose and imu go,
serialized (``cdr``): rclpy's conversion of messages to and from Python objects cost
more than the rest of the reader's work.
"""

import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import AccelStamped, PoseStamped
from pvtol_bridge import preflight
from pvtol_bridge.core import Bridge, configs_from_params
from pvtol_bridge.link import LinkError, load_signing_key, MavlinkLink
from pvtol_bridge.machine import Event
from pvtol_bridge.params import BRIDGE_PARAMS, NODE_NAME
from pvtol_bridge.telemetry import PoseSample
from pvtol_control.core import frames
from pvtol_control.nodes import cdr
from pvtol_control.nodes.paramspec import ParamError
from pvtol_control.nodes.rosnode import changes, declare, publisher, result
from pvtol_control.nodes.rosnode import spin, steady_ticker, TickInput
from pvtol_control.nodes.tickinputs import arrival_estimate, queue_depth
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64MultiArray, Header, Int32MultiArray
from std_srvs.srv import SetBool

#: What /diagnostics and the log say when the wind needs more tilt than wind_tilt_limit.
WIND_LIMITED = ('wind beyond what the bridge can hold (compensating tilt at '
                'wind_tilt_limit)')


class BridgeNode(Node):
    """ROS adapter of the bridge core."""

    def __init__(self):
        super().__init__(NODE_NAME)
        self.values = declare(self, BRIDGE_PARAMS)
        config, adapter, merged = configs_from_params(self.values)
        try:
            key = load_signing_key(merged['signing_key_file'], merged['signing_key_env'])
            link = MavlinkLink(merged['url'], config.source_system, config.source_component,
                               merged['baud'], signing_key=key)
        except LinkError as error:
            raise ParamError(str(error)) from None
        self.core = Bridge(config, adapter, link, merged)
        self._lock = threading.Lock()
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.pose_pub = publisher(self, PoseStamped, 'pose', 10)
        self.imu_pub = publisher(self, Imu, 'imu', 10)
        self.out_pub = publisher(self, Int32MultiArray, '~/mavlink_out', 10)
        self.target_pub = publisher(self, Float64MultiArray, '~/attitude_target_out', 10)
        self.diag_pub = publisher(self, DiagnosticArray, '/diagnostics', 10)
        self.cmd_in = TickInput(self, AccelStamped, 'cmd_accel', qos_profile_sensor_data,
                                queue_depth(config.command_timeout), cdr.stamp_or_nan,
                                time.monotonic, raw=True)
        self._period = 1.0 / config.rate_hz
        self._last_take = None
        if config.pose_source == 'tracker':
            self.create_subscription(PoseStamped, merged['tracker_topic'], self._on_tracker,
                                     qos_profile_sensor_data)
        self.create_service(SetBool, '~/enable', self._on_enable)
        self.create_service(SetBool, '~/arm', self._on_arm)
        self._last_diag = 0.0
        self._failsafe_logged = None
        self._preflight_logged = False
        self._wind_limited_logged = False
        self._pose_cdr = cdr.PoseStampedEncoder('world')
        self._imu_cdr = cdr.ImuEncoder(                               # not measured
            'base_link', linear_acceleration_covariance=(-1.0,) + (0.0,) * 8)
        self.ticker = steady_ticker(self, self._period, self._on_tick, 'pvtol_bridge',
                                    between=self._read)
        self.get_logger().info(f'MAVLink on {merged["url"]} as system '
                               f'{config.source_system}; failsafe {config.failsafe_action}; '
                               f'cmd_accel: {self.cmd_in.path} (a queue of '
                               f'{self.cmd_in.depth})')

    def _on_set_parameters(self, params):
        proposed = dict(self.values, **changes(params))
        try:
            with self._lock:
                self.core.reconfigure(proposed)
        except ParamError as error:
            return result(False, str(error))
        self.values = proposed
        return result(True)

    @staticmethod
    def _command(data):
        """Return (stamp, accel z, pitch accel) of a serialized cmd_accel."""
        try:
            stamp, _, linear, angular = cdr.decode_accel_stamped(data)
            return stamp, linear[2], angular[1]
        except cdr.CdrError:
            msg = deserialize_message(data, AccelStamped)
            return (msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9,
                    msg.accel.linear.z, msg.accel.angular.y)

    def _take_commands(self, now):
        """Return [(arrival, accel z, pitch accel)] of the cmd_accel queued since the last."""
        taken = self.cmd_in.take()
        earliest = now - self._period if self._last_take is None else self._last_take
        self._last_take = now
        if not taken:
            return []
        ros_now = self.get_clock().now().nanoseconds * 1e-9
        out = []
        for data, arrival in taken:
            stamp, accel_z, pitch_accel = self._command(data)
            if arrival is None:
                arrival = arrival_estimate(now, earliest, ros_now - stamp)
            out.append((arrival, accel_z, pitch_accel))
        return out

    def _on_tracker(self, msg):
        """Hand a tracker pose to the core (stamped when taken); publish its pose sample."""
        mono = time.monotonic()
        ros_ns = self.get_clock().now().nanoseconds
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        taken = mono - max(0, ros_ns - stamp_ns) * 1e-9
        p, o = msg.pose.position, msg.pose.orientation
        with self._lock:
            sample = self.core.set_tracker_pose(mono, taken, (p.x, p.y, p.z),
                                                (o.w, o.x, o.y, o.z))
        if sample is not None:
            self.pose_pub.publish(self._pose(sample, max(0, min(stamp_ns, ros_ns))))

    def _on_enable(self, request, response):
        with self._lock:
            response.success, response.message = self.core.request_enable(
                request.data, time.monotonic())
        self.get_logger().info(f'enable {request.data}: {response.message}')
        return response

    def _on_arm(self, request, response):
        with self._lock:
            response.success, response.message = self.core.request_arm(
                request.data, time.monotonic())
        self.get_logger().info(f'arm {request.data}: {response.message}')
        return response

    def _read(self, timeout):
        """Between ticks: sleep on the link; publish each sample as it arrives (stamped)."""
        if not self.core.link.wait(min(timeout, 0.1)):
            return
        with self._lock:
            samples = self.core.poll(time.monotonic())
        if not samples:
            return
        # one ROS-clock reading per batch: each sample's stamp is it less its age
        ros_ns, mono = self.get_clock().now().nanoseconds, time.monotonic()
        for sample in samples:
            stamp_ns = max(0, ros_ns - max(0, int(round((mono - sample.t) * 1e9))))
            if isinstance(sample, PoseSample):
                self.pose_pub.publish(self._pose(sample, stamp_ns))
            else:
                self.imu_pub.publish(self._imu(sample, stamp_ns))

    def _log_preflight(self, findings):
        """Log the preflight check's findings once: blocking as errors, warnings as warnings."""
        log = self.get_logger()
        for finding in findings:
            if finding.severity == preflight.BLOCK:
                log.error(f'preflight: {preflight.text(finding)}')
            elif finding.severity == preflight.WARN:
                log.warning(f'preflight: {preflight.text(finding)}')
        blocks = preflight.blocking(findings)
        if not blocks:
            log.info(f'preflight: nothing blocks a flight ({len(findings)} settings checked)')
        elif self.core.config.preflight == 'enforce':
            log.error(f'preflight: arm and enable refused until {len(blocks)} setting(s) are '
                      'fixed (python -m pvtol_bridge.preflight --apply)')

    def _on_tick(self):
        now = time.monotonic()
        commands = self._take_commands(now)
        with self._lock:
            for arrival, accel_z, pitch_accel in commands:
                self.core.set_command(arrival, accel_z, pitch_accel)
            sent = self.core.tick(now)
            failsafe, transition = self.core.failsafe, self.core.transition
            findings = self.core.preflight
            status = None
            if now - self._last_diag >= 1.0 or sent.kind == 'release':
                self._last_diag = now
                status = self.core.status(now)
        if findings is not None and not self._preflight_logged:
            self._preflight_logged = True
            self._log_preflight(findings)
        if failsafe != self._failsafe_logged:
            # Any source (watchdog, link, the pilot's mode switch); a disable is logged
            # by its service.
            self._failsafe_logged = failsafe
            if failsafe and not (transition and transition.event == Event.DISABLE):
                self.get_logger().error(f'failsafe: {failsafe}')
        if sent.kind == 'target':
            self.target_pub.publish(Float64MultiArray(data=[float(v) for v in sent.values]))
        elif sent.kind != 'none':
            self.out_pub.publish(Int32MultiArray(data=list(sent.values)))
        if status is not None:
            if status['wind_limited'] != self._wind_limited_logged:
                self._wind_limited_logged = status['wind_limited']
                if status['wind_limited']:
                    self.get_logger().warning(
                        f'{WIND_LIMITED}: along {status["wind_along"]:.1f} m/s, across '
                        f'{status["wind_across"]:.1f} m/s')
            self.diag_pub.publish(self._diagnostics(status))

    def _pose(self, sample, stamp_ns):
        """Return the serialized PoseStamped of a sample (y: across the plane, not (2))."""
        return self._pose_cdr.encode(*divmod(stamp_ns, 1_000_000_000),
                                     (sample.x, sample.y, sample.z),
                                     frames.pitch_quaternion(sample.pitch))

    def _imu(self, sample, stamp_ns):
        """Return the serialized Imu of a sample: its orientation and pitch rate."""
        return self._imu_cdr.encode(*divmod(stamp_ns, 1_000_000_000),
                                    frames.pitch_quaternion(sample.pitch),
                                    (0.0, sample.pitch_rate, 0.0))

    def _diagnostics(self, status):
        level = DiagnosticStatus.OK
        if status['link'] != 'up':
            level = DiagnosticStatus.ERROR
        elif status['failsafe'] or status['wind_limited']:
            level = DiagnosticStatus.WARN
        message = status['failsafe'] or f'link {status["link"]}, {status["state"]}'
        if status['wind_limited']:
            message += f', {WIND_LIMITED}'
        diag = DiagnosticStatus(level=level, name=f'{self.get_name()}: MAVLink',
                                message=message, hardware_id=self.values['url'])
        diag.values = [KeyValue(key=k, value=str(v)) for k, v in status.items()]
        diag.values += [KeyValue(key='cmd_accel_path', value=self.cmd_in.path),
                        KeyValue(key='cmd_accel_lost', value=str(self.cmd_in.lost))]
        return DiagnosticArray(header=Header(stamp=self.get_clock().now().to_msg()),
                               status=[diag])

    def destroy_node(self):
        """Run the failsafe (land or release), close the link, then destroy the node."""
        core = getattr(self, 'core', None)
        ticker = getattr(self, 'ticker', None)
        if ticker is not None:
            ticker.stop()
        if core is not None:
            with self._lock:
                core.shutdown(time.monotonic())
                core.link.close()
        super().destroy_node()


def main(args=None):
    """Run the bridge node: init, node, spin; clean shutdown in any case."""
    return spin(BridgeNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
