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
Issues 28 and 29 on real firmware: the preflight check, and the bridge dying, on SITL.

Skipped as test_sitl.py is (``PVTOL_ARDUPILOT_SITL``, a private network namespace);
each test starts SITL with test_sitl's ``_beside_sitl`` and runs a role of
``sitl_preflight_steps.py`` beside it, which writes what it measured as JSON.

- The check on copter.parm as shipped blocks (exit 1) on RC_OVERRIDE_TIME, FS_GCS_ENABLE
  and FS_OPTIONS, each with its fix, in under 10 s and without a PARAM_SET; ``--apply
  --yes`` writes exactly test_sitl's ``PREFLIGHT_FIXES`` and exits 0; again, 0.  The same
  for attitude targets and for a safety pilot.  MAV_GCS_SYSID 1 blocks, and the bridge
  refuses to arm naming it.
- With the fixes, the bridge's process killed (SIGKILL) in a hover at 1.5 m, SITL's
  radio held by nobody (throttle down): the GCS failsafe lands the vehicle (LAND,
  touched down below 1 m/s by SIM_STATE's truth, disarmed) in STABILIZE, ACRO and
  GUIDED_NOGPS; with copter.parm as shipped (``preflight: warn``) it falls.
- Issue 29: armed by the bridge and never enabled, ArduCopter disarms by itself
  (DISARM_DELAY) and the bridge releases the throttle in the same tick: the radio's
  throttle is the vehicle's again (RC_CHANNELS on a second link), and a ground
  station's arming spins the motors from it (SERVO_OUTPUT_RAW).

About 6 minutes for the checks, 1.5 minutes for each flight.
"""

import json
from pathlib import Path
import re
import sys

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import test_sitl  # noqa: E402 (beside this file)
from test_sitl import ATTITUDE_FIXES, bridge_params, FIXED, PREFLIGHT_FIXES  # noqa: E402

pytestmark = test_sitl.pytestmark
STEPS = str(Path(__file__).resolve().parent / 'sitl_preflight_steps.py')
TOUCHDOWN = 0.1             #: [m] above the ground at boot: touched down
LAND = 9                    #: ArduCopter's custom mode LAND
GUIDED_NOGPS = 20


def _steps(tmp_path, role, *args, parm=None, fixes=FIXED):
    out = tmp_path / f'{role}.json'
    command = [sys.executable, STEPS, role, str(out), *(str(a) for a in args)]
    test_sitl._beside_sitl(command, tmp_path, parm=parm, fixes=fixes)
    return json.loads(out.read_text())


def _parm_plus(tmp_path, lines):
    """Return copter.parm with ``lines`` {name: value} appended, as a file."""
    parm = tmp_path / 'copter_plus.parm'
    parm.write_text(test_sitl._parm().read_text() + '\n'
                    + ''.join(f'{k} {v}\n' for k, v in lines.items()))
    return parm


def _values(run):
    """Return {parameter: value read} of a run's findings ('FS_OPTIONS (bit 4)': FS_OPTIONS)."""
    return {f['name'].split(' ')[0]: f['value'] for f in run['json']['findings']}


def _blocking(run):
    return [f for f in run['json']['findings'] if f['severity'] == 'block']


def _changed(run):
    """Return {name: new value} of the 'changed NAME old -> new' lines of an --apply."""
    found = {}
    for line in run['json']['changed']:
        match = re.fullmatch(r'changed (\S+) \S+ -> (\S+)', line)
        assert match, line
        found[match.group(1)] = float(match.group(2))
    return found


@pytest.mark.parametrize('interface, pilot', sorted(PREFLIGHT_FIXES))
def test_the_check_on_copter_parm_as_shipped_and_its_apply(interface, pilot, tmp_path):
    """Blocks, says the fixes, writes nothing; --apply writes PREFLIGHT_FIXES; then 0."""
    parm = None
    params = test_sitl.find_config('mavlink_ardupilot_sitl.yaml')
    if interface == 'attitude_target':
        parm = _parm_plus(tmp_path, {'GUID_OPTIONS': 8})   # as the flights have it
        params = bridge_params(tmp_path, command_interface='attitude_target')
    steps = _steps(tmp_path, 'check', params, pilot, parm=parm, fixes=None)
    first, plain, apply, again = (steps[k] for k in ('first', 'plain', 'apply', 'again'))
    print(f'{interface}, pilot {pilot}:')
    for name, run in (('first', first), ('plain', plain), ('apply', apply),
                      ('again', again)):
        counts = run['json']['counts'] if run['json'] else run['stderr'][-300:]
        print(f'  {name:6s} exit {run["status"]}  {run["seconds"]:5.2f} s  {counts}')
    print('  blocking:', [(f['name'], f['shown'], f['fix']) for f in _blocking(first)])
    print('  changed:', apply['json']['changed'])
    assert first['status'] == 1 and plain['status'] == 1
    assert all(f['fix'] for f in _blocking(first)), _blocking(first)  # each says its fix
    assert plain['seconds'] < 10.0 and again['seconds'] < 10.0
    assert _values(plain) == _values(first)                          # nothing written
    assert steps['plain_param_values_on_5762'] == 0                   # no PARAM_SET seen
    assert apply['status'] == 0 and again['status'] == 0
    assert _changed(apply) == pytest.approx(PREFLIGHT_FIXES[interface, pilot])
    echoed = {name for name, _ in steps['apply_param_values_on_5762']}
    assert echoed == set(PREFLIGHT_FIXES[interface, pilot])           # what SITL saw set
    assert not _blocking(again)
    for name, value in PREFLIGHT_FIXES[interface, pilot].items():
        assert _values(again)[name] == pytest.approx(value)
    if (interface, pilot) == ('rc_override', 'absent'):
        names = {f['name'] for f in _blocking(first)}
        assert names == {'RC_OVERRIDE_TIME', 'FS_GCS_ENABLE', 'FS_OPTIONS (bit 4)'}, names


def test_mav_gcs_sysid_1_blocks_and_the_bridge_refuses_naming_it(tmp_path):
    """The fixes in, MAV_GCS_SYSID 1: the one blocking finding, and the bridge's refusal."""
    parm = _parm_plus(tmp_path, {'MAV_GCS_SYSID': 1})
    params = test_sitl.find_config('mavlink_ardupilot_sitl.yaml')
    steps = _steps(tmp_path, 'sysid', params, parm=parm)
    check, runner = steps['check'], steps['runner']
    refusal = runner['stderr'].strip().splitlines()[-1]
    print('blocking:', [(f['name'], f['shown'], f['why']) for f in _blocking(check)])
    print('runner:', runner['status'], refusal)
    assert check['status'] == 1
    assert [f['name'] for f in _blocking(check)] == ['MAV_GCS_SYSID']
    assert _blocking(check)[0]['fix'] == {'MAV_GCS_SYSID': 255}
    assert runner['status'] != 0
    # the bridge refuses ~/arm already (its overrides would be dropped), enable too
    assert 'refused: preflight: MAV_GCS_SYSID 1' in refusal, refusal


def touchdown(result):
    """
    Return the touch-down of a flight the bridge was killed in, by SIM_STATE's truth.

    (seconds after the kill, the fastest descent [m/s] within 0.3 s before it and 0.2 s
    after, the fastest descent after the kill), or None if it never came down.
    """
    kill = result['kill']
    after = [s for s in result['sim'] if s[0] >= kill]
    down = next((s for s in after if s[1] < TOUCHDOWN), None)
    if down is None:
        return None
    near = [s[2] for s in after if down[0] - 0.3 <= s[0] <= down[0] + 0.2]
    return down[0] - kill, max(near), max(s[2] for s in after)


def _modes_after(result):
    return [(round(t - result['kill'], 2), mode, armed) for t, mode, armed in result['beats']
            if t >= result['kill'] - 1.0]


@pytest.mark.parametrize('case', ['stabilize', 'acro', 'guided_nogps', 'shipped'])
def test_the_bridge_killed_in_a_hover(case, tmp_path):
    """SIGKILL at 1.5 m, nobody on the radio: LAND, under 1 m/s, disarmed (shipped: falls)."""
    mode, fixes, parm = case, FIXED, None
    if case == 'guided_nogps':          # armed in STABILIZE, the bridge asks GUIDED_NOGPS
        mode, fixes = 'stabilize', ATTITUDE_FIXES
        parm = _parm_plus(tmp_path, {'GUID_OPTIONS': 8})
        params = bridge_params(tmp_path, command_interface='attitude_target')
    elif case == 'shipped':             # copter.parm as shipped: only a warning lets it fly
        mode, fixes = 'stabilize', None
        params = bridge_params(tmp_path, preflight='warn')
    else:
        params = test_sitl.find_config('mavlink_ardupilot_sitl.yaml')
    result = _steps(tmp_path, 'kill', params, mode, parm=parm, fixes=fixes)
    print((tmp_path / 'runner.log').read_text()[-400:] if 'error' in result else '')
    assert 'error' not in result, result.get('error')
    texts = [(round(t - result['kill'], 2), text) for t, text in result['texts']
             if t >= result['kill']]
    down = touchdown(result)
    modes = _modes_after(result)
    print(f'{case}: killed at {result["height_at_kill"]:.2f} m in mode '
          f'{result["mode_before"]}; modes after (s, mode, armed) {modes}; texts {texts}')
    if down:
        print(f'  touched down {down[0]:.2f} s after the kill at {down[1]:.2f} m/s '
              f'(fastest descent {down[2]:.2f} m/s)')
    assert down is not None, 'never came down within 40 s'
    if case == 'shipped':
        assert down[1] > 3.0                     # issue 28: 5.2 m/s
        return
    assert result['mode_before'] == (GUIDED_NOGPS if case == 'guided_nogps'
                                     else {'stabilize': 0, 'acro': 1}[case])
    land = next(t for t, m, _ in modes if m == LAND)
    # FS_GCS_TIMEOUT 2 s after the GCS was last heard, checked at 3 Hz: overrides count
    # as hearing it, attitude targets do not (only the bridge's 1 Hz heartbeat: LAND came
    # 1.63 s after the kill in GUIDED_NOGPS, 2.22-2.26 s with overrides)
    assert (1.0 if case == 'guided_nogps' else 1.9) < land < 2.5
    assert any('GCS Failsafe' in text for _, text in texts), texts
    assert down[1] < 1.0 and down[2] < 1.0
    assert modes[-1][2] is False                 # disarmed
    assert all(m == LAND for t, m, _ in modes if t >= land)


def test_armed_and_never_enabled_the_bridge_lets_go_when_the_autopilot_disarms(tmp_path):
    """Issue 29: DISARM_DELAY disarms; release in the same tick; the radio is back."""
    params = test_sitl.find_config('mavlink_ardupilot_sitl.yaml')
    r = _steps(tmp_path, 'hold', params)
    ticks = r['ticks']
    armed_ticks = [i for i, k in enumerate(ticks) if k[1]]
    assert armed_ticks, 'the bridge never saw the vehicle armed'
    seen = next(i for i in range(armed_ticks[0], len(ticks)) if not ticks[i][1])
    held = ticks[seen - 1]
    release = next(i for i in range(seen, len(ticks)) if ticks[i][3] == 'release')
    disarm_after = ticks[seen][0] - r['armed']
    beat = next(t for t, _, armed in r['beats'] if not armed and t > r['armed'])
    back = next((t for t, chan3 in r['rc'] if t > beat and chan3 == 1200), None)
    print(f'held {held[2]} {held[3]} {held[4]}; the autopilot disarmed it '
          f'{disarm_after:.1f} s after the arming; release {release - seen} tick(s) after '
          f'the bridge saw it: {ticks[release][2:]}; the radio throttle (1200) on '
          f'RC_CHANNELS {back - beat if back else float("nan"):.2f} s after the monitor\'s '
          'disarmed heartbeat')
    assert held[2] == 'holding' and held[3] == 'override'
    assert 8.0 < disarm_after < 14.0                            # DISARM_DELAY 10 s
    assert release - seen <= 1
    assert back is not None and back - beat < 0.5
    assert all(k[3] == 'none' for k in ticks[release:] if k[0] > r['released'])
    # the pilot's own arming from the ground station, then the radio's throttle
    assert r['gcs_armed'] is not None
    idle = [s for s in r['servos'] if r['gcs_armed'] < s[0] < r['throttle_up']]
    up = [s for s in r['servos'] if r['throttle_up'] + 1.0 < s[0] < r['throttle_down']]
    idle_pwm = sum(s[1] for s in idle) / len(idle)
    up_pwm = sum(s[1] for s in up) / len(up)
    print(f'motor 1 armed at idle {idle_pwm:.0f} us, radio throttle 1300: {up_pwm:.0f} us')
    assert up_pwm > idle_pwm + 50
