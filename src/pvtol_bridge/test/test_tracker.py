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

"""The room's frames, the tracker's input and its forwarding to the autopilot."""

import math
from pathlib import Path
import random
import sys

from pvtol_bridge import external_nav, room
from pvtol_bridge.sender import mavlink, Sender
from pvtol_bridge.tracker import TrackerInput
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bridge_fakes import FakeLink, G, heartbeat, make, telemetry  # noqa: E402, I100

LEVEL = (1.0, 0.0, 0.0, 0.0)


def yaw_q(yaw):
    """ENU/FLU quaternion of a level vehicle heading ``yaw`` (counterclockwise from x)."""
    return (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


def pitch_q(pitch):
    """ENU/FLU quaternion pitched ``pitch`` about +y (left): nose down for pitch > 0."""
    return (math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0)


# ------------------------------------------------------------ worked examples of frames

@pytest.mark.parametrize('enu, ned', [((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),     # east
                                      ((0.0, 2.0, 0.0), (2.0, 0.0, 0.0)),     # north
                                      ((0.0, 0.0, 3.0), (0.0, 0.0, -3.0)),    # up
                                      ((1.0, 2.0, 3.0), (2.0, 1.0, -3.0))])
def test_enu_positions_are_ned_swapped_and_down(enu, ned):
    assert room.enu_to_ned(enu) == ned
    assert room.ned_to_enu(ned) == enu


@pytest.mark.parametrize('q_enu, euler_deg', [
    (LEVEL, (0.0, 0.0, 90.0)),                      # nose east: NED yaw 90
    (yaw_q(math.pi / 2), (0.0, 0.0, 0.0)),          # nose north: NED yaw 0
    (yaw_q(math.pi), (0.0, 0.0, -90.0)),            # nose west: NED yaw -90 (270)
    (pitch_q(math.radians(10)), (0.0, -10.0, 90.0)),   # FLU nose down = FRD pitch -10
])
def test_enu_flu_quaternions_become_mavlinks_ned_frd_angles(q_enu, euler_deg):
    q = room.enu_flu_to_ned_frd(q_enu)
    angles = [math.degrees(a) for a in room.euler_from_quaternion(q)]
    assert angles == pytest.approx(euler_deg, abs=1e-9)
    back, q_enu = room.ned_frd_to_enu_flu(q), room.normalized(q_enu)
    assert abs(sum(a * b for a, b in zip(back, q_enu))) == pytest.approx(1.0)   # q or -q


def test_a_roll_keeps_its_sign():
    # FLU roll about +x by +15 deg lifts y (left) toward z: the right side down, FRD +15
    a = math.radians(15.0)
    q = room.enu_flu_to_ned_frd((math.cos(a / 2), math.sin(a / 2), 0.0, 0.0))
    assert math.degrees(room.euler_from_quaternion(q)[0]) == pytest.approx(15.0)


def test_the_plane_along_across_and_tilt():
    plane = room.Plane(1.0, 2.0, 0.5, math.pi / 2)      # +x is the room's north
    x, y, z = plane.coordinates((1.5, 5.0, 2.0))
    assert (x, y, z) == pytest.approx((3.0, 0.5, 1.5))   # 3 north, 0.5 east (right)
    assert plane.velocity((0.0, 1.0, -0.2)) == pytest.approx((1.0, 0.0, -0.2))
    # nose north, pitched 8 deg nose down: the thrust leans toward +x
    q = room.multiply(yaw_q(math.pi / 2), pitch_q(math.radians(8.0)))
    assert math.degrees(plane.tilt(q)) == pytest.approx(8.0)
    assert math.degrees(room.Plane(yaw=0.0).tilt(q)) == pytest.approx(0.0, abs=1e-9)


def test_quaternions_that_are_not_rotations_are_refused():
    for q in ((0.0, 0.0, 0.0, 0.0), (2.0, 0.0, 0.0, 0.0), (math.nan, 0.0, 0.0, 1.0)):
        with pytest.raises(ValueError):
            room.normalized(q)


# ------------------------------------------------------------------ the tracker input

def fed(tracker, samples, rate=100.0, noise=0.0, seed=1):
    """Feed ``samples(t) -> (position, q)`` at ``rate`` for 1 s; return the last pose."""
    rnd = random.Random(seed)
    pose = None
    for i in range(int(rate)):
        t = i / rate
        position, q = samples(t)
        position = tuple(p + rnd.gauss(0.0, noise) for p in position)
        pose = tracker.on_pose(t + 0.015, t, position, q) or pose
    return pose


def test_the_velocity_is_the_slope_of_noisy_positions():
    tracker = TrackerInput(velocity_window=0.5, cross_window=0.2, plane=room.Plane())
    pose = fed(tracker, lambda t: ((0.5 * t, -0.2 * t, 1.0 + 0.3 * t), LEVEL), noise=0.002)
    assert pose.velocity == pytest.approx((0.5, -0.2, 0.3), abs=0.01)
    assert pose.vy == pytest.approx(0.2, abs=0.02)      # across: north is to the left
    assert (pose.x, pose.z) == pytest.approx((0.5 * 0.99, 1.0 + 0.3 * 0.99), abs=0.01)
    assert tracker.refused == 0 and tracker.fresh(1.0) and not tracker.fresh(1.3)


def test_a_jump_is_refused_and_a_pose_that_stays_away_goes_stale():
    tracker = TrackerInput(timeout=0.3, jump_limit=1.0, plane=room.Plane())
    fed(tracker, lambda t: ((0.0, 0.0, 1.0), LEVEL))
    assert tracker.on_pose(1.0, 1.0, (1.2, 0.0, 1.0), LEVEL) is None    # a marker swap
    assert 'jumped 1.20 m' in tracker.refusal
    for i in range(1, 40):                      # the swapped body stays: still refused
        assert tracker.on_pose(1.0 + i / 100, 1.0 + i / 100, (1.2, 0.0, 1.0), LEVEL) is None
    assert not tracker.fresh(1.39)
    assert tracker.on_pose(1.4, 1.4, (0.05, 0.0, 1.0), LEVEL) is not None   # ours again


@pytest.mark.parametrize('position, q, words', [
    ((math.nan, 0.0, 0.0), LEVEL, 'not finite'),
    ((0.0, math.inf, 0.0), LEVEL, 'not finite'),
    ((0.0, 0.0, 0.0), (math.nan, 0.0, 0.0, 1.0), 'not a pose'),
    ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0), 'not a pose'),
    ((0.0, 0.0), LEVEL, 'not a pose'),
])
def test_what_cannot_be_a_pose_is_refused(position, q, words):
    tracker = TrackerInput()
    assert tracker.on_pose(1.0, 0.99, position, q) is None
    assert words in tracker.refusal and tracker.last is None


