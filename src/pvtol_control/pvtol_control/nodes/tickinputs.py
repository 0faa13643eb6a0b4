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
Inputs taken at the tick: what queues between two ticks, in which order it is applied.

A node that wakes once per period does not run a callback per message: its inputs wait
in a queue (the subscription's own history where rclpy can take from it, else a
bounded queue its callbacks fill) and the tick takes them all.  This module holds what
that needs without ROS: the sample a queue holds, the order samples are applied in
(their stamps), how deep a queue must be (the longest gap the watchdog allows at the
fastest input rate), the count of samples a full queue dropped, and when a message
taken at the tick most likely arrived.  Time is always an argument.
"""

from collections import deque
import heapq
import math
import threading
from typing import NamedTuple, Optional

POSE = 'pose'
IMU = 'imu'

#: How a node's queued inputs reach its tick (the parameter ``input_path``): taken from
#: the subscription's own history (no wake-up per message), or one callback each.
INPUT_PATHS = ('take', 'callbacks')

#: The fastest input rate the queues are sized for [Hz]: twice the sim's imu (100 Hz).
MAX_INPUT_RATE_HZ = 200.0


class Sample(NamedTuple):
    """One pose or imu sample as a queue holds it."""

    stamp: float                      #: header stamp [s]: when it was sampled
    kind: str                         #: POSE or IMU
    values: tuple                     #: POSE: (x, z, pitch); IMU: (pitch_rate,)
    received: Optional[float] = None  #: node time it arrived where known (a callback's)


def _merge_key(sample):
    stamp = sample.stamp
    # A stamp that is not a number cannot be placed: it goes as soon as it is its
    # input's next (its own input's order is kept whatever the stamps say).
    return stamp if math.isfinite(stamp) else -math.inf


def in_stamp_order(samples):
    """
    Return ``samples`` with the inputs interleaved by stamp, each in the order given.

    The samples of one input (one ``kind``) keep the order they came in, which is
    their arrival order: a sample stamped out of line (in the future, or delivered
    long after it was taken) is judged where it arrived, as a callback per sample
    would have judged it, so the commands are the same.  Where each input's stamps
    rise, as a publisher's do, this is plain stamp order.  Equal stamps keep the
    order of the kinds' first appearance in ``samples``.
    """
    by_kind = {}
    for sample in samples:
        by_kind.setdefault(sample.kind, []).append(sample)
    return list(heapq.merge(*by_kind.values(), key=_merge_key))


def queue_depth(longest_gap_s, rate_hz=MAX_INPUT_RATE_HZ):
    """
    Return how many messages a queue holds so that none is lost over ``longest_gap_s``.

    ``longest_gap_s`` is the longest time between two takes the node's watchdog lets
    pass (beyond it every queued sample is too old to be used anyway); one more for the
    message that arrives while the tick takes.
    """
    if not (longest_gap_s > 0.0 and rate_hz > 0.0):
        raise ValueError(f'queue_depth needs a positive gap and rate, not '
                         f'{longest_gap_s!r} s at {rate_hz!r} Hz')
    return math.ceil(longest_gap_s * rate_hz - 1e-9) + 1


class InputQueue:
    """
    A bounded queue a callback fills and the tick empties; what it drops is counted.

    The callback path (where rclpy cannot take without one): at most ``depth`` items,
    the oldest dropped when a new one comes to a full queue, each drop counted in
    ``lost`` exactly.  The callback and the tick may run in two threads.
    """

    def __init__(self, depth):
        if depth < 1:
            raise ValueError(f'depth must be at least 1, not {depth!r}')
        self.depth = int(depth)
        self._items = deque()
        self._lock = threading.Lock()
        self.lost = 0
        self.full_takes = 0

    def __len__(self):
        return len(self._items)

    def put(self, item):
        """Queue ``item``; a full queue drops its oldest and counts it."""
        with self._lock:
            if len(self._items) >= self.depth:
                self._items.popleft()
                self.lost += 1
            self._items.append(item)

    def take(self):
        """Return everything queued, oldest first, and empty the queue."""
        with self._lock:
            items = list(self._items)
            self._items.clear()
        if len(items) >= self.depth:
            self.full_takes += 1
        return items


class LossCounter:
    """
    Samples a subscription's own history dropped, estimated from what the tick took.

    The take path: the history is DDS KEEP_LAST of ``depth``, which replaces its oldest
    sample without telling anyone (Cyclone DDS raises no SAMPLE_LOST for it, and its
    message info carries no sequence numbers).  Only a take that found the history full
    can have lost anything; then the gap between the newest stamp of the previous take
    and the oldest of this one, in the sample period of this take's stamps, says how
    many: ``lost`` is that estimate, ``full_takes`` how often the history was full.
    """

    def __init__(self, depth):
        if depth < 1:
            raise ValueError(f'depth must be at least 1, not {depth!r}')
        self.depth = int(depth)
        self.lost = 0
        self.full_takes = 0
        self._newest = None

    def taken(self, stamps):
        """Account for one take: the stamps [s] of the messages taken, oldest first."""
        finite = [s for s in stamps if math.isfinite(s)]
        if len(stamps) >= self.depth:
            self.full_takes += 1
            steps = sorted(b - a for a, b in zip(finite, finite[1:]) if b > a)
            if self._newest is not None and steps and finite[0] > self._newest:
                period = steps[len(steps) // 2]
                self.lost += max(0, round((finite[0] - self._newest) / period) - 1)
        if finite:
            self._newest = finite[-1] if self._newest is None else max(self._newest,
                                                                       finite[-1])


def arrival_estimate(now, earliest, age):
    """
    Return when a message taken at ``now`` most likely arrived (all on one clock).

    ``age`` is how old its stamp says it is (receiver's time less the stamp: exact up
    to the transport where the sender's clock is this one).  It cannot have arrived
    before ``earliest`` (the previous take, which would have taken it) nor after
    ``now``: the estimate ``now - age`` is kept within those, so a sender whose clock
    runs off moves it by at most one take's interval.
    """
    if not math.isfinite(age):
        return now
    return min(now, max(earliest, now - age))
