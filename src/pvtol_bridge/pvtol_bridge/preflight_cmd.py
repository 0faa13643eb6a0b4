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
``python -m pvtol_bridge.preflight`` (``ros2 run pvtol_bridge preflight``): the I/O.

Connects with the bridge's link (``link.MavlinkLink``: the URL, system id and signing
key of the bridge's params file, as ``calibrate`` does), waits for the vehicle's
heartbeat (sending a GCS heartbeat once a second until then, so that a vehicle behind
``udpout`` or ``tcp`` learns where we are), reads every parameter
``preflight.names`` lists with PARAM_REQUEST_READ (ten at a time, each asked again
every 0.3 s, at most six times: a name the firmware does not have costs 2 s, a renamed
one nothing once its other name has answered), and prints ``preflight.table`` (or
``preflight.to_json`` with ``--json``).  With a tracker on ArduPilot it asks for
GPS_GLOBAL_ORIGIN (MAV_CMD_REQUEST_MESSAGE): seen, the EKF has an origin; not seen,
unknown.

``--apply`` shows what it would write, asks ``y/N`` on stdin (unless ``--yes``),
refuses while the heartbeat shows the vehicle armed, and PARAM_SETs each fix (PX4's
integers bytewise, the type as read; at most three tries), waits for the PARAM_VALUE
echo, prints ``changed NAME old -> new`` (so that it can be undone), then reads
everything again and checks again.  Without ``--apply`` it never sends PARAM_SET.

