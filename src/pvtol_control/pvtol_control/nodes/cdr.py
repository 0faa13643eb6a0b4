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
The streamed messages in their serialized form (CDR), read and written without rclpy.

rclpy turns every message it takes into Python objects field by field, and every
message it publishes back (an Imu: a header, two vectors, a quaternion and three numpy
covariance arrays), which on this project's 2-core machine costs 40-130 us a message,
more than the rest of a tick.  The nodes' streams (pose, imu, ground truth, cmd_accel)
go instead as the bytes the middleware carries (a subscription with ``raw=True``,
``Publisher.publish(bytes)``), read and written here with ``struct`` in a few
microseconds.

The format is what rmw_cyclonedds (and rclpy's ``serialize_message``) produce on
Jazzy: a 4-byte encapsulation header, 00 01 00 00 (CDR, little-endian), then the
fields in order, each aligned to its size (8 for float64) counted from the end of that
header; a string is its uint32 length with the NUL, its bytes and the NUL.  A decoder
refuses (``CdrError``) what it cannot read for sure: another encapsulation (big-endian,
XCDR2), a length that does not fit.  The node then falls back to rclpy's
``deserialize_message``, so nothing is misread.  test_cdr checks every layout here
against hand-made bytes; test_ros_cdr against rclpy's own serializer.
"""

import struct

#: Encapsulation header of classic CDR, little-endian (what Jazzy's rmw sends).
CDR_LE = b'\x00\x01\x00\x00'

_STAMP = struct.Struct('<iI')
_LENGTH = struct.Struct('<I')
_D3 = struct.Struct('<3d')
_D6 = struct.Struct('<6d')
_D7 = struct.Struct('<7d')
_D4 = struct.Struct('<4d')


class CdrError(ValueError):
    """The bytes are not a message this module can read for sure."""


def _align(offset, size):
    """Return ``offset`` (counted from the end of the encapsulation) rounded up to ``size``."""
    return (offset + size - 1) // size * size


def _string(data, body):
    """Return (the string at body offset ``body``, the body offset after it)."""
    if body + 4 > len(data) - 4:
        raise CdrError('message too short for a string length')
    (length,) = _LENGTH.unpack_from(data, 4 + body)
    start = 4 + body + 4
    if length < 1 or start + length > len(data) or data[start + length - 1] != 0:
        raise CdrError(f'string of length {length} does not fit the message')
    return data[start:start + length - 1].decode('utf-8', 'replace'), body + 4 + length


def _header(data):
    """Return (stamp [s], frame_id, body offset after the header) of a stamped message."""
    if len(data) < 16 or data[:2] != CDR_LE[:2]:
        raise CdrError(f'not little-endian classic CDR (encapsulation {data[:4].hex()})')
    sec, nanosec = _STAMP.unpack_from(data, 4)
    frame_id, body = _string(data, 8)
    return sec + nanosec * 1e-9, frame_id, body


def _doubles(data, body, layout):
    """Return the float64s of ``layout`` at body offset ``body`` (aligned to 8)."""
    start = 4 + _align(body, 8)
    if start + layout.size > len(data):
        raise CdrError('message too short for its fields')
    return layout.unpack_from(data, start)


def stamp_of(data):
    """Return the header stamp [s] of any serialized message that starts with a Header."""
    if len(data) < 12 or data[:2] != CDR_LE[:2]:
        raise CdrError(f'not little-endian classic CDR (encapsulation {data[:4].hex()})')
    sec, nanosec = _STAMP.unpack_from(data, 4)
    return sec + nanosec * 1e-9


def stamp_or_nan(data):
    """Return ``stamp_of(data)``, or NaN where it cannot be read (for counting losses)."""
    try:
        return stamp_of(data)
    except CdrError:
        return float('nan')


def decode_pose_stamped(data):
    """Return (stamp [s], frame_id, position x y z, orientation x y z w) of a PoseStamped."""
    stamp, frame_id, body = _header(data)
    v = _doubles(data, body, _D7)
    return stamp, frame_id, v[:3], v[3:]


def decode_imu(data):
    """Return (stamp [s], frame_id, orientation x y z w, angular_velocity x y z) of an Imu."""
    stamp, frame_id, body = _header(data)
    start = _align(body, 8)
    orientation = _doubles(data, start, _D4)
    rate = _doubles(data, start + 32 + 72, _D3)       # after orientation_covariance[9]
    return stamp, frame_id, orientation, rate


def decode_accel_stamped(data):
    """Return (stamp [s], frame_id, linear x y z, angular x y z) of an AccelStamped."""
    stamp, frame_id, body = _header(data)
    v = _doubles(data, body, _D6)
    return stamp, frame_id, v[:3], v[3:]


_CLOCK = struct.Struct('<HHiI')


def encode_clock(sec, nanosec):
    """Return a serialized rosgraph_msgs/Clock."""
    return _CLOCK.pack(0x0100, 0, sec, nanosec)


def _string_format(text):
    """Return (struct format, its size) of a string field: length, bytes, NUL."""
    raw = text.encode('utf-8')
    return f'I{len(raw) + 1}s', 4 + len(raw) + 1, raw


def _pad(body, size):
    """Return the struct pad bytes that align body offset ``body`` to ``size``."""
    return 'x' * (_align(body, size) - body)


class _Encoder:
    """A stamped message whose frame ids are fixed: one struct.pack per message."""

    def __init__(self, frame_id):
        fmt, size, self._frame_id = _string_format(frame_id)
        self._format = '<HHiI' + fmt                  # encapsulation, stamp, frame_id
        self._body = 8 + size

    def _add(self, fmt, size, align=8):
        self._format += _pad(self._body, align) + fmt
        self._body = _align(self._body, align) + size

    def _finish(self):
        self._struct = struct.Struct(self._format)
        self.size = self._struct.size

    def _head(self, sec, nanosec):
        return (0x0100, 0, sec, nanosec, len(self._frame_id) + 1, self._frame_id)


class PoseStampedEncoder(_Encoder):
    """geometry_msgs/PoseStamped in ``frame_id``."""

    def __init__(self, frame_id):
        super().__init__(frame_id)
        self._add('7d', 56)
        self._finish()

    def encode(self, sec, nanosec, position, orientation):
        """Return the serialized PoseStamped (position x y z, orientation x y z w)."""
        return self._struct.pack(*self._head(sec, nanosec), *position, *orientation)


class ImuEncoder(_Encoder):
    """sensor_msgs/Imu in ``frame_id`` with fixed covariances (9 values each)."""

    def __init__(self, frame_id, orientation_covariance=(0.0,) * 9,
                 angular_velocity_covariance=(0.0,) * 9,
                 linear_acceleration_covariance=(0.0,) * 9):
        super().__init__(frame_id)
        self._add('4d9d3d9d3d9d', 8 * 37)
        self._finish()
        self._covariances = tuple(tuple(float(v) for v in c) for c in (
            orientation_covariance, angular_velocity_covariance,
            linear_acceleration_covariance))
        if any(len(c) != 9 for c in self._covariances):
            raise ValueError('each Imu covariance has 9 values')

    def encode(self, sec, nanosec, orientation, angular_velocity,
               linear_acceleration=(0.0, 0.0, 0.0)):
        """Return the serialized Imu (orientation x y z w, rates and accelerations x y z)."""
        oc, ac, lc = self._covariances
        return self._struct.pack(*self._head(sec, nanosec), *orientation, *oc,
                                 *angular_velocity, *ac, *linear_acceleration, *lc)


class TwistLikeEncoder(_Encoder):
    """geometry_msgs/AccelStamped or TwistStamped: a header, linear x y z, angular x y z."""

    def __init__(self, frame_id):
        super().__init__(frame_id)
        self._add('6d', 48)
        self._finish()

    def encode(self, sec, nanosec, linear, angular):
        """Return the serialized message."""
        return self._struct.pack(*self._head(sec, nanosec), *linear, *angular)


class OdometryEncoder(_Encoder):
    """nav_msgs/Odometry in ``frame_id`` of ``child_frame_id``, covariances all zero."""

    def __init__(self, frame_id, child_frame_id):
        super().__init__(frame_id)
        fmt, size, self._child = _string_format(child_frame_id)
        self._add(fmt, size, align=4)
        self._add('7d36d6d36d', 8 * 85)
        self._finish()
        self._zeros = (0.0,) * 36

    def encode(self, sec, nanosec, position, orientation, linear, angular):
        """Return the serialized Odometry (pose, then twist, in ROS frames)."""
        z = self._zeros
        return self._struct.pack(*self._head(sec, nanosec), len(self._child) + 1,
                                 self._child, *position, *orientation, *z, *linear,
                                 *angular, *z)