def test_stamps_from_the_future_or_out_of_order_are_refused():
    tracker = TrackerInput()
    assert tracker.on_pose(1.0, 1.1, (0.0, 0.0, 0.0), LEVEL) is None
    assert 'after it arrived' in tracker.refusal
    assert tracker.on_pose(1.0, 0.9, (0.0, 0.0, 0.0), LEVEL) is not None
    assert tracker.on_pose(1.01, 0.9, (0.0, 0.0, 0.0), LEVEL) is None
    assert tracker.on_pose(3.0, 1.5, (0.0, 0.0, 0.0), LEVEL) is None   # 1.5 s late
    assert tracker.refused == 3


def test_the_plane_at_enable_runs_along_the_heading_through_the_pose():
    tracker = TrackerInput(origin_up=0.1, jump_limit=0.0)
    q = yaw_q(math.radians(30.0))
    tracker.on_pose(1.0, 0.99, (2.0, 3.0, 0.1), q)
    plane = tracker.hold_plane()
    assert (plane.east, plane.north, plane.up) == (2.0, 3.0, 0.1)
    assert math.degrees(plane.yaw) == pytest.approx(30.0)
    pose = tracker.on_pose(1.01, 1.0, (2.0 + math.cos(math.radians(30.0)),
                                       3.0 + math.sin(math.radians(30.0)), 1.6), q)
    assert (pose.x, pose.y, pose.z) == pytest.approx((1.0, 0.0, 1.5))
    assert tracker.hold_plane() is plane            # held: a later enable keeps it


