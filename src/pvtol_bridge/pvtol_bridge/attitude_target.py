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
The attitude-target interface: SET_ATTITUDE_TARGET (82) in place of RC override.

With ``command_interface: attitude_target`` the bridge sends the autopilot the setpoint
that the RC path encodes in sticks (``attitude.PitchAdapter.target``,
``attitude.hold_target``), so the attitude-loop inversion and the hover estimate are
the same, without stick curves, dead zones or 1 us PWM steps.  What the firmware does
with the message (ArduCopter 4.7 ``GCS_MAVLINK_Copter::handle_message_set_attitude_
target``, ``ModeGuided::set_angle`` and ``angle_control_run``):

- accepted only in GUIDED and GUIDED_NOGPS (custom mode 20; the bridge asks for it on
  enable);
- ``type_mask`` bit 6 (throttle ignore) set: the message is refused; bit 7 (attitude
  ignore) clear: the quaternion must be of unit length (1e-3) and becomes the attitude
  target (``input_quaternion``: the same input shaping, ATC_INPUT_TC, as STABILIZE's
  lean angles, so the ``angle`` calibration holds); bit 7 set: all three body rates
  must be given and are flown as in ACRO without the trainer (``input_rate_bf_...``,
  so the ``rate`` calibration holds with ``k_level`` 0);
- ``thrust`` is a climb rate (0.5 = hold) unless GUID_OPTIONS bit 3 (8, "SetAttitude-
  Target interprets Thrust As Thrust") is set; then it is the throttle output in
  [-1, 1] (negative = 0) through ``set_throttle_out(thrust, true, ...)``, with angle
  boost (ATC_ANGLE_BOOST) as in STABILIZE: the bridge refuses to enable without it;
- after GUID_TIMEOUT (default 3 s) without a message the vehicle levels and holds its
  climb rate at 0; a positive thrust on the ground spools the motors and takes off.

PX4 (OFFBOARD, main mode 6): the setpoint stream must be running before the switch is
accepted and stopping it for COM_OF_LOSS_T (1 s) triggers PX4's offboard-loss action;
its ``thrust`` is the normalized collective thrust in [0, 1], with no angle boost.

Frames: the quaternion rotates FRD body to NED (MAVLink), built from Euler angles in
the order yaw, pitch, roll as ArduPilot's ``Quaternion::from_euler``.  Pure.
"""

import math
from typing import NamedTuple

RATES_IGNORE = 0b0000111      #: body roll, pitch and yaw rates ignored
THROTTLE_IGNORE = 0b1000000   #: bit 6
ATTITUDE_IGNORE = 0b10000000  #: bit 7
GUIDED_NOGPS = 20             #: ArduCopter custom mode
GUID_OPTIONS_THRUST = 8       #: GUID_OPTIONS bit 3: thrust is thrust, not a climb rate
PX4_OFFBOARD_MAIN = 6         #: PX4 main mode OFFBOARD
PX4_OFFBOARD = PX4_OFFBOARD_MAIN << 16   #: its custom_mode in a heartbeat


class AttitudeTarget(NamedTuple):
    """The fields of one SET_ATTITUDE_TARGET (FRD/NED, rad, rad/s, thrust 0..1)."""

    type_mask: int
    q: tuple
    body_roll_rate: float
    body_pitch_rate: float
    body_yaw_rate: float
    thrust: float


def quaternion_from_euler(roll, pitch, yaw):
    """Return (w, x, y, z) of the rotation yaw, then pitch, then roll (ArduPilot's order)."""
    cr, sr = math.cos(roll / 2.0), math.sin(roll / 2.0)
    cp, sp = math.cos(pitch / 2.0), math.sin(pitch / 2.0)
    cy, sy = math.cos(yaw / 2.0), math.sin(yaw / 2.0)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def euler_from_quaternion(q):
    """Return (roll, pitch, yaw) of a unit quaternion (w, x, y, z); the inverse of the above."""
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def _thrust(thrust):
    if not math.isfinite(thrust):
        raise ValueError(f'non-finite thrust {thrust!r}')
    return min(max(thrust, 0.0), 1.0)


def angle_target(roll, pitch, yaw, thrust):
    """
    Return the AttitudeTarget of an attitude [rad] and a thrust (clamped to [0, 1]).

    Body rates are ignored.  Non-finite input raises ValueError: it never reaches the
    autopilot.
    """
    if not all(map(math.isfinite, (roll, pitch, yaw))):
        raise ValueError(f'non-finite attitude target {(roll, pitch, yaw)!r}')
    return AttitudeTarget(RATES_IGNORE, quaternion_from_euler(roll, pitch, yaw),
                          0.0, 0.0, 0.0, _thrust(thrust))


def rate_target(roll_rate, pitch_rate, yaw_rate, thrust):
    """Return the AttitudeTarget of body rates [rad/s] and a thrust; the attitude ignored."""
    if not all(map(math.isfinite, (roll_rate, pitch_rate, yaw_rate))):
        raise ValueError(f'non-finite rate target {(roll_rate, pitch_rate, yaw_rate)!r}')
    return AttitudeTarget(ATTITUDE_IGNORE, (1.0, 0.0, 0.0, 0.0), roll_rate, pitch_rate,
                          yaw_rate, _thrust(thrust))


def yaw_hold_rate(yaw, yaw0, time_constant=0.5):
    """Return the yaw rate [rad/s] that brings ``yaw`` back to ``yaw0`` (shortest way)."""
    error = math.remainder(yaw0 - yaw, 2.0 * math.pi)
    return error / time_constant


def guid_options_refusal(value):
    """Return why GUID_OPTIONS ``value`` cannot fly the thrust path ('' if it can)."""
    if value is None:
        return 'GUID_OPTIONS has not been read from the autopilot'
    if not math.isfinite(value) or int(value) & GUID_OPTIONS_THRUST == 0:
        return (f'GUID_OPTIONS is {value:g}: bit 3 (8, "SetAttitudeTarget interprets Thrust '
                'As Thrust") is off, so ArduCopter would read the thrust as a climb rate; '
                f'set GUID_OPTIONS to {int(value) | 8 if math.isfinite(value) else 8}')
    return ''
