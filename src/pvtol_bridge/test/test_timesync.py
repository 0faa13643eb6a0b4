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

"""The boot-clock offset: jitter, a floor delay, drift, a reboot; never a future stamp."""

import math
import random

from pvtol_bridge.timesync import BootClock
import pytest


def stream(clock, t0, n, boot0=0.0, period=0.02, floor=0.0005, jitter=0.03, seed=1,
           drift=0.0):
    """Stamp samples taken every ``period`` s that arrive after floor + a jittery delay."""
    rng = random.Random(seed)
    out = []
    for i in range(n):
        taken = t0 + i * period
        boot_ms = (boot0 + i * period * (1.0 + drift)) * 1000.0
        arrival = taken + floor + rng.expovariate(1.0 / jitter) * (rng.random() < 0.5)
        out.append((taken, arrival, clock.stamp(arrival, boot_ms)))
    return out


def test_stamps_are_the_sample_times_within_the_floor_delay_despite_jitter():
    clock = BootClock()
    samples = stream(clock, 100.0, 500)
    assert samples[0][2] == samples[0][1]                    # first: its arrival
    errors = [stamp - taken for taken, _, stamp in samples[50:]]
    assert max(abs(e) for e in errors) < 0.001               # within 1 ms of the truth
    assert all(stamp <= arrival for _, arrival, stamp in samples)
    ages = [arrival - taken for taken, arrival, _ in samples]
    assert max(ages) > 0.05                                  # the jitter was real


def test_a_reboot_starts_afresh_and_resettles_within_two_seconds():
    clock = BootClock()
    stream(clock, 100.0, 300, boot0=500.0)
    after = stream(clock, 106.0, 300, boot0=0.0, seed=2)      # time_boot_ms back to 0
    assert clock.reboots == 1
    settled = [stamp - taken for taken, _, stamp in after if taken >= 108.0]
    assert max(abs(e) for e in settled) < 0.001
    assert all(stamp <= arrival for _, arrival, stamp in after)


def test_it_follows_the_drift_between_the_clocks():
    clock = BootClock(window=5.0)
    samples = stream(clock, 0.0, 6000, drift=50e-6)            # 50 ppm, 2 minutes
    late = [stamp - taken for taken, _, stamp in samples[-500:]]
    assert max(abs(e) for e in late) < 0.001


def test_non_finite_input_gives_the_arrival():
    clock = BootClock()
    assert clock.stamp(5.0, math.nan) == 5.0
    assert math.isnan(clock.stamp(math.nan, 100.0))
    with pytest.raises(ValueError):
        BootClock(window=0.0)


def test_it_follows_a_clock_that_runs_slower_than_ours():
    # PX4 SITL in lockstep with SIH on a loaded machine: 0.91 of real time (measured)
    clock = BootClock()
    samples = stream(clock, 0.0, 3000, drift=-0.09)             # 60 s at 50 Hz
    late = [stamp - taken for taken, _, stamp in samples[-1500:]]
    assert max(abs(e) for e in late) < 0.003                   # a 10 s window: 0.9 s
    assert clock.skew == pytest.approx(0.09, abs=0.002)
    assert all(stamp <= arrival for _, arrival, stamp in samples)
    assert clock.reboots == 0


def test_it_follows_a_clock_whose_rate_changes():
    # PX4 SITL after arming: 6 % slow for 6 s, then as fast as ours (measured, roughly)
    clock = BootClock()
    slow = stream(clock, 0.0, 400, drift=-0.06)                  # 8 s
    boot0 = 400 * 0.02 * 0.94
    after = stream(clock, 8.0, 1000, boot0=boot0, seed=2)       # 20 s at our rate
    errors = [stamp - taken for taken, _, stamp in slow[150:] + after]
    # placed at the window's oldest minimum, the line stamped 0.38 s too old on PX4; now
    # only the slope's lag shows, on the safe side (too new, never after the arrival)
    assert min(errors) > -0.005 and max(errors) < 0.04
    late = [stamp - taken for taken, _, stamp in after if taken > 20.0]
    assert max(abs(e) for e in late) < 0.003
    assert all(stamp <= arrival for _, arrival, stamp in slow + after)


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_a_lockstep_clock_whose_rate_wanders_never_looks_stale(seed):
    # PX4 SITL on a loaded machine (measured 2026-12-18 in 2 s pieces: 0.87-0.99 of real
    # time, changing from one piece to the next), and a drop to 0.8 as it arms: every
    # stamp must stay well inside the controller's 0.25 s input timeout
    rng = random.Random(seed)
    clock, t, boot, samples = BootClock(), 0.0, 0.0, []
    for piece in range(30):                                     # 60 s
        rate = 0.8 if piece == 10 else rng.uniform(0.87, 0.99)
        part = stream(clock, t, 100, boot0=boot, drift=rate - 1.0, seed=seed * 100 + piece)
        samples += part
        t, boot = t + 2.0, boot + 2.0 * rate
    errors = [stamp - taken for taken, _, stamp in samples[250:]]
    assert min(errors) > -0.15 and max(errors) < 0.1
    assert all(stamp <= arrival for _, arrival, stamp in samples)
    assert clock.reboots == 0


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_a_lockstep_clock_that_drops_to_six_tenths_never_looks_stale(seed):
    # PX4 SITL, a loaded machine, 83 s into a flight (measured 2026-12-18): its clock ran
    # at 0.6 of real time for about 1.5 s, still sending 50 Hz of its own time (30 Hz of
    # ours); the line's bound by the newest 20 samples spanned 0.66 s, so the stamps
    # aged to 0.29 s and the controller stopped on stale input
    rng = random.Random(seed)
    clock, t, boot, samples = BootClock(), 0.0, 0.0, []
    for piece in range(20):                                     # 2 s pieces
        rate = 0.6 if piece == 12 else rng.uniform(0.9, 0.99)
        n = int(round(2.0 * rate / 0.02))
        part = stream(clock, t, n, boot0=boot, period=0.02 / rate, drift=rate - 1.0,
                      seed=seed * 100 + piece)
        samples += part
        t, boot = t + n * 0.02 / rate, boot + n * 0.02
    errors = [stamp - taken for taken, _, stamp in samples[250:]]
    assert min(errors) > -0.15 and max(errors) < 0.1
    assert all(stamp <= arrival for _, arrival, stamp in samples)


def test_a_repeated_boot_time_keeps_a_bounded_memory_and_stamps_before_arrival():
    clock = BootClock()
    stamps = [(arrival, clock.stamp(arrival, 1000.0)) for arrival in
              (5.0 + 0.02 * i for i in range(1000))]
    assert len(clock._recent) <= 100
    assert all(stamp <= arrival for arrival, stamp in stamps)
