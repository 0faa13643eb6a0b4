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
Issue 28 on PX4 SITL (SIH): the preflight check as PX4 boots, and the bridge killed in OFFBOARD.

Skipped as test_px4_sitl.py is (``PVTOL_PX4_SITL``, a private network namespace).  PX4
as its SITL start-up leaves it, attitude targets (OFFBOARD), no pilot: the check blocks
on COM_OBL_RC_ACT (0, Position: the offboard-loss action needs a position and a pilot)
and warns on NAV_RCL_ACT; ``--apply --yes`` writes the fixes (PX4's integer parameters
bytewise) and the check passes.  Then the bridge flies OFFBOARD at 1.5 m and its process
is killed with SIGKILL: PX4's offboard-loss failsafe takes it to AUTO.LAND (custom main
mode 4, sub mode 6) within COM_OF_LOSS_T + 0.5 s, and it lands, by SIH's truth
(HIL_STATE_QUATERNION).  ``px4_preflight_steps.py`` does it beside PX4; about 2 minutes.
"""

import json
from pathlib import Path
import sys

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import test_px4_sitl  # noqa: E402 (beside this file)

pytestmark = test_px4_sitl.pytestmark
HERE = Path(__file__).resolve().parent
AUTO_LAND = (4 << 16) | (6 << 24)       #: PX4 custom mode: main mode 4 (AUTO), sub mode 6
AUTO_LOITER = (4 << 16) | (3 << 24)     #: Hold
TOUCHDOWN = 0.1                         #: [m] above where it stood


def _findings(run):
    return {f['name']: f for f in run['json']['findings']}


def _severity(run, severity):
    return sorted(n for n, f in _findings(run).items() if f['severity'] == severity)


def test_px4_sitl_preflight_then_the_bridge_killed_in_offboard(tmp_path):
    params = test_px4_sitl._params(tmp_path, command_interface='attitude_target',
                                   pitch_mapping='angle')
    out = tmp_path / 'killed.json'
    done, log = test_px4_sitl._beside_px4(
        [sys.executable, str(HERE / 'px4_preflight_steps.py'), str(params), str(out)],
        tmp_path)
    assert done.returncode == 0, (done.stderr[-3000:], log[-2000:])
    r = json.loads(out.read_text())
    first, apply, again = r['first'], r['apply'], r['again']
    for name in ('first', 'apply', 'again'):
        run = r[name]
        print(f'PX4 preflight {name}: exit {run["status"]} in {run["seconds"]:.2f} s, '
              f'{run["json"]["counts"] if run["json"] else run["stderr"][-300:]}')
    print('  blocking:', [(f['name'], f['shown'], f['fix']) for f in
                          _findings(first).values() if f['severity'] == 'block'])
    print('  warnings:', [(f['name'], f['shown'], f['fix']) for f in
                          _findings(first).values() if f['severity'] == 'warn'])
    print('  changed:', apply['json']['changed'])
    assert first['status'] == 1 and 'COM_OBL_RC_ACT' in _severity(first, 'block')
    assert 'NAV_RCL_ACT' in _severity(first, 'warn')
    assert apply['status'] == 0 and again['status'] == 0 and not _severity(again, 'block')
    fixes = first['json']['fixes']
    assert fixes == test_px4_sitl.OFFBOARD_FIXES     # what the OFFBOARD flights start with
    assert {line.split()[1] for line in apply['json']['changed']} == set(fixes)
    for name, value in fixes.items():        # read back as written (integers bytewise)
        assert _findings(again)[name]['value'] == pytest.approx(value), name
    loss = _findings(again)['COM_OF_LOSS_T']['value']

    print((tmp_path / 'runner.log').read_text()[-600:] if 'error' in r else '')
    assert 'error' not in r, r['error']
    kill = r['kill']
    modes = [(round(t - kill, 2), hex(m), a) for t, m, a in r['modes'] if t >= kill - 1.0]
    texts = [(round(t - kill, 2), text) for t, text in r['texts'] if t >= kill - 1.0]
    land = next((t for t, m, _ in r['modes'] if t >= kill and m == AUTO_LAND), None)
    truth = [s for s in r['truth'] if s[0] >= kill]
    before = [s for s in r['truth'] if s[0] <= kill][-1]
    down = next((s for s in truth if s[2] < TOUCHDOWN), None)
    impact = max(s[3] for s in truth if down and down[0] - 0.3 <= s[0] <= down[0] + 0.2) \
        if down else float('nan')

    def px4_clock(t):
        """Return PX4's time [s] (lockstep: not the wall's) when this script was at ``t``."""
        return [b for b in r['boot'] if b[0] <= t][-1][1]
    failsafes = [t for t, text in r['texts'] if t >= kill and text.startswith('Failsafe')]
    hold = r['params']['COM_FAIL_ACT_T']
    first = px4_clock(failsafes[0]) - px4_clock(kill) if failsafes else float('nan')
    landing = px4_clock(failsafes[-1]) - px4_clock(kill) if failsafes else float('nan')
    print(f'PX4 SIH, bridge SIGKILLed in {hex(r["mode_before"])} at {before[2]:.2f} m: '
          f'modes (s, mode, armed) {modes}; texts {texts}; params {r["params"]}')
    print(f'  first failsafe {first:.2f} s after the kill on the PX4 clock '
          f'({failsafes[0] - kill if failsafes else float("nan"):.2f} s on the wall), the '
          f'action {landing:.2f} s (COM_FAIL_ACT_T {hold:g}), AUTO.LAND in the heartbeat '
          f'{land - kill if land else float("nan"):.2f} s on the wall; touched down '
          f'{down[0] - kill if down else float("nan"):.2f} s after, at {impact:.2f} m/s '
          f'(fastest descent {max(s[3] for s in truth):.2f} m/s)')
    assert r['mode_before'] == (6 << 16)                # OFFBOARD
    # PX4's failsafe within COM_OF_LOSS_T + 0.5 s of the last setpoint (at most a tick
    # before the kill): the first is the lost MANUAL_CONTROL the bridge keeps alive
    # beside the targets (COM_RC_LOSS_T 0.5 s), Hold for COM_FAIL_ACT_T, then the
    # action both losses now have: Land
    assert failsafes and first <= loss + 0.45, texts
    out_of_offboard = next(m for t, m, _ in r['modes'] if t >= kill and m != (6 << 16))
    assert out_of_offboard in (AUTO_LOITER, AUTO_LAND), hex(out_of_offboard)
    assert landing <= first + hold + 0.5
    assert land is not None
    assert down is not None and impact < 1.0
    assert r['modes'][-1][2] is False                   # disarmed
