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

"""``make stress`` (the package bench/stress/) in quick mode, in-process: every bound asserted."""

import copy
import importlib.util
import json
from pathlib import Path
import sys

import pytest

STRESS = Path(__file__).resolve().parent.parent / 'bench' / 'stress' / '__init__.py'
_spec = importlib.util.spec_from_file_location('stress', STRESS,
                                               submodule_search_locations=[str(STRESS.parent)])
stress = importlib.util.module_from_spec(_spec)
sys.modules['stress'] = stress             # for the package's relative imports
_spec.loader.exec_module(stress)

TARGETS = ('supervisor', 'bridge', 'stepper', 'params', 'link')


@pytest.fixture(scope='module')
def figures():
    lines = []
    result = stress.run(quick=True, seed=1, out=lines.append)
    result['printed'] = lines
    return result


@pytest.mark.parametrize('target', TARGETS)
def test_hostile_inputs_give_no_bad_command_and_no_escape(figures, target):
    t = figures[target]
    assert t['inputs'] >= stress.QUICK_INPUTS
    assert t['nonfinite_out'] == 0
    assert t['out_of_limits'] == 0
    assert t['violations'] == 0
    assert t['escapes'] == 0
    assert t['commands_out'] > 0          # the fuzzing reached the outputs
    assert t['refusals'] > 0              # and the refusals


def test_no_valid_datagram_is_lost_after_a_hostile_one(figures):
    link = figures['link']
    assert link['probes_sent'] == stress.QUICK_INPUTS
    assert link['probes_back'] == link['probes_sent']
    assert link['bad_frames'] > 0


def test_command_loss_lands_within_250_ms_at_the_vehicle(figures):
    t = figures['command_loss']
    assert t['trials'] == stress.QUICK_TRIALS and t['failed'] == 0
    assert 150.0 <= t['p50_ms'] <= t['max_ms'] <= 250.0   # command_timeout is 0.15 s
    assert t['land_first'] == t['trials']                  # failsafe_action land


def test_heartbeat_loss_fails_safe_within_link_timeout_plus_100_ms(figures):
    t = figures['heartbeat_loss']
    assert t['trials'] == stress.QUICK_TRIALS and t['failed'] == 0
    bound = (stress.LINK_TIMEOUT + 0.1) * 1e3
    assert stress.LINK_TIMEOUT * 1e3 <= t['p50_ms'] <= t['max_ms'] <= bound
    assert t['bridge_detect_max_ms'] <= bound


def test_link_back_does_not_resume_until_enabled_again(figures):
    t = figures['link_back']
    assert t['trials'] == stress.QUICK_TRIALS
    assert t['silent_resume'] == 0
    assert t['reenable_refused'] == 0 and t['reenable_failed'] == 0
    assert t['reenable_max_ms'] <= 100.0


def test_arming_is_refused_with_the_throttle_up(figures):
    t = figures['arming']
    assert t['trials'] == stress.QUICK_TRIALS and t['failed'] == 0
    assert t['refused_throttle_up'] == stress.QUICK_TRIALS
    # the pilot's disarm while driving releases the sticks within a tick or two (20 Hz)
    assert t['released_on_disarm'] == stress.QUICK_TRIALS
    assert t['release_on_disarm_max_ms'] <= 100.0
    assert t['accepted_throttle_up'] == 0
    assert t['arm_sent_throttle_up'] == 0


@pytest.mark.parametrize('attack', ('wrong_key', 'wrong_key_future', 'unsigned', 'unsigned_v1',
                                    'replayed'))
def test_signing_wrong_key_unsigned_and_replayed_frames_change_nothing(figures, attack):
    s = figures['signing'][attack]
    assert s['sent'] > 0 and s['accepted'] == 0
    assert s['dropped_by_link'] >= s['sent']
    assert s['state_changed'] == 0 and s['failsafe'] == 0
    assert s['genuine_after'] == 1            # the vehicle's own frames still pass


def test_replayed_heartbeats_do_not_hide_a_lost_vehicle(figures):
    s = figures['signing']['replayed_heartbeats_after_loss']
    assert s['sent'] > 0 and s['accepted'] == 0
    assert s['failsafe_ms'] <= (stress.LINK_TIMEOUT + 0.1) * 1e3


def test_a_spoofer_with_the_vehicle_id_does_not_get_the_stream(figures):
    t = figures['spoof']
    assert t['trials'] == stress.QUICK_TRIALS and t['failed'] == 0
    assert t['frames_to_vehicle'] > 0
    assert t['frames_stolen'] == 0 and t['repinned_checks'] == 0


def test_the_quick_run_breaks_no_bound(figures):
    assert stress.check_bounds(figures) == []


@pytest.mark.parametrize('target, key, value', [
    ('supervisor', 'nonfinite_out', 1),
    ('bridge', 'escapes', 1),
    ('stepper', 'out_of_limits', 2),
    ('params', 'inputs', 10),
    ('command_loss', 'max_ms', 251.0),
    ('heartbeat_loss', 'max_ms', 601.0),
    ('link_back', 'silent_resume', 1),
    ('arming', 'arm_sent_throttle_up', 1),
    ('spoof', 'trials_with_theft', 1),
])
def test_a_broken_bound_makes_the_exit_status_non_zero(figures, capsys, target, key, value):
    intact = copy.deepcopy(figures)
    assert stress.main(['--quick'], runner=lambda **_: copy.deepcopy(intact)) == 0
    broken = copy.deepcopy(figures)
    broken[target][key] = value
    assert stress.main(['--quick'], runner=lambda **_: broken) == 1
    out = capsys.readouterr().out.splitlines()
    assert any(line.startswith(f'BOUND BROKEN: {target}') for line in out)
    last = json.loads(out[-1])                            # one JSON line at the end
    assert last['broken'] and last[target][key] == value


def test_a_signing_attack_that_got_through_breaks_a_bound(figures):
    broken = copy.deepcopy(figures)
    broken['signing']['replayed']['accepted'] = 3
    assert any('replayed' in s for s in stress.check_bounds(broken))


def test_the_counting_sees_an_escape_and_a_pwm_off_limits(monkeypatch):
    calls = []

    def tick(self, now):
        calls.append(now)
        raise ZeroDivisionError('planted')
    monkeypatch.setattr(stress.ControllerSupervisor, 'tick', tick)
    tally = stress.fuzz_supervisor(300, 0)
    assert calls and sum(tally.escapes.values()) == len(calls)
    under = stress.BridgeUnderTest()
    under.link.sent.append(stress.mavlink.MAVLink_rc_channels_override_message(
        1, 1, 65535, 2500, 1500, *([65535] * 5 + [0] * 10)))
    tally = stress.Tally('bridge')
    stress.check_sent(tally, under, 0.0)
    assert tally.out_of_limits == 1        # 2500 us on the pitch channel (max 1900)


def test_reasons_are_counted_without_their_numbers():
    assert stress.short('pose stamped 0.300 s in the future refused (beyond 0.05)') == \
        'pose stamped # s in the future refused'
    assert stress.short("a1: expected a number, got 'x'") == 'a1: expected a number, got …'
    assert stress.short('non-finite command refused: u1=np.float32(inf) u2=-1.5') == \
        'non-finite command refused: u1=# u2=#'
