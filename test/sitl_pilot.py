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
Beside ArduCopter SITL: the safety pilot's hands and a second ground station.

Run inside the SITL test's network namespace (test_sitl.py), next to the runner:

- ``gust AFTER NAME VALUE``: AFTER s after the vehicle arms, PARAM_SET NAME (a SITL
  SIM_WIND_* parameter) to VALUE over SITL's second MAVLink port (TCP 5762), as a gust;
- ``pilot HOLD``: the safety pilot's start.  Sticks on SITL's radio (UDP 5501, eight
  uint16 PWM at 50 Hz; channel 5 at 1800, STABILIZE on copter.parm's switch), the mode
  and arming over TCP 5762 as a ground station does for the pilot: ALT_HOLD, arm with
  the throttle down, climb at 1700 us to 1.5 m, mid stick, STABILIZE after 3 s (the
  runner then engages), HOLD s later the switch to LOITER (1700 us on channel 5).

Each line it prints starts with the seconds since it started.
"""

import argparse
import os
import socket
import struct
import sys
import time

os.environ.setdefault('MAVLINK20', '1')

from pymavlink import mavutil  # noqa: E402, I100


class Station:
    """A ground station on TCP 5762 that also holds the pilot's radio (UDP 5501)."""

    def __init__(self):
        self.start = time.monotonic()
        self.radio = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sticks = [1500, 1500, 1000, 1500, 1800, 1000, 1000, 1000]
        self.state = {'z': None, 'mode': None, 'armed': False}
        for _ in range(120):            # SITL opens 5762 once a client is on 5760
            try:
                self.link = mavutil.mavlink_connection('tcp:127.0.0.1:5762', source_system=250)
                break
            except OSError:
                time.sleep(1.0)
        else:
            raise SystemExit('no SITL on TCP 5762')

    def log(self, *what):
        print(f'{time.monotonic() - self.start:7.2f}', *what, flush=True)

    def pump(self, seconds):
        """Send the sticks at 50 Hz and read the vehicle for ``seconds``."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.radio.sendto(struct.pack('<8H', *self.sticks), ('127.0.0.1', 5501))
            while True:
                msg = self.link.recv_match(blocking=False)
                if msg is None:
                    break
                if msg.get_srcSystem() != 1:
                    continue
                kind = msg.get_type()
                if kind == 'HEARTBEAT':
                    self.state['mode'] = msg.custom_mode
                    self.state['armed'] = bool(msg.base_mode & 128)
                elif kind == 'LOCAL_POSITION_NED':
                    self.state['z'] = -msg.z
                elif kind == 'STATUSTEXT':
                    self.log('text', msg.text)
            time.sleep(0.02)

    def command(self, command, *params):
        params = list(params) + [0.0] * (7 - len(params))
        self.link.mav.command_long_send(1, 1, command, 0, *params)

    def wait_armed(self):
        while not self.state['armed']:
            self.pump(0.5)


def gust(station, after, name, value):
    station.wait_armed()
    station.log('armed')
    station.pump(after)
    station.link.mav.param_set_send(1, 1, name.encode(), value,
                                    mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
    station.log('set', name, value)
    station.pump(2.0)


def pilot(station, hold):
    s = station
    while s.state['z'] is None:
        s.command(511, 32, 1e5)          # LOCAL_POSITION_NED at 10 Hz on this link
        s.pump(1.0)
    while not s.state['armed']:
        s.command(176, 1, 2)             # ALT_HOLD
        s.pump(0.5)
        s.command(400, 1)                # arm, the throttle stick down
        s.pump(2.0)
    ground = s.state['z']
    s.log('armed in mode', s.state['mode'])
    s.sticks[2] = 1700
    while s.state['z'] - ground < 1.5:
        s.pump(0.1)
    s.sticks[2] = 1500
    s.pump(3.0)
    while s.state['mode'] != 0:
        s.command(176, 1, 0)             # STABILIZE: the pilot's switch, through the GCS
        s.pump(0.5)
    s.log(f'STABILIZE at {s.state["z"] - ground:.2f} m')
    s.pump(hold)
    s.sticks[4] = 1700                   # the switch to LOITER
    s.log('switch to LOITER')
    s.pump(1.0)
    s.log('mode 1 s later', s.state['mode'])
    s.pump(5.0)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    sub = parser.add_subparsers(dest='role', required=True)
    g = sub.add_parser('gust', help='PARAM_SET a SIM_WIND_* parameter after the arming')
    g.add_argument('after', type=float)
    g.add_argument('name')
    g.add_argument('value', type=float)
    p = sub.add_parser('pilot', help="the safety pilot's start, LOITER after HOLD s")
    p.add_argument('hold', type=float)
    args = parser.parse_args(argv)
    station = Station()
    if args.role == 'gust':
        gust(station, args.after, args.name, args.value)
    else:
        pilot(station, args.hold)
    return 0


if __name__ == '__main__':
    sys.exit(main())
