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
The fault trials over real UDP on loopback, with latency p50 / p99 / max.

- command loss -> LAND asked or channels released, at the vehicle end, from the last
  command;
- vehicle heartbeat loss -> failsafe, at the vehicle end, from the last heartbeat it
  sent, then link back -> no silent resume (nothing drives until ``request_enable``);
- arming refused with the throttle up, and a disarm under the bridge released at once;
- spoofing: a frame with the vehicle's system id from a new address must not re-pin the
  bridge's stream while the known address is alive.
"""

from collections import Counter
import math
import time

from pvtol_bridge.link import MavlinkLink
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .common import COMMAND_LOSS_BOUND, HEARTBEAT_LOSS_BOUND, percentiles, short
from .loopback import drive, Pair, run_pairs, wait


def settled(pair, results, pause, u1=1.0):
    """Drive ``pair``, then let it fly ``pause`` s; return the time, or None (a failed trial)."""
    if not (yield from drive(pair, results, u1)):
        results['failed'] += 1
        return None
    now, _ = yield wait(pause)
    return now


def command_loss_trials(pair, n, results):
    for _ in range(n):
        if (yield from settled(pair, results, 0.2)) is None:
            continue
        pair.commanding = False
        t_last = pair.last_cmd
        v = pair.vehicle
        now, ok = yield (lambda now: v.first_event(t_last) is not None), 1.0
        if ok:
            results['latency'].append(v.first_event(t_last) - t_last)
            results['kinds'][dict(v.events)[v.first_event(t_last)]] += 1
        else:
            results['failed'] += 1


def heartbeat_loss_trials(pair, n, results, back):
    b, v = pair.bridge, pair.vehicle
    for _ in range(n):
        if (yield from settled(pair, results, 0.2)) is None:
            continue
        v.heartbeats = False
        t_hb = v.last_hb
        now, ok = yield (lambda now: v.first_event(t_hb) is not None), 2.0
        if not ok:
            results['failed'] += 1
            continue
        results['latency'].append(v.first_event(t_hb) - t_hb)
        now, ok = yield (lambda now: (b.failsafe or '').startswith('link lost')), 1.0
        results['bridge_detect'].append(now - t_hb)
        # link back, commands still flowing: nothing may drive until request_enable
        v.heartbeats = True
        v.heartbeat_now()
        t_back = now
        now, ok = yield (lambda now: b.link_up(now)), 1.0
        now, _ = yield wait(0.5)
        silent = [t for t in v.driven if t > t_back]
        if silent or b.state == 'driving' or b.enabled:
            back['silent_resume'] += 1
        back['trials'] += 1
        ok, why = b.request_enable(True, now)
        if not ok:
            back['reenable_refused'][short(why)] += 1
            continue
        t_enable = now
        now, ok = yield (lambda now: any(t > t_enable for t in v.driven)), 1.0
        if ok:
            back['reenable_latency'].append(next(t for t in v.driven if t > t_enable)
                                            - t_enable)
        else:
            back['reenable_failed'] += 1


def arming_trials(pair, n, results):
    b, v = pair.bridge, pair.vehicle
    for _ in range(n):
        now = yield from settled(pair, results, 0.1, u1=1.3)
        if now is None:
            continue
        before = len(v.arm_commands)
        ok, why = b.request_arm(True, now)             # driving, throttle up
        results['bridge_refused' if not ok else 'bridge_accepted'] += 1
        if not ok:
            results['reasons'][short(why)] += 1
        v.armed = False                                 # the pilot disarmed
        v.heartbeat_now()
        now, _ = yield (lambda now: not b.armed), 1.0
        t_disarm = now
        # a disarmed vehicle is released at once (``machine``: driving --disarmed-->)
        now, ok = yield (lambda now: b.state == 'releasing'), 0.1
        results['released_on_disarm'] += int(ok)
        results['release_ms'].append((now - t_disarm) * 1e3)
        now, _ = yield wait(0.3)
        up = [c for c in v.arm_commands[before:] if c[1] is None or c[1] > 1130]
        results['arm_sent_throttle_up'] += len(up)
        b.request_enable(False, now)
        pair.commanding = False
        now, _ = yield (lambda now: b.state == 'idle'), 2.0
        t_arm = now
        ok, why = b.request_arm(True, now)
        now, ok = yield (lambda now: b.state == 'holding' and v.armed), 3.0
        if ok:
            results['arm_latency'].append(now - t_arm)
        else:
            results['failed'] += 1
        results['arm_sent_throttle_up'] += sum(1 for c in v.arm_commands[before:] if not c[2])


def spoof_trials(pair, n, results):
    """Send the vehicle's system id from a new address, and count who gets the stream."""
    b, v = pair.bridge, pair.vehicle
    spoofer = MavlinkLink(f'udpout:127.0.0.1:{b.link.local_port}', 1, 1)
    stolen = []

    def listen(now):
        for msg, _ in spoofer.receive():
            if msg.get_type() == 'RC_CHANNELS_OVERRIDE':
                stolen.append(now)
    pair.extra.append(listen)
    heartbeat = mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 128 | 1, 0, 4, 3)
    try:
        for _ in range(n):
            if (yield from settled(pair, results, 0.1)) is None:
                continue
            known = b.target_address
            repins = 0
            t0, n_stolen, n_vehicle = time.monotonic(), len(stolen), len(v.driven)
            for _ in range(15):                       # 0.15 s of spoofed heartbeats, 100 Hz
                spoofer.send(heartbeat)
                now, _ = yield wait(0.01)
                repins += b.target_address != known
            now, _ = yield wait(0.1)
            got = len(stolen) - n_stolen
            delivered = len([t for t in v.driven[n_vehicle:] if t > t0])
            results['frames_stolen'] += got
            results['frames_to_vehicle'] += delivered
            results['repinned_checks'] += repins
            results['trials'] += 1
            results['trials_with_theft'] += got > 0
    finally:
        pair.extra.remove(listen)
        spoofer.close()


