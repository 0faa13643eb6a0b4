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
SIH's ground truth beside PX4's estimate (run by test_px4_sitl.py inside the namespace).

    python3 px4_truth.py OUT.jsonl SECONDS

listens on PX4's second link (UDP 14540), asks it for HIL_STATE_QUATERNION (SIH's ground
truth: PX4 streams it from the ``*_groundtruth`` topics) and LOCAL_POSITION_NED (EKF2's
estimate) at 50 Hz and ATTITUDE (EKF2's) at 25 Hz, and writes each as a line: ``["T", t,
north, east, up, v_north, v_east, pitch, roll]`` (metres from the first truth sample,
radians), ``["E", t, north, east, up, v_north, v_east]`` (PX4's local frame) or ``["A",
t, pitch, roll]``, t [s] on this script's clock.  ``truth_figures`` compares them.
"""

import json
import math
import statistics
import sys
import time

from pvtol_bridge.link import MavlinkLink
from pvtol_sim.mocap import north_east


def pitch_roll(q):
    """Return (pitch, roll) [rad] of a unit quaternion (w, x, y, z), MAVLink's Euler angles."""
    w, x, y, z = q
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    return pitch, math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))


def _nearest(rows, t, j):
    """Advance ``j`` to the last of ``rows`` (by time) at or before ``t``; return it."""
    while j + 1 < len(rows) and rows[j + 1][1] <= t:
        j += 1
    return j


def record(out_path, seconds):
    link = MavlinkLink('udpin:127.0.0.1:14540', 250, 192)
    start, asked, origin = time.monotonic(), -math.inf, None
    with open(out_path, 'w') as out:
        while time.monotonic() - start < seconds:
            now = time.monotonic()
            if now - asked > 2.0:
                asked = now
                mav = link.mav
                link.send(mav.heartbeat_encode(6, 8, 0, 0, 0))
                for message, interval in ((115, 20000), (32, 20000), (30, 40000)):
                    link.send(mav.command_long_encode(1, 1, 511, 0, message, interval,
                                                      0, 0, 0, 0, 0))
            link.wait(0.05)
            for msg, _ in link.receive():
                t = round(time.monotonic() - start, 3)
                kind = msg.get_type()
                if kind == 'HIL_STATE_QUATERNION':
                    if origin is None:
                        origin = (msg.lat, msg.lon, msg.alt)
                    north, east = north_east(msg.lat * 1e-7, msg.lon * 1e-7,
                                             (origin[0] * 1e-7, origin[1] * 1e-7))
                    row = ['T', t, north, east, (msg.alt - origin[2]) / 1000.0,
                           msg.vx / 100.0, msg.vy / 100.0, *pitch_roll(msg.attitude_quaternion)]
                elif kind == 'LOCAL_POSITION_NED':
                    row = ['E', t, msg.x, msg.y, -msg.z, msg.vx, msg.vy]
                elif kind == 'ATTITUDE':
                    row = ['A', t, msg.pitch, msg.roll]
                else:
                    continue
                out.write(json.dumps(row) + '\n')
    link.close()


def hold_spread(path, window=15.0):
    """
    Return (std along the plane [m], its direction (north, east)) of the truth's hold.

    The flight's setpoint step is where the true position moved most in 10 s (a 1 m
    step against a hold that wanders tenths) with the vehicle in the air, 1 m up or more
    (not the take-off's drift); its direction is the plane's, and the hold is the
    ``window`` seconds ending 5 s before it.  No clock is shared with the runner.  A hold
    with fewer samples than 10 Hz over the window raises ValueError: a truth that stopped
    must not pass for a still vehicle.
    """
    rows = [json.loads(line) for line in open(path)]
    truth = [r for r in rows if r[0] == 'T']
    moves, j = [], 0
    for r in truth:
        while truth[j][1] < r[1] - 10.0:
            j += 1
        if r[4] >= 1.0 and truth[j][4] >= 1.0:
            moves.append((math.hypot(r[2] - truth[j][2], r[3] - truth[j][3]), r, truth[j]))
    if not moves:
        raise ValueError(f'{path}: the truth never shows the vehicle 1 m up')
    _, after, before = max(moves, key=lambda m: m[0])
    dn, de = after[2] - before[2], after[3] - before[3]
    norm = math.hypot(dn, de) or 1.0
    u = (dn / norm, de / norm)
    t_step = before[1]
    hold = [r[2] * u[0] + r[3] * u[1] for r in truth
            if t_step - 5.0 - window <= r[1] <= t_step - 5.0]
    if len(hold) < 10.0 * window:
        raise ValueError(f'{path}: {len(hold)} truth samples in the {window:g} s hold before '
                         f'the step found at {t_step:.1f} s (at least {10 * window:g} wanted)')
    return statistics.pstdev(hold), u


def truth_figures(path, start, end):
    """
    Return the truth's drift and the estimate's errors between ``start`` and ``end`` [s].

    ``truth_drift``: the largest horizontal distance of the true position from where it
    was at ``start``; ``position_error``, ``velocity_error``: rms over both horizontal
    axes of estimate - truth (the position's mean offset at ``start`` removed);
    ``pitch_error_mean``, ``pitch_error_std`` [deg]: EKF2's pitch - the truth's, and
    ``pitch_error_swing`` [deg], how far its 5-s means spread (max - min): a tilt the
    estimate does not see is a horizontal force of g tan(error) on the vehicle.
    """
    rows = [json.loads(line) for line in open(path)]
    truth = [r for r in rows if r[0] == 'T' and start <= r[1] <= end]
    estimate = [r for r in rows if r[0] == 'E' and start <= r[1] <= end]
    if len(truth) < 10 or len(estimate) < 10:
        return {}
    pairs, j = [], 0
    for r in truth:
        j = _nearest(estimate, r[1], j)
        pairs.append((r, estimate[j]))
    t0, e0 = pairs[0]
    pos = [(e[i] - e0[i]) - (r[i] - t0[i]) for r, e in pairs for i in (2, 3)]
    vel = [e[i] - r[i] for r, e in pairs for i in (5, 6)]
    out = {'truth_drift': max(math.hypot(r[2] - t0[2], r[3] - t0[3]) for r in truth),
           'position_error': math.sqrt(statistics.fmean(v * v for v in pos)),
           'velocity_error': math.sqrt(statistics.fmean(v * v for v in vel))}
    attitude = [r for r in rows if r[0] == 'A' and start <= r[1] <= end]
    truth = [r for r in truth if len(r) > 7]
    if len(attitude) > 10 and len(truth) > 10:
        errors, j = [], 0
        for a in attitude:
            j = _nearest(truth, a[1], j)
            errors.append((a[1], math.degrees(a[2] - truth[j][7])))
        means = [statistics.fmean(e for t, e in errors if w <= t < w + 5.0)
                 for w in range(int(start), int(end) - 4)
                 if any(w <= t < w + 5.0 for t, _ in errors)]
        out.update({'pitch_error_mean': statistics.fmean(e for _, e in errors),
                    'pitch_error_std': statistics.pstdev(e for _, e in errors),
                    'pitch_error_swing': max(means) - min(means)})
    return out


if __name__ == '__main__':
    record(sys.argv[1], float(sys.argv[2]))
