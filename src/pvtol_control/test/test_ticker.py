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

"""The steady ticker: its period on the clock, skipped periods, stop and failure."""

import time

from pvtol_control.nodes.ticker import SteadyTicker
import pytest


def test_it_ticks_on_absolute_deadlines():
    calls = []
    ticker = SteadyTicker(0.01, lambda: calls.append(time.monotonic())).start()
    time.sleep(0.5)
    ticker.stop()
    assert not ticker.running
    # absolute deadlines: the count follows the elapsed time, whatever each wake's delay
    span = calls[-1] - calls[0]
    assert len(calls) - 1 == pytest.approx(span / 0.01, abs=1.5)
    assert len(calls) >= 25 and ticker.ticks == len(calls)


def test_a_late_call_runs_at_once_and_whole_missed_periods_are_skipped():
    """On a fake clock that only the waits and the first call move, as rcl's timers do."""
    now = [0.0]
    calls = []

    def callback():
        calls.append(now[0])
        if len(calls) == 1:
            now[0] += 0.035           # this call overruns the next deadline by 25 ms
        elif len(calls) == 3:
            raise SystemExit          # not an Exception: ends the loop without a failure

    def wait(timeout):                # what the thread does meanwhile: time passes
        now[0] += timeout

    ticker = SteadyTicker(0.01, callback, clock=lambda: now[0], between=wait)
    with pytest.raises(SystemExit):
        ticker._run()                 # in this thread
    # deadlines 0.01 ... 0.05: the first ran from 0.01 to 0.045; 0.02 and 0.03 are
    # skipped, 0.04 runs at once (late), 0.05 on time
    assert calls == pytest.approx([0.01, 0.045, 0.05])
    assert ticker.skipped == 2 and ticker.failed is None


def test_between_ticks_it_runs_what_waits_and_keeps_the_deadlines():
    """A reader that wakes at 3 ms steps, as a socket with traffic would."""
    now = [0.0]
    calls, waits = [], []

    def callback():
        calls.append(round(now[0], 6))
        if len(calls) == 3:
            raise SystemExit

    def between(timeout):
        waits.append(round(timeout, 6))
        now[0] += min(timeout, 0.003)

    ticker = SteadyTicker(0.01, callback, clock=lambda: now[0], between=between)
    with pytest.raises(SystemExit):
        ticker._run()
    assert calls == pytest.approx([0.01, 0.02, 0.03])
    assert all(w <= 0.01 + 1e-9 for w in waits) and len(waits) == 12   # 4 waits a period


def test_a_failure_between_ticks_stops_it_too():
    seen = []

    def between(timeout):
        raise OSError('socket gone')

    ticker = SteadyTicker(0.005, lambda: None, between=between,
                          on_failure=lambda e, text: seen.append(e))
    ticker.start()
    ticker._thread.join(1.0)
    assert not ticker.running and isinstance(ticker.failed, OSError) and seen


def test_a_failing_callback_stops_it_and_says_why():
    seen = []

    def boom():
        raise RuntimeError('plant exploded')

    ticker = SteadyTicker(0.005, boom, on_failure=lambda e, text: seen.append((e, text)))
    ticker.start()
    ticker._thread.join(1.0)
    assert not ticker.running and isinstance(ticker.failed, RuntimeError)
    assert seen and 'plant exploded' in seen[0][1] and 'Traceback' in seen[0][1]


def test_the_period_must_be_positive():
    with pytest.raises(ValueError):
        SteadyTicker(0.0, lambda: None)