Exit status: 0 nothing blocks a flight, 1 something does (also after a refused or
declined ``--apply``), 2 it could not check (no link, no heartbeat, no parameters, a
params file or profile that does not fit).
"""

import argparse
import math
import sys
import time

from pvtol_bridge import preflight
from pvtol_bridge.autopilot import decode, encode
from pvtol_bridge.link import LinkError, load_signing_key, MavlinkLink
from pvtol_bridge.params import BRIDGE_PARAMS, NODE_NAME
from pvtol_control.nodes.configfiles import find_config
from pvtol_control.nodes.paramspec import load_params_file, ParamError, validate
from pymavlink.dialects.v20 import ardupilotmega as mavlink

RETRY = 0.3          #: [s] between two PARAM_REQUEST_READ of one name
TRIES = 6            #: requests of one name before it counts as not there
BATCH = 10           #: requests sent at a time (ArduPilot queues 20)
SET_TRIES = 3        #: PARAM_SET of one name without its echo
SET_WAIT = 1.0       #: [s] for the echo
POLL = 0.01          #: [s]
PROFILE_OF = {mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA: 'ardupilot', mavlink.MAV_AUTOPILOT_PX4: 'px4'}
LABEL = {'ardupilot': 'ArduCopter', 'px4': 'PX4'}


class CheckError(RuntimeError):
    """The check could not be made (exit 2); says why."""


def build_parser():
    """Build the command line parser (every flag documented in --help)."""
    parser = argparse.ArgumentParser(
        prog='python -m pvtol_bridge.preflight',
        description="Check the autopilot's settings the bridge's safety rests on (the GCS "
                    'failsafe, RC override timing, the mode switch, the RC calibration, '
                    'attitude-target and external-navigation settings) and, with --apply, '
                    'write the fixes.  Exit 0: nothing blocks a flight; 1: something does; '
                    '2: could not check.')
    parser.add_argument('--url', default=None,
                        help="pymavlink URL of the vehicle (default: the params file's url); "
                             'tcp:127.0.0.1:5760 for SITL, udpin:0.0.0.0:14550, /dev/ttyUSB0')
    parser.add_argument('--mavlink-params', default=None, metavar='FILE',
                        help="the bridge's params file (its pvtol_bridge section; a path or "
                             'a name in config/): profile, command_interface, source_system, '
                             'channels, signing, failsafe_action and the calibrated angle_max')
    parser.add_argument('--pilot', choices=preflight.PILOTS, default='absent',
                        help='absent (default): nobody holds the sticks, the autopilot must '
                             'land by itself when the bridge stops; present: a safety pilot '
                             'holds the transmitter')
    parser.add_argument('--pose-source', choices=preflight.POSE_SOURCES, default=None,
                        help="where the bridge's pose comes from (default: the params "
                             "file's pose_source, else autopilot)")
    parser.add_argument('--json', action='store_true',
                        help='print the findings as JSON (messages go to stderr)')
    parser.add_argument('--apply', action='store_true',
                        help='write the fixes (PARAM_SET, each read back) after showing them '
                             'and asking; never while the vehicle is armed')
    parser.add_argument('--yes', action='store_true', help='with --apply: do not ask')
    parser.add_argument('--timeout', type=float, default=8.0,
                        help='give up waiting for the heartbeat, and reading parameters, '
                             'after this long [s] (default 8)')
    return parser


def settings(args):
    """
    Return (url, Options, link keywords, profile or None, target system) from ``args``.

    The params file's names the bridge does not know (a newer file's) are left out; the
    profile is None unless the file names one (the heartbeat then says which).
    """
    raw = (load_params_file(find_config(args.mavlink_params), NODE_NAME)
           if args.mavlink_params else {})
    known = {s.name for s in BRIDGE_PARAMS}
    values = validate(BRIDGE_PARAMS, {k: v for k, v in raw.items() if k in known})
    url = args.url or raw.get('url')
    if not url:
        raise ParamError('give --url (or a params file with a url)')
    angle = raw.get('angle_max')
    options = preflight.Options.from_values(
        dict(values, pose_source=args.pose_source or raw.get('pose_source', 'autopilot')),
        pilot=args.pilot, angle_max=float(angle) if angle is not None else None)
    key = load_signing_key(values['signing_key_file'], values['signing_key_env'])
    link = {'source_system': values['source_system'],
            'source_component': values['source_component'], 'baud': values['baud'],
            'signing_key': key}
    return url, options, link, raw.get('profile'), values['target_system']


class Session:
    """The vehicle at the other end of ``link``: its heartbeat and its parameters."""

    def __init__(self, link, target_system=0, clock=time.monotonic, sleep=time.sleep):
        self.link = link
        self.clock = clock
        self.sleep = sleep
        self.system = target_system or None    #: the vehicle's system id once heard
        self.component = None
        self.autopilot = None
        self.armed = None
        self.origin = None                     #: GPS_GLOBAL_ORIGIN seen
        self.values = {}                       #: name -> (value as sent, param_type)

    def pump(self, duration=POLL):
        """Read what has arrived for ``duration`` s; keep heartbeats and PARAM_VALUEs."""
        end = self.clock() + duration
        while True:
            for msg, _ in self.link.receive():
                self._take(msg)
            left = end - self.clock()
            if left <= 0.0:
                return
            self.link.wait(min(left, POLL))

    def _take(self, msg):
        kind = msg.get_type()
        src = msg.get_srcSystem()
        if kind == 'HEARTBEAT':
            if msg.type == mavlink.MAV_TYPE_GCS or msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID:
                return
            if self.system is None:
                self.system = src
            if src == self.system:
                if self.component is None:
                    self.component = msg.get_srcComponent()
                self.autopilot = msg.autopilot
                self.armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        elif src != self.system:
            return
        elif kind == 'PARAM_VALUE':
            name = msg.param_id
            if isinstance(name, bytes):
                name = name.decode('ascii', errors='replace')
            self.values[name.rstrip('\x00')] = (msg.param_value, msg.param_type)
        elif kind == 'GPS_GLOBAL_ORIGIN':
            self.origin = True

    def send(self, message):
        """Send one message."""
        self.link.send(message)

    def wait_heartbeat(self, timeout):
        """Wait for the vehicle's heartbeat, sending ours once a second; CheckError if none."""
        deadline = self.clock() + timeout
        last = -math.inf
        while self.autopilot is None:
            now = self.clock()
            if now > deadline:
                whose = f' from system {self.system}' if self.system else ''
                raise CheckError(f'no vehicle heartbeat{whose} within {timeout:g} s')
            if now - last >= 1.0:
                self.send(mavlink.MAVLink_heartbeat_message(
                    mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                    mavlink.MAV_STATE_ACTIVE, 3))
                last = now
            self.pump()

    def read(self, profile, still_missing, timeout):
        """
        Read parameters until ``still_missing(read)`` is empty; return name -> value.

        Each missing name is asked every RETRY s, at most TRIES times, BATCH at a time;
        ``timeout`` bounds the whole.  Values are decoded (``autopilot.decode``).
        """
        self.values = {}
        asked = {}
        deadline = self.clock() + timeout
        while self.clock() < deadline:
            read = self.decoded(profile)
            need = still_missing(read)
            now = self.clock()
            due = [n for n in need if asked.get(n, (0, -math.inf))[0] < TRIES
                   and now - asked.get(n, (0, -math.inf))[1] >= RETRY][:BATCH]
            if not need or (not due and all(asked.get(n, (0,))[0] >= TRIES
                                            and now - asked[n][1] >= RETRY for n in need)):
                break
            for name in due:
                self.send(mavlink.MAVLink_param_request_read_message(
                    self.system, self.component or 0, name.encode('ascii'), -1))
                asked[name] = (asked.get(name, (0,))[0] + 1, now)
            self.pump(0.02)
        return self.decoded(profile)

    def decoded(self, profile):
        """Return name -> value of what was read (PX4's integers unpacked)."""
        return {n: decode(profile, v, t) for n, (v, t) in self.values.items()}

    def write(self, profile, name, value):
        """PARAM_SET ``name`` and wait for its echo; return the value read back, or None."""
        old = self.values.get(name)
        kind = old[1] if old is not None else mavlink.MAV_PARAM_TYPE_REAL32
        for _ in range(SET_TRIES):
            self.values.pop(name, None)
            self.send(mavlink.MAVLink_param_set_message(
                self.system, self.component or 0, name.encode('ascii'),
                encode(profile, value, kind), kind))
            end = self.clock() + SET_WAIT
            while self.clock() < end and name not in self.values:
                self.pump(0.02)
            if name in self.values:
                got, kind = self.values[name]
                return decode(profile, got, kind)
        if old is not None:
            self.values[name] = old
        return None

    def request_origin(self):
        """Ask for GPS_GLOBAL_ORIGIN (49) with MAV_CMD_REQUEST_MESSAGE."""
        self.send(mavlink.MAVLink_command_long_message(
            self.system, self.component or 0, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
            mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, 0, 0, 0, 0, 0, 0))


