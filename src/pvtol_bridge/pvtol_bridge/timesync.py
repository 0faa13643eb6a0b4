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
  between two crystal clocks (tens of ppm: a millisecond in a minute);
- and a clock that runs at another *rate* than ours: PX4 SITL in lockstep with SIH
  keeps its own time, and on a loaded machine it ran at 0.91 of real time (measured
  2026-12-18: 22.9 s of time_boot_ms in 25.1 s), so ``arrival - boot`` grows by 9 ms
  every 100 ms and the smallest value of a 10 s window would stamp every sample up to
  0.9 s too old.  So the window is cut into ``bucket``-long pieces, the smallest delay
  of each kept, and the offset is the line under those minima: its slope the least
  squares one of the minima (the rate difference, at most ``max_skew``), placed at the
  lowest of them; with less than ``MIN_BUCKETS`` of them, the plain minimum;
- and a rate that changes: PX4 SITL's ran slower while it booted and armed than later
  (measured 2026-12-18: arrival - boot grew 6 % for 6 s after arming, then the fitted
  slope fell to 3 % and the line, placed at the window's oldest minimum, stamped every
  sample 0.38 s too old: the controller stopped on stale input).  So the line is
  placed at the lowest minimum of the last ``anchor`` seconds only; a slope that lags
  a change costs at most its error times ``anchor``;
- and a rate that wanders: on a loaded machine PX4 SITL's ran at 0.87-0.99 of real time,
  changing every second or two (measured 2026-12-18), and the slope never caught up:
  stamps up to 0.2 s too old, and flights stopped on stale input a second after
  arming.  So the line never stands more than ``LAG`` (50 ms) below the plain smallest
  delay of the samples of the last ``RECENT`` seconds of the autopilot's time, which is
  too old by at most that span (on our clock) times the rate difference, whatever the
  slope.  The span is the autopilot's time, not a count of samples nor our time: 83 s
  into a flight PX4 SITL's clock ran at 0.6 of real time for 1.5 s, still sending 50 Hz
  of its own time (30 Hz of ours), and the newest 20 samples (the bound before) spanned
  0.66 s of ours: stamps aged to 0.29 s and the controller stopped on stale input.
  0.1 s of its time is 0.17 s of ours at 0.6, 0.07 s of age beyond ``LAG``; and one
  late arrival does not empty the span (samples come in the order they were taken).

Pure: times in, times out; the caller's clock is the reference (monotonic).
"""

from collections import deque
import math


MIN_BUCKETS = 4           #: bucket minima needed before the rate difference is fitted
RECENT = 0.1              #: [s, autopilot] the newest samples whose minimum bounds the lag
LAG = 0.05                #: [s] how far the line may lag that minimum
RECENT_MAX = 100          #: the most samples kept for that minimum


class BootClock:
    """Minimum-delay estimate of (our clock - the autopilot's boot clock), rate included."""

    def __init__(self, window=10.0, reboot_jump=1.0, bucket=0.5, max_skew=0.2, anchor=1.5):
        if not (math.isfinite(window) and window > 0.0 and reboot_jump > 0.0):
            raise ValueError('window and reboot_jump must be positive')
        if not (0.0 < bucket <= window and 0.0 <= max_skew < 1.0):
            raise ValueError('bucket must be in (0, window] and max_skew in [0, 1)')
        if not (math.isfinite(anchor) and anchor > 0.0):
            raise ValueError('anchor must be positive')
        self.window = window
        self.anchor = anchor
        self.reboot_jump = reboot_jump
        self.bucket = bucket
        self.max_skew = max_skew
        self.offset = None            #: the estimate [s] at the last sample: ours = boot + it
        self.skew = 0.0               #: d offset / d our time: the clocks' rate difference
        self.reboots = 0
        self._last_boot = None
        self._buckets = deque()       #: [start, arrival, smallest arrival - boot] per bucket
        #: the newest samples' (boot, arrival - boot); a count bound too, should an
        #: autopilot repeat one time_boot_ms
        self._recent = deque(maxlen=RECENT_MAX)
        self._at = None               #: the arrival ``offset`` is for

    def reset(self):
        """Forget the estimate (a new vehicle, a new link)."""
        self.offset = None
        self.skew = 0.0
        self._last_boot = None
        self._buckets.clear()
        self._recent.clear()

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
        if self.offset is not None and delay < self.predict(arrival) - self.reboot_jump:
            self._restart()                  # the clock jumped: a reboot we missed
        buckets = self._buckets
        if buckets and arrival - buckets[-1][0] < self.bucket:
            if delay < buckets[-1][2]:
                buckets[-1][1:] = [arrival, delay]
        else:
            buckets.append([arrival, arrival, delay])
            while buckets[0][0] < arrival - self.window:
                buckets.popleft()
            self.skew = self._slope()
        line = min(d + self.skew * (arrival - a) for start, a, d in buckets
                   if start >= arrival - self.anchor or start == buckets[-1][0])
        # the plain minimum of the last RECENT (autopilot) seconds is that span times the
        # rate difference too old, whatever the slope: the line never stays more than
        # LAG below it (within LAG the line rules, smooth from sample to sample)
        recent = self._recent
        recent.append((boot, delay))
        while recent[0][0] < boot - RECENT:
            recent.popleft()
        self.offset = max(line, min(d for _, d in recent) - LAG)
        self._at = arrival
        taken = boot + self.offset                  # the line at the arrival, then at
        taken -= self.skew * (arrival - taken)      # the moment the sample was taken
        return min(arrival, taken)

    def predict(self, arrival):
        """Return the offset the estimate gives at ``arrival`` (None before any sample)."""
        if self.offset is None:
            return None
        return self.offset + self.skew * (arrival - self._at)

    def _slope(self):
        """
        Return the rate difference: the median slope between the complete buckets' minima.

        The median of the pairwise slopes (Theil-Sen), so a bucket whose samples all came
        late does not tilt it; 0 with fewer than ``MIN_BUCKETS``; within ``max_skew``.
        """
        points = [(a, d) for _, a, d in list(self._buckets)[:-1]]
        if len(points) < MIN_BUCKETS:
            return 0.0
        slopes = sorted((d2 - d1) / (a2 - a1) for i, (a1, d1) in enumerate(points)
                        for a2, d2 in points[i + 1:] if a2 > a1)
        if not slopes:
            return 0.0
        n = len(slopes)
        median = slopes[n // 2] if n % 2 else 0.5 * (slopes[n // 2 - 1] + slopes[n // 2])
        return max(-self.max_skew, min(self.max_skew, median))

    def _restart(self):
        self.reboots += 1
        self.offset = None
        self.skew = 0.0
        self._buckets.clear()
        self._recent.clear()
