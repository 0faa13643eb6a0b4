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

"""The plane's telemetry: the horizontal velocity from the position's slope (PX4 SIH)."""

import math
import random
from types import SimpleNamespace

from pvtol_bridge.telemetry import PlaneTelemetry
import pytest


def _attitude(ms):
    return SimpleNamespace(roll=0.0, pitch=0.0, yaw=0.0, rollspeed=0.0, pitchspeed=0.0,
                           time_boot_ms=ms)


def _fly(window, seconds=20.0, seed=4):
    """Fly 0.3 sin(0.5 t) m north, the reported velocity off by a slow 0.3 m/s."""
    rng = random.Random(seed)
    tel = PlaneTelemetry(velocity_window=window)
    bias, errors = 0.0, []
    for i in range(int(seconds * 50)):
        t = i * 0.02
        bias += -bias * 0.02 / 4.0 + rng.gauss(0.0, 0.3 * math.sqrt(2 * 0.02 / 4.0))
        north = 0.3 * math.sin(0.5 * t) + rng.gauss(0.0, 0.005)
        v_true = 0.15 * math.cos(0.5 * t)
        ms = int(t * 1000)
        tel.on_attitude(t, _attitude(ms))
        msg = SimpleNamespace(x=north, y=0.0, z=-1.5, vx=v_true + bias, vy=0.0, vz=0.1,
                              time_boot_ms=ms)
        sample = tel.on_position(t, msg)
        if t > 2.0:
            errors.append(tel.velocity()[0] - v_true)
    return tel, sample, errors


def test_the_autopilots_velocity_by_default():
    tel, sample, errors = _fly(0.0)
    assert max(abs(e) for e in errors) > 0.2            # its error, passed on
    assert sample.vz == pytest.approx(-0.1)


def test_the_positions_slope_over_the_window_instead():
    tel, sample, errors = _fly(0.5)
    rms = math.sqrt(sum(e * e for e in errors) / len(errors))
    # a 0.25 s lag on 0.15 m/s at 0.5 rad/s is 0.02 m/s; the position's noise adds less
    assert rms < 0.03 and max(abs(e) for e in errors) < 0.06
    assert sample.vx == pytest.approx(tel.velocity()[0])
    assert sample.vz == pytest.approx(-0.1)             # the vertical stays the autopilot's


def _rates(cutoff, rates, period=0.02, start_ms=1000):
    """Feed ATTITUDEs with these pitch rates [rad/s, MAVLink]; return the rates seen (ROS)."""
    tel = PlaneTelemetry(rate_cutoff=cutoff)
    seen = []
    for i, rate in enumerate(rates):
        ms = start_ms + int(round(i * period * 1000))
        msg = SimpleNamespace(roll=0.0, pitch=0.0, yaw=0.0, rollspeed=0.0, pitchspeed=rate,
                              time_boot_ms=ms)
        seen.append(tel.on_attitude(i * period, msg).pitch_rate)
    return tel, seen


def test_without_a_cutoff_the_pitch_rate_is_the_autopilots():
    _, seen = _rates(0.0, [0.0, 0.3, -0.2, 0.1])
    assert seen == [-0.0, -0.3, 0.2, -0.1]             # ROS sign: nose down positive


def test_the_cutoff_is_a_first_order_low_pass_on_the_samples_times():
    # a step of 0.1 rad/s at 50 Hz through 2 Hz: 1 - exp(-2 pi 2 t) at each sample
    _, seen = _rates(2.0, [0.0] + [0.1] * 50)
    for i in (1, 4, 10, 25):
        expected = 0.1 * (1.0 - math.exp(-2.0 * math.pi * 2.0 * 0.02 * i))
        assert -seen[i] == pytest.approx(expected, rel=1e-9)
    assert -seen[4] == pytest.approx(0.0634, abs=2e-4)     # about one time constant: 63 %


def test_the_cutoff_takes_the_gyros_noise_off():
    # white noise at 50 Hz through a 2 Hz first order: variance k / (2 - k) of it
    rng = random.Random(7)
    _, seen = _rates(2.0, [rng.gauss(0.0, 0.035) for _ in range(20000)])
    k = 1.0 - math.exp(-2.0 * math.pi * 2.0 * 0.02)
    std = math.sqrt(sum(s * s for s in seen[100:]) / len(seen[100:]))
    assert std == pytest.approx(0.035 * math.sqrt(k / (2.0 - k)), rel=0.05)
    assert std < 0.013                  # PX4 SIH's 0.035 rad/s within (65)'s d = 0.03


def test_a_gap_restarts_the_filter_and_a_repeat_keeps_it():
    tel = PlaneTelemetry(rate_cutoff=2.0)

    def feed(t, ms, rate):
        msg = SimpleNamespace(roll=0.0, pitch=0.0, yaw=0.0, rollspeed=0.0, pitchspeed=rate,
                              time_boot_ms=ms)
        return tel.on_attitude(t, msg).pitch_rate

    assert feed(0.0, 1000, 0.0) == 0.0
    assert feed(0.02, 1020, 0.1) == pytest.approx(-0.1 * (1 - math.exp(-0.08 * math.pi)))
    assert feed(0.021, 1020, 0.5) == pytest.approx(-0.1 * (1 - math.exp(-0.08 * math.pi)))
    assert feed(1.0, 2000, 0.3) == pytest.approx(-0.3)     # 0.98 s later: the rate itself


def test_with_a_tracker_the_rate_loses_the_corrections_rate():
    # the pitch the controller sees is the autopilot's less the correction: so is its rate
    # (a gyro error the AHRS integrated into its pitch is the correction's rate)
    tel = PlaneTelemetry()
    tel.pitch_correction_rate = 0.02
    msg = SimpleNamespace(roll=0.0, pitch=0.0, yaw=0.0, rollspeed=0.0, pitchspeed=0.05,
                          time_boot_ms=1000)
    assert tel.on_attitude(0.0, msg).pitch_rate == pytest.approx(-0.03)    # ROS sign
    assert tel.plane_pitch_rate() == pytest.approx(-0.03)
