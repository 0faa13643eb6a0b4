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

"""Inputs taken at the tick, without ROS: order, queue depth, losses, arrival times."""

import math

from pvtol_control.nodes.supervisor import ControllerSupervisor
from pvtol_control.nodes.tickinputs import arrival_estimate, IMU, in_stamp_order, InputQueue
from pvtol_control.nodes.tickinputs import LossCounter, POSE, queue_depth, Sample
import pytest


def pose(stamp, x=0.0, received=None):
    return Sample(stamp, POSE, (x, 0.15, 0.0), received)


def imu(stamp, rate=0.0, received=None):
    return Sample(stamp, IMU, (rate,), received)


def test_inputs_interleave_by_stamp_each_in_its_own_order():
    samples = [pose(0.00), pose(0.02), pose(0.04), imu(0.00), imu(0.01), imu(0.02),
               imu(0.03), imu(0.04)]
    ordered = in_stamp_order(samples)
    assert [s.stamp for s in ordered] == [0.0, 0.0, 0.01, 0.02, 0.02, 0.03, 0.04, 0.04]
    assert [s.kind for s in ordered[:2]] == [POSE, IMU]      # equal stamps: pose came first
    # one pose out of line (stamped in the future): it keeps its place among the poses
    odd = [pose(0.00), pose(0.5), pose(0.02), imu(0.01), imu(0.03)]
    assert [(s.kind, s.stamp) for s in in_stamp_order(odd)] == [
        (POSE, 0.0), (IMU, 0.01), (IMU, 0.03), (POSE, 0.5), (POSE, 0.02)]
    # a stamp that is not a number goes as soon as it is its input's next
    nan = [pose(0.00), pose(math.nan), pose(0.02), imu(0.01)]
    assert [s.stamp for s in in_stamp_order(nan)][:2] == [0.0, pytest.approx(math.nan,
                                                                             nan_ok=True)]
    assert in_stamp_order([]) == []


def test_queue_depth_holds_the_watchdog_gap_at_the_fastest_rate():
    assert queue_depth(0.25) == 51               # 50 samples at 200 Hz, plus one in flight
    assert queue_depth(0.15, 200.0) == 31
    assert queue_depth(0.5, 20.0) == 11
    assert queue_depth(0.001, 200.0) == 2
    with pytest.raises(ValueError):
        queue_depth(0.0)


def test_input_queue_drops_the_oldest_and_counts_it():
    q = InputQueue(3)
    for i in range(5):
        q.put(i)
    assert len(q) == 3 and q.lost == 2
    assert q.take() == [2, 3, 4] and q.full_takes == 1
    assert q.take() == [] and q.lost == 2
    q.put(7)
    assert q.take() == [7] and q.full_takes == 1
    with pytest.raises(ValueError):
        InputQueue(0)


def test_loss_counter_estimates_what_a_full_history_dropped():
    c = LossCounter(5)
    c.taken([0.00, 0.01, 0.02])                      # not full: nothing lost
    assert (c.lost, c.full_takes) == (0, 0)
    c.taken([0.03, 0.04, 0.05, 0.06, 0.07])          # full, but no gap: nothing lost
    assert (c.lost, c.full_takes) == (0, 1)
    c.taken([0.11, 0.12, 0.13, 0.14, 0.15])          # full after 0.08, 0.09, 0.10 went
    assert (c.lost, c.full_takes) == (3, 2)
    c.taken([0.30])                                  # a gap without a full history: the
    assert c.lost == 3                               # publisher paused, nothing was lost
    c.taken([])
    assert c.lost == 3


def test_arrival_estimate_stays_within_the_take_interval():
    assert arrival_estimate(10.0, 9.95, 0.012) == pytest.approx(9.988)
    assert arrival_estimate(10.0, 9.95, 3.0) == 9.95      # sender's clock behind
    assert arrival_estimate(10.0, 9.95, -2.0) == 10.0     # sender's clock ahead
    assert arrival_estimate(10.0, 9.95, math.nan) == 10.0


