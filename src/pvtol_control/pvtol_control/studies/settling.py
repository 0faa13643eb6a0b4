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
When a run counts as settled: the bands and the settle time, for every runner.

Settled means |x - x_d| <= 1 cm, |z - z_d| <= 5 mm and |pitch| <= 0.5 deg, staying
within to the end of the run (the bands of the closed-loop tests and of the map).
"""

import math

#: Bands for the settling times: |x - x_d| [m], |z - z_d| [m], |pitch| [rad].
SETTLE_BANDS = {'x': 0.01, 'z': 0.005, 'pitch': math.radians(0.5)}


def settle_time(times, errors, band):
    """Return the first time after which |error| stays within ``band``; None if never."""
    last_out = None
    for t, e in zip(times, errors):
        if not abs(e) <= band:
            last_out = t
    if last_out is None:
        return times[0]
    if last_out == times[-1]:
        return None
    idx = times.index(last_out)
    return times[idx + 1]
