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
The batch simulator against the embedded runner, trajectory for trajectory.

Same loop, two implementations: ``pvtol_sim.batch.simulate`` (numpy over the
batch) and ``pvtol_sim.runner.simulate`` (one trajectory, the cores the nodes use).  Each case
compares x and z at every controller tick, in metres, until the batch declares the
trajectory diverged, and the outcomes (settle time, divergence tick, largest pitch).
"""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pvtol_control.core.controller
from pvtol_control.core.frames import GRAVITY
from pvtol_control.core.law import nested_saturations, sat
from pvtol_control.studies import lqr
from pvtol_sim import batch, runner
import pytest

CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'paper.yaml'
DURATION = 60.0

#: (eps, pitch0 [deg]): nominal, inside and far outside the bound (64), saturating
#: (|pitch0| >= 20 deg drives sigma_a..sigma_d into their limits), and ones that do not
#: settle within the 60 s.
NESTED_CASES = [(0.0, -6.0), (0.05, 10.0), (0.3, -6.0), (-0.5, 20.0), (0.8, -40.0),
                (1.0, 55.0)]
#: The LQR baseline tips over from 35 deg: a diverging case, compared until it diverges.
LQR_CASES = [(0.0, -6.0), (0.4, 15.0), (-0.2, 35.0)]


def single_runs(scenario, cases):
    runs = []
    for eps, pitch0_deg in cases:
        sim = dataclasses.replace(scenario.sim, epsilon=eps, pitch0=math.radians(pitch0_deg))
        runs.append(runner.simulate(dataclasses.replace(scenario, sim=sim), DURATION))
    return runs


def compare(result, runs, scenario, limit):
    """Return the largest |x|, |z| difference [m]; check the outcomes on the way."""
    worst = 0.0
    for j, rows in enumerate(runs):
        x, z, pitch = (np.array(rows[k]) for k in ('x', 'z', 'pitch'))
        over = np.flatnonzero(np.abs(pitch) > limit)
        n = over[0] if over.size else len(x)       # ticks before the single run diverged
        if over.size:
            assert result.diverged[j]
            assert result.fail_time[j] == pytest.approx(rows['t'][n], abs=1e-12)
        else:
            assert not result.diverged[j]
        assert np.all(np.isnan(result.records['x'][n:, j]))   # frozen after divergence
        worst = max(worst, np.max(np.abs(result.records['x'][:n, j] - x[:n])),
                    np.max(np.abs(result.records['z'][:n, j] - z[:n])))
        assert result.max_abs_pitch[j] == pytest.approx(np.max(np.abs(pitch[:n])), abs=1e-9)
        if not over.size:
            s = runner.summarize(rows, scenario.setpoint)
            times = [s['settle_time_x'], s['settle_time_z'], s['settle_time_pitch']]
            if None in times:
                assert result.failed[j] and math.isnan(result.settle_time[j])
            else:
                assert not result.failed[j]
                assert result.settle_time[j] == pytest.approx(max(times), abs=1e-9)
    return worst


@pytest.fixture(scope='module')
def paper():
    return runner.Scenario.from_file(CONFIG), batch.BatchSettings.from_file(CONFIG)


@pytest.fixture(scope='module')
def nested_runs(paper):
    return single_runs(paper[0], NESTED_CASES)


@pytest.mark.parametrize('method, tolerance', [('direct', 1e-12), ('rotation', 1e-9)])
def test_nested_saturations_match_the_single_runner(paper, nested_runs, method, tolerance):
    scenario, settings = paper
    eps, pitch0 = zip(*NESTED_CASES)
    result = batch.simulate(settings, eps, np.radians(pitch0), DURATION, method=method,
                            record=True)
    assert result.t[-1] == DURATION and len(result.t) == len(nested_runs[0]['t'])
    worst = compare(result, nested_runs, scenario, scenario.controller.max_tilt)
    assert worst <= tolerance
    # The cases do what they are there for: some settle, some do not, some saturate.
    assert result.failed.tolist() == [False, False, False, True, True, True]
    assert saturations_hit(nested_runs[0]) == [False, True, False, True]
    assert saturations_hit(nested_runs[4]) == [False, True, True, True]


def saturations_hit(rows):
    """Which of sigma_a, sigma_b, sigma_c, sigma_d of (65) clipped at some tick."""
    hit = [False] * 4
    for x, vx, pitch, rate in zip(rows['x'], rows['vx_est'], rows['pitch'], rows['pitch_rate']):
        _, active = nested_saturations(-x / GRAVITY, -vx / GRAVITY, pitch, rate,
                                       0.25, 0.12, 0.6, 0.03)
        hit = [h or a for h, a in zip(hit, active)]
    return hit


def test_lqr_baseline_matches_the_single_runner_until_it_diverges(paper, monkeypatch):
    scenario, settings = paper
    k = lqr.lateral_gain(scenario.controller.rate_hz)

    def lqr_law(x, vx, theta, theta_rate, a, b, c, d):
        return -sat(a, k[0] * x + k[1] * vx + k[2] * theta + k[3] * theta_rate), (False,) * 4

    monkeypatch.setattr(pvtol_control.core.controller, 'nested_saturations', lqr_law)
    runs = single_runs(scenario, LQR_CASES)
    eps, pitch0 = zip(*LQR_CASES)
    result = batch.simulate(settings, eps, np.radians(pitch0), DURATION, controller='lqr',
                            lqr_gain=k, record=True)
    worst = compare(result, runs, scenario, scenario.controller.max_tilt)
    assert worst <= 1e-9
    assert result.diverged.tolist() == [False, False, True]
    assert 0.0 < result.fail_time[2] < 10.0


def test_other_rates_and_start_match_too(tmp_path):
    # Physics 120 Hz, controller 20 Hz, pose 30 Hz, imu 60 Hz: the newest pose seen by
    # a tick is 0 to 3 physics steps old.  Off the ground, moving, with a target offset.
    text = CONFIG.read_text(encoding='utf-8')
    text = text.replace('physics_rate_hz: 100.0', 'physics_rate_hz: 120.0')
    text = text.replace('pose_rate_hz: 50.0', 'pose_rate_hz: 30.0')
    text = text.replace('imu_rate_hz: 100.0', 'imu_rate_hz: 60.0')
    text = text.replace('z0: 0.0', 'z0: 1.0\n    vx0: 0.3\n    x0: -0.5')
    text = text.replace('    x0: 0.0\n', '')
    path = tmp_path / 'rates.yaml'
    path.write_text(text, encoding='utf-8')
    scenario = runner.Scenario.from_file(path)
    settings = batch.BatchSettings.from_file(path)
    assert scenario.sim.physics_rate_hz == 120.0 and scenario.sim.x0 == -0.5
    assert settings.sim['pose_rate_hz'] == 30.0 and settings.sim['vx0'] == 0.3
    cases = [(0.0, -6.0), (0.2, 25.0)]
    runs = single_runs(scenario, cases)
    eps, pitch0 = zip(*cases)
    result = batch.simulate(settings, eps, np.radians(pitch0), DURATION, record=True)
    assert compare(result, runs, scenario, scenario.controller.max_tilt) <= 1e-9