def test_the_autopilots_pitch_drift_in_flight_is_corrected_by_the_trackers():
    tracker = TrackerInput(plane=room.Plane(), pitch_time=0.5)
    q = pitch_q(math.radians(2.0))             # markers 2 deg nose down of the IMU's level

    def fly(seconds, t0, ap_pitch, driving):
        out = []
        for i in range(int(seconds * 100)):    # the tracker at 100 Hz, ATTITUDE at 50 Hz
            t = t0 + i / 100
            tracker.on_pose(t + 0.015, t, (0.0, 0.0, 0.0), q)
            if i % 2:
                out.append(tracker.compare(t + 0.004, ap_pitch(t + 0.004), driving))
        return out
    assert fly(5.0, 0.0, lambda t: 0.0, False)[-1] == 0.0     # a bias, not an error
    assert math.degrees(tracker.bias) == pytest.approx(2.0, abs=0.01)
    drift = math.radians(0.5)                  # in flight its estimate drifts 0.5 deg up
    corrections = fly(5.0, 5.0, lambda t: drift, True)
    assert 0.0 < corrections[0] < 0.05 * drift            # low-passed: 0.04 of it a sample
    assert corrections[-1] == pytest.approx(drift, rel=1e-3)
    assert tracker.compare(20.0, math.nan, True) == corrections[-1]        # not taken


def test_the_corrections_rate_is_the_drift_rate_of_the_autopilots_pitch_error():
    # an AHRS whose pitch drifts up 0.01 rad/s off the truth (its gyro's error integrated):
    # the correction follows the drift, and its rate is the gyro's error, taken off the rate
    tracker = TrackerInput(plane=room.Plane(), pitch_time=0.5)
    level = pitch_q(0.0)
    rates = []
    for i in range(1000):
        t = i / 100
        driving = t >= 1.0
        tracker.on_pose(t + 0.015, t, (0.0, 0.0, 0.0), level)
        ap = 0.01 * max(0.0, t - 1.0)
        if i % 2:
            tracker.compare(t + 0.004, ap, driving)
            rates.append((t, tracker.correction_rate))
    assert all(r == 0.0 for t, r in rates if t < 1.0)              # not driving: none
    late = [r for t, r in rates if t > 5.0]
    assert min(late) == pytest.approx(0.01, rel=0.02) and max(late) < 0.0101
    assert tracker.correction == pytest.approx(0.01 * 8.99 - 0.01 * 0.5, abs=2e-4)  # lags tau
    tracker.compare(10.05, 0.09, True)              # no new pose: the rate holds ...
    assert tracker.correction_rate == pytest.approx(0.01, rel=0.02)
    tracker.compare(10.2, 0.09, True)               # ... for 0.1 s, then the correction stands
    assert tracker.correction_rate == 0.0


def test_the_pitches_are_compared_at_the_trackers_moment():
    # pitching at 12 deg/s, the tracker's pose 25 ms older than the ATTITUDE: compared
    # at the same moment there is no difference; unpaired it would read 0.3 deg
    tracker = TrackerInput(plane=room.Plane(), pitch_time=0.5)
    rate = math.radians(12.0)
    for i in range(200):
        t = i / 100
        tracker.on_pose(t + 0.025, t, (0.0, 0.0, 0.0), pitch_q(-rate * t))    # nose up
        tracker.compare(t + 0.025, rate * (t + 0.025), driving=False)
    assert math.degrees(tracker.difference) == pytest.approx(0.0, abs=0.01)


# ------------------------------------------------------------- into the autopilot

def test_odometry_is_ned_frd_with_the_body_velocity():
    tracker = TrackerInput(plane=room.Plane())
    q = yaw_q(math.pi / 2)                      # nose north
    for i in range(11):                          # moving north at 1 m/s, 2 m up
        pose = tracker.on_pose(i / 100 + 0.01, i / 100, (3.0, i / 100, 2.0), q)
    msg = external_nav.odometry(pose, 1.5e6)
    assert (msg.frame_id, msg.child_frame_id) == (mavlink.MAV_FRAME_LOCAL_FRD,
                                                  mavlink.MAV_FRAME_BODY_FRD)
    assert (msg.x, msg.y, msg.z) == pytest.approx((0.1, 3.0, -2.0))
    assert room.euler_from_quaternion(msg.q) == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
    assert (msg.vx, msg.vy, msg.vz) == pytest.approx((1.0, 0.0, 0.0), abs=1e-9)   # forward
    assert msg.time_usec == 1500000
    assert all(math.isnan(c) for c in msg.pose_covariance)


