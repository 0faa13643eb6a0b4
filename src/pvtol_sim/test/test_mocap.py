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

"""The tracker simulator, the truths it samples and the autopilots' external-nav model."""

import math
import os
import statistics

from pvtol_bridge import room
from pvtol_sim import mocap
from pvtol_sim.vision import VisionInput
import pytest

os.environ.setdefault('MAVLINK20', '1')

from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402, I100

LEVEL = (1.0, 0.0, 0.0, 0.0)


def sampled(tracker, seconds=1.0, step=0.0025, truth=lambda t: ((t, 0.0, 1.0), LEVEL)):
    """Step a truth at 400 Hz through ``tracker``; return [(delivered at, taken, pos, q)]."""
    out = []
    for i in range(int(round(seconds / step)) + 1):
        t = i * step
        tracker.observe(t, *truth(t))
        out += [(t, *s) for s in tracker.due(t)]
    return out


def test_the_tracker_samples_at_its_rate_with_its_latency_and_noise():
    tracker = mocap.Tracker(rate_hz=100.0, latency=0.015, noise=0.002, angle_noise=0.0,
                            seed=3)
    out = sampled(tracker, 10.0)
    assert len(out) == pytest.approx(1000, abs=2)
    assert all(0.015 - 1e-9 <= at - taken < 0.015 + 0.0025 for at, taken, _, _ in out)
    gaps = [b[1] - a[1] for a, b in zip(out, out[1:])]
    assert statistics.fmean(gaps) == pytest.approx(0.01, rel=1e-3)
    errors = [p[0] - taken for _, taken, p, _ in out]      # the truth's x is t
    assert statistics.pstdev(errors) == pytest.approx(0.002, rel=0.1)
    assert abs(statistics.fmean(errors)) < 0.0003


def test_dropouts_silence_the_tracker_and_seeded_runs_repeat():
    def run():
        tracker = mocap.Tracker(dropouts=[(0.5, 0.2)], drop_probability=0.1, seed=5)
        return tracker, sampled(tracker, 1.0)
    tracker, out = run()
    assert not [s for s in out if 0.5 <= s[1] < 0.7]
    assert tracker.dropped - 20 == pytest.approx(0.1 * 80, abs=6)
    assert run()[1] == out
    with pytest.raises(ValueError):
        mocap.Tracker(rate_hz=0.0)
    with pytest.raises(ValueError):
        mocap.Tracker(latency=-0.01)


def test_the_vehicle_truth_is_enu_flu():
    # heading east (NED yaw 90 deg), 1 m along, 0.5 m right (south), 2 m up, 10 deg nose down
    position, q = mocap.vehicle_truth(1.0, 2.0, math.radians(10.0), 0.5, 0.0, math.pi / 2)
    assert position == pytest.approx((1.0, -0.5, 2.0))
    assert math.degrees(room.yaw_enu(q)) == pytest.approx(0.0, abs=1e-9)
    assert math.degrees(room.Plane(yaw=0.0).tilt(q)) == pytest.approx(10.0)


def test_sim_state_and_hil_state_quaternion_become_metres_from_the_first_sample():
    truth = mocap.TruthLocal()
    q = room.quaternion_from_euler(0.0, 0.0, math.pi / 2)            # nose east
    first = mavlink.MAVLink_sim_state_message(
        *q, 0, 0, math.pi / 2, 0, 0, 0, 0, 0, 0, 0.0, 0.0, 584.0, 0, 0, 0.0, 0.0, 0.0,
        -353632610, 1491652300)
    assert truth.take(0.0, first)[0] == (0.0, 0.0, 0.0)
    later = mavlink.MAVLink_sim_state_message(
        *q, 0, 0, math.pi / 2, 0, 0, 0, 0, 0, 0, 0.0, 0.0, 585.5, 0, 0, 1.0, 0.0, 0.0,
        -353632610 + 90, 1491652300 - 110)    # 1 m north, 1 m west (1e-7 deg: 1.1 cm)
    position, q_enu = truth.take(0.1, later)
    assert position == pytest.approx((-1.0, 1.0, 1.5), abs=0.01)
    assert math.degrees(room.yaw_enu(q_enu)) == pytest.approx(0.0, abs=1e-6)
    assert truth.last[3] == pytest.approx((0.0, 1.0, 0.0))      # 1 m/s north
    hil = mocap.TruthLocal()
    msg = mavlink.MAVLink_hil_state_quaternion_message(
        0, list(LEVEL), 0, 0, 0, 473977420, 85455940, 488000, 100, -50, 20, 0, 0, 0, 0, 0)
    hil.take(0.0, msg)
    msg.lat += 90
    position, _ = hil.take(0.1, msg)
    assert position == pytest.approx((0.0, 1.0, 0.0), abs=0.01)
    assert hil.last[3] == pytest.approx((-0.5, 1.0, -0.2))


def odometry(frame=20, child=12, x=1.0, q=LEVEL, vx=0.5, estimator=2):
    return mavlink.MAVLink_odometry_message(
        0, frame, child, x, 2.0, -3.0, list(q), vx, 0.0, 0.0, 0.0, 0.0, 0.0,
        [math.nan] * 21, [math.nan] * 21, 0, estimator, 100)


def origin():
    return mavlink.MAVLink_set_gps_global_origin_message(1, -353632610, 1491652300, 584000, 0)


def test_ardupilot_takes_only_local_frd_and_body_frd_and_needs_an_origin():
    vision = VisionInput('ardupilot', True, delay=0.01, gps=False)
    vision.on_odometry(1.0, odometry(frame=1))            # LOCAL_NED: dropped
    assert vision.ignored == 1 and vision.estimate(1.0) is None
    vision.on_odometry(1.0, odometry())
    assert vision.estimate(1.0) is None                   # no origin yet
    vision.on_origin(origin())
    (n, e, d), v = vision.estimate(1.0)
    assert (n, e, d) == pytest.approx((1.0 + 0.5 * 0.01, 2.0, -3.0))   # carried by its lag
    assert vision.estimate(1.0 + 1.01 - 0.01) is None                    # lost after 1 s
    # a body velocity is turned to NED by the message's quaternion: nose east
    vision.on_odometry(2.0, odometry(q=room.quaternion_from_euler(0.0, 0.0, math.pi / 2)))
    assert vision.estimate(2.0)[1] == pytest.approx((0.0, 0.5, 0.0), abs=1e-9)


def test_px4_takes_ned_and_frd_poses_without_an_origin_and_nothing_not_finite():
    vision = VisionInput('px4', True, gps=False)
    vision.on_odometry(1.0, odometry(frame=1, child=1, estimator=6))   # MOCAP: not EKF2's
    assert vision.estimate(1.0) is None and vision.ignored == 1
    assert vision.dead_reckoning(3.0, 1.0) == pytest.approx((0.2, -0.1))   # and it runs away
    vision.ignored = 0
    vision.on_odometry(1.0, odometry(frame=1, child=1))
    assert vision.estimate(1.0) is not None and vision.ignored == 0
    vision.on_odometry(1.1, odometry(x=math.nan))
    assert vision.ignored == 1 and vision.estimate(1.1)[0][0] == pytest.approx(1.05)
    off = VisionInput('px4', False, gps=False)            # EKF2_EV_CTRL without bit 0
    off.on_odometry(1.0, odometry())
    assert off.estimate(1.0) is None
