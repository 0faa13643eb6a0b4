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
Fuzz the controller's ``ControllerSupervisor``.

on_pose, on_imu, tick, set_setpoint and propose with NaN, +-inf, huge, subnormal and
numeric values of other types, stale / equal / backwards / far-future stamps and floods;
every control output is checked against [u1_min, u1_max] x [-a, a].
"""

from pvtol_control.nodes.params import CONTROLLER_PARAMS
from pvtol_control.nodes.supervisor import ControllerSupervisor

from .common import check_values, finite, G, Hostile, Tally


def fuzz_supervisor(n, seed):
    """Feed ``n`` hostile inputs to a ControllerSupervisor; return its Tally."""
    tally = Tally('supervisor')
    h = Hostile(seed)
    rng = h.rng
    sup = ControllerSupervisor()
    clock = 0.0
    while tally.inputs < n:
        clock += rng.choice((0.01, 0.01, 0.02, 0.05, 0.0))
        if rng.random() < 0.002:
            clock -= rng.uniform(0.0, 5.0)            # a sim restarted: time went back
        r = rng.random()
        hostile = rng.random() < 0.5
        now = clock if not hostile or rng.random() < 0.7 else h.stamp(clock, 1.0)
        try:
            if r < 0.35:
                args = (rng.gauss(0.0, 0.5), rng.gauss(0.15, 0.2), rng.gauss(0.0, 0.1))
                if hostile:
                    args = tuple(h.value(a, 0.4) for a in args)
                stamp = h.stamp(clock) if hostile else clock - 0.002
                if rng.random() < 0.02:                # a flood of the same sample
                    for _ in range(50):
                        sup.on_pose(now, *args, stamp=stamp)
                    tally.inputs += 49
                ok = sup.on_pose(now, *args, stamp=stamp)
                if not ok:
                    tally.refuse(sup.reason)
            elif r < 0.7:
                rate = h.value(rng.gauss(0.0, 0.2), 0.4) if hostile else rng.gauss(0.0, 0.2)
                stamp = h.stamp(clock) if hostile else clock - 0.001
                if not sup.on_imu(now, rate, stamp=stamp):
                    tally.refuse(sup.reason)
            elif r < 0.96:
                out = sup.tick(now)
                if out is None:
                    tally.refuse(sup.reason)
                else:
                    check_control_output(tally, sup, out)
            elif r < 0.98:
                ok, why = sup.set_setpoint(h.value(rng.uniform(-2, 2), 0.5),
                                           h.value(rng.uniform(0, 3), 0.5))
                if not ok:
                    tally.refuse(why)
            else:
                ok, why = sup.propose(h.changes(CONTROLLER_PARAMS))
                if not ok:
                    tally.refuse(why)
                check_values(tally, CONTROLLER_PARAMS, sup.values, 'propose')
        except Exception as error:  # noqa: B902  (an escape is what is counted)
            tally.escape(('on_pose', 'on_imu', 'tick', 'set_setpoint', 'propose')[
                0 if r < 0.35 else 1 if r < 0.7 else 2 if r < 0.96 else 3 if r < 0.98 else 4],
                error, (now, r))
            sup = ControllerSupervisor()             # start afresh after a bug
        if hostile:
            tally.inputs += 1
        else:
            tally.honest += 1
    return tally


def check_control_output(tally, sup, out):
    tally.commands += 1
    cfg = sup.config
    if not finite(out.u1, out.u2, out.accel_z, out.pitch_accel):
        tally.nonfinite += 1
        tally.violate('non-finite command out', out)
        return
    tol = 1e-9
    if not (cfg.u1_min - tol <= out.u1 <= cfg.u1_max + tol) or abs(out.u2) > cfg.a + tol \
            or abs(out.accel_z - out.u1 * G) > 1e-6 * max(1.0, abs(out.accel_z)) \
            or out.pitch_accel != out.u2:
        tally.out_of_limits += 1
        tally.violate('command outside [u1_min, u1_max] x [-a, a]', out)
