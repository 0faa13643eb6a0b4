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
The harness of the trials over real UDP on loopback (no fuzzing of its own).

A bridge core on ``MavlinkLink`` (127.0.0.1) and a thin fake vehicle built from pymavlink
make a ``Pair``; ``run_pairs`` steps several pairs at once, each running its trials (a
generator) in turn; ``drive`` brings a pair to driving.
"""

from collections import deque
import time

from pvtol_bridge.core import Bridge, configs_from_params
from pvtol_bridge.link import MavlinkLink
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .common import G, LINK_TIMEOUT, short


class FakeVehicle:
    """A thin MAVLink vehicle: heartbeats, telemetry, and a record of what it received."""

    def __init__(self, port, key=None, system=1):
        self.link = MavlinkLink(f'udpout:127.0.0.1:{port}', system, 1, signing_key=key)
        self.armed = True
        self.mode = 0
        self.heartbeats = True
        self.hb_period = 0.2
        self.tel_period = 0.02
        self.last_hb = None
        self.last_tel = None
        self.boot = time.monotonic()
        self.throttle = None            #: the throttle PWM in force (None: released)
        self.driven = []                #: receive times of frames with a throttle PWM
        self.events = []                #: (receive time, 'land' | 'release')
        self.arm_commands = []          #: (receive time, throttle in force, accepted)
        self.captured = deque(maxlen=200)   #: the bytes of the frames it sent

    def _send(self, msg):
        self.link.send(msg)
        self.captured.append((msg.get_type(), bytes(msg.get_msgbuf())))

    def heartbeat_now(self):
        self.last_hb = None

    def poll(self, now):
        for msg, _ in self.link.receive():
            kind = msg.get_type()
            if kind == 'RC_CHANNELS_OVERRIDE':
                thr = msg.chan3_raw
                if thr == 0:
                    self.throttle = None
                    self.events.append((now, 'release'))
                elif thr != 65535:
                    self.throttle = thr
                    self.driven.append(now)
            elif kind == 'COMMAND_LONG':
                c = msg.command
                result = mavlink.MAV_RESULT_ACCEPTED
                if c == mavlink.MAV_CMD_DO_SET_MODE and int(msg.param2) == 9 \
                        or c == mavlink.MAV_CMD_NAV_LAND:
                    self.mode = 9
                    self.events.append((now, 'land'))
                elif c == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
                    if msg.param1 > 0.5:
                        ok = self.throttle is not None and self.throttle <= 1100 + 30
                        self.arm_commands.append((now, self.throttle, ok))
                        if ok:
                            self.armed = True
                            self.heartbeat_now()
                        else:
                            result = mavlink.MAV_RESULT_DENIED
                    else:
                        self.armed = False
                        self.heartbeat_now()
                self.link.send(mavlink.MAVLink_command_ack_message(c, result))

    def step(self, now):
        if self.heartbeats and (self.last_hb is None or now - self.last_hb >= self.hb_period):
            base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (128 if self.armed else 0)
            self._send(mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, base,
                self.mode, 4, 3))
            self.last_hb = now
        if self.last_tel is None or now - self.last_tel >= self.tel_period:
            self.last_tel = now
            boot = int((now - self.boot) * 1000.0) & 0xFFFFFFFF
            self._send(mavlink.MAVLink_attitude_message(boot, 0.0, 0.01, 0.0, 0.0, 0.0, 0.0))
            self._send(mavlink.MAVLink_local_position_ned_message(boot, 0.0, 0.0, -1.0, 0.0,
                                                                  0.0, 0.0))

    def first_event(self, since):
        return next((t for t, _ in self.events if t > since), None)


def trial_bridge(key=None):
    config, adapter, merged = configs_from_params({
        'url': 'udpin:127.0.0.1:0', 'autopilot_params': 'configured',
        'link_timeout': LINK_TIMEOUT, 'release_duration': 0.2})
    link = MavlinkLink('udpin:127.0.0.1:0', config.source_system, config.source_component,
                       signing_key=key)
    return Bridge(config, adapter, link, merged)


class Pair:
    """A bridge core and a fake vehicle over UDP, stepped by the scheduler."""

    def __init__(self, key=None, phase=0.0):
        self.bridge = trial_bridge(key)
        self.vehicle = FakeVehicle(self.bridge.link.local_port, key)
        self.commanding = False
        self.u1 = 1.0
        self.last_cmd = None
        self.next_tick = time.monotonic() + phase
        self.next_cmd = self.next_tick + 0.021
        self.extra = []              #: more things to poll (spoofers)

    def step(self, now):
        v, b = self.vehicle, self.bridge
        v.poll(now)
        v.step(now)
        b.poll(now)
        if self.commanding and now >= self.next_cmd:
            b.set_command(now, G * self.u1, 0.0)
            self.last_cmd = now
            self.next_cmd = max(self.next_cmd + 0.05, now)
        if now >= self.next_tick:
            b.tick(now)
            self.next_tick = max(self.next_tick + 0.05, now)
        for thing in self.extra:
            thing(now)

    def close(self):
        self.bridge.link.close()
        self.vehicle.link.close()


def run_pairs(pairs, trials, timeout=600.0):
    """
    Run each pair's trial generator in turn until every one is done.

    A generator yields (condition(now) -> bool, timeout [s]) and is resumed with
    (now, whether the condition came true) once it does or the timeout passes.
    """
    waits = {}
    for pair, gen in zip(pairs, trials):
        waits[id(pair)] = (pair, gen, None, 0.0)
    start = time.monotonic()
    active = list(waits.values())
    now = start
    for i, (pair, gen, _, _) in enumerate(active):
        cond, limit = gen.send(None)
        active[i] = (pair, gen, cond, now + limit)
    while active and now - start < timeout:
        now = time.monotonic()
        still = []
        for pair, gen, cond, deadline in active:
            pair.step(now)
            met = cond(now)
            if met or now >= deadline:
                try:
                    cond, limit = gen.send((now, bool(met)))
                except StopIteration:
                    continue
                deadline = now + limit
            still.append((pair, gen, cond, deadline))
        active = still
        time.sleep(0.0005)
    for pair, gen, _, _ in active:
        gen.close()


def wait(seconds):
    return (lambda now: False), seconds


def drive(pair, results, u1=1.0):
    """Bring ``pair`` to driving: vehicle armed in STABILIZE, fresh commands, enabled."""
    b, v = pair.bridge, pair.vehicle
    # a new enable is refused while LAND is asked (``machine``): wait for its end (3 s)
    now, ok = yield (lambda now: b.state != 'landing'), 4.0
    v.mode, v.heartbeats = 0, True
    v.heartbeat_now()
    pair.u1 = u1
    pair.commanding = True
    now, ok = yield (lambda now: b.link_up(now) and b.armed and b.custom_mode == 0
                     and b.telemetry_fresh(now) and b.command_fresh(now)), 3.0
    ok, why = b.request_enable(True, now)
    if not ok:
        results['enable_refused'][short(why)] += 1
        return False
    now, ok = yield (lambda now: bool(v.driven) and v.driven[-1] > now - 0.03), 1.0
    return ok
