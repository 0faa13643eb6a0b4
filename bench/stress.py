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
``make stress``: hostile input and faults, measured (no ROS), then one JSON line.

Fuzzing (at least 10^5 hostile inputs per target, seeded, time an argument):

- ``supervisor``: the controller's ``ControllerSupervisor`` (on_pose, on_imu, tick,
  set_setpoint, propose) with NaN, +-inf, huge, subnormal and numeric values of other
  types, stale / equal / backwards / far-future stamps and floods;
- ``bridge``: the bridge core (``pvtol_bridge.core.Bridge``) over a recording link:
  set_command (numpy scalars among the values), handle() of real (packed and parsed)
  MAVLink messages with hostile fields from the vehicle's system id, from a new address
  and from foreign ids, tick, the requests; two profiles (ArduPilot with ``land``, PX4
  with ``release``) and one that reads the autopilot's parameters;
- ``stepper``: the sim's ``SimStepper`` (command, tick, reconfigure);
- ``params``: ``validate`` of the three parameter tables, ``load_params_file`` on
  hostile YAML files, and the run-time paths (``ControllerSupervisor.propose``,
  ``SimStepper.reconfigure``, ``Bridge.reconfigure``) with values of every type;
- ``link``: random, truncated, bit-flipped and glued datagrams through
  ``pvtol_bridge.link.MavlinkLink`` over UDP, each followed by a valid probe datagram
  (a datagram is self-contained: garbage must never cost the next one).

Counted per target: commands out, non-finite commands out, commands outside the
configured limits (PWM outside the RC min/max, u1 outside [u1_min, u1_max], |u2| > a,
MANUAL_CONTROL out of range, sim samples stamped out of order), safety violations
(a driving frame without a fresh command, telemetry and link; ARM sent with the throttle
up), exceptions escaping (each a bug) and refusals by reason.

Trials over real UDP on loopback (``MavlinkLink`` on 127.0.0.1, the bridge core and a
thin fake vehicle built from pymavlink; several pairs at once, each running its trials
in turn), with latency p50 / p99 / max:

- command loss -> LAND asked or channels released, at the vehicle end, from the last
  command (bound 250 ms);
- vehicle heartbeat loss -> failsafe, at the vehicle end, from the last heartbeat it
  sent (bound link_timeout + 0.1 s), then link back -> no silent resume (nothing
  drives until ``request_enable``);
- arming refused with the throttle up (the bridge refuses while it drives; the arm it
  does send comes with the throttle at minimum);
- spoofing: a frame with the vehicle's system id from a new address must not re-pin the
  bridge's stream while the known address is alive;
- signing: with a key on both ends, wrong-key, unsigned and replayed frames change
  nothing, and a wrong-key frame with a far-future timestamp does not lock the
  vehicle's genuine frames out.

