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
The calibration command against the vehicle simulator, in virtual time.

The simulator's airframe constants (measured on SITL) are the truth the fits must
find; its firmware model is not the bridge's, so recovering them is not a tautology.
"""

import dataclasses
import math

from pvtol_bridge import calibrate
from pvtol_bridge.flight import Clock
from pvtol_control.nodes.paramspec import load_params_file
from pvtol_sim.mavlink_runner import make_bridge
from pvtol_sim.mavlink_vehicle import make_vehicle, vehicle_params
import pytest


def calibrate_on_the_simulator(mode, extra=(), vehicle=None):
    bridge = make_bridge({'url': 'udpin:127.0.0.1:0'})
    values, sim = vehicle_params((), dict({'url': f'udpout:127.0.0.1:{bridge.link.local_port}',
                                           'mode': mode}, **(vehicle or {})))
    sim = dataclasses.replace(sim, pitch0=0.0)
    sim_vehicle = make_vehicle(values, sim, now=0.0)

    def exchange(now):
        sim_vehicle.poll(now)
        sim_vehicle.step(now)
    args = calibrate.build_parser().parse_args(['--url', 'sim', '--out', 'unused.yaml',
                                                '--arm', *extra])
    lines = []
    try:
        status, section, notes = calibrate.run(args, bridge, {'url': 'sim'}, {},
                                               out=lines.append, clock=Clock(False),
                                               exchange=exchange)
    finally:
        bridge.link.close()
        sim_vehicle.link.close()
    return status, section, notes, lines, sim_vehicle


@pytest.mark.parametrize('mode', ['stabilize', 'acro'])
def test_it_finds_the_vehicles_constants(mode):
    # an airframe unlike the bridge's defaults (drags 0.3, no trim): the fits must find it
    airframe = {'ahrs_pitch_bias_deg': 0.5, 'drag': 0.5, 'vertical_drag': 0.15,
                'hover_throttle': 0.33}
    status, section, notes, lines, vehicle = calibrate_on_the_simulator(mode, (), airframe)
    assert status == 0, lines[-3:]
    truth = vehicle.copter.airframe
    cfg = vehicle.config
    assert section['hover_seed'] == pytest.approx(truth.hover_throttle, rel=0.003)
    assert math.degrees(section['hover_pitch']) == pytest.approx(0.5, abs=0.05)
    assert section['vertical_drag'] == pytest.approx(cfg.vertical_drag, abs=0.06)
    assert section['horizontal_drag'] == pytest.approx(cfg.drag, abs=0.08)
    # what the bridge must invert comes from the autopilot, as read
    assert section['hover_throttle'] == 0.39 and section['throttle_min'] == 1000
    if mode == 'stabilize':
        # ATC_INPUT_TC 0.15 s plus the rate loop and the 20 ms input latency
        assert 0.17 <= section['angle_lead1'] <= 0.24
        assert 0.005 <= section['angle_lead2'] <= 0.016
        assert any(n.startswith('STABILIZE: gain 1.0') for n in notes)
    else:
        assert 0.03 <= section['rate_lead'] <= 0.09
        assert any(n.startswith('ACRO:') for n in notes)
    assert any('landed and disarmed' in line for line in lines)
    assert not vehicle.armed


def test_a_limit_aborts_with_land_and_nothing_to_write():
    status, section, _, lines, vehicle = calibrate_on_the_simulator(
        'stabilize', ('--max-drift', '0.02'), {'cross_disturbance': 0.2})
    assert status == 3 and section is None
    assert any('aborted: drift' in line for line in lines)
    assert vehicle.mode == 9                        # LAND asked


def test_the_file_it_writes_loads_as_a_bridge_file(tmp_path):
    path = tmp_path / 'cal.yaml'
    calibrate.write_file(str(path), {'url': 'tcp:127.0.0.1:5760', 'angle_lead1': 0.2,
                                     'hover_seed': 0.3603},
                         ['STABILIZE: gain 1.0', 'vertical: hover 0.36'])
    values = load_params_file(str(path), 'pvtol_bridge')
    assert values == {'url': 'tcp:127.0.0.1:5760', 'angle_lead1': 0.2, 'hover_seed': 0.3603}
    assert calibrate._previous_notes(str(path)) == ['STABILIZE: gain 1.0']


def test_help_and_bad_arguments(capsys):
    with pytest.raises(SystemExit) as done:
        calibrate.main(['--help'])
    assert done.value.code == 0
    assert '--max-height' in capsys.readouterr().out
    out = []
    assert calibrate.main(['--url', 'tcp:127.0.0.1:1', '--out', 'x.yaml', '--height', '2.8'],
                          out=out.append) == 2
    assert 'max-height' in out[-1]
    out.clear()
    assert calibrate.main(['--url', 'nowhere', '--out', 'x.yaml'], out=out.append) == 2
    assert 'nowhere' in out[-1]
