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

"""The height above the ground from DISTANCE_SENSOR."""

import math

from pvtol_bridge.ground import DOWNWARD, RangeHeight, TIMEOUT
from pvtol_bridge.sender import mavlink
import pytest


def reading(cm, low=10, high=1000, orientation=DOWNWARD, quality=0):
    """Return a DISTANCE_SENSOR as pymavlink decodes it (distances in cm)."""
    return mavlink.MAVLink_distance_sensor_message(0, low, high, cm, 0, 0, orientation, 0,
                                                   signal_quality=quality)


def test_the_height_is_the_reading_above_the_grounds_less_the_tilt():
    ground = RangeHeight()
    ground.on_distance(0.0, reading(12))
    ground.level(0.05)
    assert ground.zero == pytest.approx(0.12)
    ground.on_distance(1.0, reading(162))
    assert ground.height(1.1) == pytest.approx(1.5)
    # tilted 20 degrees at the same height the beam is 1 / cos longer (1.72 m)
    ground.on_distance(2.0, reading(round(162 / math.cos(math.radians(20.0)))))
    assert ground.height(2.0, math.cos(math.radians(20.0))) == pytest.approx(1.5, abs=0.01)


def test_below_its_minimum_it_is_at_least_that_close_beyond_its_maximum_it_says_nothing():
    ground = RangeHeight()
    ground.on_distance(0.0, reading(0, low=20))       # on the ground, under its minimum
    ground.level(0.0)
    assert ground.zero == pytest.approx(0.20)
    ground.on_distance(0.5, reading(5, low=20))
    assert ground.height(0.5) == pytest.approx(0.0)
    ground.on_distance(1.0, reading(500, low=20))
    ground.on_distance(1.05, reading(65535, low=20))      # lw20-like: beyond its range
    assert ground.height(1.05) is None


def test_stale_sideways_or_invalid_readings_say_nothing():
    ground = RangeHeight()
    ground.on_distance(0.0, reading(10))
    ground.level(0.0)
    ground.on_distance(1.0, reading(110))
    assert ground.height(1.0 + TIMEOUT + 0.01) is None            # stale
    assert ground.height(0.99) is None                            # from the future
    ground.on_distance(2.0, reading(300, orientation=0))          # facing forward
    ground.on_distance(2.0, reading(300, quality=1))              # marked invalid
    assert ground.height(2.0) is None and ground.readings == 2
    ground.on_distance(3.0, reading(60))
    assert ground.height(3.0, float('nan')) == pytest.approx(0.5)


def test_without_a_reading_on_the_ground_there_is_no_zero():
    ground = RangeHeight()
    ground.level(0.0)                   # no sensor, or not yet: no zero
    ground.on_distance(1.0, reading(150))
    assert ground.zero is None and ground.height(1.0) is None


def test_out_of_range_right_after_a_reading_near_the_ground_is_under_its_minimum():
    # PX4 SIH: back on the ground 2 cm below where it stood, 655.35 m for 13 s
    ground = RangeHeight()
    ground.on_distance(0.0, reading(0, low=0, high=10000))
    ground.level(0.0)
    for i in range(1, 300):                               # 15 s at 20 Hz
        ground.on_distance(0.05 * i, reading(65535, low=0, high=10000))
    assert ground.height(0.05 * 299) == pytest.approx(0.0)
    # not after a gap: then it says nothing
    ground.on_distance(20.0, reading(65535, low=0, high=10000))
    assert ground.height(20.0) is None
    ground.on_distance(21.0, reading(65535, low=0, high=10000))
    assert ground.height(21.0) is None
