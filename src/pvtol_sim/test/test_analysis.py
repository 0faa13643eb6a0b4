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

"""``python -m pvtol_sim.analysis robustness``: its CSV is the batch's numbers."""

import csv
import io
import math
from pathlib import Path
import subprocess
import sys

import numpy as np
from pvtol_control.studies import lqr
from pvtol_sim import analysis, batch
import pytest

CONFIG = Path(__file__).resolve().parents[3] / 'config' / 'paper.yaml'
EPS = [-0.5, 0.0, 0.5]
PITCH0 = [-30.0, 0.0, 30.0]


def test_cli_on_a_tiny_grid_writes_the_batch_numbers(tmp_path, capsys):
    out_csv, out_png = tmp_path / 'r.csv', tmp_path / 'r.png'
    status = analysis.main(['robustness', '--config', str(CONFIG), '--eps-min', '-0.5',
                            '--eps-max', '0.5', '--eps-steps', '3', '--pitch0-min-deg', '-30',
                            '--pitch0-max-deg', '30', '--pitch0-steps', '3',
                            '--duration', '40', '--csv', str(out_csv), '--png', str(out_png),
                            '--quiet'])
    assert status == 0
    printed = capsys.readouterr()
    assert 'bound (64) for these gains: |eps| <= 0.06456' in printed.out
    assert printed.err == ''                                  # --quiet: no bar
    with open(out_csv, newline='', encoding='utf-8') as stream:
        rows = list(csv.DictReader(stream))
    assert len(rows) == 2 * 9
    settings = batch.BatchSettings.from_file(CONFIG)
    e, p = np.meshgrid(EPS, PITCH0)
    k = lqr.lateral_gain(20.0)
    for name in ('nested', 'lqr'):
        direct = batch.simulate(settings, e.ravel(), np.radians(p.ravel()), 40.0,
                                controller=name, lqr_gain=k)
        mine = [r for r in rows if r['controller'] == name]
        assert [float(r['epsilon']) for r in mine] == e.ravel().tolist()
        assert [float(r['pitch0_deg']) for r in mine] == pytest.approx(p.ravel().tolist())
        for j, row in enumerate(mine):
            settle = math.nan if row['settle_time_s'] == '' else float(row['settle_time_s'])
            assert settle == pytest.approx(direct.settle_time[j], abs=1e-12, nan_ok=True)
            assert (row['outcome'] == 'diverged') == bool(direct.diverged[j])
            assert (row['outcome'] == 'settled') == (not direct.failed[j])
            assert float(row['max_abs_pitch_deg']) == pytest.approx(
                math.degrees(direct.max_abs_pitch[j]), abs=1e-12)
            assert float(row['final_x_m']) == pytest.approx(direct.final[0, j], abs=1e-12)
    # What the grid shows at 40 s: from 0 deg all settle; from 30 deg the LQR tips over
    # and the nested saturations are still flying back.
    outcomes = {(r['controller'], round(float(r['pitch0_deg']), 9)): r['outcome'] for r in rows}
    assert outcomes[('nested', 0.0)] == outcomes[('lqr', 0.0)] == 'settled'
    assert outcomes[('lqr', 30.0)] == 'diverged'
    assert outcomes[('nested', 30.0)] == 'not settled'
    png = out_png.read_bytes()
    assert png[:8] == b'\x89PNG\r\n\x1a\n' and len(png) > 10_000


def test_settled_interval_and_progress_bar():
    r = batch.BatchResult(np.zeros(6), np.zeros(6), np.zeros(6),
                          np.array([True, False, False, False, False, True]), np.zeros(6, bool),
                          np.zeros(6), np.zeros(6), np.zeros((6, 6)), np.zeros(1))
    # 2 pitch rows x 3 eps columns: pitch0 -10 fails at eps = -1, pitch0 5 at eps = +1.
    iv = analysis.settled_eps_interval(r, [-1.0, 0.0, 1.0], [-10.0, 5.0], 10.0)
    assert iv == (0.0, 0.0)
    assert analysis.settled_eps_interval(r, [-1.0, 0.0, 1.0], [-10.0, 5.0], 5.0) == (-1.0, 0.0)
    stream = io.StringIO()
    bar = analysis.ProgressBar(4, stream=stream, width=10)
    for done in range(5):
        bar.show(done, 'x')
    bar.close()
    text = stream.getvalue()
    assert '[##########] 100%' in text and '[#####.....]  50%' in text
    quiet = io.StringIO()
    analysis.ProgressBar(4, quiet=True, stream=quiet).show(2)
    assert quiet.getvalue() == ''


def test_help_and_bad_arguments(capsys):
    done = subprocess.run([sys.executable, '-m', 'pvtol_sim.analysis', 'robustness', '--help'],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and '--eps-min' in done.stdout and '--quiet' in done.stdout
    assert analysis.main(['robustness', '--eps-steps', '0', '--quiet']) == 2
    assert analysis.main(['robustness', '--controllers', 'pid', '--quiet']) == 2
    assert analysis.main(['robustness', '--config', '/nonexistent.yaml', '--quiet']) == 2
    assert 'error:' in capsys.readouterr().err
