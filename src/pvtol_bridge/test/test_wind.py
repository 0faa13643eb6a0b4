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

"""The wind estimate on its own: a planar vehicle with drag in wind, no ROS, no clock."""

import math
import random

from pvtol_bridge.hover import GRAVITY as G
from pvtol_bridge.wind import WindConfig, WindEstimator
import pytest

C = 0.3         #: drag [1/s], SITL's quad


def fly(est, wind, seconds, t0=0.0, hold=True, noise=0.0, seed=1, v0=(0.0, 0.0), learn=True,
        dt=0.02):
    """
    Fly a point mass v' = g tan(tilt) - c (v - w) at 50 Hz in ``wind`` (along, across).

    ``hold``: the tilt is the estimate's compensation plus a velocity damper (as the
    bridge and the controller together would); else the vehicle stays level and drifts.
    Returns the velocities and the time at the end; ``est.tilts`` holds the tilts flown.
    """
    rng = random.Random(seed)
    v = list(v0)
    t = t0
    steps = int(round(seconds / dt))
    est.tilts = []
    for _ in range(steps):
        w = wind(t) if callable(wind) else wind
        tilt = [est.tilt(i) + math.atan(-0.5 * v[i] / G) if hold else 0.0 for i in (0, 1)]
        est.tilts.append(tilt)
        for i in (0, 1):
            v[i] += (G * math.tan(tilt[i]) - C * (v[i] - w[i])) * dt
            v[i] += noise * math.sqrt(dt) * rng.gauss(0.0, 1.0)
        t += dt
        est.measure(t, [vi + rng.gauss(0.0, 0.01) for vi in v], tilt, learn=learn)
    return v, t


def started(**kw):
    est = WindEstimator(WindConfig(drag=C, **kw))
    est.start(0.0, (0.0, 0.0), (0.0, 0.0))
    return est


def test_a_steady_wind_is_found_on_both_axes_and_cancelled():
    est = started()
    v, _ = fly(est, (3.0, -2.0), 20.0)
    assert est.wind(0)[0] == pytest.approx(3.0, abs=0.1)
    assert est.wind(1)[0] == pytest.approx(-2.0, abs=0.1)
    assert all(abs(vi) < 0.05 for vi in v)                  # the vehicle is held
    # the tilt into the wind over the last 5 s: atan(-c w / g), 5.2 degrees for 3 m/s
    lean = sum(tilt[0] for tilt in est.tilts[-250:]) / 250
    assert lean == pytest.approx(math.atan(-C * 3.0 / G), abs=0.003)
    assert est.wind(0)[1] < 0.6 and not est.limited     # the spread over 5 s [m/s]


def test_a_drifting_vehicle_teaches_the_wind_too():
    est = started()
    fly(est, (2.0, 0.0), 25.0, hold=False)                   # level, carried off
    assert est.wind(0)[0] == pytest.approx(2.0, abs=0.1)


def test_it_starts_from_a_vehicle_the_pilot_holds_in_the_wind():
    # a pilot holds the vehicle still leaning 5.2 degrees into a 3 m/s wind: the estimate
    # starts at that wind, not at 0
    est = WindEstimator(WindConfig(drag=C))
    lean = math.atan(-C * 3.0 / G)
    est.start(0.0, (0.0, 0.0), (lean, 0.0))
    assert est.wind(0)[0] == pytest.approx(3.0, abs=1e-9)
    v, _ = fly(est, (3.0, 0.0), 2.0)
    assert abs(v[0]) < 0.02 and est.wind(0)[0] == pytest.approx(3.0, abs=0.1)


def test_a_gust_is_followed_within_seconds():
    est = started()
    gust = (lambda t: (0.0 if t < 10.0 else 4.0 * (1.0 - math.exp(-(t - 10.0) / 5.0)), 0.0))
    fly(est, gust, 10.0)
    assert abs(est.wind(0)[0]) < 0.05
    fly(est, gust, 10.0, t0=10.0)
    lag = gust(20.0)[0] - est.instant(0)
    assert abs(lag) < 0.3            # the force follows the gust within a second or so
    fly(est, gust, 20.0, t0=20.0)
    assert est.wind(0)[0] == pytest.approx(gust(40.0)[0], abs=0.1)   # and so does its mean


def test_turbulence_leaves_the_steady_wind_and_a_fair_std():
    est = started()
    fly(est, (3.0, 0.0), 60.0, noise=0.1)       # white force noise: 0.7 m/s^2 rms at 50 Hz
    w, std = est.wind(0)
    assert abs(w - 3.0) < 0.3 and 0.01 < std < 1.0


def test_beyond_the_limit_the_tilt_is_bounded_and_says_so():
    est = started(tilt_limit=math.radians(3.0))
    fly(est, (3.0, 0.0), 20.0)
    assert est.tilt(0) == pytest.approx(-math.radians(3.0))
    assert est.limited and est.status()['wind_limited']
    assert est.compensated(0) == pytest.approx(G * math.tan(math.radians(3.0)))
    assert est.wind(0)[0] == pytest.approx(3.0, abs=0.2)     # still measured in full


def test_on_the_ground_it_learns_nothing_and_off_it_is_zero():
    est = started()
    fly(est, (3.0, 0.0), 10.0, hold=False, learn=False)
    assert est.force(0) == 0.0
    off = WindEstimator(WindConfig(drag=C, enabled=False))
    off.start(0.0, (0.0, 0.0), (0.1, 0.0))
    fly(off, (3.0, 0.0), 5.0)
    assert off.force(0) == 0.0 and off.tilt(0) == 0.0 and off.status()['wind_estimation'] == 'off'
    est.stop()
    assert est.tilt(0) == 0.0 and est.compensated(1) == 0.0


def test_non_finite_and_out_of_order_samples_are_ignored():
    est = started()
    fly(est, (1.0, 0.0), 5.0)
    before = (est.force(0), est.force(1), est.samples)
    for bad in ((math.nan, 0.0), (math.inf, 0.0)):
        est.measure(6.0, bad, (0.0, 0.0))
        est.measure(6.0, (0.0, 0.0), bad)
    est.measure(1.0, (9.0, 9.0), (0.0, 0.0))                  # older than the last
    est.measure(7.0, (0.0, 0.0), (1.3, 0.0))                  # beyond 70 degrees
    assert (est.force(0), est.force(1), est.samples) == before


def test_settings_that_cannot_work_are_refused_with_the_reason():
    with pytest.raises(ValueError, match='drift'):
        WindConfig(drift=0.0)
    with pytest.raises(ValueError, match='drag'):
        WindConfig(drag=-0.1)
    with pytest.raises(ValueError, match='tilt_limit'):
        WindConfig(tilt_limit=math.radians(75.0))
