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

"""The embedded closed loop: the paper's experiment, a sweep, the observer, the CLI."""

import csv
import dataclasses
import json
import math
from pathlib import Path

from pvtol_control.nodes.paramspec import ParamError
from pvtol_control.studies.settling import settle_time
from pvtol_sim.__main__ import main
from pvtol_sim.runner import COLUMNS, Scenario, simulate, summarize
import pytest

CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'paper.yaml'


@pytest.fixture(scope='module')
def paper():
    return Scenario.from_file(CONFIG)


def with_sim(scenario, **changes):
    return dataclasses.replace(scenario, sim=dataclasses.replace(scenario.sim, **changes))


def test_paper_experiment_settles_within_1_cm_and_5_mm(paper):
    assert paper.setpoint == (0.0, 0.15)
    rows = simulate(paper, 60.0)
    assert abs(rows['x'][-1] - 0.0) <= 0.01
    assert abs(rows['z'][-1] - 0.15) <= 0.005
    summary = summarize(rows, paper.setpoint)
    assert summary['max_abs_pitch_deg'] == pytest.approx(6.0, abs=1e-9)
    assert summary['settle_time_z'] is not None and summary['settle_time_z'] < 40.0
    assert summary['settle_time_x'] is not None and summary['settle_time_x'] < 40.0
    assert max(abs(u2) for u2 in rows['u2']) <= paper.controller.a


@pytest.mark.parametrize('eps', [-0.06, 0.0, 0.06])
@pytest.mark.parametrize('pitch0_deg', [-10.0, -6.0, 0.0, 6.0, 10.0])
def test_sweep_inside_the_bound_converges(paper, eps, pitch0_deg):
    # |eps| <= 0.065 is inside the paper's bound (64) for its gains.
    rows = simulate(with_sim(paper, epsilon=eps, pitch0=math.radians(pitch0_deg)), 60.0)
    assert abs(rows['x'][-1]) <= 0.01
    assert abs(rows['z'][-1] - 0.15) <= 0.005
    assert abs(rows['pitch'][-1]) <= math.radians(0.5)


def test_observer_estimates_converge_to_the_true_velocities(paper):
    rows = simulate(with_sim(paper, epsilon=0.05, pitch0=math.radians(8.0)), 30.0)
    t = rows['t']
    err = [max(abs(a - b), abs(c - d)) for a, b, c, d in
           zip(rows['vx_est'], rows['vx'], rows['vz_est'], rows['vz'])]
    early = max(e for tt, e in zip(t, err) if 1.0 <= tt <= 3.0)
    late = max(e for tt, e in zip(t, err) if tt >= 20.0)
    assert max(abs(v) for v in rows['vx']) > 0.5      # there was motion to estimate
    assert late < 2e-3 and late < early / 10.0


def test_rates_must_divide_the_physics_rate(paper):
    bad = dataclasses.replace(paper, sim=dataclasses.replace(paper.sim, pose_rate_hz=30.0))
    with pytest.raises(ParamError, match='whole multiple of pose_rate_hz'):
        simulate(bad, 1.0)


def test_settle_time():
    assert settle_time([0, 1, 2, 3], [5, 0.5, 0.1, 0.0], 0.2) == 2
    assert settle_time([0, 1, 2], [0.0, 0.0, 1.0], 0.2) is None
    assert settle_time([0, 1], [0.0, 0.0], 0.2) == 0


def test_cli_writes_csv_and_prints_the_summary(tmp_path, capsys):
    out = tmp_path / 'run.csv'
    assert main(['--duration', '5', '--epsilon', '0.02', '--pitch0-deg', '-3',
                 '--csv', str(out), '--no-plot']) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    with open(out, newline='') as stream:
        rows = list(csv.reader(stream))
    assert tuple(rows[0]) == COLUMNS
    assert len(rows) == 1 + 5 * 20 + 1
    assert float(rows[1][3]) == pytest.approx(math.radians(-3.0))
    assert summary['final_x'] == pytest.approx(float(rows[-1][1]))
    assert summary['duration'] == 5.0


def test_cli_plots(tmp_path, capsys):
    png = tmp_path / 'fig.png'
    assert main(['--duration', '2', '--csv', '', '--plot', str(png)]) == 0
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and png.stat().st_size > 10000


def test_cli_refuses_bad_input(tmp_path, capsys):
    assert main(['--epsilon', 'nan', '--no-plot', '--csv', '']) == 2
    assert 'epsilon' in capsys.readouterr().err
    assert main(['--pitch0-deg', '120', '--no-plot', '--csv', '']) == 2
    assert 'above the maximum' in capsys.readouterr().err
    assert main(['--config', str(tmp_path / 'none.yaml'), '--no-plot', '--csv', '']) == 2
    assert 'cannot read' in capsys.readouterr().err
