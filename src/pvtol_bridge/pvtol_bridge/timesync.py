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
The autopilot's clock on ours: when a telemetry sample was taken.

ATTITUDE and LOCAL_POSITION_NED carry ``time_boot_ms``, the autopilot's time since its
boot.  The bridge stamps each sample with that moment on its own clock, so the
controller times its observer (66) by when the vehicle was measured, not by when the
sample happened to be read.  The offset between the clocks is estimated with a
minimum-delay filter: every sample gives ``arrival - boot``, which is the offset plus
a transport delay that is never negative, so the smallest value over a sliding window
is the offset plus the smallest delay seen (on one machine a fraction of a
millisecond; over a radio link its latency floor, which is the age the controller
should assume anyway).  Jitter only ever adds delay, so it cannot pull the estimate.

Rules:

- a stamp is never later than the sample's arrival (nothing is stamped in the future);
- the first sample is stamped with its arrival (the delay is not known yet);
- an autopilot reboot (``time_boot_ms`` going back by more than ``reboot_jump``, or an
  offset that moves by more than that) starts the estimate afresh;
- the window (``window`` seconds of samples) lets the estimate follow the slow drift
  between two crystal clocks (tens of ppm: a millisecond in a minute).

Pure: times in, times out; the caller's clock is the reference (monotonic).
"""

from collections import deque
import math


class BootClock:
    """Minimum-delay estimate of (our clock - the autopilot's boot clock)."""

    def __init__(self, window=10.0, reboot_jump=1.0):
        if not (math.isfinite(window) and window > 0.0 and reboot_jump > 0.0):
            raise ValueError('window and reboot_jump must be positive')
        self.window = window
        self.reboot_jump = reboot_jump
        self.offset = None            #: the estimate [s]: our time = boot time + offset
        self.reboots = 0
        self._last_boot = None
        self._candidates = deque()    #: (arrival, arrival - boot), the window's minima

    def reset(self):
        """Forget the estimate (a new vehicle, a new link)."""
        self.offset = None
        self._last_boot = None
        self._candidates.clear()

    def stamp(self, arrival, boot_ms):
        """
        Return the time on our clock at which the sample of ``boot_ms`` was taken.

        ``arrival`` [s, our clock] is when it was read.  Non-finite input gives the
        arrival itself (no better guess, never a wrong one).
        """
        if not (math.isfinite(arrival) and math.isfinite(boot_ms)):
            return arrival
        boot = boot_ms / 1000.0
        if self._last_boot is not None and boot < self._last_boot - self.reboot_jump:
            self._restart()
        self._last_boot = boot
        delay = arrival - boot
        if self.offset is not None and delay < self.offset - self.reboot_jump:
            self._restart()                  # the clock jumped: a reboot we missed
        candidates = self._candidates
        while candidates and candidates[-1][1] >= delay:
            candidates.pop()                 # a monotone queue of the window's minima
        candidates.append((arrival, delay))
        while candidates[0][0] < arrival - self.window:
            candidates.popleft()
        self.offset = candidates[0][1]
        return min(arrival, boot + self.offset)

    def _restart(self):
        self.reboots += 1
        self.offset = None
        self._candidates.clear()
