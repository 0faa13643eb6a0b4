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
ArduCopter SITL's truth beside a flight (run by test_sitl.py inside the namespace).

    python3 sitl_truth.py OUT.jsonl SECONDS

is a second ground station on TCP 5762 (system 250; SITL opens it once a client is on
5760) that asks for SIM_STATE (the simulator's own state, not the EKF's) at 50 Hz and
writes each as a line ``[t, north, east, up, yaw]``: metres from the first sample,
radians, t [s] on this script's clock.  ``climb_and_step`` judges a flight by it (PX4's
SIH truth too, from ``px4_truth.py``'s rows).
"""

import json
import math
import sys
import time

from pvtol_sim.mocap import north_east
from pymavlink import mavutil


def record(out_path, seconds):
    """Record SIM_STATE for ``seconds`` into ``out_path``."""
    for _ in range(120):
        try:
            link = mavutil.mavlink_connection('tcp:127.0.0.1:5762', source_system=250)
            break
        except OSError:
            time.sleep(1.0)
    else:
        raise SystemExit('no SITL on TCP 5762')
    start, asked, origin = time.monotonic(), -math.inf, None
    with open(out_path, 'w') as out:
        while time.monotonic() - start < seconds:
            now = time.monotonic()
            if now - asked > 5.0:
                asked = now
                link.mav.command_long_send(1, 1, 511, 0, 108, 20000, 0, 0, 0, 0, 0)
            msg = link.recv_match(type='SIM_STATE', blocking=True, timeout=0.1)
            if msg is None or msg.get_srcSystem() != 1:
                continue
            lat, lon = _degrees(msg, 'lat'), _degrees(msg, 'lon')
            if origin is None:
                origin = (lat, lon, msg.alt)
            north, east = north_east(lat, lon, origin)
            out.write(json.dumps([round(time.monotonic() - start, 3), north, east,
                                  msg.alt - origin[2], msg.yaw]) + '\n')
            out.flush()                 # read while this may still run
    link.close()


def _degrees(msg, name):
    """
    Return SIM_STATE's latitude or longitude [deg].

    The 1e-7 integer where the message has it; ArduCopter SITL 4.7 fills the float field
    with degrees times 1e7 (a float32: 3.5 m steps), so a float beyond 360 is scaled.
    """
    whole = getattr(msg, f'{name}_int', 0)
    if whole:
        return whole * 1e-7
    value = getattr(msg, name)
    return value * 1e-7 if abs(value) > 360.0 else value


def _lift_off(times, heights, above=0.1):
    """Return the first time the height is ``above`` m over where it started."""
    h0 = heights[0]
    return next((t for t, h in zip(times, heights) if h > h0 + above), None)


def _settled_at(times, errors, band, since):
    """Return the first time at or after ``since`` from which |error| <= band to the end."""
    last_out = None
    for t, e in zip(times, errors):
        if t >= since and not abs(e) <= band:
            last_out = t
    if last_out is None:
        return since
    later = [t for t in times if t > last_out]
    return later[0] if later else math.inf


def load(path):
    """Return the recorded truth as (t, north, east, up) rows."""
    return [tuple(json.loads(line)[:4]) for line in open(path)]


def climb_and_step(rows, truth, z_target, step, band=0.1):
    """
    Return issue 27's figures of a flight in the simulator's truth, and the clock offset.

    ``truth``: (t, north, east, up) rows on their own clock, tied to the runner's rows by
    the lift-off seen in both.  ``climb_time``: from the lift-off until the true height
    stays within ``band`` of ``z_target`` (until the step), ``climb_reached`` until it
    first gets there; ``climb_overshoot``: the
    highest true height above it before the step; ``step_time``: from the step (t, dx)
    until the true position along the step stays within ``band`` of where it was before
    the step plus dx (to the end); ``step_overshoot``: how far it went past that;
    ``z_error_truth``: mean |height - z_target| over the 15 s before the step.  The step's
    direction is the true displacement from the 5 s before it to the last 5 s; heights
    are from where the truth started (on the ground).
    """
    tt = [r[0] for r in truth]
    up = [r[3] for r in truth]
    ground = _lift_off(tt, up)
    ground_rows = _lift_off(rows['t'], rows['z'])
    if ground is None or ground_rows is None:
        return {}
    offset = ground - ground_rows                   # truth clock = rows clock + offset
    t_step, dx = step
    ts = t_step + offset
    climb = [(t, h) for t, h in zip(tt, up) if ground <= t < ts]
    climb_time = _settled_at([t for t, _ in climb], [h - z_target for _, h in climb], band,
                             ground) - ground
    before = [r for r in truth if ts - 5.0 <= r[0] < ts]
    end = [r for r in truth if r[0] >= tt[-1] - 5.0]
    n0, e0 = (sum(r[i] for r in before) / len(before) for i in (1, 2))
    n1, e1 = (sum(r[i] for r in end) / len(end) for i in (1, 2))
    norm = math.hypot(n1 - n0, e1 - e0) or 1.0
    un, ue = (n1 - n0) / norm, (e1 - e0) / norm
    after = [(r[0], (r[1] - n0) * un + (r[2] - e0) * ue) for r in truth if r[0] >= ts]
    step_time = _settled_at([t for t, _ in after], [a - abs(dx) for _, a in after], band,
                            ts) - ts
    hold = [h for t, h in zip(tt, up) if ts - 15.0 <= t < ts]
    reach = next((t for t, h in climb if abs(h - z_target) <= band), math.inf) - ground
    return {'climb_time': climb_time,
            'climb_reached': reach,
            'climb_overshoot': max(h for _, h in climb) - z_target,
            'step_time': step_time,
            'step_overshoot': max(a for _, a in after) - abs(dx),
            'z_error_truth': sum(abs(h - z_target) for h in hold) / len(hold),
            'clock_offset': offset}


#: Issue 27's bounds on the designed gains' flight, in the truth.
BOUNDS = {'climb_time': 12.0, 'step_time': 10.0, 'climb_overshoot': 0.15,
          'step_overshoot': 0.15, 'z_error_truth': 0.1}


if __name__ == '__main__':
    record(sys.argv[1], float(sys.argv[2]))
