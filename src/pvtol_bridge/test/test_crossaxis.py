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

"""The out-of-plane hold: bounded, the right sign, and it holds a drifting axis."""

import math

from pvtol_bridge.crossaxis import cross_plane, CrossAxisConfig, CrossAxisHold
import pytest

G = 9.80665


def test_cross_plane_is_the_bodys_right_at_the_heading():
    assert cross_plane(0.0, 1.0, 0.0) == pytest.approx(1.0)      # heading north: east
    assert cross_plane(1.0, 0.0, math.pi / 2) == pytest.approx(-1.0)   # heading east


def test_it_holds_the_axis_against_a_push_with_a_bounded_roll():
    hold = CrossAxisHold()
    hold.reset(0.0)
    y, v, worst = 0.0, 0.3, 0.0                      # drifting sideways at 0.3 m/s
    for _ in range(1200):                            # 60 s at 20 Hz
        roll = hold.step(y, v)
        worst = max(worst, abs(roll))
        a = G * math.tan(roll) + 0.02                # a light steady breeze
        v += a * 0.05
        y += v * 0.05
    assert abs(v) < 0.01
    assert abs(y - 0.02 / hold.config.kp) < 0.01     # PD: breeze / kp
    assert worst <= math.radians(5.0) + 1e-12


def test_the_sign_leans_against_the_error():
    hold = CrossAxisHold()
    hold.reset(0.0)
    assert hold.step(1.0, 0.0) < 0.0                 # right of the plane: roll left
    assert hold.step(0.0, -1.0) > 0.0                # moving left: roll right
    assert abs(hold.step(100.0, 100.0)) == pytest.approx(math.radians(5.0))


def test_off_or_without_a_target_it_asks_nothing():
    hold = CrossAxisHold(CrossAxisConfig(enabled=False))
    hold.reset(0.0)
    assert hold.step(5.0, 1.0) == 0.0
    fresh = CrossAxisHold()
    assert fresh.step(5.0, 1.0) == 0.0
    fresh.reset(0.0)
    assert fresh.step(math.nan, 0.0) == 0.0


def test_bad_gains_are_refused():
    with pytest.raises(ValueError, match='kp'):
        CrossAxisConfig(kp=0.0)
    with pytest.raises(ValueError, match='20 degrees'):
        CrossAxisConfig(max_angle=math.radians(30.0))