Exit status 1 when a bound is broken (each is printed).
"""

import argparse
from collections import Counter, deque
import hashlib
import json
import math
import os
from pathlib import Path
import random
import re
import socket
import sys
import tempfile
import time
import warnings

import numpy as np

os.environ.setdefault('MAVLINK20', '1')

from pvtol_bridge import core  # noqa: E402, I100
from pvtol_bridge.core import Bridge, configs_from_params  # noqa: E402
from pvtol_bridge.link import MavlinkLink  # noqa: E402
from pvtol_bridge.params import BRIDGE_PARAMS, NODE_NAME as BRIDGE_NODE  # noqa: E402
from pvtol_control.nodes.params import CONTROLLER_PARAMS  # noqa: E402
from pvtol_control.nodes.params import NODE_NAME as CONTROLLER_NODE  # noqa: E402
from pvtol_control.nodes.paramspec import load_params_file, ParamError, validate  # noqa: E402
from pvtol_control.nodes.supervisor import ControllerSupervisor  # noqa: E402
from pvtol_sim.params import NODE_NAME as SIM_NODE_NAME, SIM_PARAMS  # noqa: E402
from pvtol_sim.plant import SimConfig  # noqa: E402
from pvtol_sim.stepper import SimStepper  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

G = 9.80665
FULL_INPUTS = 100_000
QUICK_INPUTS = 2_000
FULL_TRIALS = 100
QUICK_TRIALS = 4
LINK_TIMEOUT = 0.5            #: [s] the trials' link_timeout (its minimum)
COMMAND_LOSS_BOUND = 0.25     #: [s] command loss -> LAND asked or channels released
HEARTBEAT_LOSS_BOUND = LINK_TIMEOUT + 0.1
REENABLE_BOUND = 0.1          #: [s] re-enable -> the first override: within two ticks
VEHICLE = ('127.0.0.1', 40001)      #: the vehicle's address in the fuzzed bridge core
INTRUDER = ('127.0.0.1', 40666)     #: another address sending the vehicle's system id
NAN, INF = math.nan, math.inf

#: Values no sensor or controller should send, as float64 (Python API) ...
SPECIAL = (NAN, INF, -INF, 1e308, -1e308, 1.7976931348623157e308, 5e-324, -5e-324,
           2.2250738585072014e-308, 0.0, -0.0, 1e-300, 1e300, 3.4e38, -3.4e38, 1e9, -1e9)
#: ... and as float32 (what a MAVLink float field can carry).
SPECIAL32 = (NAN, INF, -INF, 3.4028234e38, -3.4028234e38, 1.4e-45, -1.4e-45, 1.18e-38, 0.0,
             -0.0, 1e30, -1e30, 1e6, -1e6, 100.0, -100.0, 3.2, -3.2)


# ------------------------------------------------------------------ counting


def short(reason):
    """Return a refusal reason without its numbers and values, so reasons can be counted."""
    lines = str(reason).splitlines()
    text = (lines[0] if lines else '').split(' (')[0]
    text = re.sub(r"'[^']*'|\"[^\"]*\"|\[[^\]]*\]|\{[^}]*\}", '…', text)
    text = re.sub(r'got .*', 'got …', text)
    text = re.sub(r'np\.\w+\(([^()]*)\)', r'\1', text)      # np.float32(1.5) is a number too
    text = re.sub(r'(?<![\w.])[-+]?(\d+\.?\d*(e[-+]?\d+)?|nan|inf)(?!\w)', '#', text)
    return text.strip()[:90]


class Tally:
    """Counts of one fuzzed target."""

    def __init__(self, name):
        self.name = name
        self.inputs = 0            #: hostile inputs fed
        self.honest = 0            #: well-formed inputs fed between them (to keep it flying)
        self.commands = 0          #: commands (frames, outputs, samples) out
        self.nonfinite = 0         #: non-finite commands out
        self.out_of_limits = 0     #: commands outside the configured limits
        self.violations = Counter()   #: safety rules broken, by rule
        self.escapes = Counter()      #: exceptions escaping, by call and kind
        self.refusals = Counter()     #: refusals, by reason
        self.examples = {}            #: one input per escape or violation kind

    def refuse(self, reason):
        self.refusals[short(reason)] += 1

    def escape(self, what, error, example=None):
        key = f'{what}: {type(error).__name__}: {short(error)}'
        self.escapes[key] += 1
        self.examples.setdefault(key, repr(example)[:300])

    def violate(self, rule, example=None):
        self.violations[rule] += 1
        self.examples.setdefault(rule, repr(example)[:300])

    def figures(self):
        return {'inputs': self.inputs, 'honest_inputs': self.honest,
                'commands_out': self.commands, 'nonfinite_out': self.nonfinite,
                'out_of_limits': self.out_of_limits,
                'violations': sum(self.violations.values()),
                'escapes': sum(self.escapes.values()),
                'refusals': sum(self.refusals.values()),
                'refusal_reasons': len(self.refusals)}

    def report(self, out):
        f = self.figures()
        out(f'{self.name:<10} {f["inputs"]:>8} {f["commands_out"]:>9} {f["nonfinite_out"]:>9} '
            f'{f["out_of_limits"]:>9} {f["violations"]:>9} {f["escapes"]:>8} '
            f'{f["refusals"]:>9}')
        for kind, counter in (('ESCAPE', self.escapes), ('VIOLATION', self.violations)):
            for key, n in counter.most_common():
                out(f'    {kind} x{n}: {key}  e.g. {self.examples.get(key, "")}')
        for reason, n in self.refusals.most_common(8):
            out(f'    refused x{n}: {reason}')
        if len(self.refusals) > 8:
            rest = sum(n for _, n in self.refusals.most_common()[8:])
            out(f'    refused x{rest}: ({len(self.refusals) - 8} other reasons)')


def percentiles(values):
    """Return (p50, p99, max) of ``values`` (nearest rank), or NaNs if empty."""
    if not values:
        return NAN, NAN, NAN
    s = sorted(values)

    def rank(p):
        return s[max(0, math.ceil(p / 100.0 * len(s)) - 1)]
    return rank(50), rank(99), s[-1]


def finite(*values):
    try:
        return all(math.isfinite(v) for v in values)
    except TypeError:
        return False


# ----------------------------------------------------------- hostile values


class Hostile:
    """Seeded generators of hostile values, times and parameter values."""

    def __init__(self, seed):
        self.rng = random.Random(seed)

    def value(self, normal, p=0.3):
        """
        Return a float-like sample value: ``normal`` mostly, else a special or odd type.

        The odd types include numpy scalars (what a Python caller may pass; a ROS message
        field is always a Python float).
        """
        rng = self.rng
        r = rng.random()
        if r > p:
            return normal
        r /= p
        if r < 0.75:
            return rng.choice(SPECIAL)
        return rng.choice((int(normal), True, False, 10**6, -(10**6), np.float32(normal),
                           np.float64(normal), np.float32(np.inf), np.float64(np.nan)))

    def f32(self, normal, p=0.4):
        return normal if self.rng.random() > p else self.rng.choice(SPECIAL32)

    def uint(self, bits, normal, p=0.4):
        rng = self.rng
        if rng.random() > p:
            return normal
        return rng.choice((0, 2**bits - 1, rng.randrange(2**bits), 2**(bits - 1)))

    def stamp(self, now, p=0.3):
        """Return a sample stamp: ``now`` less a small delay mostly, else stale, future, odd."""
        rng = self.rng
        if rng.random() > p:
            return now - rng.uniform(0.0, 0.02)
        return rng.choice((now, now - rng.uniform(0.2, 100.0), now + rng.uniform(0.05, 5.0),
                           now + 1e9, now - 1e9, NAN, INF, -INF, 0.0, -0.0, 5e-324, 1e308,
                           -1e308, now - 0.25, now + 0.05, now + 0.0500001))

    def param(self, spec):
        """Return a hostile value for ``spec``: valid, off range, odd or of another type."""
        rng = self.rng
        r = rng.random()
        low = spec.low if spec.low is not None else -1e6
        high = spec.high if spec.high is not None else 1e6
        kind = spec.kind
        if r < 0.35:                          # a valid value of the right type
            if kind == 'bool':
                return rng.random() < 0.5
            if kind == 'str':
                return rng.choice(spec.choices) if spec.choices else spec.default
            if kind == 'int':
                return rng.randint(int(math.ceil(low)), int(math.floor(high)))
            return rng.choice((low, high, rng.uniform(low, high), spec.default))
        if r < 0.55 and kind in ('int', 'float'):    # just outside, or special
            off = rng.choice((low - 1, high + 1, low - abs(low) * 1e-9 - 1e-12,
                              high + abs(high) * 1e-9 + 1e-12, -low, -high))
            if kind == 'int':
                return rng.choice((int(off), 10**400, -(10**400), 2**63, -2**63 - 1))
            return rng.choice((off, NAN, INF, -INF, 1e308, -1e308, 5e-324, -0.0,
                               np.float64(off), np.float32(high)))
        return rng.choice((None, '', 'nan', '1.0', 'land; rm -rf /', '\x00\xff', b'bytes',
                           [], [1.0, 2.0], {}, {'a': 1}, (1,), True, False, 0, 1, -1, 1.0,
                           10**400, NAN, INF, object(), 1j, set(), '9' * 5000))

    def changes(self, specs, unknown=0.05):
        """Return a dict of one to three hostile parameter values (some of unknown names)."""
        rng = self.rng
        out = {}
        for _ in range(rng.randint(1, 3)):
            if rng.random() < unknown:
                out[rng.choice(('nope', '', 'A1', 'a1 ', '__class__', 'x' * 300))] = 1.0
            else:
                spec = rng.choice(specs)
                out[spec.name] = self.param(spec)
        return out


def within(spec, value):
    """Whether a value that validation let through is of the spec's type and in range."""
    kind = spec.kind
    if kind == 'bool':
        return isinstance(value, bool)
    if kind == 'str':
        return isinstance(value, str) and (not spec.choices or value in spec.choices)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    if kind == 'float' and (not isinstance(value, float) or not math.isfinite(value)):
        return False
    if kind == 'int' and not isinstance(value, int):
        return False
    return ((spec.low is None or value >= spec.low)
            and (spec.high is None or value <= spec.high))