def merge(into, results):
    """Add one pair's ``results`` into ``into``: lists joined, counts and dicts summed."""
    for k, value in results.items():
        if isinstance(value, list):
            into.setdefault(k, []).extend(value)
        elif isinstance(value, Counter):
            into.setdefault(k, Counter()).update(value)
        elif isinstance(value, dict):
            merge(into.setdefault(k, {}), value)
        else:
            into[k] = into.get(k, 0) + value


def udp_trials(trials, concurrency, out):
    """Run the four kinds of trials (and spoofing) over UDP on loopback; return figures."""
    figures = {}

    def parallel(kind, make_gen, new_results):
        per = [trials // concurrency + (i < trials % concurrency) for i in range(concurrency)]
        pairs = [Pair(phase=0.05 * i / concurrency) for i in range(concurrency)]
        results = [new_results() for _ in pairs]
        t0 = time.monotonic()
        try:
            run_pairs(pairs, [make_gen(p, k, r) for p, k, r in zip(pairs, per, results)])
        finally:
            for p in pairs:
                p.close()
        merged = {}
        for r in results:
            merge(merged, r)
        out(f'  {kind}: {trials} trials on {concurrency} pairs in '
            f'{time.monotonic() - t0:.1f} s')
        return merged

    def base():
        return {'latency': [], 'failed': 0, 'enable_refused': Counter(), 'kinds': Counter()}

    r = parallel('command loss', command_loss_trials, base)
    p50, p99, worst = percentiles(r['latency'])
    figures['command_loss'] = {'trials': len(r['latency']), 'failed': r['failed'],
                               'p50_ms': p50 * 1e3, 'p99_ms': p99 * 1e3, 'max_ms': worst * 1e3,
                               'bound_ms': COMMAND_LOSS_BOUND * 1e3,
                               'land_first': r['kinds']['land'],
                               'release_first': r['kinds']['release']}

    def hb_base():
        d = base()
        d['bridge_detect'] = []
        d['back'] = {'trials': 0, 'silent_resume': 0, 'reenable_refused': Counter(),
                     'reenable_latency': [], 'reenable_failed': 0}
        return d
    r = parallel('heartbeat loss + link back',
                 lambda p, k, d: heartbeat_loss_trials(p, k, d, d['back']), hb_base)
    p50, p99, worst = percentiles(r['latency'])
    d50, d99, dmax = percentiles(r['bridge_detect'])
    figures['heartbeat_loss'] = {'trials': len(r['latency']), 'failed': r['failed'],
                                 'p50_ms': p50 * 1e3, 'p99_ms': p99 * 1e3,
                                 'max_ms': worst * 1e3, 'bound_ms': HEARTBEAT_LOSS_BOUND * 1e3,
                                 'bridge_detect_p50_ms': d50 * 1e3,
                                 'bridge_detect_max_ms': dmax * 1e3}
    back = r['back']
    e50, e99, emax = percentiles(back['reenable_latency'])
    figures['link_back'] = {'trials': back['trials'], 'silent_resume': back['silent_resume'],
                            'reenable_refused': sum(back['reenable_refused'].values()),
                            'reenable_failed': back['reenable_failed'],
                            'reenable_p50_ms': e50 * 1e3, 'reenable_p99_ms': e99 * 1e3,
                            'reenable_max_ms': emax * 1e3}

    def arm_base():
        d = base()
        d.update({'bridge_refused': 0, 'bridge_accepted': 0, 'arm_sent_throttle_up': 0,
                  'arm_latency': [], 'reasons': Counter(), 'released_on_disarm': 0,
                  'release_ms': []})
        return d
    r = parallel('arming with the throttle up', arming_trials, arm_base)
    a50, a99, amax = percentiles(r['arm_latency'])
    figures['arming'] = {'trials': len(r['arm_latency']), 'failed': r['failed'],
                         'refused_throttle_up': r['bridge_refused'],
                         'released_on_disarm': r['released_on_disarm'],
                         'release_on_disarm_max_ms': max(r['release_ms'], default=math.nan),
                         'accepted_throttle_up': r['bridge_accepted'],
                         'arm_sent_throttle_up': r['arm_sent_throttle_up'],
                         'arm_p50_ms': a50 * 1e3, 'arm_p99_ms': a99 * 1e3,
                         'arm_max_ms': amax * 1e3,
                         'reasons': dict(r['reasons'])}

    def spoof_base():
        d = base()
        d.update({'frames_stolen': 0, 'frames_to_vehicle': 0, 'repinned_checks': 0,
                  'trials': 0, 'trials_with_theft': 0})
        return d
    r = parallel('spoofing (vehicle system id from a new address)', spoof_trials, spoof_base)
    total = r['frames_stolen'] + r['frames_to_vehicle']
    figures['spoof'] = {'trials': r['trials'], 'failed': r['failed'],
                        'trials_with_theft': r['trials_with_theft'],
                        'frames_stolen': r['frames_stolen'],
                        'frames_to_vehicle': r['frames_to_vehicle'],
                        'stolen_fraction': r['frames_stolen'] / total if total else 0.0,
                        'repinned_checks': r['repinned_checks']}
    return figures
