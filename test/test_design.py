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
The gain designer (issue 27): its search on a small grid, and the designed files.

The search's tests fly a small grid (seconds); the designed files of config/ are held to
the issue's acceptance with the embedded runner (the settle times ``make demo`` prints),
the gain checker's ``--strict`` and the full robustness map, and each is rewritten by the
command its header names and must come out the same.
"""

from pathlib import Path
import re
import shlex

import numpy as np
from pvtol_control.core import design, gains
from pvtol_control.nodes.configfiles import find_config
from pvtol_control.nodes.paramspec import ParamError
from pvtol_sim import analysis, batch
from pvtol_sim.runner import Scenario, simulate, summarize
import pytest

ROOT = Path(__file__).resolve().parents[1]
PAPER_FILE = find_config('paper.yaml')
DESIGNED = ROOT / 'config' / 'designed_paper.yaml'
SITL = ROOT / 'config' / 'designed_ardupilot_sitl.yaml'


def runner_summary(gain_set, setpoint=None, pitch0=None):
    """Fly the paper's scenario in the embedded runner with ``gain_set``; its summary."""
    import dataclasses
    scenario = Scenario.from_file(PAPER_FILE)
    ctrl = dataclasses.replace(scenario.controller,
                               **{k: gain_set[k] for k in gains_names()})
    sim = scenario.sim if pitch0 is None else dataclasses.replace(scenario.sim,
                                                                  pitch0=pitch0)
    scenario = dataclasses.replace(scenario, controller=ctrl, sim=sim,
                                   setpoint=setpoint or scenario.setpoint)
    rows = simulate(scenario, 60.0)
    out = summarize(rows, scenario.setpoint)
    out['max_abs_x'] = max(abs(x - scenario.setpoint[0]) for x in rows['x'])
    return out


def gains_names():
    return ('a1', 'a2', 'a', 'b', 'c', 'd', 'k11', 'k12', 'k21', 'k22')


@pytest.fixture(scope='module')
def small():
    """Run the designer on a small grid, for the paper's model and room."""
    return design.design(design.Spec(), PAPER_FILE, design.Search.small())


def test_the_small_search_keeps_every_constraint_with_margin_delta(small):
    spec = small.spec
    margins = design.margins(small.gains, spec.epsilon, spec.delta)
    assert min(margins.values()) >= spec.delta, margins
    assert design.tolerated_epsilon(small.gains, spec.delta) >= spec.epsilon
    # and the paper's do not: three constraints fail at eps = 0 already
    assert min(design.margins(small.paper, 0.0, spec.delta).values()) < 0.0


def test_the_small_search_flies_faster_than_the_papers_gains_within_the_room(small):
    spec = small.spec
    assert small.flown.settled and small.flown.excursion <= spec.room
    assert small.flown.max_pitch <= spec.max_pitch
    lo, hi = small.flown.u1_range
    assert spec.thrust[0] <= lo and hi <= spec.thrust[1]
    assert small.nominal.settle_x < small.paper_nominal.settle_x - 5.0
    assert small.nominal.settle_z < small.paper_nominal.settle_z - 10.0
    # the batch's settle times are the embedded runner's (what make demo prints)
    ran = runner_summary(small.gains)
    assert ran['settle_time_x'] == pytest.approx(small.nominal.settle_x, abs=1e-9)
    assert ran['settle_time_z'] == pytest.approx(small.nominal.settle_z, abs=1e-9)
    assert ran['max_abs_x'] == pytest.approx(small.nominal.excursion, rel=1e-6)
    # x cannot beat (65)'s linear part (poles at -1), whatever the saturations
    assert small.nominal.settle_x >= small.linear.settle_x
    assert small.linear.settle_x > 10.0


def test_the_small_search_holds_the_map_wherever_the_papers_gains_do(small):
    grid = design.Search.small().map_grid
    s = batch.BatchSettings.from_file(PAPER_FILE)
    paper = analysis.run_grid(s, *grid, controllers=('nested',))['nested']
    ours = analysis.run_grid(batch.BatchSettings(dict(s.gains, **small.gains), s.sim), *grid,
                             controllers=('nested',))['nested']
    assert not np.any(~paper.failed & ours.failed)
    assert small.map_settled == int(np.sum(~ours.failed)) >= int(np.sum(~paper.failed))


def test_more_coupling_costs_speed_and_room(small):
    # |eps| 0.025 leaves c <= 0.165: from -6 deg that swings further than 1.5 m ...
    with pytest.raises(ParamError, match='room'):
        design.design(design.Spec(epsilon=0.025), PAPER_FILE, design.Search.small())
    # ... and in a larger room it is slower
    more = design.design(design.Spec(epsilon=0.025, room=2.5), PAPER_FILE,
                         design.Search.small())
    assert more.flown.excursion > 1.5
    assert design.tolerated_epsilon(more.gains, 1e-3) >= 0.025
    assert more.gains['c'] < small.gains['c']
    assert more.flown.settle_x > small.flown.settle_x


