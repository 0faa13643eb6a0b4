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

"""The fits recover the constants of responses of known models (noisy, jittered)."""

import math
import random

from pvtol_bridge import fit
import pytest

G = 9.80665


def jittered_times(n, period=0.025, seed=1):
    rng = random.Random(seed)
    return [i * period + rng.uniform(0.0, 0.004) for i in range(n)]


def test_angle_loop_leads_from_doublets():
    rng = random.Random(2)
    t = jittered_times(400)
    sp = [0.002 + (0.05 if 1 <= ti < 2.2 else -0.05 if 2.2 <= ti < 3.4 else 0.0) for ti in t]
    y = [v + 0.003 + rng.gauss(0, 3e-4)
         for v in fit.simulate_angle_loop(t, [s - 0.002 for s in sp], 0.12, 0.05, 0.03)]
    f = fit.fit_angle_loop(t, sp, y)
    lead1, lead2 = fit.leads(0.12, 0.05, 0.03)
    assert f.gain == pytest.approx(1.0, abs=0.02)
    assert f.leads[0] == pytest.approx(lead1, abs=0.01)
    assert f.leads[1] == pytest.approx(lead2, abs=0.0015)
    assert f.rms < 1e-3


def test_rate_loop_with_the_trainer():
    rng = random.Random(3)
    t = jittered_times(400)
    r = [0.35 if 1 <= ti < 1.25 else -0.35 if 4 <= ti < 4.25 else 0.0 for ti in t]
    y = [v + rng.gauss(0, 3e-4) for v in fit.simulate_rate_loop(t, r, 1.0, 0.04, 0.02)]
    f = fit.fit_rate_loop(t, r, y)
    assert f.k_level == pytest.approx(1.0, abs=0.08)
    assert f.gain == pytest.approx(1.0, abs=0.05)
    assert f.lead == pytest.approx(0.06, abs=0.012)


def test_vertical_hover_drag_and_delay():
    rng = random.Random(4)
    hover, drag, delay = 0.361, 0.25, 0.04
    t, k, vz = [], [], []
    v, now, h = 0.0, 0.0, 0.0025
    commands = []
    for i in range(4000):                   # 10 s: doublets of thrust at 20 Hz
        now = i * h
        if i % 20 == 0:
            scale = 1.06 if 2 <= now < 3.5 else 0.94 if 3.5 <= now < 5 else 1.0
            commands.append((now, hover * scale * (1.0 - 0.1 * v / G)))
        applied = [c for c in commands if c[0] <= now - delay]
        kk = applied[-1][1] if applied else hover
        v += (G * (kk / hover - 1.0) - drag * v) * h
        if i % 10 == 0:                       # 40 Hz telemetry
            t.append(now)
            k.append(commands[-1][1])
            vz.append(v + rng.gauss(0, 0.004))
    f = fit.fit_vertical(t, k, vz)
    assert f.hover == pytest.approx(hover, rel=0.002)
    assert f.drag == pytest.approx(drag, abs=0.05)
    assert f.delay == pytest.approx(delay, abs=0.03)


def test_tilt_trim_apart_from_drag():
    rng = random.Random(5)
    trim, drag = math.radians(0.12), 0.4
    t, angle, vel = [], [], []
    v = 0.0
    for i in range(1200):                     # 30 s at 40 Hz of a wandering pitch
        now = i * 0.025
        a_pitch = trim + math.radians(2.0) * math.sin(0.7 * now) * (1 if now > 10 else 0.1)
        v += (-G * math.tan(a_pitch - trim) - drag * v) * 0.025
        t.append(now)
        angle.append(a_pitch + rng.gauss(0, 2e-4))
        vel.append(v + rng.gauss(0, 0.003))
    f = fit.fit_tilt(t, angle, vel, sign=-1.0)
    assert math.degrees(f.trim) == pytest.approx(0.12, abs=0.02)
    assert f.drag == pytest.approx(drag, abs=0.08)
    fixed = fit.fit_tilt(t, angle, vel, sign=-1.0, drag=drag)
    assert math.degrees(fixed.trim) == pytest.approx(0.12, abs=0.02)


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match='too few'):
        fit.fit_angle_loop([0.0, 1.0], [0.0, 1.0], [0.0, 1.0])
    t = jittered_times(50)
    with pytest.raises(ValueError, match='never moved'):
        fit.fit_angle_loop(t, [0.0] * 50, [0.0] * 50)
    with pytest.raises(ValueError, match='non-finite'):
        fit.fit_vertical(t, [0.3] * 49 + [math.nan], [0.0] * 50)
    with pytest.raises(ValueError, match='increase'):
        fit.fit_rate_loop(t[::-1], [0.1] * 50, [0.0] * 50)
