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
The CDR layouts, without ROS: against bytes rclpy's serialize_message produced on Jazzy.

The fixtures were made with rclpy 7.1.3 (from-source Jazzy, rmw_cyclonedds) from the
messages each test names; test/test_cdr_vs_rclpy.py checks the same against a live
rclpy where one is installed.
"""

import hashlib
import math

from pvtol_control.nodes import cdr
import pytest

# PoseStamped: stamp 1700000000.123456789, frame 'world', position (0.5, -0.25, 1.125),
# orientation (0, 0.125, 0, 0.9921567416492215)
POSE = bytes.fromhex(
    '0001000000f1536515cd5b0706000000776f726c6400000000000000000000000000e03f000000000000'
    'd0bf000000000000f23f0000000000000000000000000000c03f00000000000000005f75bc7ebfbfef3f')
# Imu: stamp 42.5, frame 'base_link', orientation (0, 0.0625, 0, 0.998044963916957),
# angular_velocity (0.01, -0.375, 0.02), linear_acceleration_covariance[0] = -1
IMU = bytes.fromhex(
    '000100002a0000000065cd1d0a000000626173655f6c696e6b0000000000000000000000000000000000'
    'b03f00000000000000001fbffefdfbefef3f' + '00' * 72 + '7b14ae47e17a843f000000000000d8bf'
    '7b14ae47e17a943f' + '00' * 72 + '00' * 24 + '000000000000f0bf' + '00' * 64)
# AccelStamped: stamp 11.25, frame 'base_link', linear.z 9.80665, angular.y -0.125
ACCEL = bytes.fromhex(
    '000100000b00000080b2e60e0a000000626173655f6c696e6b00000000000000000000000000000000'
    '00000005a3923a019d23400000000000000000000000000000c0bf0000000000000000')
# Odometry: stamp 3 s 7 ns, 'world' / 'base_link', position (1, 0, 2), orientation w 1,
# twist linear (0.5, 0, -0.5), angular y 0.25: 724 bytes of this hash
ODOM_SHA256 = 'd1a037fedc53348a915f7f0bea7c2e2b8d6744e5c5694391db9d75ff8772c7ff'


def test_the_fixtures_are_whole():
    assert len(POSE) == 84 and len(IMU) == 324 and len(ACCEL) == 76
    assert hashlib.sha256(IMU).hexdigest() == (
        'a4846e4d2d48acec0ab776b259c2e12dfdaa9c9d8072502bb3d3161ca3491fda')


def test_pose_stamped_both_ways():
    stamp, frame, position, orientation = cdr.decode_pose_stamped(POSE)
    assert stamp == pytest.approx(1700000000.123456789, abs=1e-6)
    assert frame == 'world'
    assert position == (0.5, -0.25, 1.125)
    assert orientation == (0.0, 0.125, 0.0, 0.9921567416492215)
    encoded = cdr.PoseStampedEncoder('world').encode(1700000000, 123456789, position,
                                                     orientation)
    assert encoded == POSE


def test_imu_both_ways():
    stamp, frame, orientation, rate = cdr.decode_imu(IMU)
    assert stamp == 42.5 and frame == 'base_link'
    assert orientation == (0.0, 0.0625, 0.0, 0.998044963916957)
    assert rate == (0.01, -0.375, 0.02)
    encoder = cdr.ImuEncoder('base_link', linear_acceleration_covariance=(-1.0,) + (0.0,) * 8)
    assert encoder.encode(42, 500000000, orientation, rate) == IMU


def test_accel_stamped_both_ways():
    stamp, frame, linear, angular = cdr.decode_accel_stamped(ACCEL)
    assert stamp == 11.25 and frame == 'base_link'
    assert linear == (0.0, 0.0, 9.80665) and angular == (0.0, -0.125, 0.0)
    assert cdr.stamp_of(ACCEL) == 11.25
    assert cdr.TwistLikeEncoder('base_link').encode(11, 250000000, linear, angular) == ACCEL


def test_odometry_encodes_as_rclpy_does():
    encoded = cdr.OdometryEncoder('world', 'base_link').encode(
        3, 7, (1.0, 0.0, 2.0), (0.0, 0.0, 0.0, 1.0), (0.5, 0.0, -0.5), (0.0, 0.25, 0.0))
    assert len(encoded) == 724
    assert hashlib.sha256(encoded).hexdigest() == ODOM_SHA256


def test_frame_ids_of_any_length_keep_the_alignment():
    for frame in ('', 'w', 'wo', 'wor', 'worl', 'world', 'map_frame_12'):
        data = cdr.PoseStampedEncoder(frame).encode(1, 2, (1.0, 2.0, 3.0),
                                                    (0.1, 0.2, 0.3, 0.4))
        body = 8 + 4 + len(frame) + 1
        assert len(data) == 4 + (body + 7) // 8 * 8 + 56
        assert cdr.decode_pose_stamped(data) == (1 + 2e-9, frame, (1.0, 2.0, 3.0),
                                                 (0.1, 0.2, 0.3, 0.4))
        imu = cdr.ImuEncoder(frame).encode(5, 0, (0.0, 0.0, 0.0, 1.0), (1.0, -2.0, 3.0))
        assert cdr.decode_imu(imu)[1:] == (frame, (0.0, 0.0, 0.0, 1.0), (1.0, -2.0, 3.0))


@pytest.mark.parametrize('bad', [
    b'', b'\x00\x01\x00\x00\x01', POSE[:40],                     # short
    b'\x00\x00' + POSE[2:],                                      # big-endian CDR
    b'\x00\x07' + POSE[2:],                                      # XCDR2
    POSE[:12] + b'\xff\x00\x00\x00' + POSE[16:],                 # string past the end
    POSE[:12] + b'\x00\x00\x00\x00' + POSE[16:],                 # no NUL
    POSE[:21] + b'x' + POSE[22:],                                # string not terminated
])
def test_what_it_cannot_read_for_sure_is_refused(bad):
    with pytest.raises(cdr.CdrError):
        cdr.decode_pose_stamped(bad)


def test_non_finite_values_pass_through():
    data = cdr.PoseStampedEncoder('world').encode(0, 0, (math.nan, 0.0, math.inf),
                                                  (0.0, 0.0, 0.0, 1.0))
    _, _, position, _ = cdr.decode_pose_stamped(data)
    assert math.isnan(position[0]) and position[2] == math.inf
