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
Fuzz the bridge core (``pvtol_bridge.core.Bridge``) over a recording link.

set_command (numpy scalars among the values), handle() of real (packed and parsed)
MAVLink messages with hostile fields from the vehicle's system id, from a new address
and from foreign ids, tick, the requests; two profiles (ArduPilot with ``land``, PX4
with ``release``) and one that reads the autopilot's parameters.  Every frame the bridge
sends is checked (PWM within the RC min/max, MANUAL_CONTROL in range, no ARM with the
throttle up, no driving without a fresh command, telemetry and link).
"""

from collections import Counter

from pvtol_bridge.core import Bridge, configs_from_params, ProbeInput
from pvtol_bridge.rc_override import EXT_IGNORE, EXT_RELEASE, IGNORE, RELEASE
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .common import finite, G, Hostile, LINK_TIMEOUT, short, Tally


VEHICLE = ('127.0.0.1', 40001)      #: the vehicle's address in the fuzzed bridge core
INTRUDER = ('127.0.0.1', 40666)     #: another address sending the vehicle's system id


class RecordingLink:
    """A link double: records what the bridge sends, delivers nothing by itself."""

    def __init__(self):
        self.sent = []
        self.pinned = None
        self.bad_frames = 0

    def send(self, message):
        self.sent.append(message)

    def receive(self):
        return []

    def pin(self, address):
        self.pinned = address


_TX = {}
_RX = mavlink.MAVLink(None)
_PACKER = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)


def wire(message, system=1, component=1):
    """Pack ``message`` as sent by ``system`` and parse it back; None if it cannot be."""
    tx = _TX.get((system, component))
    if tx is None:
        tx = _TX[(system, component)] = mavlink.MAVLink(None, srcSystem=system,
                                                        srcComponent=component)
    try:
        parsed = _RX.parse_buffer(message.pack(tx))
    except Exception:  # noqa: B902  (a field pymavlink cannot pack: not on the wire)
        _RX.buf, _RX.buf_index = bytearray(), 0
        return None
    return parsed[0] if parsed and parsed[0].get_type() != 'BAD_DATA' else None


def hostile_message(h, profile):
    """Return a MAVLink message object with hostile fields (not yet packed)."""
    rng = h.rng
    kind = rng.choice(('HEARTBEAT', 'HEARTBEAT', 'ATTITUDE', 'ATTITUDE', 'LOCAL_POSITION_NED',
                       'LOCAL_POSITION_NED', 'PARAM_VALUE', 'STATUSTEXT', 'COMMAND_ACK',
                       'EXTENDED_SYS_STATE', 'RC_CHANNELS_OVERRIDE', 'COMMAND_LONG'))
    boot = h.uint(32, int(rng.uniform(0, 1e6)), 0.5)
    if kind == 'HEARTBEAT':
        mode = (7 << 16) if profile == 'px4' else 0
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (128 if rng.random() < 0.8 else 0)
        return mavlink.MAVLink_heartbeat_message(
            h.uint(8, mavlink.MAV_TYPE_QUADROTOR, 0.3),
            h.uint(8, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0.3), h.uint(8, base, 0.4),
            rng.choice((mode, 1, 9, 2, (5 << 16), (4 << 16) | (6 << 24))) if rng.random() < 0.4
            else h.uint(32, mode, 0.3), h.uint(8, 4, 0.3), h.uint(8, 3, 0.3))
    if kind == 'ATTITUDE':
        return mavlink.MAVLink_attitude_message(
            boot, *(h.f32(rng.gauss(0.0, 0.05)) for _ in range(6)))
    if kind == 'LOCAL_POSITION_NED':
        return mavlink.MAVLink_local_position_ned_message(
            boot, h.f32(rng.gauss(0, 1)), h.f32(rng.gauss(0, 1)), h.f32(-abs(rng.gauss(1, 1))),
            *(h.f32(rng.gauss(0.0, 0.3)) for _ in range(3)))
    if kind == 'PARAM_VALUE':
        names = [b'MOT_THST_HOVER', b'ANGLE_MAX', b'RC3_MIN', b'RC3_MAX', b'RC2_TRIM',
                 b'RC3_DZ', b'ACRO_RP_RATE', b'RC2_REVERSED', b'MPC_THR_HOVER', b'ACRO_THR_MID']
        name = rng.choice(names) if rng.random() < 0.8 else bytes(
            rng.randrange(256) for _ in range(rng.randint(0, 16)))
        return mavlink.MAVLink_param_value_message(
            name, h.f32(rng.uniform(0, 2000), 0.6), 9, h.uint(16, 30), h.uint(16, 0))
    if kind == 'STATUSTEXT':
        text = bytes(rng.randrange(256) for _ in range(rng.randint(0, 50)))
        return mavlink.MAVLink_statustext_message(h.uint(8, 6), text)
    if kind == 'COMMAND_ACK':
        return mavlink.MAVLink_command_ack_message(h.uint(16, 400), h.uint(8, 0))
    if kind == 'EXTENDED_SYS_STATE':
        return mavlink.MAVLink_extended_sys_state_message(h.uint(8, 3), h.uint(8, 2, 0.6))
    if kind == 'RC_CHANNELS_OVERRIDE':
        return mavlink.MAVLink_rc_channels_override_message(
            h.uint(8, 255), h.uint(8, 190), *(h.uint(16, 1500, 0.6) for _ in range(18)))
    return mavlink.MAVLink_command_long_message(
        h.uint(8, 255), h.uint(8, 190), h.uint(16, 400), 0, *(h.f32(1.0) for _ in range(7)))


class BridgeUnderTest:
    """One bridge core, its recording link and the bookkeeping of what it has sent."""

    def __init__(self, **values):
        values.setdefault('autopilot_params', 'configured')
        values.setdefault('link_timeout', LINK_TIMEOUT)
        self.values = values
        self.profile = values.get('profile', 'ardupilot')
        self.fresh()

    def fresh(self):
        config, adapter, merged = configs_from_params(self.values)
        self.link = RecordingLink()
        self.bridge = Bridge(config, adapter, self.link, merged)
        self.last_throttle = None     #: the throttle PWM last sent (None: not driven)

    def honest(self, now, enable=True):
        """Feed a heartbeat (armed), telemetry and a command; enable if it may."""
        b = self.bridge
        mode = (7 << 16) if self.profile == 'px4' else 0
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | 128
        for msg in (mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, base, mode,
                4, 3),
                mavlink.MAVLink_attitude_message(int(now * 1000) & 0xFFFFFFFF, 0.0, 0.01, 0.0,
                                                 0.0, 0.0, 0.0),
                mavlink.MAVLink_local_position_ned_message(int(now * 1000) & 0xFFFFFFFF, 0.0,
                                                           0.0, -1.0, 0.0, 0.0, 0.0)):
            b.handle(wire(msg), VEHICLE, now)
        b.set_command(now, G, 0.0)
        if enable and not b.enabled:
            b.request_enable(True, now)


def check_sent(tally, under, now):
    """Check every frame the bridge sent since the last call."""
    b = under.bridge
    m = b.mapping
    channels = {m.throttle.number: m.throttle, m.pitch.number: m.pitch, m.roll.number: m.roll}
    for msg in under.link.sent:
        try:
            msg.pack(_PACKER)
        except Exception as error:  # noqa: B902  (the real link would raise it)
            tally.violate(f'unpackable {msg.get_type()} sent ({type(error).__name__})',
                          msg.to_dict())
            continue
        kind = msg.get_type()
        if kind == 'RC_CHANNELS_OVERRIDE':
            values = [getattr(msg, f'chan{i}_raw') for i in range(1, 19)]
            driven = False
            for i, v in enumerate(values, start=1):
                if not isinstance(v, int):
                    tally.nonfinite += 1
                    tally.violate('non-integer PWM', values)
                    continue
                if v in ((IGNORE, RELEASE) if i <= 8
                         else (EXT_IGNORE, EXT_RELEASE, IGNORE)):
                    continue
                ch = channels.get(i)
                if ch is None or not ch.low <= v <= ch.high:
                    tally.out_of_limits += 1
                    tally.violate('PWM outside the RC min/max or on a channel not driven',
                                  values)
                else:
                    driven = True
            if driven:
                tally.commands += 1
            thr = values[m.throttle.number - 1]
            under.last_throttle = thr if thr not in (IGNORE, RELEASE) else None
        elif kind == 'MANUAL_CONTROL':
            tally.commands += 1
            x, y, z = msg.x, msg.y, msg.z
            if not (-1000 <= x <= 1000 and -1000 <= y <= 1000 and 0 <= z <= 1000):
                tally.out_of_limits += 1
                tally.violate('MANUAL_CONTROL out of range', (x, y, z))
            under.last_throttle = z
        elif kind == 'COMMAND_LONG':
            params = [getattr(msg, f'param{i}') for i in range(1, 8)]
            if not finite(*params):
                tally.nonfinite += 1
                tally.violate('non-finite COMMAND_LONG parameter', params)
            if msg.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM and msg.param1 > 0.5:
                low = 0 if under.profile == 'px4' else m.min_throttle_pwm
                if under.profile != 'px4' and under.last_throttle != low:
                    tally.violate('ARM sent with the throttle not at minimum',
                                  under.last_throttle)
    under.link.sent.clear()


def check_tick(tally, under, sent, now):
    b = under.bridge
    if sent.reason == 'driving' and sent.kind in ('override', 'manual'):
        if not (b.enabled and b.link_up(now) and b.command_fresh(now)
                and b.telemetry_fresh(now)):
            tally.violate('drove without a fresh command, telemetry and link', sent.reason)
    elif sent.kind == 'none' and not sent.reason.startswith(('idle', 'released')):
        tally.refuse(sent.reason)


def fuzz_bridge(n, seed):
    """Feed ``n`` hostile inputs to three bridge cores; return the Tally."""
    tally = Tally('bridge')
    h = Hostile(seed)
    rng = h.rng
    unders = [BridgeUnderTest(), BridgeUnderTest(profile='px4', failsafe_action='release'),
              BridgeUnderTest(autopilot_params='read', param_timeout=1.0)]
    clock = 100.0
    failsafes = Counter()
    while tally.inputs < n:
        under = unders[tally.inputs % 3] if rng.random() < 0.9 else rng.choice(unders)
        b = under.bridge
        clock += rng.choice((0.0, 0.002, 0.005, 0.01, 0.02, 0.05))
        if rng.random() < 0.001:
            clock += rng.uniform(0.2, 5.0)            # the process stalled
        now = clock
        r = rng.random()
        what = 'honest'
        before = b.failsafe
        try:
            if r < 0.08 or (not b.enabled and r < 0.12):
                under.honest(now)
                tally.honest += 1
            elif r < 0.30:
                what = 'set_command'
                ok = b.set_command(now, h.value(G + rng.gauss(0, 1), 0.6),
                                   h.value(rng.gauss(0, 0.2), 0.6))
                if not ok:
                    tally.refuse('set_command: non-finite command dropped')
                tally.inputs += 1
            elif r < 0.62:
                what = 'handle'
                count = 50 if rng.random() < 0.01 else 1     # a flood
                for _ in range(count):
                    system = 1 if rng.random() < 0.75 else rng.choice((0, 2, 254, 255, 1))
                    address = VEHICLE if rng.random() < 0.9 else rng.choice((INTRUDER, None))
                    msg = wire(hostile_message(h, under.profile), system,
                               rng.choice((1, 1, 0, 190)))
                    if msg is None:
                        continue
                    foreign = b.foreign_messages
                    b.handle(msg, address, now)
                    if b.foreign_messages > foreign:
                        tally.refuse('handle: foreign system id ignored')
                    tally.inputs += 1
            elif r < 0.92:
                what = 'tick'
                sent = b.tick(now)
                check_tick(tally, under, sent, now)
                tally.inputs += 1
            else:
                what = 'request'
                k = rng.random()
                if k < 0.4:
                    ok, why = b.request_enable(rng.random() < 0.7, now)
                elif k < 0.7:
                    ok, why = b.request_arm(rng.random() < 0.7, now)
                elif k < 0.8:
                    ok, why = b.request_mode(rng.choice(('STABILIZE', 'acro', 'LAND', '',
                                                         'GUIDED', 'x' * 100)), now)
                else:
                    ok, why = True, ''
                    b.set_probe_input(rng.choice((None, ProbeInput(
                        h.value(0.1, 0.6), h.value(1.0, 0.6)))))
                if not ok:
                    tally.refuse(why)
                tally.inputs += 1
        except Exception as error:  # noqa: B902  (an escape is what is counted)
            where = f'{under.profile}/{under.values["autopilot_params"]}: {what}'
            tally.escape(where, error, (b.state, b.last_sent.reason, b.probe_input))
            under.fresh()
            continue
        if b.failsafe != before and b.failsafe:
            failsafes[short(b.failsafe)] += 1
        check_sent(tally, under, now)
        if under.bridge.param_error and rng.random() < 0.01:
            tally.refuse(f'enable: {under.bridge.param_error}')
            under.fresh()                              # a new connection
    for reason, count in failsafes.items():
        tally.refusals[f'failsafe: {reason}'] += count
    return tally
