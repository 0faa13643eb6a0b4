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

"""The figures of the trials as a table, and the bounds checked against all the figures."""

from .common import COMMAND_LOSS_BOUND, HEARTBEAT_LOSS_BOUND, REENABLE_BOUND


def print_trials(f, out):
    out(f'{"trial":<16} {"n":>4} {"p50 ms":>8} {"p99 ms":>8} {"max ms":>8} {"bound ms":>9}')
    for name in ('command_loss', 'heartbeat_loss'):
        t = f[name]
        out(f'{name:<16} {t["trials"]:>4} {t["p50_ms"]:>8.1f} {t["p99_ms"]:>8.1f} '
            f'{t["max_ms"]:>8.1f} {t["bound_ms"]:>9.0f}')
    t = f['link_back']
    out(f'{"link_back":<16} {t["trials"]:>4}  silent resumes {t["silent_resume"]}, '
        f're-enable -> first override p50 {t["reenable_p50_ms"]:.1f} max '
        f'{t["reenable_max_ms"]:.1f} ms')
    t = f['arming']
    out(f'{"arming":<16} {t["trials"]:>4}  refused with throttle up {t["refused_throttle_up"]}, '
        f'accepted {t["accepted_throttle_up"]}, ARM sent with throttle up '
        f'{t["arm_sent_throttle_up"]}, released on a disarm {t["released_on_disarm"]} '
        f'(max {t["release_on_disarm_max_ms"]:.0f} ms); arm p50 {t["arm_p50_ms"]:.0f} max '
        f'{t["arm_max_ms"]:.0f} ms')
    t = f['spoof']
    out(f'{"spoof":<16} {t["trials"]:>4}  trials with frames stolen {t["trials_with_theft"]}, '
        f'frames stolen {t["frames_stolen"]} vs to the vehicle {t["frames_to_vehicle"]} '
        f'({100 * t["stolen_fraction"]:.0f} %)')
    for name, s in f['signing'].items():
        if isinstance(s, dict):
            extra = ''.join(f', {k} {s[k]}' for k in ('state_changed', 'failsafe',
                                                      'genuine_after', 'failsafe_ms')
                            if k in s)
            out(f'  signing {name:<30} sent {s["sent"]:>5}, accepted {s["accepted"]}{extra}')


def check_bounds(f):
    """Return the broken bounds as a list of sentences."""
    broken = []
    for name in ('supervisor', 'bridge', 'stepper', 'params', 'link'):
        t = f[name]
        for key in ('nonfinite_out', 'out_of_limits', 'violations', 'escapes'):
            if t[key]:
                broken.append(f'{name}: {key} = {t[key]} (must be 0)')
        if t['inputs'] < f['required_inputs']:
            broken.append(f'{name}: only {t["inputs"]} hostile inputs '
                          f'(< {f["required_inputs"]})')
    if f['link']['probes_back'] != f['link']['probes_sent']:
        broken.append('link: valid datagrams lost after hostile ones')
    for name, bound in (('command_loss', COMMAND_LOSS_BOUND),
                        ('heartbeat_loss', HEARTBEAT_LOSS_BOUND)):
        t = f[name]
        if t['failed'] or t['trials'] < f['required_trials']:
            broken.append(f'{name}: {t["failed"]} trials failed, {t["trials"]} measured')
        if not t['max_ms'] <= bound * 1e3:
            broken.append(f'{name}: max {t["max_ms"]:.1f} ms > {bound * 1e3:.0f} ms')
    t = f['link_back']
    if t['silent_resume'] or t['trials'] < f['required_trials']:
        broken.append(f'link_back: {t["silent_resume"]} silent resumes in {t["trials"]} trials')
    if t['reenable_refused'] or t['reenable_failed']:
        broken.append('link_back: re-enable after link back did not drive')
    elif t['reenable_max_ms'] > REENABLE_BOUND * 1e3:
        broken.append(f'link_back: re-enable -> first override {t["reenable_max_ms"]:.0f} ms '
                      f'> {REENABLE_BOUND * 1e3:.0f} ms')
    t = f['arming']
    if t['accepted_throttle_up'] or t['arm_sent_throttle_up'] or t['failed'] \
            or t['refused_throttle_up'] < f['required_trials'] \
            or t['released_on_disarm'] < f['required_trials']:
        broken.append(f'arming: {t["accepted_throttle_up"]} accepted and '
                      f'{t["arm_sent_throttle_up"]} ARM sent with the throttle up, '
                      f'{t["released_on_disarm"]} released on a disarm, '
                      f'{t["failed"]} failed')
    t = f['spoof']
    if t['trials_with_theft'] or t['repinned_checks'] or t['failed']:
        broken.append(f'spoof: {t["trials_with_theft"]} of {t["trials"]} trials re-pinned the '
                      f'stream to the spoofer ({t["frames_stolen"]} frames stolen, '
                      f'{t["failed"]} failed)')
    for name, s in f['signing'].items():
        if not isinstance(s, dict):
            broken.append(f'signing: {name}')
            continue
        if s['accepted']:
            broken.append(f'signing: {s["accepted"]} {name} frames accepted')
        if s.get('state_changed') or s.get('failsafe') or s.get('genuine_after') == 0:
            broken.append(f'signing: {name} frames changed the bridge (state '
                          f'{s["state_changed"]}, failsafe {s["failsafe"]}, genuine frames '
                          f'after {s["genuine_after"]})')
        if 'failsafe_ms' in s and not s['failsafe_ms'] <= HEARTBEAT_LOSS_BOUND * 1e3:
            broken.append(f'signing: replayed heartbeats delayed the link-loss failsafe '
                          f'({s["failsafe_ms"]:.0f} ms)')
    return broken