def check_values(tally, specs, values, where):
    by_name = {s.name: s for s in specs}
    for name, value in values.items():
        spec = by_name.get(name)
        if spec is None or not within(spec, value):
            tally.out_of_limits += 1
            tally.violate(f'{where}: accepted {name} outside its spec', value)


# ------------------------------------------------------------------ supervisor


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


# ------------------------------------------------------------------ bridge core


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
                if v in ((core.IGNORE, core.RELEASE) if i <= 8
                         else (core.EXT_IGNORE, core.EXT_RELEASE, core.IGNORE)):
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
            under.last_throttle = thr if thr not in (core.IGNORE, core.RELEASE) else None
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
                    b.set_probe_input(rng.choice((None, core.ProbeInput(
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


# ------------------------------------------------------------------ sim stepper


def fuzz_stepper(n, seed):
    """Feed ``n`` hostile inputs to a SimStepper; return the Tally."""
    tally = Tally('stepper')
    h = Hostile(seed)
    rng = h.rng
    specs = SIM_PARAMS
    stepper = SimStepper(SimConfig())
    last = [-INF, -INF]
    while tally.inputs < n:
        r = rng.random()
        hostile = rng.random() < 0.6
        what = 'command' if r < 0.45 else 'tick' if r < 0.97 else 'reconfigure'
        try:
            if what == 'command':
                u1 = h.value(1.0 + rng.gauss(0, 0.1), 0.8) if hostile else 1.0
                u2 = h.value(rng.gauss(0, 0.2), 0.8) if hostile else 0.0
                try:
                    stepper.command(u1, u2)
                except ValueError as error:
                    tally.refuse(error)
            elif what == 'tick':
                out = stepper.tick()
                for i, samples in enumerate((out.poses, out.imus)):
                    for sample in samples:
                        tally.commands += 1
                        if not finite(*sample):
                            tally.nonfinite += 1
                            tally.violate('non-finite sample out', sample)
                        if sample[0] < last[i] or sample[0] > out.t + 1e-9:
                            tally.out_of_limits += 1
                            tally.violate('sample stamped out of order or ahead of sim time',
                                          (sample[0], last[i], out.t))
                        last[i] = sample[0]
                if not finite(*out.truth):
                    tally.nonfinite += 1
                    tally.violate('non-finite true state', out.truth)
            else:
                ok, why = stepper.reconfigure(h.changes(specs, 0.1))
                if not ok:
                    tally.refuse(why)
        except Exception as error:  # noqa: B902  (an escape is what is counted)
            tally.escape(what, error, stepper.plant.state)
            stepper = SimStepper(SimConfig())
            last = [-INF, -INF]
        if hostile or what != 'command':
            tally.inputs += 1
        else:
            tally.honest += 1
    return tally


# ------------------------------------------------------------------ parameters


YAML_VALUES = ('.nan', '.inf', '-.inf', '1.0e400', '1e400', '9' * 400, '-9' * 1, '0x7fffffff',
               '~', 'null', 'yes', 'no', 'on', "'0.1'", '[1.0, 2.0]', '{a: 1}', '!!binary aGk=',
               '2001-12-14', '1_000.0', '0.1', '1.0', '100000.0', '-1.0', '4.9e-324', '""',
               '&a 1.0', '*a', '!!float 1', '!!python/object:os.system ls', '0o17', '.NaN',
               '"\\x00"', '!!str 0.1', '!!int 3', '[[[[[[[[]]]]]]]]', '? a : b')


def hostile_yaml(h, node, specs):
    """Return the text of a hostile ROS 2 params file for ``node``."""
    rng = h.rng
    r = rng.random()
    if r < 0.05:
        return bytes(rng.randrange(256) for _ in range(rng.randint(0, 200)))
    if r < 0.06:   # deep enough for a RecursionError in PyYAML's composer (it is slow)
        depth = rng.randint(300, 700) if rng.random() < 0.1 else rng.randint(1, 50)
        return '[' * depth + ']' * rng.randint(0, depth)
    if r < 0.10:
        return rng.choice(('', '---', '- a\n- b', '42', 'null', '{', 'a: [', '\t: x',
                           'a: &x [*x]', 'a: 1\na: 2', '\ufeffx: 1', '%YAML 9.9\n---\na: 1'))
    if r < 0.12:   # a small billion laughs
        lines = ['a: &a ["x","x","x","x","x","x","x","x","x"]']
        for i in range(1, 6):
            prev = chr(ord('a') + i - 1)
            name = chr(ord('a') + i)
            lines.append(f'{name}: &{name} [' + ','.join([f'*{prev}'] * 9) + ']')
        return '\n'.join(lines) + '\n'
    key = rng.choice((node, f'/{node}', '/**', f'/ns/{node}', 'other', 42, '', '/**/' + node))
    lines = [f'{key}:']
    if rng.random() < 0.05:
        lines.append(rng.choice(('  ros__parameters: 5', '  ros__parameters:', '  other: {}',
                                 '  - a', '  ros__parameters: [1, 2]')))
        return '\n'.join(lines) + '\n'
    lines.append('  ros__parameters:')
    for _ in range(rng.randint(1, 6)):
        spec = rng.choice(specs)
        if rng.random() < 0.5:
            value = rng.choice(YAML_VALUES)
        else:
            v = h.param(spec)
            value = json.dumps(v) if isinstance(v, (bool, int, float, str, list)) \
                and not (isinstance(v, str) and len(v) > 100) else 'null'
            if isinstance(v, float) and math.isfinite(v):
                value = repr(v)
        name = spec.name if rng.random() < 0.95 else rng.choice(('unknown', '"a1"', '1', '~'))
        lines.append(f'    {name}: {value}')
    return '\n'.join(lines) + '\n'


def fuzz_params(n, seed):
    """Feed ``n`` hostile parameter sets (files, dicts, run-time changes); return the Tally."""
    tally = Tally('params')
    h = Hostile(seed)
    rng = h.rng
    tables = ((CONTROLLER_NODE, CONTROLLER_PARAMS), (SIM_NODE_NAME, SIM_PARAMS),
              (BRIDGE_NODE, BRIDGE_PARAMS))
    sup = ControllerSupervisor()
    stepper = SimStepper(SimConfig())
    under = BridgeUnderTest()
    with tempfile.TemporaryDirectory(prefix='pvtol-stress-') as tmp:
        paths = [Path(tmp) / f'params{i}.yaml' for i in range(16)]
        while tally.inputs < n:
            r = rng.random()
            node, specs = rng.choice(tables)
            what = 'file' if r < 0.2 else 'validate' if r < 0.6 else 'propose' if r < 0.8 \
                else 'sim reconfigure' if r < 0.95 else 'bridge reconfigure'
            try:
                if what == 'file':
                    path = rng.choice(paths)
                    text = hostile_yaml(h, node, specs)
                    if isinstance(text, bytes):
                        path.write_bytes(text)
                    else:
                        path.write_text(text, encoding='utf-8')
                    try:
                        values = load_params_file(str(path), node, specs)
                        tally.commands += 1
                        check_values(tally, specs, values, 'load_params_file')
                    except ParamError as error:
                        tally.refuse(f'file: {short(str(error).split(": ", 1)[-1])}')
                elif what == 'validate':
                    try:
                        values = validate(specs, h.changes(specs))
                        tally.commands += 1
                        check_values(tally, specs, values, 'validate')
                    except ParamError as error:
                        tally.refuse(f'validate: {short(str(error).split(": ")[-1])}')
                elif what == 'propose':
                    ok, why = sup.propose(h.changes(CONTROLLER_PARAMS))
                    tally.commands += ok
                    if not ok:
                        tally.refuse(f'propose: {short(why.split(": ")[-1])}')
                    check_values(tally, CONTROLLER_PARAMS, sup.values, 'propose')
                    cfg = sup.config
                    if not cfg.u1_min < cfg.u1_max:
                        tally.violate('propose: u1_min >= u1_max accepted', cfg)
                elif what == 'sim reconfigure':
                    ok, why = stepper.reconfigure(h.changes(SIM_PARAMS, 0.1))
                    tally.commands += ok
                    if not ok:
                        tally.refuse(f'sim reconfigure: {short(why.split(": ")[-1])}')
                    import dataclasses
                    check_values(tally, SIM_PARAMS, dataclasses.asdict(stepper.plant.config),
                                 'sim reconfigure')
                else:
                    b = under.bridge
                    proposed = dict(b.values, **h.changes(BRIDGE_PARAMS))
                    try:
                        b.reconfigure(proposed)
                        tally.commands += 1
                    except ParamError as error:
                        tally.refuse(f'bridge reconfigure: {short(str(error).split(": ")[-1])}')
                    check_values(tally, BRIDGE_PARAMS, b.values, 'bridge reconfigure')
            except Exception as error:  # noqa: B902  (an escape is what is counted)
                tally.escape(what, error, (node, text if what == 'file' else ''))
                sup, stepper, under = (ControllerSupervisor(), SimStepper(SimConfig()),
                                       BridgeUnderTest())
            tally.inputs += 1
    return tally


# ------------------------------------------------------------------ link parser


def probe_frame(tx, seq):
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, seq, 4, 3).pack(tx)


def hostile_datagram(h, tx, tx1):
    """Return a hostile datagram: random, truncated, flipped, glued, v1, odd flags."""
    rng = h.rng
    good = rng.choice((
        mavlink.MAVLink_attitude_message(1, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0),
        mavlink.MAVLink_local_position_ned_message(1, 1.0, 2.0, -3.0, 0.0, 0.0, 0.0),
        mavlink.MAVLink_statustext_message(6, b'x' * 50),
        mavlink.MAVLink_param_value_message(b'MOT_THST_HOVER', 0.39, 9, 30, 1)))
    frame = bytearray(good.pack(rng.choice((tx, tx, tx1))))
    r = rng.random()
    if r < 0.2:
        return bytes(rng.randrange(256) for _ in range(rng.randint(0, 300)))
    if r < 0.4:
        return bytes(frame[:rng.randint(0, len(frame) - 1)])
    if r < 0.5:
        tail = [rng.randrange(256) for _ in range(rng.randint(0, 3))]
        return bytes([rng.choice((0xFD, 0xFE))] + tail)
    if r < 0.65:
        for _ in range(rng.randint(1, 3)):
            frame[rng.randrange(len(frame))] ^= 1 << rng.randrange(8)
        return bytes(frame)
    if r < 0.75:
        return bytes(frame) + bytes(rng.randrange(256) for _ in range(rng.randint(1, 40)))
    if r < 0.85:
        return bytes(rng.randrange(256) for _ in range(rng.randint(1, 40))) + bytes(frame)
    if r < 0.9:
        frame[2] = rng.randrange(2, 256) & ~1 if frame[0] == 0xFD else frame[2]
        return bytes(frame)                       # unknown incompat flags
    if r < 0.95:
        frame[1] = rng.randrange(256)             # a length that lies
        return bytes(frame)
    return b''.join(bytes(rng.choice((frame, frame[:5]))) for _ in range(rng.randint(2, 20)))


def fuzz_link(n, seed):
    """Send ``n`` hostile datagrams (each then a valid probe) to a MavlinkLink over UDP."""
    tally = Tally('link')
    h = Hostile(seed)
    link = MavlinkLink('udpin:127.0.0.1:0')
    tx = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    tx1 = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    tx1.WIRE_PROTOCOL_VERSION = '1.0'
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
    target = ('127.0.0.1', link.local_port)
    probes_sent = probes_back = garbage_messages = 0
    seq = 0
    try:
        while tally.inputs < n:
            batch = min(100, n - tally.inputs)
            expected = set()
            for _ in range(batch):
                data = hostile_datagram(h, tx, tx1)
                sock.sendto(data, target)
                seq = (seq + 1) % 1000 + 1000
                sock.sendto(probe_frame(tx, seq), target)
                expected.add(seq)
                probes_sent += 1
                tally.inputs += 1
            deadline = time.monotonic() + 1.0
            got = 0
            while got < 2 * batch and time.monotonic() < deadline:
                try:
                    received = link.receive()
                except Exception as error:  # noqa: B902  (an escape is what is counted)
                    tally.escape('receive', error)
                    break
                if not received:
                    link.wait(0.01)
                    continue
                for msg, _ in received:
                    tally.commands += 1
                    if msg.get_type() == 'HEARTBEAT' and msg.custom_mode in expected:
                        expected.discard(msg.custom_mode)
                        probes_back += 1
                    else:
                        garbage_messages += 1
                got = probes_sent - len(expected)
                if not expected:
                    break
            lost = len(expected)
            if lost:
                tally.violations['valid datagram lost after a hostile one'] += lost
    finally:
        sock.close()
        link.close()
    tally.refusals['bad frames counted by the link'] = link.bad_frames
    tally.extra = {'probes_sent': probes_sent, 'probes_back': probes_back,
                   'messages_from_hostile_datagrams': garbage_messages,
                   'bad_frames': link.bad_frames}
    return tally


# ------------------------------------------------------------------ UDP trials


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


def command_loss_trials(pair, n, results):
    for _ in range(n):
        if not (yield from drive(pair, results)):
            results['failed'] += 1
            continue
        yield wait(0.2)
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
        if not (yield from drive(pair, results)):
            results['failed'] += 1
            continue
        yield wait(0.2)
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
        if not (yield from drive(pair, results, u1=1.3)):
            results['failed'] += 1
            continue
        now, _ = yield wait(0.1)
        before = len(v.arm_commands)
        ok, why = b.request_arm(True, now)             # driving, throttle up
        results['bridge_refused' if not ok else 'bridge_accepted'] += 1
        if not ok:
            results['reasons'][short(why)] += 1
        v.armed = False                                 # the pilot disarmed
        v.heartbeat_now()
        now, _ = yield (lambda now: not b.armed), 1.0
        ok, why = b.request_arm(True, now)             # still enabled, throttle up
        results['bridge_refused' if not ok else 'bridge_accepted'] += 1
        if not ok:
            results['reasons'][short(why)] += 1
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
            if not (yield from drive(pair, results)):
                results['failed'] += 1
                continue
            yield wait(0.1)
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
            for k, value in r.items():
                if isinstance(value, list):
                    merged.setdefault(k, []).extend(value)
                elif isinstance(value, Counter):
                    merged.setdefault(k, Counter()).update(value)
                elif isinstance(value, dict):
                    inner = merged.setdefault(k, {})
                    for kk, vv in value.items():
                        if isinstance(vv, list):
                            inner.setdefault(kk, []).extend(vv)
                        elif isinstance(vv, Counter):
                            inner.setdefault(kk, Counter()).update(vv)
                        else:
                            inner[kk] = inner.get(kk, 0) + vv
                else:
                    merged[k] = merged.get(k, 0) + value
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
                  'arm_latency': [], 'reasons': Counter()})
        return d
    r = parallel('arming with the throttle up', arming_trials, arm_base)
    a50, a99, amax = percentiles(r['arm_latency'])
    figures['arming'] = {'trials': len(r['arm_latency']), 'failed': r['failed'],
                         'refused_throttle_up': r['bridge_refused'],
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


# ------------------------------------------------------------------ signing


def signer(key, link_id, timestamp, system=1):
    """Return a MAVLink packer that signs with ``key`` (as the vehicle's system)."""
    mav = mavlink.MAVLink(None, srcSystem=system, srcComponent=1)
    mav.signing.secret_key = key
    mav.signing.sign_outgoing = True
    mav.signing.link_id = link_id
    mav.signing.timestamp = timestamp
    return mav


def signing_checks(frames, out):
    """With a key on both ends: wrong-key, unsigned and replayed frames change nothing."""
    key = hashlib.sha256(b'pvtol stress key').digest()
    wrong = hashlib.sha256(b'not the key').digest()
    pair = Pair(key)
    b, v = pair.bridge, pair.vehicle
    attacker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    attacker.bind(('127.0.0.1', 0))
    attacker_address = attacker.getsockname()
    target = ('127.0.0.1', b.link.local_port)
    results = {'enable_refused': Counter()}
    counts = {}
    received = Counter()
    original_receive = b.link.receive

    def watched_receive(limit=1000):
        got = original_receive(limit)
        for msg, address in got:
            if address == attacker_address:
                received[msg.get_type()] += 1
        return got
    b.link.receive = watched_receive

    def forged(kind, mav, n):
        """``n`` frames of the vehicle's id that try to change the bridge's state."""
        msgs = (mavlink.MAVLink_heartbeat_message(  # disarmed, LAND
                    mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 1, 9, 4, 3),
                mavlink.MAVLink_attitude_message(0, 0.5, 0.7, 1.0, 0.0, 3.0, 0.0),
                mavlink.MAVLink_local_position_ned_message(0, 99.0, 99.0, -50.0, 5.0, 5.0, 5.0))
        return [bytes(msgs[i % 3].pack(mav)) for i in range(n)]

    def gen():
        if not (yield from drive(pair, results)):
            counts['drive_failed'] = 1
            return
        yield wait(0.3)
        link_id = v.link.mav.signing.link_id
        stamp = v.link.mav.signing.timestamp
        mav1 = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        mav1.WIRE_PROTOCOL_VERSION = '1.0'
        attacks = (
            ('wrong_key', forged('wrong_key', signer(wrong, link_id, stamp + 100), frames)),
            ('wrong_key_future', forged('wrong_key_future', signer(wrong, link_id, 2**47),
                                        frames)),
            ('unsigned', forged('unsigned', mavlink.MAVLink(None, srcSystem=1, srcComponent=1),
                                frames)),
            ('unsigned_v1', forged('unsigned_v1', mav1, frames)),
            ('replayed', [data for _, data in list(v.captured)] * (frames // 100 + 1)),
        )
        for name, datagrams in attacks:
            datagrams = datagrams[:frames]
            bad_before = b.link.bad_frames
            state_before = (b.state, b.armed, b.custom_mode, b.target_address)
            failsafe_before = b.failsafe
            accepted_before = sum(received.values())
            for i in range(0, len(datagrams), 20):
                for data in datagrams[i:i + 20]:
                    attacker.sendto(data, target)
                yield wait(0.002)
            now, _ = yield wait(0.7)            # longer than link_timeout
            t_attack = now - 0.7
            counts[name] = {
                'sent': len(datagrams),
                'accepted': sum(received.values()) - accepted_before,
                'dropped_by_link': b.link.bad_frames - bad_before,
                'state_changed': int((b.state, b.armed, b.custom_mode, b.target_address)
                                     != state_before),
                'failsafe': int(b.failsafe != failsafe_before),
                'genuine_after': int(b.last_heartbeat_rx is not None
                                     and b.last_heartbeat_rx > t_attack + 0.3),
            }
        # the vehicle stops; replayed heartbeats must not keep the link up
        old = [data for kind, data in list(v.captured) if kind == 'HEARTBEAT']
        if not b.enabled and not (yield from drive(pair, results)):
            counts['drive_failed'] = 1
            return
        v.heartbeats = False
        t_hb = v.last_hb
        replays = 0
        while True:
            now, ok = yield (lambda now: v.first_event(t_hb) is not None), 0.05
            if ok or now - t_hb > 2.0:
                break
            for data in old:
                attacker.sendto(data, target)
                replays += 1
        event = v.first_event(t_hb)
        counts['replayed_heartbeats_after_loss'] = {
            'sent': replays, 'accepted': received['HEARTBEAT'],
            'failsafe_ms': (event - t_hb) * 1e3 if event is not None else INF}
    try:
        run_pairs([pair], [gen()], timeout=120.0)
    finally:
        attacker.close()
        pair.close()
    out('  signing: ' + ', '.join(f'{k} {v_["accepted"]}/{v_["sent"]} accepted'
                                  for k, v_ in counts.items() if isinstance(v_, dict)))
    return counts


# ------------------------------------------------------------------ the run


def run(quick=False, seed=0, out=print):
    """Run every part; return the figures (a dict of plain numbers and dicts)."""
    # numpy scalars among the hostile values overflow on the way (they are counted by
    # what comes out, not by numpy's warnings)
    warnings.simplefilter('ignore', RuntimeWarning)
    n = QUICK_INPUTS if quick else FULL_INPUTS
    trials = QUICK_TRIALS if quick else FULL_TRIALS
    concurrency = 2 if quick else 10
    figures = {'mode': 'quick' if quick else 'full', 'seed': seed, 'required_inputs': n,
               'required_trials': trials}
    t0 = time.monotonic()
    out(f'== fuzzing: {n} hostile inputs per target (seed {seed})')
    out(f'{"target":<10} {"inputs":>8} {"cmds out":>9} {"nonfinite":>9} {"off-limit":>9} '
        f'{"violation":>9} {"escapes":>8} {"refusals":>9}')
    tallies = [fuzz_supervisor(n, seed), fuzz_bridge(n, seed + 1), fuzz_stepper(n, seed + 2),
               fuzz_params(n, seed + 3), fuzz_link(n, seed + 4)]
    for tally in tallies:
        tally.report(out)
        figures[tally.name] = tally.figures()
        figures[tally.name].update(getattr(tally, 'extra', {}))
    out(f'   ({time.monotonic() - t0:.1f} s)')
    out(f'== UDP trials on loopback: {trials} each, link_timeout {LINK_TIMEOUT:g} s')
    figures.update(udp_trials(trials, concurrency, out))
    figures['signing'] = signing_checks(40 if quick else 1000, out)
    figures['wall_s'] = time.monotonic() - t0
    print_trials(figures, out)
    return figures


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
        f'{t["arm_sent_throttle_up"]}; arm p50 {t["arm_p50_ms"]:.0f} max '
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
            or t['refused_throttle_up'] < 2 * f['required_trials']:
        broken.append(f'arming: {t["accepted_throttle_up"]} accepted and '
                      f'{t["arm_sent_throttle_up"]} ARM sent with the throttle up, '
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


def main(argv=None, runner=run):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--quick', action='store_true',
                        help=f'{QUICK_INPUTS} inputs per target and {QUICK_TRIALS} trials '
                        f'(the test), instead of {FULL_INPUTS} and {FULL_TRIALS}')
    parser.add_argument('--seed', type=int, default=0, help='seed of the hostile inputs')
    args = parser.parse_args(argv)
    figures = runner(quick=args.quick, seed=args.seed)
    broken = check_bounds(figures)
    for sentence in broken:
        print(f'BOUND BROKEN: {sentence}')
    figures['broken'] = broken
    print(json.dumps(figures, sort_keys=True, default=str))
    return 1 if broken else 0


if __name__ == '__main__':
    sys.exit(main())