def test_a_non_finite_pose_never_reaches_the_autopilot():
    tracker = TrackerInput(plane=room.Plane())
    pose = tracker.on_pose(1.0, 0.99, (0.0, 0.0, 0.0), LEVEL)
    bad = pose._replace(position=(math.nan, 0.0, 0.0))
    with pytest.raises(ValueError):
        external_nav.odometry(bad, 0)
    link = FakeLink()
    sender = Sender(link, 'px4')
    sender.target = (1, 1)
    nav = external_nav.ExternalNav(sender)
    nav.offer(1.0, bad)                         # even past the tracker's own checks
    assert nav.dropped == 1 and not link.sent


def test_forwarding_is_bounded_to_its_rate_and_the_newest_goes():
    link = FakeLink()
    sender = Sender(link, 'ardupilot')
    sender.target = (1, 1)
    nav = external_nav.ExternalNav(sender, rate_hz=50.0)
    tracker = TrackerInput(plane=room.Plane())
    for i in range(240):                        # 1 s of a 240 Hz tracker
        t = i / 240
        nav.offer(t + 0.004, tracker.on_pose(t + 0.004, t, (0.001 * i, 0.0, 0.0), LEVEL))
    odometry = [m for m in link.sent if m.get_type() == 'ODOMETRY']
    assert 49 <= len(odometry) <= 51
    assert odometry[-1].y == pytest.approx(0.001 * 239, abs=0.005)


def test_the_origin_goes_once_a_second_until_a_position_streams():
    link = FakeLink()
    sender = Sender(link, 'ardupilot')
    sender.target = (1, 1)
    nav = external_nav.ExternalNav(sender, origin=(-35.363261, 149.165230, 584.0))
    for i in range(60):                         # 3 s at 20 Hz, a position after 2 s
        nav.tick(i / 20, position_streams=i >= 40)
    origins = [m for m in link.sent if m.get_type() == 'SET_GPS_GLOBAL_ORIGIN']
    assert len(origins) == 2
    assert (origins[0].latitude, origins[0].longitude, origins[0].altitude) == \
        (-353632610, 1491652300, 584000)


# ------------------------------------------------------------------ in the bridge core

def holding_on_the_tracker(position=True, **kw):
    """Return a bridge on the tracker, armed on the ground at t = 1.0, poses fed at 20 Hz."""
    bridge, link = make(pose_source='tracker', **kw)
    t = 0.0
    for i in range(21):
        t = 0.05 * i
        link.inbox = ([(heartbeat(armed=i > 6), ('127.0.0.1', 5760))] if i % 5 == 0 else []) \
            + telemetry(t)[:None if position else 1]       # ATTITUDE, LOCAL_POSITION_NED
        bridge.poll(t)
        bridge.set_tracker_pose(t, t - 0.01, (2.0, 3.0, 0.05), yaw_q(math.pi / 2))
        if i == 1:
            assert bridge.request_arm(True, t)[0]
        bridge.tick(t)
    assert bridge.state == 'holding'
    return bridge, link, t


def test_enable_is_refused_without_a_fresh_tracker_pose_and_taken_with_one():
    bridge, link, t = holding_on_the_tracker()
    bridge.set_command(t + 0.35, G, 0.0)
    ok, why = bridge.request_enable(True, t + 0.35)      # the last pose 0.36 s old
    assert not ok and 'no fresh tracker pose' in why and 'tracker_timeout 0.3 s' in why
    sample = bridge.set_tracker_pose(t + 0.35, t + 0.34, (2.0, 3.0, 0.05), yaw_q(math.pi / 2))
    link.inbox = telemetry(t + 0.35)
    bridge.poll(t + 0.35)
    bridge.set_command(t + 0.35, G, 0.0)
    ok, why = bridge.request_enable(True, t + 0.35)
    assert ok, why
    # the plane is held through the pose at enable: x 0 there, z from the floor
    assert (sample.x, sample.z) == pytest.approx((0.0, 0.05))
    plane = bridge.tracker.plane
    assert (plane.east, plane.north, math.degrees(plane.yaw)) == pytest.approx((2.0, 3.0, 90.0))
    moved = bridge.set_tracker_pose(t + 0.4, t + 0.39, (2.0, 3.1, 0.3), yaw_q(math.pi / 2))
    assert (moved.x, moved.z) == pytest.approx((0.1, 0.3))     # north is +x here


