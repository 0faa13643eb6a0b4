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
The preflight check and the bridge killed in OFFBOARD, on PX4 SITL (SIH), in its namespace.

    python3 px4_preflight_steps.py MAVLINK.yaml OUT.json

run by test_px4_sitl_preflight.py beside PX4: the preflight command on PX4's GCS link
(``udpin:127.0.0.1:14550``) plainly, with ``--apply --yes`` and plainly again (each
``--json``); then the embedded runner flies OFFBOARD (attitude targets) to 1.5 m above
where it stood, and once SIH's truth (HIL_STATE_QUATERNION, on PX4's second link, UDP
14540) has held there for 3 s the runner's process is killed with SIGKILL.  The second
link records PX4's heartbeat (mode changes), its texts and the truth until PX4 has
disarmed (or 60 s).  Writes what it measured as JSON: times [s] on this script's
monotonic clock, each truth sample as (t, PX4's time_usec / 1e6 (0 on this PX4), height
above the first sample [m], descent speed [m/s]); PX4's clock from ATTITUDE's
time_boot_ms; COM_FAIL_ACT_T, COM_RC_LOSS_T and COM_OF_LOSS_T as read.
"""

import json
import math
import subprocess
import sys
import time

from pvtol_bridge.link import MavlinkLink

URL = 'udpin:127.0.0.1:14550'


def preflight(params, *extra):
    """Run the preflight command (--json); return its exit status, seconds and JSON."""
    start = time.monotonic()
    done = subprocess.run([sys.executable, '-m', 'pvtol_bridge.preflight', '--url', URL,
                           '--mavlink-params', params, '--json', *extra],
                          capture_output=True, text=True, timeout=120)
    try:
        doc = json.loads(done.stdout)
    except ValueError:
        doc = None
    return {'status': done.returncode, 'seconds': time.monotonic() - start, 'json': doc,
            'stderr': done.stderr[-3000:]}


class Monitor:
    """PX4's second link: heartbeat changes, texts and SIH's truth, time-stamped here."""

    def __init__(self):
        self.link = MavlinkLink('udpin:127.0.0.1:14540', 250, 191)
        self.truth = []
        self.alt0 = None
        self.modes = []         #: (t, custom_mode, armed) at each change
        self.texts = []
        self.mode = self.armed = None
        self.boot = []          #: (t, PX4's time_boot_ms / 1000) of ATTITUDE: PX4's clock
        self.params = {}        #: name -> value of PARAM_VALUEs seen
        self._asked = -math.inf

    def poll(self):
        now = time.monotonic()
        if now - self._asked > 2.0:
            self._asked = now
            mav = self.link.mav
            self.link.send(mav.heartbeat_encode(6, 8, 0, 0, 0))
            for msg_id in (115, 0, 30):     # HIL_STATE_QUATERNION, HEARTBEAT, ATTITUDE
                self.link.send(mav.command_long_encode(1, 1, 511, 0, msg_id, 20000,
                                                       0, 0, 0, 0, 0))
            for name in (b'COM_FAIL_ACT_T', b'COM_RC_LOSS_T', b'COM_OF_LOSS_T'):
                if name.decode() not in self.params:     # floats: no bytewise integers
                    self.link.send(mav.param_request_read_encode(1, 1, name, -1))
        for msg, _ in self.link.receive():
            if msg.get_srcSystem() != 1:
                continue
            kind = msg.get_type()
            if kind == 'HEARTBEAT' and msg.autopilot == 12:
                state = (msg.custom_mode, bool(msg.base_mode & 128))
                if state != (self.mode, self.armed):
                    self.modes.append((now, *state))
                self.mode, self.armed = state
            elif kind == 'ATTITUDE':
                self.boot.append((now, msg.time_boot_ms / 1000.0))
            elif kind == 'PARAM_VALUE':
                name = msg.param_id
                name = name.decode() if isinstance(name, bytes) else name
                self.params[name.rstrip('\x00')] = msg.param_value
            elif kind == 'STATUSTEXT':
                self.texts.append((now, msg.text))
            elif kind == 'HIL_STATE_QUATERNION':
                alt = msg.alt / 1000.0
                if self.alt0 is None:
                    self.alt0 = alt
                self.truth.append((now, msg.time_usec / 1e6, alt - self.alt0, msg.vz / 100.0))

    def run(self, seconds, until=None):
        end = time.monotonic() + seconds
        while time.monotonic() < end and not (until and until()):
            self.poll()
            time.sleep(0.005)


def _held(monitor, since):
    """Whether the truth has held 1.5 m above the start (within 0.3 m, slowly) for 3 s."""
    now = time.monotonic()
    recent = [s for s in monitor.truth if s[0] >= now - 3.0]
    return (now - since > 25.0 and len(recent) > 30
            and all(abs(s[2] - 1.5) < 0.3 and abs(s[3]) < 0.3 for s in recent))


def main(params, out_path):
    result = {'first': preflight(params), 'apply': preflight(params, '--apply', '--yes')}
    result['again'] = preflight(params)
    monitor = Monitor()
    log = open('runner.log', 'w')
    runner = subprocess.Popen(
        [sys.executable, '-m', 'pvtol_sim', '--backend', 'mavlink', '--mavlink-url', URL,
         '--arm', '--mavlink-params', params, '--flight-mode', 'stabilize', '--from-rest',
         '--setpoint', '0', '1.5', '--duration', '400', '--csv', '', '--no-plot'],
        stdout=log, stderr=log)
    armed = None
    deadline = time.monotonic() + 200.0
    while time.monotonic() < deadline and runner.poll() is None:
        monitor.run(0.1)
        if armed is None and monitor.armed:
            armed = time.monotonic()
        if armed is not None and _held(monitor, armed):
            break
    if runner.poll() is not None or armed is None or not _held(monitor, armed):
        runner.kill()
        result['error'] = f'no hover at 1.5 m to kill the bridge in ({runner.poll()})'
    else:
        result['mode_before'] = monitor.mode
        result['kill'] = time.monotonic()
        runner.kill()                       # SIGKILL: the bridge's process
        runner.wait()
        disarmed = None
        end = time.monotonic() + 60.0
        while time.monotonic() < end:
            monitor.run(0.1)
            if disarmed is None and monitor.armed is False:
                disarmed = time.monotonic()
            if disarmed is not None and time.monotonic() - disarmed > 1.0:
                break
    result.update(truth=monitor.truth, modes=monitor.modes, texts=monitor.texts,
                  boot=monitor.boot, params=monitor.params)
    monitor.link.close()
    with open(out_path, 'w') as stream:
        json.dump(result, stream)
    return 0


if __name__ == '__main__':
    sys.exit(main(*sys.argv[1:3]))
