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
The height above the ground from a downward range sensor (DISTANCE_SENSOR), if any.

The hover estimate must know when the ground holds the vehicle up (``hover``: lift-off,
the ground band).  The autopilot's position is a poor witness there: PX4 SIH's EKF2
read 0.16-0.38 m above the take-off point for up to 15 s with the vehicle back on the
ground after a low bounce (against SIH's ground truth, in five flights), and
0.4-0.7 m after a landing; the hover estimate, taking a vehicle at rest with less than
hover thrust for one hovering, sank 4-7 % and held it there.  A range sensor measures
that height directly (SIH has one, perfect, published at 50 Hz; a real one has a
minimum range, below which it reads its minimum or nothing).

``RangeHeight`` takes each DISTANCE_SENSOR that faces down (MAV_SENSOR_ROTATION_PITCH_270)
and is not marked invalid (signal_quality 1); a reading below the sensor's minimum
is taken as the minimum (the vehicle is at least that close), one beyond its maximum
as no reading, unless it follows within ``TIMEOUT`` a reading (or such a reading) below
``NEAR``: no vehicle leaves its sensor's range upward that fast, so it is under the
minimum (SIH, with the vehicle back on the ground 2 cm below where it stood, read
655.35 m, its out-of-range value, for 13 s).  ``level`` takes the reading of a vehicle
standing on the ground as the ground's zero (the sensor sits above its feet);
``height`` is then the newest reading, younger than ``timeout``, times cos(tilt) (the
beam leans with the vehicle), less that zero; None without a zero or a fresh reading,
and the bridge falls back on the position.  Pure: time is an argument.
"""

import math

DOWNWARD = 25           #: MAV_SENSOR_ROTATION_PITCH_270
INVALID_QUALITY = 1     #: DISTANCE_SENSOR signal_quality: 0 unknown, 1 invalid, 100 perfect
TIMEOUT = 0.3           #: [s] an older reading says nothing
NEAR = 0.5              #: [m] out of range within ``TIMEOUT`` of a reading below this: under it


class RangeHeight:
    """The height above the ground by a downward range sensor; see the module docstring."""

    def __init__(self, timeout=TIMEOUT):
        self.timeout = timeout
        self.zero = None        #: [m] the reading of the vehicle on the ground
        self.readings = 0       #: downward readings taken
        self._last = None       #: (receive time, distance [m])

    def on_distance(self, now, msg):
        """Take a DISTANCE_SENSOR received at ``now`` (other orientations are ignored)."""
        if msg.orientation != DOWNWARD or msg.signal_quality == INVALID_QUALITY:
            return
        distance, low, high = (0.01 * v for v in (
            msg.current_distance, msg.min_distance, msg.max_distance))
        if not all(map(math.isfinite, (now, distance, low, high))):
            return
        if high > low and distance > high:
            last = self._last
            if last is not None and last[1] < NEAR and now - last[0] <= self.timeout:
                distance = low          # out of range from near the ground: under it
            else:
                self._last = None       # beyond its range: no reading
                return
        self._last = (now, max(distance, low))
        self.readings += 1

    def fresh(self, now):
        """Return the newest reading [m] if younger than ``timeout``, else None."""
        if self._last is None or not 0.0 <= now - self._last[0] <= self.timeout:
            return None
        return self._last[1]

    def level(self, now, cos_tilt=1.0):
        """Take the fresh reading as the ground's zero: the vehicle stands on the ground."""
        reading = self.fresh(now)
        self.zero = None if reading is None else reading * _cos(cos_tilt)

    def height(self, now, cos_tilt=1.0):
        """Return the height [m] above the ground, or None (no zero, no fresh reading)."""
        reading = self.fresh(now)
        if reading is None or self.zero is None:
            return None
        return reading * _cos(cos_tilt) - self.zero


def _cos(cos_tilt):
    return max(0.0, min(1.0, cos_tilt)) if math.isfinite(cos_tilt) else 1.0