def _same(a, b):
    return a is not None and abs(a - b) <= 1e-4 * max(1.0, abs(b))


def _fmt(value):
    return preflight._fmt(value)


def inspect(session, profile, options, timeout, say):
    """Read what the check needs and check it; return (findings, values read)."""
    if profile == 'ardupilot' and options.pose_source == 'tracker':
        session.request_origin()
    read = session.read(profile, lambda r: preflight.missing(profile, options, r), timeout)
    if not read:
        raise CheckError('the vehicle answered no PARAM_REQUEST_READ')
    session.pump(0.05)
    say(f'read {len(read)} parameters')
    return preflight.check(profile, read, options, bool(session.armed), session.origin), read


def apply_fixes(session, profile, findings, read, args, say, ask):
    """Write the fixes (module doc); return the 'changed' lines, or None if nothing was written."""
    todo = preflight.fixes(findings)
    if not todo:
        say('nothing to change')
        return None
    say('the fixes:')
    for name, value in todo.items():
        say(f'  {name} {_fmt(read.get(name))} -> {_fmt(value)}')
    session.pump(0.05)
    if session.armed:
        say('refused: the vehicle is armed (disarm it, then run --apply again); nothing written')
        return None
    if not args.yes:
        answer = ask(f'write these {len(todo)} parameters? [y/N] ')
        if answer.strip().lower() not in ('y', 'yes'):
            say('nothing written')
            return None
    changed = []
    for name, value in todo.items():
        session.pump(0.0)
        if session.armed:
            say(f'the vehicle armed: stopped before {name}')
            break
        got = session.write(profile, name, value)
        if got is None:
            say(f'failed {name}: no PARAM_VALUE echo after {SET_TRIES} tries')
        elif not _same(got, value):
            say(f'failed {name}: reads back {_fmt(got)}, not {_fmt(value)}')
        else:
            line = f'changed {name} {_fmt(read.get(name))} -> {_fmt(got)}'
            changed.append(line)
            say(line)
    boot = [n for n in todo if n in preflight.REBOOT and any(f' {n} ' in c for c in changed)]
    if boot:
        say(f'reboot the autopilot: {", ".join(boot)} take effect at boot')
    return changed


