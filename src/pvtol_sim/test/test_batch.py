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
The batch simulator on its own: convergence inside (64), divergence, refusals.

Its agreement with the embedded runner is test/test_batch_vs_single.py.
"""

import math
from pathlib import Path
import warnings

import numpy as np
from pvtol_control.nodes.paramspec import ParamError
from pvtol_control.studies import lqr
from pvtol_sim import batch
from pvtol_sim.analysis import eps_bound
import pytest

CONFIG = Path(__file__).resolve().parents[3] / 'config' / 'paper.yaml'


@pytest.fixture(scope='module')
def paper():
    return batch.BatchSettings.from_file(CONFIG)


def test_inside_the_papers_bound_everything_converges(paper):
    bound = eps_bound(paper.gains)
    assert bound == pytest.approx(0.06456, abs=1e-5)
    e, p = np.meshgrid(np.linspace(-bound, bound, 5), np.radians([-10.0, -6.0, 0.0, 6.0, 10.0]))
    r = batch.simulate(paper, e.ravel(), p.ravel(), 60.0)
    assert not r.failed.any() and not r.diverged.any()
    assert np.all(r.settle_time <= 45.0)
    assert np.max(np.abs(r.final[0])) <= 0.01                 # x [m]
    assert np.max(np.abs(r.final[2] - 0.15)) <= 0.005         # z [m]
    assert np.max(np.abs(r.final[4])) <= math.radians(0.5)    # pitch
    # The paper's experiment: z is the last to settle, as in the single runner.
    j = 1 * 5 + 2                                              # eps = 0, pitch0 = -6 deg
    assert r.settle_time[j] == pytest.approx(25.75)


def test_diverged_runs_freeze_quietly_and_leave_the_others_alone(paper):
    k = lqr.lateral_gain(20.0)
    alone = batch.simulate(paper, 0.0, math.radians(-6.0), 30.0, controller='lqr', lqr_gain=k)
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        mixed = batch.simulate(paper, [0.0, 0.0, 0.0, 0.0],
                               np.radians([40.0, -6.0, 70.0, -35.0]), 30.0,
                               controller='lqr', lqr_gain=k, record=True)
    assert mixed.diverged.tolist() == [True, False, True, True]
    assert mixed.fail_time[2] == 0.0                 # beyond max_tilt = 60 deg at the start
    assert 0.0 < mixed.fail_time[0] < 10.0 and 0.0 < mixed.fail_time[3] < 10.0
    assert np.all(np.abs(mixed.final[4, [0, 3]]) > math.radians(60.0))
    assert np.all(np.isfinite(mixed.final))
    n = int(round(mixed.fail_time[0] / 0.05))
    assert np.isfinite(mixed.records['x'][n - 1, 0]) and np.isnan(mixed.records['x'][n, 0])
    assert mixed.settle_time[1] == alone.settle_time[0]
    assert mixed.final[:, 1] == pytest.approx(alone.final[:, 0], abs=1e-12)
    assert math.isnan(mixed.settle_time[0]) and mixed.failed[0]


def test_rotation_and_direct_integrators_agree(paper):
    rng = np.random.default_rng(5)
    eps = rng.uniform(-1.0, 1.0, 12)
    pitch0 = np.radians(rng.uniform(-40.0, 40.0, 12))
    a = batch.simulate(paper, eps, pitch0, 20.0, method='rotation', record=True)
    b = batch.simulate(paper, eps, pitch0, 20.0, method='direct', record=True)
    for key in ('x', 'z'):
        assert np.nanmax(np.abs(a.records[key] - b.records[key])) <= 1e-9
    assert np.array_equal(a.diverged, b.diverged)


def test_not_settled_by_the_end_is_a_failure_not_a_divergence(paper):
    # From 40 deg the nested saturations drift ~250 m away and fly back at d g = 0.29 m/s.
    r = batch.simulate(paper, 0.0, math.radians(40.0), 60.0)
    assert r.failed[0] and not r.diverged[0] and math.isnan(r.settle_time[0])
    assert r.final[0, 0] > 100.0
    assert abs(r.final[4, 0]) < math.radians(0.5)


def test_refusals(paper):
    with pytest.raises(ParamError, match='pose_noise_m'):
        batch.sim_settings({'pose_noise_m': 0.01})
    with pytest.raises(ParamError, match='x0: expected a number'):
        batch.sim_settings({'x0': 'far'})
    with pytest.raises(ParamError, match='whole multiple'):
        batch.simulate(batch.BatchSettings(paper.gains, dict(paper.sim, pose_rate_hz=30.0)),
                       0.0, 0.0, 1.0)
    with pytest.raises(ValueError, match='lqr_gain'):
        batch.simulate(paper, 0.0, 0.0, 1.0, controller='lqr')
    with pytest.raises(ValueError, match='duration'):
        batch.simulate(paper, 0.0, 0.0, -1.0)
