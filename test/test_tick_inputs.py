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
The controller's inputs taken at the tick give the commands a callback per sample gave.

A recorded input stream: the sim stepper and the controller supervisor flown in closed
loop the way the node flew before issue 19, with a callback per pose (50 Hz) and imu
(100 Hz) sample at its arrival (transport delays drawn per sample, a few late ones, the
tick itself late by up to 1.5 ms) and faults on the way: a non-finite pose and imu, a
0.4 s blackout, a sample stamped in the future, one delivered long after it was taken.
Every arrival and every tick, with its command, is recorded.  The record is then
replayed through ``ControllerSupervisor.take``: the samples queued between two ticks,
taken at the tick, in stamp order; once with their arrival times (the node's callbacks
path) and once without (the take path, judged at the tick).  Each tick's command must
be the recorded one, exactly.
"""

import heapq
import math
import random

from pvtol_control.core import frames
from pvtol_control.nodes.supervisor import ControllerSupervisor
from pvtol_control.nodes.tickinputs import IMU, POSE, Sample
from pvtol_sim.plant import SimConfig
from pvtol_sim.stepper import SimStepper
import pytest

TICK = 0.05
SECONDS = 20.0
BLACKOUT = (8.0, 8.4)


def _delay(rng):
    """Transport and executor delay of one message [s]: mostly ~1 ms, 2 % of them late."""
    late = rng.random() < 0.02
    return 0.0003 + rng.expovariate(1.0 / 0.0008) + (rng.uniform(0.005, 0.02) if late else 0.0)


def record(seconds=SECONDS, seed=7):
    """
    Fly the callback-per-sample controller in closed loop; return what happened.

    The record is a list, in the order things happened, of ('sample', Sample with its
    arrival time in ``received``) and ('tick', t, ControlOutput or None, state).
    """
    rng = random.Random(seed)
    stepper = SimStepper(SimConfig.from_params({
        'pose_noise_m': 0.002, 'pitch_noise_rad': 0.002, 'gyro_noise_rad_s': 0.01,
        'seed': 3}))
    sup = ControllerSupervisor()
    events, seq, out = [], [0], []

    def at(t, kind, payload=None):
        seq[0] += 1
        heapq.heappush(events, (t, seq[0], kind, payload))

    def published(sample):
        if not (BLACKOUT[0] <= sample.stamp < BLACKOUT[1]):
            at(sample.stamp + _delay(rng), 'arrive', sample)

    at(stepper.tick_period, 'sim')
    k = 1
    at(k * TICK + rng.uniform(0.0, 0.0015), 'tick')
    faults = {5.0: 'nan pose', 11.0: 'future pose', 13.0: 'old pose', 15.0: 'inf imu'}
    while events:
        t, _, kind, payload = heapq.heappop(events)
        if t > seconds:
            break
        if kind == 'sim':
            tick = stepper.tick()
            for ts, x, z, pitch in tick.poses:
                published(Sample(ts, POSE, (x, z, pitch)))
            for ts, rate, _ in tick.imus:
                published(Sample(ts, IMU, (rate,)))
            for when in [w for w in faults if w <= tick.t]:
                fault = faults.pop(when)
                if fault == 'nan pose':
                    at(tick.t + 0.001, 'arrive', Sample(tick.t, POSE, (math.nan, 0.1, 0.0)))
                elif fault == 'future pose':
                    at(tick.t + 0.001, 'arrive', Sample(tick.t + 0.3, POSE, (0.0, 0.1, 0.0)))
                elif fault == 'old pose':
                    at(tick.t + 0.001, 'arrive', Sample(tick.t - 0.6, POSE, (0.0, 0.1, 0.0)))
                else:
                    at(tick.t + 0.001, 'arrive', Sample(tick.t, IMU, (math.inf,)))
            at(t + stepper.tick_period, 'sim')
        elif kind == 'arrive':
            sample = payload._replace(received=t)
            out.append(('sample', sample))
            if sample.kind == POSE:
                sup.on_pose(t, *sample.values, sample.stamp)
            else:
                sup.on_imu(t, *sample.values, sample.stamp)
        elif kind == 'tick':
            command = sup.tick(t)
            out.append(('tick', t, command, sup.state))
            if command is not None:
                at(t + _delay(rng), 'command', command)
            k += 1
            at(k * TICK + rng.uniform(0.0, 0.0015), 'tick')
        else:                                     # the command reaches the plant
            stepper.command(frames.u1_from_thrust_accel(payload.accel_z), payload.pitch_accel)
    return out


def replay(recorded, with_arrival=True, drain=None):
    """Replay ``recorded`` through take(); return [(t, command, state)] per tick."""
    sup = ControllerSupervisor()
    queued, out = [], []
    for entry in recorded:
        if entry[0] == 'sample':
            sample = entry[1]
            queued.append(sample if with_arrival else sample._replace(received=None))
            continue
        t = entry[1]
        sup.take(t, drain(queued) if drain else queued)
        queued = []
        out.append((t, sup.tick(t), sup.state))
    return out


@pytest.fixture(scope='module')
def recorded():
    return record()


def ticks_of(recorded):
    return [(e[1], e[2], e[3]) for e in recorded if e[0] == 'tick']


def test_the_record_is_a_flight_with_faults_in_it(recorded):
    ticks = ticks_of(recorded)
    samples = [e[1] for e in recorded if e[0] == 'sample']
    assert len(ticks) == pytest.approx(SECONDS / TICK, abs=2)
    assert sum(s.kind == POSE for s in samples) == pytest.approx(50 * (SECONDS - 0.4), abs=5)
    assert sum(s.kind == IMU for s in samples) == pytest.approx(100 * (SECONDS - 0.4), abs=5)
    commands = [c for _, c, _ in ticks if c is not None]
    assert len(commands) > 0.9 * len(ticks)
    states = {s for _, _, s in ticks}
    assert {'active', 'stale', 'refused'} <= states, states
    assert any(any(c.saturated) for c in commands)       # the law is not idling
    pitch = [s.values[2] for s in samples if s.kind == POSE and math.isfinite(s.values[0])]
    assert min(pitch) < math.radians(-5.0)               # the paper's -6 degree start
    # several samples wait for most ticks: the queue is doing something
    between = []
    count = 0
    for e in recorded:
        if e[0] == 'sample':
            count += 1
        else:
            between.append(count)
            count = 0
    assert sorted(between)[len(between) // 2] >= 7


@pytest.mark.parametrize('with_arrival', [True, False], ids=['callbacks', 'take'])
def test_taken_at_the_tick_the_commands_are_the_recorded_ones(recorded, with_arrival):
    expected = ticks_of(recorded)
    got = replay(recorded, with_arrival)
    assert len(got) == len(expected)
    differ = [(t, a, b) for (t, a, _), (_, b, _) in zip(expected, got) if a != b]
    assert differ == [], f'{len(differ)} ticks differ, first at t = {differ[0][0]:.3f}'
    if with_arrival:       # judged at their arrivals, even the states are the same
        assert [s for _, _, s in got] == [s for _, _, s in expected]


def test_the_comparison_sees_a_wrong_drain(recorded):
    """Only the oldest sample of each input per tick: the commands must differ."""
    def oldest_only(samples):
        first = {}
        for s in samples:
            first.setdefault(s.kind, s)
        return list(first.values())

    expected = ticks_of(recorded)
    got = replay(recorded, True, oldest_only)
    differ = sum(a != b for (_, a, _), (_, b, _) in zip(expected, got))
    assert differ > len(expected) // 2