def test_the_pose_is_forwarded_and_the_origin_sent_until_a_position_streams():
    bridge, link, t = holding_on_the_tracker(position=False, ekf_origin_latitude=47.0,
                                             ekf_origin_longitude=8.5)
    odometry = link.of('ODOMETRY')
    assert len(odometry) == 21                       # 20 Hz here: under the 50 Hz bound
    assert (odometry[-1].x, odometry[-1].y, odometry[-1].z) == pytest.approx((3.0, 2.0, -0.05))
    origins = link.of('SET_GPS_GLOBAL_ORIGIN')
    assert len(origins) == 2 and origins[0].latitude == 470000000   # at 0 and 1 s
    status = bridge.status(t)
    assert status['pose_source'] == 'tracker' and status['tracker_forwarded'] == 21


def test_a_refused_pose_changes_nothing_and_is_counted():
    bridge, link, t = holding_on_the_tracker()
    before = bridge.tracker.last
    assert bridge.set_tracker_pose(t, t, (math.nan, 0.0, 0.0), LEVEL) is None
    assert bridge.set_tracker_pose(t, t, (9.0, 3.0, 0.05), yaw_q(math.pi / 2)) is None
    assert bridge.tracker.last is before and bridge.tracker.refused == 2
    assert 'jumped' in bridge.status(t)['tracker_refusal']


def test_without_a_tracker_its_poses_are_ignored():
    bridge, link = make()
    assert bridge.set_tracker_pose(0.0, 0.0, (0.0, 0.0, 0.0), LEVEL) is None
    assert bridge.tracker is None and 'tracker_age' not in bridge.status(0.0)


def test_an_autopilot_velocity_that_disagrees_with_the_tracker_is_not_taken():
    # PX4 streams LOCAL_POSITION_NED without a position (its dead reckoning, 6 m/s off
    # on SIH once EKF2 had no pose): the bridge's estimates must not fly on it
    from bridge_fakes import position
    bridge, link, t = holding_on_the_tracker()
    tel = bridge.adapter.telemetry
    for i, (vn, ve) in enumerate([(0.1, 0.0), (3.0, -1.5)]):
        now = t + 0.05 * (i + 1)
        link.inbox = [(position(3.0, 2.0, -0.05, vn=vn, ve=ve), None)]
        bridge.poll(now)
        sample = bridge.set_tracker_pose(now, now - 0.01, (2.0, 3.0, 0.05), yaw_q(math.pi / 2))
        if i == 0:      # agrees within tracker_velocity_tolerance (0.5 m/s): the EKF's
            assert tel.position.v_north == pytest.approx(0.1) and tel.velocity_rejected == 0
        else:           # runs away: the tracker's slope (at rest) instead, counted
            assert tel.position.v_north == pytest.approx(0.0, abs=0.01)
            assert sample.vx == pytest.approx(0.0, abs=0.01) and tel.velocity_rejected == 1
    assert bridge.status(now)['tracker_velocity_rejected'] == 1


def test_px4_is_sent_no_origin():
    # EKF2 needs none for vision and takes one it is sent: at 0, 0 SIH refused to arm
    bridge, link = make(pose_source='tracker', profile='px4')
    for i in range(40):
        t = 0.05 * i
        link.inbox = ([(heartbeat(), ('127.0.0.1', 14550))] if i % 5 == 0 else []) \
            + telemetry(t)[:1]
        bridge.poll(t)
        bridge.set_tracker_pose(t, t - 0.01, (0.0, 0.0, 0.0), LEVEL)
        bridge.tick(t)
    assert link.of('ODOMETRY') and not link.of('SET_GPS_GLOBAL_ORIGIN')
    assert link.of('ODOMETRY')[-1].estimator_type == mavlink.MAV_ESTIMATOR_TYPE_VISION
    # and the room's frame as its navigation frame (FRD: yaw never aligned, no arming)
    assert link.of('ODOMETRY')[-1].frame_id == mavlink.MAV_FRAME_LOCAL_NED
