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
The tracker simulator node ``pvtol_tracker``: a motion-capture driver for rehearsal.

Publishes ``geometry_msgs/PoseStamped`` on ``topic`` (default ``tracker/pose``; give a
vrpn_mocap-style ``/vrpn_mocap/<body>/pose`` to rehearse a lab's launch line) in the
room's ENU frame ``frame_id``, as a motion-capture driver does: ``mocap.Tracker``'s
samples of a truth at ``rate_hz`` with ``latency``, ``noise``, ``angle_noise`` and
``drop_probability``, each stamped with the moment it was taken.  The truth
(``source``):

- ``mavlink``: a simulator's truth on ``truth_url``: SIM_STATE of ArduCopter SITL (its
  second port, tcp:127.0.0.1:5762) or HIL_STATE_QUATERNION of PX4 SIH (its second
  link, udpin:127.0.0.1:14540), asked for at ``truth_rate_hz`` once the vehicle's
  heartbeat is heard (``mocap.TruthLocal``: metres from the first sample);
- ``ground_truth``: the sim node's ``ground_truth`` (nav_msgs/Odometry, the world frame:
  already ENU).

One thread of its own (``ticker.SteadyTicker``) reads the truth and publishes what is
due; the executor serves the subscription and parameters.
"""

import threading
import time

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from pvtol_control.nodes.paramspec import ParamError
from pvtol_control.nodes.rosnode import declare, publisher, spin, steady_ticker
from pvtol_sim.mocap import Tracker, TRUTH_IDS, TruthLocal
from pvtol_sim.params import TRACKER_NODE, TRACKER_PARAMS
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data


class TrackerNode(Node):
    """A simulated motion-capture driver (see the module docstring)."""

    def __init__(self):
        super().__init__(TRACKER_NODE)
        v = self.values = declare(self, TRACKER_PARAMS)
        try:
            self.tracker = Tracker(v['rate_hz'], v['latency'], v['noise'], v['angle_noise'],
                                   (), v['drop_probability'], v['seed'])
        except ValueError as error:
            raise ParamError(str(error)) from None
        self._lock = threading.Lock()
        self.pub = publisher(self, PoseStamped, v['topic'], 10)
        self.link = self.truth = None
        self._asked = -1e9
        if v['source'] == 'mavlink':
            from pvtol_bridge.link import LinkError, MavlinkLink
            try:
                self.link = MavlinkLink(v['truth_url'], 250, 191)
            except LinkError as error:
                raise ParamError(str(error)) from None
            self.truth = TruthLocal()
        else:
            self.create_subscription(Odometry, 'ground_truth', self._on_ground_truth,
                                     qos_profile_sensor_data)
        period = min(0.005, 0.5 / v['rate_hz'])
        self.ticker = steady_ticker(self, period, self._on_tick, TRACKER_NODE)
        self.get_logger().info(f"tracker on {v['topic']} at {v['rate_hz']:g} Hz, "
                               f"{v['latency'] * 1e3:g} ms, {v['noise'] * 1e3:g} mm, from "
                               + (v['truth_url'] if self.link else 'ground_truth'))

    def _on_ground_truth(self, msg):
        p, o = msg.pose.pose.position, msg.pose.pose.orientation
        with self._lock:
            self.tracker.observe(time.monotonic(), (p.x, p.y, p.z), (o.w, o.x, o.y, o.z))

    def _read_truth(self, now):
        for msg, _ in self.link.receive():
            kind = msg.get_type()
            if kind == 'HEARTBEAT' and self.truth.count == 0 and now - self._asked > 2.0 \
                    and msg.type != 6:          # not a ground station's
                self._asked = now
                profile = 'px4' if msg.autopilot == 12 else 'ardupilot'
                from pvtol_bridge.sender import mavlink
                self.link.send(mavlink.MAVLink_command_long_message(
                    msg.get_srcSystem(), msg.get_srcComponent(),
                    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, TRUTH_IDS[profile],
                    1.0e6 / self.values['truth_rate_hz'], 0, 0, 0, 0, 0))
            pose = self.truth.take(now, msg)
            if pose is not None:
                self.tracker.observe(now, *pose)

    def _on_tick(self):
        now = time.monotonic()
        with self._lock:
            if self.link is not None:
                self._read_truth(now)
            due = self.tracker.due(now)
        if not due:
            return
        ros_ns, mono = self.get_clock().now().nanoseconds, time.monotonic()
        for taken, position, q in due:
            msg = PoseStamped()
            stamp = max(0, ros_ns - int(round((mono - taken) * 1e9)))
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
            msg.header.frame_id = self.values['frame_id']
            msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = position
            o = msg.pose.orientation
            o.w, o.x, o.y, o.z = q
            self.pub.publish(msg)

    def destroy_node(self):
        """Stop the thread, close the link, then destroy the node."""
        ticker = getattr(self, 'ticker', None)
        if ticker is not None:
            ticker.stop()
        if getattr(self, 'link', None) is not None:
            self.link.close()
        super().destroy_node()


def main(args=None):
    """Run the tracker node: init, node, spin; clean shutdown in any case."""
    return spin(TrackerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
