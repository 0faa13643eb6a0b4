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
