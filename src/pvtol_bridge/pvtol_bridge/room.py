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
The room's frames: a tracker's ENU/FLU pose as MAVLink's NED/FRD, and the flight plane.

The one place the bridge converts between the frames of ROS (REP-103: the world ENU, x
east, y north, z up; the body FLU, x forward, y left, z up) and of MAVLink (the local
frame NED, x north, y east, z down; the body FRD, x forward, y right, z down).  A
motion-capture driver publishes ``geometry_msgs/PoseStamped`` in the room's ENU frame
(vrpn_mocap); the autopilot takes the same pose as ODOMETRY in NED/FRD.  Quaternions
are (w, x, y, z) here, as MAVLink orders them (ROS's message orders x, y, z, w).

For vectors: NED = (y, x, -z) of ENU, FRD = (x, -y, -z) of FLU.  For a rotation from
the body to the world: R_ned_frd = T R_enu_flu B, T the ENU -> NED swap and B the FRD
-> FLU flip; as quaternions q_ned_frd = q_T q_enu_flu q_B with q_T = (0, 1/sqrt 2,
1/sqrt 2, 0) and q_B = (0, 1, 0, 0).  A yaw of psi in ENU (counterclockwise from east)
is pi/2 - psi in NED (clockwise from north); pitch changes sign (FLU's y points left).

The flight plane (``Plane``) is a vertical plane of the room: an origin and a direction
``yaw`` (ENU, counterclockwise from the room's x).  In it x runs along ``yaw``, z up
from the origin, y across (to the right of +x, as ``crossaxis``), and the tilt of the
thrust toward +x is the pitch the paper's model (2) sees (ROS sign: nose down
positive, ``pvtol_control.core.frames``).  Pure.
"""

import math
from typing import NamedTuple

_H = math.sqrt(0.5)
Q_ENU_TO_NED = (0.0, _H, _H, 0.0)       #: q_T: rotates ENU axes onto NED
Q_FLU_TO_FRD = (0.0, 1.0, 0.0, 0.0)     #: q_B: pi about x


def enu_to_ned(v):
    """Return the NED vector of an ENU vector ``v`` (x east, y north, z up)."""
    return (v[1], v[0], -v[2])


def ned_to_enu(v):
    """Return the ENU vector of a NED vector ``v`` (x north, y east, z down)."""
    return (v[1], v[0], -v[2])


def multiply(p, q):
    """Return the Hamilton product p q of two quaternions (w, x, y, z)."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return (pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw)


def normalized(q):
    """Return ``q`` of unit length with w >= 0; ValueError if it is not finite or near zero."""
    if not all(map(math.isfinite, q)):
        raise ValueError(f'quaternion {q!r} is not finite')
    n = math.sqrt(sum(c * c for c in q))
    if not 0.9 < n < 1.1:
        raise ValueError(f'quaternion {q!r} is not of unit length ({n:.3f})')
    sign = -1.0 if q[0] < 0.0 else 1.0
    return tuple(sign * c / n for c in q)


def enu_flu_to_ned_frd(q):
    """Return the NED/FRD quaternion of an ENU/FLU body-to-world quaternion (w, x, y, z)."""
    return normalized(multiply(multiply(Q_ENU_TO_NED, q), Q_FLU_TO_FRD))


def ned_frd_to_enu_flu(q):
    """Return the ENU/FLU quaternion of a NED/FRD body-to-world quaternion (w, x, y, z)."""
    # q_T and q_B are their own inverses up to sign
    return normalized(multiply(multiply(Q_ENU_TO_NED, q), Q_FLU_TO_FRD))


def rotate(q, v):
    """Return ``v`` rotated by the unit quaternion ``q``: the body vector in the world."""
    w, x, y, z = q
    vx, vy, vz = v
    # v + 2 w (u x v) + 2 u x (u x v), u = (x, y, z)
    cx, cy, cz = y * vz - z * vy, z * vx - x * vz, x * vy - y * vx
    return (vx + 2.0 * (w * cx + y * cz - z * cy),
            vy + 2.0 * (w * cy + z * cx - x * cz),
            vz + 2.0 * (w * cz + x * cy - y * cx))


def conjugate(q):
    """Return the inverse of a unit quaternion."""
    return (q[0], -q[1], -q[2], -q[3])


def quaternion_from_euler(roll, pitch, yaw):
    """Return the NED/FRD (w, x, y, z) of yaw, then pitch, then roll (MAVLink's order)."""
    cr, sr = math.cos(roll / 2.0), math.sin(roll / 2.0)
    cp, sp = math.cos(pitch / 2.0), math.sin(pitch / 2.0)
    cy, sy = math.cos(yaw / 2.0), math.sin(yaw / 2.0)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def euler_from_quaternion(q):
    """Return (roll, pitch, yaw) [rad] of a NED/FRD quaternion: MAVLink's ATTITUDE angles."""
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def yaw_enu(q):
    """Return the heading [rad] of an ENU/FLU quaternion: its nose, counterclockwise from x."""
    nose = rotate(q, (1.0, 0.0, 0.0))
    return math.atan2(nose[1], nose[0])


def wrap(angle):
    """Return ``angle`` [rad] in [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


class Plane(NamedTuple):
    """A vertical flight plane of the room: origin (ENU) [m] and direction ``yaw`` [rad]."""

    east: float = 0.0
    north: float = 0.0
    up: float = 0.0
    yaw: float = 0.0    #: +x of the plane, ENU: counterclockwise from the room's x

    def coordinates(self, position):
        """Return (x, y, z) [m] of a room ENU position: along, across (right), up."""
        de, dn, du = position[0] - self.east, position[1] - self.north, position[2] - self.up
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return de * c + dn * s, de * s - dn * c, du

    def velocity(self, velocity):
        """Return (vx, vy, vz) [m/s] of a room ENU velocity: along, across, up."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return (velocity[0] * c + velocity[1] * s, velocity[0] * s - velocity[1] * c,
                velocity[2])

    def tilt(self, q):
        """
        Return the thrust's tilt toward +x [rad, ROS: nose down +] of an ENU/FLU quaternion.

        The body's z axis (the thrust) in the room, seen in the plane: atan2 of its part
        along +x over its part up; the pitch model (2) sees (``pvtol_control.core.frames``).
        """
        tx, ty, tz = rotate(q, (0.0, 0.0, 1.0))
        along = tx * math.cos(self.yaw) + ty * math.sin(self.yaw)
        return math.atan2(along, tz)


def plane_at(position, q, up=0.0):
    """Return the Plane through ``position`` along the heading of ``q`` (ENU), z from ``up``."""
    return Plane(position[0], position[1], up, yaw_enu(q))
