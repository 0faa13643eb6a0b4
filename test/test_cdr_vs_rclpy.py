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

"""The cdr module against rclpy's own serializer (where rclpy is installed; skipped elsewhere)."""

import math
import random

from pvtol_control.nodes import cdr
import pytest

serialization = pytest.importorskip('rclpy.serialization',
                                    reason='rclpy is not installed (source ROS 2 Jazzy); '
                                    'src/pvtol_control/test/test_cdr.py checks the layouts '
                                    'against bytes it made')
geometry_msgs = pytest.importorskip('geometry_msgs.msg')
nav_msgs = pytest.importorskip('nav_msgs.msg')
rosgraph_msgs = pytest.importorskip('rosgraph_msgs.msg')
sensor_msgs = pytest.importorskip('sensor_msgs.msg')

FRAMES = ('', 'w', 'world', 'base_link', 'a_rather_long_frame_name_9')


def values(rng, n):
    return tuple(rng.uniform(-10.0, 10.0) for _ in range(n))


def stamp(msg, rng):
    msg.header.stamp.sec = rng.randrange(0, 2**31)
    msg.header.stamp.nanosec = rng.randrange(0, 10**9)
    return msg.header.stamp.sec, msg.header.stamp.nanosec


@pytest.mark.parametrize('frame', FRAMES)
def test_pose_stamped(frame):
    rng = random.Random(frame)
    msg = geometry_msgs.PoseStamped()
    sec, nsec = stamp(msg, rng)
    msg.header.frame_id = frame
    p, q = values(rng, 3), values(rng, 4)
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = p
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = q
    data = serialization.serialize_message(msg)
    assert cdr.PoseStampedEncoder(frame).encode(sec, nsec, p, q) == data
    t, f, pp, qq = cdr.decode_pose_stamped(data)
    assert (f, pp, qq) == (frame, p, q) and t == pytest.approx(sec + nsec * 1e-9)
    back = serialization.deserialize_message(cdr.PoseStampedEncoder(frame).encode(
        sec, nsec, p, q), geometry_msgs.PoseStamped)
    assert back.pose.position.z == p[2] and back.header.frame_id == frame


@pytest.mark.parametrize('frame', FRAMES)
def test_imu(frame):
    rng = random.Random(frame)
    msg = sensor_msgs.Imu()
    sec, nsec = stamp(msg, rng)
    msg.header.frame_id = frame
    q, w, a = values(rng, 4), values(rng, 3), values(rng, 3)
    covs = [values(rng, 9) for _ in range(3)]
    o = msg.orientation
    o.x, o.y, o.z, o.w = q
    msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = w
    msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = a
    msg.orientation_covariance[:] = covs[0]
    msg.angular_velocity_covariance[:] = covs[1]
    msg.linear_acceleration_covariance[:] = covs[2]
    data = serialization.serialize_message(msg)
    assert cdr.ImuEncoder(frame, *covs).encode(sec, nsec, q, w, a) == data
    t, f, qq, ww = cdr.decode_imu(data)
    assert (f, qq, ww) == (frame, q, w)


@pytest.mark.parametrize('frame', FRAMES)
def test_accel_stamped(frame):
    rng = random.Random(frame)
    msg = geometry_msgs.AccelStamped()
    sec, nsec = stamp(msg, rng)
    msg.header.frame_id = frame
    lin, ang = values(rng, 3), values(rng, 3)
    msg.accel.linear.x, msg.accel.linear.y, msg.accel.linear.z = lin
    msg.accel.angular.x, msg.accel.angular.y, msg.accel.angular.z = ang
    t, f, ll, aa = cdr.decode_accel_stamped(serialization.serialize_message(msg))
    assert (f, ll, aa) == (frame, lin, ang)
    assert t == pytest.approx(sec + nsec * 1e-9)


@pytest.mark.parametrize('kind', ['AccelStamped', 'TwistStamped'])
def test_accel_and_twist_stamped_encode(kind):
    rng = random.Random(kind)
    msg = getattr(geometry_msgs, kind)()
    sec, nsec = stamp(msg, rng)
    msg.header.frame_id = 'base_link'
    lin, ang = values(rng, 3), values(rng, 3)
    body = msg.accel if kind == 'AccelStamped' else msg.twist
    body.linear.x, body.linear.y, body.linear.z = lin
    body.angular.x, body.angular.y, body.angular.z = ang
    assert cdr.TwistLikeEncoder('base_link').encode(sec, nsec, lin, ang) == (
        serialization.serialize_message(msg))


@pytest.mark.parametrize('frame, child', [('world', 'base_link'), ('', ''), ('odom', 'b')])
def test_odometry(frame, child):
    rng = random.Random(frame + child)
    msg = nav_msgs.Odometry()
    sec, nsec = stamp(msg, rng)
    msg.header.frame_id, msg.child_frame_id = frame, child
    p, q, lin, ang = values(rng, 3), values(rng, 4), values(rng, 3), values(rng, 3)
    pose, twist = msg.pose.pose, msg.twist.twist
    pose.position.x, pose.position.y, pose.position.z = p
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = q
    twist.linear.x, twist.linear.y, twist.linear.z = lin
    twist.angular.x, twist.angular.y, twist.angular.z = ang
    data = serialization.serialize_message(msg)
    assert cdr.OdometryEncoder(frame, child).encode(sec, nsec, p, q, lin, ang) == data


def test_clock():
    msg = rosgraph_msgs.Clock()
    msg.clock.sec, msg.clock.nanosec = 12345, 678900000
    assert cdr.encode_clock(12345, 678900000) == serialization.serialize_message(msg)


def test_a_nan_survives_the_trip():
    data = cdr.PoseStampedEncoder('world').encode(1, 2, (math.nan, 0.0, 0.0),
                                                  (0.0, 0.0, 0.0, 1.0))
    msg = serialization.deserialize_message(data, geometry_msgs.PoseStamped)
    assert math.isnan(msg.pose.position.x)
