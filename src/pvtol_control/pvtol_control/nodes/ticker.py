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
A steady-clock tick from a thread of its own, for a node whose tick is its whole job.

An rclpy timer costs a pass through the executor per call (the wait set rebuilt over
every entity of the node, a task made and run): at a physics rate of 100 Hz that is
most of what a node costs.  ``SteadyTicker`` sleeps to absolute deadlines on
``time.monotonic``; like rcl's timers, a call that comes late runs at once and the
whole periods missed beyond it are skipped, not run in a burst.  The executor then
wakes only for services, parameters and callbacks.  The callback runs beside the
executor's callbacks: what they share needs a lock.  ``between(timeout)``, where given,
is what the thread does while it waits (a reader that sleeps on its socket and
publishes what arrives): it must return within ``timeout``, and is called again until
the next deadline.
"""

import threading
import time
import traceback


class SteadyTicker:
    """Call ``callback()`` every ``period`` s of the steady clock until stopped."""

    def __init__(self, period, callback, name='ticker', on_failure=None, clock=time.monotonic,
                 between=None):
        if not period > 0.0:
            raise ValueError(f'period must be positive, not {period!r}')
        self.period, self.callback, self.name = float(period), callback, name
        self.on_failure, self.clock, self.between = on_failure, clock, between
        self.ticks = 0          #: calls made
        self.skipped = 0        #: whole periods missed and not run
        self.failed = None      #: the exception that stopped it, if one did
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self):
        """Start ticking (the first call one period from now); return self."""
        self._thread.start()
        return self

    def stop(self, timeout=1.0):
        """Stop ticking; wait up to ``timeout`` s for a call under way to end."""
        self._stop.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout)

    @property
    def running(self):
        """Whether the thread is still ticking."""
        return self._thread.is_alive()

    def _wait_until(self, deadline):
        """Wait for ``deadline`` (running ``between`` meanwhile); False once stopped."""
        while not self._stop.is_set():
            left = deadline - self.clock()
            if left <= 0.0:
                return True
            if self.between is None:
                self._stop.wait(left)
            else:
                self.between(left)
        return False

    def _run(self):
        deadline = self.clock() + self.period
        while True:
            try:
                if not self._wait_until(deadline):
                    return
                self.callback()
            except Exception as error:  # noqa: B902 (handed on, then the thread ends)
                self.failed = error
                if self.on_failure is not None:
                    self.on_failure(error, traceback.format_exc())
                return
            self.ticks += 1
            deadline += self.period
            behind = self.clock() - deadline
            if behind >= self.period:             # whole periods missed: skip them
                missed = int(behind // self.period)
                self.skipped += missed
                deadline += missed * self.period