def test_taken_at_the_tick_a_sample_is_judged_at_the_tick():
    """The one difference of the take path: stamps are judged when taken, not on arrival."""
    tol = 0.05
    for received, refused in ((9.98, True), (None, False)):
        sup = ControllerSupervisor({'stamp_tolerance': tol})
        # stamped 55 ms ahead of its arrival at 9.98, 35 ms ahead of the tick at 10.0
        reasons = sup.take(10.0, [pose(10.035, received=received),
                                  imu(10.0, received=received)])
        assert bool(reasons) == refused
        assert (sup.tick(10.0) is None) == refused
    sup = ControllerSupervisor({'stamp_tolerance': tol})
    reasons = sup.take(10.0, [pose(10.06), imu(10.0)])   # 60 ms ahead of the tick itself
    assert len(reasons) == 1 and 'in the future' in reasons[0] and sup.tick(10.0) is None


def test_take_applies_every_sample_and_the_newest_of_each_counts():
    sup = ControllerSupervisor()
    reasons = sup.take(0.05, [pose(0.0, x=0.3), pose(0.02, x=math.nan), pose(0.04, x=0.1),
                              imu(0.01), imu(0.03, rate=math.inf), imu(0.04)])
    assert len(reasons) == 2
    assert 'non-finite pose' in reasons[0] and 'non-finite imu' in reasons[1]
    assert sup.pose == (0.04, 0.1, 0.15, 0.0) and sup.imu == (0.04, 0.0)
    assert sup.tick(0.05) is not None and sup.state == 'active'
    # the newest refused: no command this tick
    reasons = sup.take(0.10, [pose(0.06), pose(0.08, x=math.nan), imu(0.09)])
    assert len(reasons) == 1 and sup.tick(0.10) is None


def test_on_sim_time_samples_ahead_of_the_lagging_clock_wait_for_it():
    """The clock copy lags the queue by 70 ms of sim time: held, the commands are the same."""
    lag, tick = 0.07, 0.05
    stream = []
    for i in range(400):                          # 4 s: imu at 100 Hz, pose at 50 Hz
        t = round(0.01 * i, 6)
        if i % 2 == 0:
            stream.append(pose(t, x=0.1 * math.sin(t)))
        stream.append(imu(t, rate=0.05 * math.cos(t)))
    callbacks, held, judged = (ControllerSupervisor() for _ in range(3))
    given = 0
    outs = {'callbacks': [], 'held': [], 'judged': []}
    for k in range(1, 75):
        now = k * tick
        # callbacks: each sample met once the clock had reached its stamp
        for s in stream:
            if now - tick < s.stamp <= now:
                (callbacks.on_pose if s.kind == POSE else callbacks.on_imu)(
                    s.stamp, *s.values, s.stamp)
        outs['callbacks'].append(callbacks.tick(now))
        # take: the queue already holds what was stamped up to now + lag
        new = [s for s in stream[given:] if s.stamp <= now + lag]
        given += len(new)
        held.take(now, new, hold_ahead=True)
        outs['held'].append(held.tick(now))
        judged.take(now, new)
        outs['judged'].append(judged.tick(now))
    assert sum(o is not None for o in outs['callbacks']) > 70
    assert outs['held'] == outs['callbacks']
    # judged at the lagging clock, the newest samples look 70 ms ahead: refused
    assert sum(o is not None for o in outs['judged']) < 5
    assert 'in the future' in judged.reason


def test_a_sample_that_only_waited_for_a_late_tick_is_not_refused_as_old():
    sup = ControllerSupervisor({'input_timeout': 0.25})
    assert sup.take(10.0, [pose(9.98), imu(9.99)]) == []
    assert sup.tick(10.0) is not None
    # the node stalls 0.4 s: what queued meanwhile arrived after the take at 10.0
    stalled = [pose(10.0 + 0.02 * i) for i in range(1, 21)] + [
        imu(10.0 + 0.01 * i) for i in range(1, 41)]
    assert sup.take(10.4, stalled) == []
    assert sup.tick(10.4) is not None and sup.state == 'active'
    # one that was too old already at the previous take is refused, and says so
    reasons = sup.take(10.45, [pose(10.10), pose(10.44), imu(10.44)])
    assert len(reasons) == 1 and 'older than input_timeout' in reasons[0]
    assert '0.350 s ago' in reasons[0]
