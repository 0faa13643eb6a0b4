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
PX4's own position hold on SIH, the baseline of the bridge's (run by test_px4_sitl.py).

    python3 px4_own_hold.py OUT.json [HOLD_SECONDS]

inside the namespace beside PX4: as a ground station on PX4's link (UDP 14550) it arms,
takes off with NAV_TAKEOFF to 1.5 m (MIS_TAKEOFF_ALT; nothing else is changed), asks for
AUTO.LOITER and records LOCAL_POSITION_NED, what PX4's own position controller holds,
for HOLD_SECONDS (75).  It writes the spread of the hold after its first 10 s: per axis
the standard deviation and the share of samples within 0.1 m of the mean (PX4's
setpoint is not streamed; the mean is the kindest reference), and the mean height above
where it stood; and the same spread in SIH's truth (HIL_STATE_QUATERNION, asked on the
same link: ``truth_north_std``, ``truth_east_std``), how still the vehicle really was.
The bridge's hold is judged against these in the same run (``test_px4_sitl``).
"""

import json
import math
import os
import statistics
import sys
import time

os.environ.setdefault('MAVLINK20', '1')

from pymavlink import mavutil  # noqa: E402  (MAVLINK20 must be set first)

AUTO_TAKEOFF = 4 << 16 | 2 << 24
AUTO_LOITER = 4 << 16 | 3 << 24
SETTLE = 10.0           #: [s] of the hold left out
EARTH = 6378137.0       #: [m] (flat earth about the hold)
CLIMB = 20.0            #: [s] of the take-off before AUTO.LOITER is asked


def say(text):
    print(f'[px4_own_hold] {text}', file=sys.stderr, flush=True)


def spread(values, within=0.1):
    """Return (std, share within ``within`` of the mean) of ``values``."""
    mean = statistics.fmean(values)
    return (statistics.pstdev(values),
            sum(abs(v - mean) <= within for v in values) / len(values))


def main(out_path, hold=75.0):
    m = mavutil.mavlink_connection('udpin:127.0.0.1:14550', source_system=255,
                                   source_component=190)
    if m.wait_heartbeat(timeout=60) is None:
        raise RuntimeError('no heartbeat from PX4 on UDP 14550')
    m.mav.param_set_send(1, 1, b'MIS_TAKEOFF_ALT', 1.5, mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
    state, since, asked, samples, texts = 'arm', time.monotonic(), -math.inf, [], []
    truth = []                  #: (north, east) [m] of SIH's truth in the hold
    rest = None                 #: PX4's height on the ground (its origin is not there)
    height = None               #: above it
    end = time.monotonic() + 180.0
    while time.monotonic() < end and state != 'done':
        now = time.monotonic()
        if now - asked > 1.0:
            asked = now
            m.mav.heartbeat_send(6, 8, 0, 0, 0)
            m.mav.command_long_send(1, 1, 511, 0, 32, 20000, 0, 0, 0, 0, 0)
            m.mav.command_long_send(1, 1, 511, 0, 115, 20000, 0, 0, 0, 0, 0)
            if state == 'arm':
                m.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
            elif state == 'takeoff' and now - since < 5.0:
                nan = float('nan')
                m.mav.command_long_send(1, 1, 22, 0, 0, 0, 0, nan, nan, nan, nan)
            elif state == 'climb' and now - since > CLIMB:
                # PX4 goes to AUTO.LOITER itself at the take-off height; asked only if not
                # (asked during the climb it holds where it is: 0.35 m, once)
                m.mav.command_long_send(1, 1, 176, 0, 1, 4, 3, 0, 0, 0, 0)
        msg = m.recv_match(blocking=True, timeout=0.1)
        if msg is None:
            continue
        kind = msg.get_type()
        if kind == 'STATUSTEXT':
            texts.append(msg.text)
        elif kind == 'HEARTBEAT' and msg.get_srcSystem() == 1 and msg.autopilot == 12:
            armed = bool(msg.base_mode & 128)
            if state == 'arm' and armed:
                state, since = 'takeoff', now
                say('armed: taking off to 1.5 m')
            elif state == 'takeoff' and msg.custom_mode == AUTO_TAKEOFF:
                state, since = 'climb', now
            elif state == 'climb' and msg.custom_mode == AUTO_LOITER and height is not None \
                    and height > 1.2:
                state, since = 'hold', now
                say(f'AUTO.LOITER at {height:.2f} m: recording {hold:g} s')
            elif state == 'hold' and (msg.custom_mode != AUTO_LOITER or not armed):
                raise RuntimeError(f'PX4 left AUTO.LOITER: {texts[-3:]}')
            if state == 'hold' and now - since > hold:
                state = 'done'
        elif kind == 'HIL_STATE_QUATERNION':
            if state == 'hold' and now - since > SETTLE:
                lat = math.radians(msg.lat * 1e-7)
                truth.append((lat * EARTH, math.radians(msg.lon * 1e-7) * EARTH
                              * math.cos(lat)))
        elif kind == 'LOCAL_POSITION_NED':
            if state == 'arm':
                rest = -msg.z
            height = None if rest is None else -msg.z - rest
            if state == 'hold' and now - since > SETTLE:
                samples.append((msg.x, msg.y, -msg.z))
    if state != 'done' or len(samples) < 100 or rest is None:
        raise RuntimeError(f'no hold recorded (state {state}, {len(samples)} samples): '
                           f'{texts[-3:]}')
    north, east = (spread([s[i] for s in samples]) for i in (0, 1))
    result = {'samples': len(samples), 'north_std': north[0], 'north_within': north[1],
              'east_std': east[0], 'east_within': east[1],
              'height': statistics.fmean(s[2] for s in samples) - rest, 'texts': texts}
    if len(truth) > 100:
        result['truth_north_std'], result['truth_east_std'] = (
            statistics.pstdev(s[i] for s in truth) for i in (0, 1))
        mn, me = (statistics.fmean(s[i] for s in truth) for i in (0, 1))
        result['truth_cov'] = [statistics.fmean((s[0] - mn) * (s[0] - mn) for s in truth),
                               statistics.fmean((s[0] - mn) * (s[1] - me) for s in truth),
                               statistics.fmean((s[1] - me) * (s[1] - me) for s in truth)]
    with open(out_path, 'w') as stream:
        json.dump(result, stream)
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1], *(float(a) for a in sys.argv[2:3])))