def test_a_room_smaller_than_the_linear_loops_swing_has_no_design():
    # the linear part alone swings 0.9 m from -6 deg: no saturation levels fit 0.5 m
    with pytest.raises(ParamError, match='room'):
        design.design(design.Spec(room=0.5), PAPER_FILE, design.Search.small())


def test_a_thrust_range_caps_the_altitude_pole():
    wide = design.design(design.Spec(thrust=(0.7, 1.3)), PAPER_FILE, design.Search.small())
    narrow = design.design(design.Spec(thrust=(0.9, 1.1)), PAPER_FILE, design.Search.small())
    assert narrow.gains['a2'] < wide.gains['a2']
    assert narrow.nominal.settle_z > wide.nominal.settle_z
    for d, hi in ((wide, 1.3), (narrow, 1.1)):      # a 1 m climb: u1 = 1 + a2 / g at first
        assert 1.0 + d.gains['a2'] / 9.80665 <= hi + 1e-9


def test_the_written_file_is_the_same_for_the_same_inputs(small, tmp_path):
    one = design.write_params(tmp_path / 'one.yaml', small, PAPER_FILE, 'cmd')
    again = design.design(design.Spec(), PAPER_FILE, design.Search.small())
    two = design.write_params(tmp_path / 'two.yaml', again, PAPER_FILE, 'cmd')
    assert one == two
    checked = gains.main([str(tmp_path / 'one.yaml'), '--strict'])
    assert checked == 0


# ------------------------------------------------------------------ the designed files

def _header_command(path):
    line = next(ln for ln in path.read_text().splitlines()
                if ln.startswith('#   python -m pvtol_control.core.design'))
    return shlex.split(line[len('#   python -m pvtol_control.core.design'):])


@pytest.mark.parametrize('path', [DESIGNED, SITL])
def test_a_designed_file_passes_the_strict_checker_with_margins_of_delta(path, capsys):
    assert gains.main([str(path), '--strict']) == 0
    g = batch.BatchSettings.from_file(path).gains
    assert g['gain_check_epsilon'] >= 0.02 and g['strict_gains']
    margins = design.margins(g, g['gain_check_epsilon'], g['gain_check_delta'])
    assert min(margins.values()) >= g['gain_check_delta'], margins
    assert design.tolerated_epsilon(g, g['gain_check_delta']) >= 0.02


def test_the_designed_paper_file_flies_the_papers_scenario_fast_and_in_the_room():
    g = batch.BatchSettings.from_file(DESIGNED).gains
    ran = runner_summary(g)
    assert ran['settle_time_x'] <= 13.0 and ran['settle_time_z'] <= 6.0
    assert ran['max_abs_x'] <= 1.5 and ran['max_abs_pitch_deg'] <= 15.0
    paper = runner_summary(batch.BatchSettings.from_file(PAPER_FILE).gains)
    assert paper['settle_time_x'] > 20.0 and paper['max_abs_x'] > 3.0      # what it beats
    # the header says what the runner measures
    text = DESIGNED.read_text()
    said = re.search(r'settle x ([\d.]+) s, z ([\d.]+) s, \|x\| excursion ([\d.]+) m', text)
    assert float(said[1]) == pytest.approx(ran['settle_time_x'], abs=0.005)
    assert float(said[2]) == pytest.approx(ran['settle_time_z'], abs=0.005)
    assert float(said[3]) == pytest.approx(ran['max_abs_x'], abs=0.005)


@pytest.mark.parametrize('path', [DESIGNED, SITL])
def test_a_designed_file_holds_the_map_wherever_the_papers_gains_do(path):
    eps, pitch0, duration = analysis.map_grid()
    paper = analysis.run_grid(batch.BatchSettings.from_file(PAPER_FILE), eps, pitch0,
                              duration, controllers=('nested',))['nested']
    s = batch.BatchSettings.from_file(PAPER_FILE)
    g = batch.BatchSettings.from_file(path).gains
    ours = analysis.run_grid(batch.BatchSettings(dict(s.gains, **{k: g[k] for k in
                                                                  gains_names()}), s.sim),
                             eps, pitch0, duration, controllers=('nested',))['nested']
    lost = ~paper.failed & ours.failed
    assert not lost.any(), np.argwhere(lost)[:10]


def test_the_designed_sitl_file_steps_a_metre_without_overshoot_and_climbs_fast():
    g = batch.BatchSettings.from_file(SITL).gains
    step = runner_summary(g, setpoint=(1.0, 1.5), pitch0=0.0)
    assert step['max_abs_x'] <= 1.0 + 0.15           # never more than 0.15 m past the step
    assert step['settle_time_x'] <= 12.0 and step['settle_time_z'] <= 10.0
    assert step['max_abs_pitch_deg'] <= 10.0


@pytest.mark.parametrize('path', [DESIGNED, SITL])
def test_the_designer_rewrites_a_designed_file_as_it_is(path, tmp_path, capsys):
    args = _header_command(path)
    at = args.index('--out')
    args[at + 1] = str(tmp_path / path.name)
    assert design.main(args + ['--quiet']) == 0
    written = (tmp_path / path.name).read_text()
    assert written.replace(str(tmp_path / path.name), f'config/{path.name}') == \
        path.read_text()
