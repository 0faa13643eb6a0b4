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

"""The vehicle simulator's wind against what SITL's source says it does."""

import math
import random
import statistics

from pvtol_sim.wind import SitlWind, START_DELAY, WindConfig
import pytest


def run(wind, seconds, dt=0.0025, t0=0.0, height=2.0, on_ground=False, seed=1):
    rng = random.Random(seed)
    out, t = [], t0
    for _ in range(int(round(seconds / dt))):
        t += dt
        out.append((t, wind.step(t, dt, height, on_ground, rng)))
    return out


def test_it_blows_from_sim_wind_dir_after_the_start_delay():
    # SIM_WIND_DIR 353 (the SITL quad's heading), 3 m/s, constant with height
    wind = SitlWind(WindConfig(speed=3.0, direction=353.0, wind_type=1))
    samples = run(wind, 30.0)
    assert all(air == (0.0, 0.0, 0.0) for t, air in samples if t <= START_DELAY)
    north, east, down = samples[-1][1]
    # from 353 deg: toward 173 deg, i.e. south and a little east
    assert math.hypot(north, east) == pytest.approx(3.0, rel=1e-6)
    assert math.degrees(math.atan2(-east, -north)) % 360.0 == pytest.approx(353.0, abs=1e-3)
    assert down == 0.0


def test_a_change_rises_with_the_lowpass_of_sim_wind_tc():
    wind = SitlWind(WindConfig(speed=4.0, wind_type=1, tc=5.0))
    samples = run(wind, 5.0 + 0.8)            # one time constant tc / 2 pi after the delay
    speed = math.hypot(*samples[-1][1][:2])
    assert speed == pytest.approx(4.0 * (1.0 - math.exp(-1.0)), rel=0.01)


def test_the_default_height_profile_leaves_18_percent_at_2_m():
    wind = SitlWind(WindConfig(speed=3.0))                    # SIM_WIND_T 0 (SQRT)
    samples = run(wind, 40.0, height=2.0)
    assert math.hypot(*samples[-1][1][:2]) == pytest.approx(3.0 * math.sqrt(2.0 / 60.0))
    coef = SitlWind(WindConfig(speed=3.0, wind_type=2))
    assert math.hypot(*run(coef, 40.0, height=2.0)[-1][1][:2]) == pytest.approx(2.42)


def test_turbulence_is_about_its_parameter_rms_vertically_and_averages_out_across():
    wind = SitlWind(WindConfig(turbulence=1.0, wind_type=1))
    samples = [air for t, air in run(wind, 200.0, t0=START_DELAY) if t > START_DELAY + 5.0]
    vertical = [a[2] for a in samples]
    assert statistics.pstdev(vertical) == pytest.approx(1.0, rel=0.1)
    north = [a[0] for a in samples]
    # one second's mean of the horizontal part: white, of SITL's power at 1200 Hz
    means = [statistics.fmean(north[i:i + 400]) for i in range(0, len(north) - 400, 400)]
    assert statistics.pstdev(means) < 0.05
    assert run(SitlWind(WindConfig(turbulence=1.0)), 10.0, on_ground=True)[-1][1] == \
        (0.0, 0.0, 0.0)
