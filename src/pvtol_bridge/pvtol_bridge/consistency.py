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
Whether the autopilot's position estimate still agrees with its own velocity.

In STABILIZE, ACRO or attitude targets the bridge is the vehicle's position controller,
so it inherits the duty of a position mode's estimator failsafe: a position that jumps
or runs away is not the vehicle's, and chasing it flies the vehicle away.  PX4 SIH, with
its simulated baro and compass lost in flight ("No valid data from Baro 0"), let EKF2's
position move 0.1 m per 20 ms sample beyond what its velocity said (5 m/s), in jumps
of up to 47 m; the bridge chased it at its tilt limit and the vehicle flew 86 m away
(SIH's ground truth).  Healthy, the same EKF2's position moved at most 0.02 m per sample
beyond its velocity, and over half a second at most 0.34-0.44 m (three flights, take-off
included).

``EstimateCheck`` takes each LOCAL_POSITION_NED, stamped (``telemetry``), and keeps,
over the last ``WINDOW`` seconds, how far the position moved beyond the trapezoid
integral of its velocity, per axis (north, east, down); past ``limit`` metres it says
why (``fault``).  A gap in the samples longer than ``MAX_GAP``, or time going back (a
reboot), starts it afresh.  ``limit`` 0 checks nothing.  Pure: time is an argument.
"""

from collections import deque
import math

WINDOW = 0.5            #: [s] the gap is measured over this long
MAX_GAP = 0.25          #: [s] samples further apart are not integrated across
AXES = ('north', 'east', 'down')


class EstimateCheck:
    """The position against its velocity's integral; see the module docstring."""

    def __init__(self, limit=1.0, window=WINDOW):
        self.limit = limit
        self.window = window
        self.fault = ''                 #: why the window's estimate is not believed, or ''
        self.worst = 0.0                #: the largest gap seen [m] (diagnostics)
        self._track = deque()           #: (t, position, integral of velocity) per axis
        self._last = None               #: (t, position, velocity) of the last sample

    def measure(self, t, position, velocity):
        """Take a sample taken at ``t``: ``position`` [m] and ``velocity`` [m/s] (N, E, D)."""
        if self.limit <= 0.0 or not all(map(math.isfinite, (t, *position, *velocity))):
            return
        last = self._last
        if last is not None and not 0.0 < t - last[0] <= MAX_GAP:
            if t <= last[0] and t > last[0] - 1.0:
                return                  # out of order: ignored
            self._track.clear()         # a gap, or a reboot: afresh
            last = None
        if last is None:
            integral = (0.0, 0.0, 0.0)
        else:
            dt = t - last[0]
            integral = tuple(i + 0.5 * (v0 + v1) * dt for i, v0, v1 in
                             zip(self._track[-1][2], last[2], velocity))
        self._last = (t, tuple(position), tuple(velocity))
        self._track.append((t, tuple(position), integral))
        while self._track[0][0] < t - self.window:
            self._track.popleft()
        t0, p0, i0 = self._track[0]
        gaps = [(p - q) - (i - j) for p, q, i, j in zip(position, p0, integral, i0)]
        worst = max(range(3), key=lambda k: abs(gaps[k]))
        self.worst = max(self.worst, abs(gaps[worst]))
        if abs(gaps[worst]) > self.limit:
            self.fault = (f'the position moved {gaps[worst]:+.2f} m {AXES[worst]} beyond its '
                          f'velocity in {t - t0:.2f} s')
        else:
            self.fault = ''
