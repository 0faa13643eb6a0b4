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
The autopilots' external-navigation input, as the vehicle simulator models it.

What each firmware does with a motion-capture pose (facts.md, and the sources the bridge
cites in ``pvtol_bridge.external_nav``):

- ArduPilot (AP_VisualOdom with ``VISO_TYPE`` 1): ODOMETRY only with ``frame_id``
  MAV_FRAME_LOCAL_FRD and ``child_frame_id`` MAV_FRAME_BODY_FRD (anything else is
  dropped, GCS_Common.cpp ``handle_odometry``), the velocity turned from the body to
  NED by the message's quaternion.  Without a GPS the EKF has no position until its
  origin is set (SET_GPS_GLOBAL_ORIGIN; one that is set ignores another).
- PX4 (EKF2 with ``EKF2_EV_CTRL`` bit 0): ODOMETRY with the pose in LOCAL_NED or
  LOCAL_FRD and the velocity in BODY_FRD, LOCAL_NED or LOCAL_FRD, and an
  ``estimator_type`` of UNKNOWN, NAIVE, VISION or VIO (``handle_message_odometry``:
  MOCAP goes to ``vehicle_mocap_odometry``, which EKF2 does not fuse); no origin needed
  for a local position.  Without one PX4 still streams LOCAL_POSITION_NED (the stream
  does not look at ``xy_valid``): its dead reckoning, whose velocity runs away
  (``dead_reckoning``; SIH: 6 m/s off within a minute).

The position LOCAL_POSITION_NED reports without a GPS is the last pose taken, carried
forward by its velocity from when it was taken (arrival less the configured lag,
VISO_DELAY_MS / EKF2_EV_DELAY): the EKF's IMU fills the gaps, so a short dropout goes
on, and the estimate is lost ``TIMEOUT`` after the last pose (EKF3 and EKF2 fall back
to dead reckoning and then give up).  Its velocity is the IMU's, fused: the vehicle
simulator reports the airframe's as it does with a GPS (``mavlink_vehicle``).  A
non-finite pose is counted and dropped.  The conversions here are this module's own,
not the bridge's (``pvtol_bridge.room``): a shared one would hide a frame error.
Pure: time is an argument.
"""

import math

FRAME_LOCAL_NED, FRAME_LOCAL_FRD, FRAME_BODY_FRD = 1, 20, 12
PX4_FUSED_TYPES = (0, 1, 2, 3)  #: MAV_ESTIMATOR_TYPE UNKNOWN, NAIVE, VISION, VIO
DRIFT = 0.1             #: [m/s^2] how fast PX4's dead-reckoned velocity runs away (model)
TIMEOUT = 1.0           #: [s] after the last pose the estimate is lost (the model's)


def _rotate(q, v):
    """Return ``v`` rotated by the unit quaternion ``q`` (w, x, y, z)."""
    w, x, y, z = q
    vx, vy, vz = v
    cx, cy, cz = y * vz - z * vy, z * vx - x * vz, x * vy - y * vx
    return (vx + 2.0 * (w * cx + y * cz - z * cy),
            vy + 2.0 * (w * cy + z * cx - x * cz),
            vz + 2.0 * (w * cz + x * cy - y * cx))


class VisionInput:
    """One autopilot's external-nav input and the position it then estimates."""

    def __init__(self, autopilot, enabled, delay=0.0, gps=True):
        self.autopilot = autopilot      #: 'ardupilot' or 'px4'
        self.enabled = enabled          #: VISO_TYPE != 0 / EKF2_EV_CTRL bit 0
        self.gps = gps                  #: the autopilot has a GPS (an origin of its own)
        self.delay = delay              #: [s] VISO_DELAY_MS / EKF2_EV_DELAY
        self.origin = None              #: (lat, lon [degE7], alt [mm]) once set
        self.last = None                #: (taken, NED position, NED velocity)
        self.taken = 0
        self.ignored = 0                #: poses in a frame the firmware drops, or not finite

    def on_origin(self, msg):
        """SET_GPS_GLOBAL_ORIGIN: set once, if valid (ArduPilot's ``check_latlng``)."""
        if self.origin is None and abs(msg.latitude) <= 900000000 \
                and abs(msg.longitude) <= 1800000000:
            self.origin = (msg.latitude, msg.longitude, msg.altitude)

    def on_odometry(self, now, msg):
        """Take an ODOMETRY received at ``now`` if this firmware takes its frames."""
        frames = (msg.frame_id, msg.child_frame_id)
        if self.autopilot == 'ardupilot':
            ok = frames == (FRAME_LOCAL_FRD, FRAME_BODY_FRD)
        else:
            ok = msg.frame_id in (FRAME_LOCAL_NED, FRAME_LOCAL_FRD) and \
                msg.child_frame_id in (FRAME_BODY_FRD, FRAME_LOCAL_NED, FRAME_LOCAL_FRD) \
                and msg.estimator_type in PX4_FUSED_TYPES
        values = (msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz, *msg.q)
        if not (ok and self.enabled and all(map(math.isfinite, values))):
            self.ignored += 1
            return
        velocity = (msg.vx, msg.vy, msg.vz)
        if msg.child_frame_id == FRAME_BODY_FRD:
            velocity = _rotate(tuple(msg.q), velocity)
        self.last = (now - self.delay, (msg.x, msg.y, msg.z), velocity)
        self.taken += 1

    def dead_reckoning(self, now, since):
        """Return PX4's velocity error [m/s] (north, east) ``now``, no pose since ``since``."""
        if self.autopilot != 'px4' or self.gps:
            return None
        drift = DRIFT * max(0.0, now - since)
        return drift, -0.5 * drift

    def estimate(self, now):
        """Return the EKF's (NED position, NED velocity) now, or None: no position."""
        if self.last is None or now - self.last[0] > TIMEOUT:
            return None
        if self.autopilot == 'ardupilot' and not self.gps and self.origin is None:
            return None
        t, position, velocity = self.last
        dt = now - t
        return tuple(p + v * dt for p, v in zip(position, velocity)), velocity
