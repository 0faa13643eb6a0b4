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
Issue 28's and 29's acceptance on ArduCopter SITL, run inside test_sitl's namespace.

Run by test_sitl_preflight.py next to the SITL it starts (TCP 5760 boots it; 5762 is a
second ground station, the monitor, system 250; UDP 5501 is SITL's radio).  Each role
writes what it measured as JSON to OUT:

- ``check OUT PARAMS PILOT``: the preflight command on 5760, a plain run twice (the
  monitor on 5762 counting the PARAM_VALUEs ArduPilot sends every link when a
  parameter changes), ``--apply --yes``, a plain run again; exit status, seconds and
  findings of each;
- ``sysid OUT PARAMS``: a plain run, then the embedded runner ``--arm``: its exit status
  and last lines;
- ``kill OUT PARAMS MODE``: the embedded runner flies a hover at 1.5 m; SIGKILL once
  SIM_STATE's truth shows it holding there; the radio sends the sticks of nobody
  (throttle down); the monitor records SIM_STATE, HEARTBEAT and STATUSTEXT until the
  vehicle is disarmed on the ground (or 40 s);
- ``hold OUT PARAMS``: the bridge core (``make_bridge``, ``Flight``) arms the vehicle and
  is never enabled; each tick is recorded until ArduCopter disarms by itself
  (DISARM_DELAY) and the bridge has released; the radio's throttle is at 1200 us from
  the arming on; then the monitor arms from the radio's throttle at minimum, the radio
  raises it to 1300 us and SERVO_OUTPUT_RAW is recorded.

Times in the JSON are seconds of ``time.monotonic()`` in this process.
"""

import json
import os
import socket
import struct
import subprocess
import sys
import threading
import time

os.environ.setdefault('MAVLINK20', '1')

from pymavlink import mavutil  # noqa: E402, I100

URL = 'tcp:127.0.0.1:5760'
STICKS = [1500, 1500, 1000, 1500, 1800, 1000, 1000, 1000]      #: nobody's: throttle down
ARMED = 128
LAND = 9


def preflight(params, *extra):
    """Run the preflight command (--json); return (exit status, seconds, JSON or None, err)."""
    start = time.monotonic()
    done = subprocess.run([sys.executable, '-m', 'pvtol_bridge.preflight', '--url', URL,
                           '--mavlink-params', params, '--json', *extra],
                          capture_output=True, text=True, timeout=120)
    seconds = time.monotonic() - start
    try:
        doc = json.loads(done.stdout)
    except ValueError:
        doc = None
    return {'status': done.returncode, 'seconds': seconds, 'json': doc,
            'stderr': done.stderr[-3000:]}


class Radio:
    """SITL's radio (UDP 5501), sending ``sticks`` at 50 Hz from a thread."""

    def __init__(self):
        self.sticks = list(STICKS)
        self.socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.running = True
        threading.Thread(target=self._run, daemon=True).start()

    def _run(self):
        while self.running:
            self.socket.sendto(struct.pack('<8H', *self.sticks), ('127.0.0.1', 5501))
            time.sleep(0.02)


class Monitor:
    """A second ground station on TCP 5762 (system 250), recording in a thread."""

    STREAMS = {108: 50.0, 65: 20.0, 36: 20.0, 0: 10.0}     #: SIM_STATE, RC, servos, HB

    def __init__(self):
        for _ in range(120):        # SITL opens 5762 once a client is on 5760
            try:
                self.link = mavutil.mavlink_connection('tcp:127.0.0.1:5762',
                                                       source_system=250)
                break
            except OSError:
                time.sleep(1.0)
        else:
            raise SystemExit('no SITL on TCP 5762')
        self.lock = threading.Lock()
        self.sim = []           #: (t, height above ground, vd, vn, ve); height once grounded
        self.alt0 = None
        self.beats = []         #: (t, custom_mode, armed) on every change
        self.mode = None
        self.armed = None
        self.texts = []         #: (t, text)
        self.rc = []            #: (t, chan3_raw)
        self.servos = []        #: (t, servo1..4)
        self.params = []        #: (t, name, value) PARAM_VALUEs
        self.running = True
        self.last_request = -1e9
        threading.Thread(target=self._run, daemon=True).start()

    def request(self):
        """Ask for the streams this monitor records (again: a fresh link forgets them)."""
        with self.lock:
            for msg_id, rate in self.STREAMS.items():
                self.link.mav.command_long_send(1, 1, 511, 0, msg_id, 1e6 / rate,
                                                0, 0, 0, 0, 0)

    def command(self, command, *params):
        """Send a COMMAND_LONG to the vehicle."""
        params = list(params) + [0.0] * (7 - len(params))
        with self.lock:
            self.link.mav.command_long_send(1, 1, command, 0, *params)

    def _run(self):
        while self.running:
            now = time.monotonic()
            if now - self.last_request > 5.0:
                self.last_request = now
                self.request()
            msg = self.link.recv_match(blocking=True, timeout=0.05)
            if msg is None or msg.get_srcSystem() != 1:
                continue
            self._take(time.monotonic(), msg)

    def _take(self, t, msg):
        kind = msg.get_type()
        if kind == 'SIM_STATE':
            if self.alt0 is None:
                self.alt0 = msg.alt
            self.sim.append((t, msg.alt - self.alt0, msg.vd, msg.vn, msg.ve))
        elif kind == 'HEARTBEAT':
            mode, armed = msg.custom_mode, bool(msg.base_mode & ARMED)
            if (mode, armed) != (self.mode, self.armed):
                self.beats.append((t, mode, armed))
            self.mode, self.armed = mode, armed
        elif kind == 'STATUSTEXT':
            self.texts.append((t, msg.text))
        elif kind == 'RC_CHANNELS':
            self.rc.append((t, msg.chan3_raw))
        elif kind == 'SERVO_OUTPUT_RAW':
            self.servos.append((t, msg.servo1_raw, msg.servo2_raw, msg.servo3_raw,
                                msg.servo4_raw))
        elif kind == 'PARAM_VALUE':
            self.params.append((t, msg.param_id, msg.param_value))

    def height(self):
        """Return the newest (t, height, vd) of the truth, or None."""
        return self.sim[-1][:3] if self.sim else None

    def stop(self):
        """Stop recording."""
        self.running = False
        time.sleep(0.1)

    def record(self):
        """Return what was recorded, for the JSON."""
        return {'sim': self.sim, 'beats': self.beats, 'texts': self.texts, 'rc': self.rc,
                'servos': self.servos, 'params': self.params}


def check(out, params, pilot):
    steps = {'first': preflight(params, '--pilot', pilot)}
    monitor = Monitor()
    time.sleep(2.0)
    before = len(monitor.params)
    steps['plain'] = preflight(params, '--pilot', pilot)
    time.sleep(1.0)
    steps['plain_param_values_on_5762'] = len(monitor.params) - before
    before = len(monitor.params)
    steps['apply'] = preflight(params, '--pilot', pilot, '--apply', '--yes')
    time.sleep(1.0)
    steps['apply_param_values_on_5762'] = [p[1:] for p in monitor.params[before:]]
    steps['again'] = preflight(params, '--pilot', pilot)
    monitor.stop()
    return steps


def sysid(out, params):
    steps = {'check': preflight(params)}
    runner = subprocess.run(
        [sys.executable, '-m', 'pvtol_sim', '--backend', 'mavlink', '--mavlink-url', URL,
         '--arm', '--mavlink-params', params, '--flight-mode', 'stabilize', '--setpoint', '0',
         '1.5', '--duration', '5', '--csv', '', '--no-plot'],
        capture_output=True, text=True, timeout=300)
    steps['runner'] = {'status': runner.returncode, 'stderr': runner.stderr[-3000:]}
    return steps


def _held(monitor, since):
    """Whether the truth has held 1.5 m (within 0.15 m, |vd| < 0.25) for 3 s."""
    recent = [s for s in monitor.sim if s[0] >= time.monotonic() - 3.0]
    return (time.monotonic() - since > 3.0 and len(recent) > 60
            and all(abs(s[1] - 1.5) < 0.15 and abs(s[2]) < 0.25 for s in recent))


def kill(out, params, mode):
    radio = Radio()
    log = open('runner.log', 'w')
    runner = subprocess.Popen(
        [sys.executable, '-m', 'pvtol_sim', '--backend', 'mavlink', '--mavlink-url', URL,
         '--arm', '--mavlink-params', params, '--flight-mode', mode, '--setpoint', '0', '1.5',
         '--duration', '400', '--csv', '', '--no-plot'], stdout=log, stderr=log)
    monitor = Monitor()
    deadline = time.monotonic() + 240.0
    armed_at = None
    result = {'mode': mode}
    while time.monotonic() < deadline and runner.poll() is None:
        time.sleep(0.1)
        if monitor.armed and armed_at is None:
            armed_at = time.monotonic()
        if armed_at is not None and time.monotonic() - armed_at > 20.0 \
                and _held(monitor, armed_at):
            break
    if runner.poll() is not None or armed_at is None or not _held(monitor, armed_at):
        runner.kill()
        monitor.stop()
        result.update(error='no hover at 1.5 m to kill the bridge in',
                      runner_status=runner.poll(), **monitor.record())
        return result
    result['mode_before'] = monitor.mode
    t_kill = time.monotonic()
    runner.kill()                       # SIGKILL: the bridge's process, nothing else
    runner.wait()
    result['kill'] = t_kill
    result['height_at_kill'] = monitor.height()[1]
    end = t_kill + 40.0
    grounded = None
    while time.monotonic() < end:
        time.sleep(0.1)
        if monitor.armed is False and grounded is None:
            grounded = time.monotonic()
        if grounded is not None and time.monotonic() - grounded > 1.0:
            break
    monitor.stop()
    radio.running = False
    result.update(monitor.record())
    return result


def hold(out, params):
    from pvtol_bridge.flight import Clock, Flight
    from pvtol_bridge.params import NODE_NAME
    from pvtol_control.nodes.configfiles import find_config
    from pvtol_control.nodes.paramspec import load_params_file
    from pvtol_sim.mavlink_runner import make_bridge
    values = load_params_file(find_config(params), NODE_NAME)
    values['url'] = URL
    radio = Radio()
    bridge = make_bridge(values)
    flight = Flight(bridge, None, Clock(True), None,
                    lambda line: print(f'{time.monotonic():.2f}', line, file=sys.stderr))
    monitor = Monitor()
    result = {}
    ticks = []              #: (t, armed as the bridge saw it, state, kind, values[:4])

    def tick():
        now = flight.clock.now()
        flight.exchange(now)
        sent = bridge.tick(now)
        ticks.append((time.monotonic(), bridge.armed, str(bridge.state), sent.kind,
                      list(sent.values[:4])))
        time.sleep(max(0.0, 1.0 / bridge.config.rate_hz - (flight.clock.now() - now)))

    try:
        flight.connect(150.0, 'STABILIZE')
        flight.arm(90.0)
        result['armed'] = time.monotonic()
        radio.sticks[2] = 1200          # the radio's throttle up: the bridge holds 1000-ish
        end = time.monotonic() + 40.0
        released = None
        while time.monotonic() < end:
            tick()
            if not bridge.armed and released is None and ticks[-1][2] == 'idle':
                released = time.monotonic()
            if released is not None and time.monotonic() - released > 2.0:
                break
        result['released'] = released
        # the pilot's own flight: throttle down, arm from the ground station, throttle up
        radio.sticks[2] = 1000
        for _ in range(20):
            tick()
        result['gcs_arm'] = time.monotonic()
        deadline = time.monotonic() + 15.0
        while not monitor.armed and time.monotonic() < deadline:
            monitor.command(400, 1)
            for _ in range(20):
                tick()
        result['gcs_armed'] = time.monotonic() if monitor.armed else None
        for _ in range(40):
            tick()
        result['throttle_up'] = time.monotonic()
        radio.sticks[2] = 1300
        for _ in range(60):
            tick()
        radio.sticks[2] = 1000
        result['throttle_down'] = time.monotonic()
        for _ in range(20):
            tick()
        monitor.command(400, 0, 21196)
        for _ in range(20):
            tick()
    finally:
        bridge.shutdown(flight.clock.now())
        bridge.link.close()
        monitor.stop()
        radio.running = False
    result['ticks'] = ticks
    result.update(monitor.record())
    return result


def main(argv):
    role, out, *rest = argv
    result = {'check': check, 'sysid': sysid, 'kill': kill, 'hold': hold}[role](out, *rest)
    with open(out, 'w') as stream:
        json.dump(result, stream)
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
