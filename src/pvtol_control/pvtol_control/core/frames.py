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
The one place where the paper's normalized variables meet the ROS frames.

The paper's model (2) is written in normalized variables: positions divided by g,
thrust divided by the weight, and an x axis that points the other way from the one a
nose-down pitch accelerates toward.  On the ROS side we use SI units and REP-103:
``world`` is ENU, the vehicle moves in the world x-z plane (x horizontal, z up) and
pitch is the rotation about +y (nose down is positive and accelerates toward +x).

The mapping that turns model (2) into those signs is

    x_p = -x / g,    y_p = z / g,    theta_p = pitch,
    u1 = thrust / weight = a_z / g,  u2 = pitch angular acceleration.

The thrust points along the body +z axis, which after a pitch rotation by theta about
+y is (sin theta, cos theta) in the world x-z plane, so the ROS-frame dynamics are

    x'' = g u1 sin(theta) - g eps cos(theta) u2,
    z'' = g u1 cos(theta) + g eps sin(theta) u2 - g.

Substituting the mapping gives model (2) exactly; ``test_frames.py`` checks it.
Nothing else in the project converts between the two sets of variables.
"""

import math

#: Standard gravity [m/s^2], the g of the normalization in (1)-(2).
GRAVITY = 9.80665


def position_to_paper(x, z):
    """Map a ROS position (x, z) [m] to the paper's normalized (x_p, y_p) of (2)."""
    return -x / GRAVITY, z / GRAVITY


def position_from_paper(x_p, y_p):
    """Map the paper's normalized (x_p, y_p) of (2) to a ROS position (x, z) [m]."""
    return -x_p * GRAVITY, y_p * GRAVITY


def velocity_to_paper(vx, vz):
    """Map a ROS velocity (vx, vz) [m/s] to the paper's (x_p', y_p') of (2)."""
    return -vx / GRAVITY, vz / GRAVITY


def velocity_from_paper(vx_p, vy_p):
    """Map the paper's (x_p', y_p') of (2) to a ROS velocity (vx, vz) [m/s]."""
    return -vx_p * GRAVITY, vy_p * GRAVITY


def thrust_accel_from_u1(u1):
    """Return the specific thrust a_z [m/s^2] of the ``cmd_accel`` topic for u1 of (4)."""
    return u1 * GRAVITY


def u1_from_thrust_accel(accel_z):
    """Return the paper's u1 = thrust / weight of (2) for a thrust of accel_z [m/s^2]."""
    return accel_z / GRAVITY


def ros_state_to_paper(x, vx, z, vz, pitch, pitch_rate):
    """Map a full ROS planar state to the paper's (x, x', y, y', theta, theta') of (2)."""
    x_p, y_p = position_to_paper(x, z)
    vx_p, vy_p = velocity_to_paper(vx, vz)
    return (x_p, vx_p, y_p, vy_p, pitch, pitch_rate)


def paper_state_to_ros(x_p, vx_p, y_p, vy_p, theta, theta_rate):
    """Map the paper's state of (2) to ROS (x, vx, z, vz, pitch, pitch_rate) in SI units."""
    x, z = position_from_paper(x_p, y_p)
    vx, vz = velocity_from_paper(vx_p, vy_p)
    return (x, vx, z, vz, theta, theta_rate)


def ros_accelerations(pitch, accel_z, pitch_accel, epsilon):
    """
    World-frame accelerations (x'', z'') [m/s^2] of a vehicle in ROS units.

    Written from the rotation of the body thrust axis, not from model (2), so that a
    test can hold the mapping above against the paper's model.
    ``epsilon`` is the paper's normalized coupling of (2).
    """
    s = math.sin(pitch)
    c = math.cos(pitch)
    coupling = GRAVITY * epsilon * pitch_accel
    return (accel_z * s - coupling * c, accel_z * c + coupling * s - GRAVITY)


def pitch_quaternion(pitch):
    """Orientation (x, y, z, w) of a pure pitch rotation about +y (REP-103)."""
    half = 0.5 * pitch
    return (0.0, math.sin(half), 0.0, math.cos(half))


def pitch_from_quaternion(x, y, z, w):
    """Pitch [rad] (rotation about +y, Z-Y-X Euler angles) of an orientation quaternion."""
    s = 2.0 * (w * y - z * x)
    return math.asin(max(-1.0, min(1.0, s)))
