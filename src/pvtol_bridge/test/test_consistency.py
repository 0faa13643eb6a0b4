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

"""The autopilot's position against its own velocity."""

import math
import random

from pvtol_bridge.consistency import EstimateCheck
import pytest


def fly(check, seconds, velocity, slip=(0.0, 0.0, 0.0), t0=0.0, p0=(0.0, 0.0, 0.0),
        noise=0.0, rng=None, rate=50.0):
    """Feed ``seconds`` of samples moving at ``velocity`` plus ``slip`` unexplained."""
    t, p, faults = t0, list(p0), []
    for _ in range(int(seconds * rate)):
        t += 1.0 / rate
        p = [x + (v + s) / rate for x, v, s in zip(p, velocity, slip)]
        seen = [x + (rng.gauss(0.0, noise) if rng else 0.0) for x in p]
        check.measure(t, seen, velocity)
        faults.append(check.fault)
    return t, p, faults


def test_a_healthy_estimate_passes_with_ekf2s_velocity_error_and_noise():
    # PX4 SIH healthy: velocity off by up to 0.3 m/s against the position, 2 cm noise
    check = EstimateCheck(1.0)
    _, _, faults = fly(check, 60.0, (0.5, -0.2, 0.0), slip=(0.3, -0.3, 0.1),
                       noise=0.02, rng=random.Random(1))
    assert not any(faults) and check.worst < 0.3


def test_the_position_running_away_from_its_velocity_is_a_fault_within_a_quarter_second():
    # PX4 SIH, its baro and compass lost: 0.1 m per 20 ms sample beyond its velocity
    check = EstimateCheck(1.0)
    t, p, _ = fly(check, 5.0, (0.0, 0.0, 0.0))
    _, _, faults = fly(check, 1.0, (-0.9, 0.0, 0.0), slip=(0.0, -5.0, 0.0), t0=t, p0=p)
    first = faults.index(next(f for f in faults if f))
    assert first * 0.02 < 0.25
    assert faults[first].startswith('the position moved -1.1') and 'm east beyond' in faults[first]


def test_one_jump_of_a_reset_past_the_limit_is_a_fault_and_passes_the_window():
    check = EstimateCheck(1.0)
    t, p, _ = fly(check, 2.0, (0.0, 0.0, 0.0))
    check.measure(t + 0.02, (p[0], p[1], p[2] + 1.5), (0.0, 0.0, 0.0))
    assert 'down' in check.fault
    t, p, faults = fly(check, 1.0, (0.0, 0.0, 0.0), t0=t + 0.02, p0=(p[0], p[1], p[2] + 1.5))
    assert faults[-1] == ''                 # half a second later the window is past it
    check.measure(t + 0.02, (p[0] + 0.5, p[1], p[2]), (0.0, 0.0, 0.0))
    assert check.fault == ''                # half a metre: within the limit


def test_gaps_reboots_bad_samples_and_a_zero_limit():
    check = EstimateCheck(1.0)
    t, p, _ = fly(check, 1.0, (1.0, 0.0, 0.0))
    check.measure(t + 1.0, (p[0] + 5.0, 0.0, 0.0), (1.0, 0.0, 0.0))    # after a gap: afresh
    assert check.fault == ''
    check.measure(0.5, (50.0, 0.0, 0.0), (0.0, 0.0, 0.0))               # a reboot: afresh
    assert check.fault == ''
    check.measure(0.52, (math.nan, 0.0, 0.0), (0.0, 0.0, 0.0))          # ignored
    check.measure(0.54, (52.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert check.fault != ''
    off = EstimateCheck(0.0)
    off.measure(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    off.measure(0.02, (9.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert off.fault == '' and off.worst == 0.0


@pytest.mark.parametrize('rate', [10.0, 50.0])
def test_the_limit_is_what_it_says_at_any_rate(rate):
    for slip, expected in ((1.8, ''), (2.2, 'fault')):      # over 0.5 s: 0.9 m and 1.1 m
        check = EstimateCheck(1.0)
        _, _, faults = fly(check, 3.0, (0.0, 0.0, 0.0), slip=(slip, 0.0, 0.0), rate=rate)
        assert any(faults) == (expected == 'fault'), (slip, rate, check.worst)
