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
The tracker's pose into the autopilot: ODOMETRY, and the EKF origin where there is no GPS.

Both autopilots take a motion-capture pose as MAVLink ODOMETRY (facts.md): ArduPilot's
ExternalNav (AP_VisualOdom, ``VISO_TYPE 1``) only with ``frame_id`` MAV_FRAME_LOCAL_FRD
and ``child_frame_id`` MAV_FRAME_BODY_FRD (GCS_Common.cpp ``handle_odometry``), the
velocity in the body frame, which it turns to NED with the message's quaternion.  PX4's
EKF2 external vision (``EKF2_EV_CTRL``) takes that pair too, but with a pose frame of
FRD it fuses the yaw as relative and never sets ``yaw_align`` (ev_yaw_control.cpp):
SIH then refused to arm, "heading estimate not stable".  So PX4 gets ``frame_id``
MAV_FRAME_LOCAL_NED, the room's frame taken as the navigation frame (its yaw fused,
the compass off: docs/indoors.md), and ArduPilot LOCAL_FRD (it aligns the pose's yaw
to its own).  Otherwise the message is the same: the room's pose in NED (``room``:
north, east, down of the room's ENU), the body-to-room quaternion NED/FRD, the velocity
in the body frame (child BODY_FRD), angular rates unknown
(NaN), covariances unknown (NaN: the autopilot's own noise parameters, VISO_POS_M_NSE /
EKF2_EVP_NOISE, decide), ``estimator_type`` MAV_ESTIMATOR_TYPE_VISION: PX4 hands
MOCAP to ``vehicle_mocap_odometry``, which EKF2 does not fuse (found on SIH: EKF2 had no
position at all; ArduPilot ignores the field).  ``time_usec`` is when the tracker took
the pose, on the bridge's clock: ArduPilot estimates the offset to its own and adds
VISO_DELAY_MS; PX4 without TIMESYNC stamps it on arrival and subtracts EKF2_EV_DELAY.

Forwarding is bounded to ``rate_hz`` (ArduPilot wants at least 4 Hz; a 240 Hz tracker
would fill a telemetry radio): a pose waits for its slot on a grid of ``1 / rate_hz``
(so a 240 Hz tracker forwarded at 50 Hz sends 50 a second, not 48), and the newest one
goes.

Without a GPS, ArduPilot's EKF estimates no position until it has an origin
(SET_GPS_GLOBAL_ORIGIN; the autotest sends it too): ``ExternalNav`` sends the
configured origin once a second until the autopilot streams LOCAL_POSITION_NED (its
EKF has a position), and never again after (an EKF that has an origin ignores a new
one).  Not to PX4: EKF2 estimates a local position from vision without one, and takes
one it is sent, whose magnetic field then disagrees with the compass's (SIH, sent 0, 0:
"heading estimate not stable", arming refused).  Pure: time is an argument; it sends
through ``sender.Sender``.
"""

import math

from pvtol_bridge import room
from pvtol_bridge.sender import mavlink

NAN21 = [math.nan] * 21
ORIGIN_RETRY = 1.0          #: [s] between SET_GPS_GLOBAL_ORIGIN until a position streams


#: ``frame_id`` of each autopilot (see the module docstring)
POSE_FRAMES = {'ardupilot': mavlink.MAV_FRAME_LOCAL_FRD, 'px4': mavlink.MAV_FRAME_LOCAL_NED}


def odometry(pose, time_usec, profile='ardupilot'):
    """Return the ODOMETRY of a ``tracker.TrackerPose`` taken at ``time_usec`` [us]."""
    values = (*pose.position, *pose.q, *pose.velocity)
    if not all(map(math.isfinite, values)):
        raise ValueError(f'a non-finite pose is never sent: {values!r}')
    north, east, down = room.enu_to_ned(pose.position)
    q = room.enu_flu_to_ned_frd(pose.q)
    v_ned = room.enu_to_ned(pose.velocity)
    vx, vy, vz = room.rotate(room.conjugate(q), v_ned)     # NED -> body FRD
    return mavlink.MAVLink_odometry_message(
        int(time_usec), POSE_FRAMES[profile], mavlink.MAV_FRAME_BODY_FRD,
        north, east, down, list(q), vx, vy, vz, math.nan, math.nan, math.nan,
        NAN21, NAN21, 0, mavlink.MAV_ESTIMATOR_TYPE_VISION, 100)


def global_origin(target_system, latitude, longitude, altitude, time_usec=0):
    """Return SET_GPS_GLOBAL_ORIGIN for ``latitude``, ``longitude`` [deg], ``altitude`` [m]."""
    return mavlink.MAVLink_set_gps_global_origin_message(
        target_system, int(round(latitude * 1e7)), int(round(longitude * 1e7)),
        int(round(altitude * 1000.0)), int(time_usec))


class ExternalNav:
    """Forward tracker poses at a bounded rate; the EKF origin until a position streams."""

    def __init__(self, sender, rate_hz=50.0, origin=(0.0, 0.0, 0.0)):
        self.sender = sender
        self.rate_hz = rate_hz
        self.origin = origin            #: (latitude, longitude [deg], altitude [m])
        self.sent = 0
        self._slot = None               #: when the next may go
        self._pending = None
        self._origin_sent = None
        self.origin_sends = 0
        self.dropped = 0                #: poses not sent: not finite

    def offer(self, now, pose):
        """Take a new accepted pose; send it now if the rate allows (else it waits)."""
        self._pending = pose
        self.flush(now)

    def flush(self, now):
        """Send the waiting pose if ``1 / rate_hz`` has passed since the last one."""
        pose = self._pending
        if pose is None or self.sender.target is None:
            return
        if self._slot is not None and now < self._slot - 1e-9:
            return
        self._pending = None
        try:
            message = odometry(pose, max(0.0, pose.t) * 1e6, self.sender.profile)
        except ValueError:          # the tracker refuses what is not finite; never sent
            self.dropped += 1
            return
        self.sender.send(message)
        self._slot = now if self._slot is None else max(self._slot, now - 0.5 / self.rate_hz)
        self._slot += 1.0 / self.rate_hz
        self.sent += 1

    def tick(self, now, position_streams):
        """Send the origin once a second while the autopilot streams no position."""
        if position_streams or self.sender.target is None:
            return
        if self._origin_sent is not None and now - self._origin_sent < ORIGIN_RETRY:
            return
        self._origin_sent = now
        self.origin_sends += 1
        self.sender.send(global_origin(self.sender.target[0], *self.origin, max(0.0, now) * 1e6))