def run(args, link, out=print, err=None, ask=None, clock=time.monotonic):
    """Check (and with ``--apply`` fix) the vehicle behind ``link``; return the exit status."""
    err = err or (lambda text: print(text, file=sys.stderr))
    say = err if args.json else out
    ask = ask or ask_stdin
    url, options, _, profile_given, target = settings(args)
    session = Session(link, target, clock)
    try:
        session.wait_heartbeat(args.timeout)
        profile = PROFILE_OF.get(session.autopilot, profile_given)
        if profile is None:
            raise CheckError(f'the vehicle is autopilot {session.autopilot}, neither '
                             'ArduPilot nor PX4')
        if profile_given and profile_given != profile:
            raise CheckError(f'the params file says profile {profile_given}, the vehicle is '
                             f'{LABEL[profile]}')
        say(f'preflight: {LABEL[profile]} (system {session.system}) on {url}, '
            f'{"armed" if session.armed else "disarmed"}; pilot {options.pilot}, '
            f'{options.command_interface}, pose from {options.pose_source}')
        findings, read = inspect(session, profile, options, args.timeout, say)
        if not args.json:
            out(preflight.table(findings))
        changed = None
        if args.apply:
            changed = apply_fixes(session, profile, findings, read, args, say, ask)
            if changed:
                say('checking again')
                findings, read = inspect(session, profile, options, args.timeout, say)
                if not args.json:
                    out(preflight.table(findings))
    except CheckError as error:
        say(f'could not check: {error}')
        return 2
    if args.json:
        out(preflight.to_json(findings, {'profile': profile, 'system': session.system,
                                         'armed': bool(session.armed), 'pilot': options.pilot,
                                         'changed': changed or []}))
    return preflight.exit_status(findings)


def ask_stdin(prompt):
    """Ask on stderr, answer from stdin ('' at its end): the JSON on stdout stays whole."""
    sys.stderr.write(prompt)
    sys.stderr.flush()
    return sys.stdin.readline()


def main(argv=None, out=print, ask=None):
    """Run the check; return the exit status (0 nothing blocks, 1 something does, 2 could not)."""
    args = build_parser().parse_args(argv)
    try:
        if not (math.isfinite(args.timeout) and args.timeout > 0.0):
            raise ParamError(f'--timeout must be positive, got {args.timeout!r}')
        url, _, link_args, _, _ = settings(args)
        link = MavlinkLink(url, **link_args)
    except (ParamError, LinkError, ValueError, OSError) as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    try:
        return run(args, link, out, ask=ask)
    finally:
        link.close()


__all__ = ['main', 'run', 'build_parser', 'settings', 'Session', 'CheckError']


if __name__ == '__main__':
    sys.exit(main())
