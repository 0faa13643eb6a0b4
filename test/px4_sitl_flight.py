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
The failsafes on PX4 SITL (run by test_px4_sitl.py, inside the namespace beside PX4).

    python3 px4_sitl_flight.py land|pilot MAVLINK.yaml OUT.json

flies the bridge core with the paper's controller (``pvtol_bridge.flight``) from the
ground to 1.5 m above it in STABILIZED, hovers 15 s, then

- ``land``: stops the commands (the controller is killed) and follows PX4 until it has
  landed and disarmed;
- ``pilot``: a second MAVLink link (PX4's other port, 14540: the pilot's ground
  station) asks for POSCTL, and the bridge is watched for what it sends after.

A monitor on that second link follows PX4's HEARTBEAT (1 Hz: PX4 did not take the
20 Hz asked for) and its texts: PX4 says "Landing at current position" as its commander
switches to AUTO.LAND, so that text's arrival is the moment of the switch (to a few
milliseconds on one machine), the heartbeat's confirming it within a second.
It writes what it measured as JSON and says on stderr what it waits for.
"""

import json
import math
import sys

from pvtol_bridge import modes
from pvtol_bridge.flight import Clock, Flight
from pvtol_bridge.link import MavlinkLink
from pvtol_control.core.controller import Controller
from pvtol_control.nodes.configfiles import find_config
from pvtol_control.nodes.paramspec import load_params_file
from pvtol_sim.mavlink_runner import make_bridge
from pvtol_sim.runner import Scenario

MONITOR_URL = 'udpin:127.0.0.1:14540'


def say(text):
    print(f'[px4_sitl_flight] {text}', file=sys.stderr, flush=True)


class Monitor:
    """PX4's second link: its heartbeat at 20 Hz and its texts, time-stamped here."""

    def __init__(self):
        self.link = MavlinkLink(MONITOR_URL, 250, 191)
        self.modes = []             #: (time, custom_mode) at each change
        self.texts = []             #: (time, text)
        self.armed = None
        self._asked = -math.inf

    def poll(self, now):
        if now - self._asked > 2.0:
            self._asked = now
            mav = self.link.mav
            self.link.send(mav.heartbeat_encode(6, 8, 0, 0, 0))
            self.link.send(mav.command_long_encode(1, 1, 511, 0, 0, 50000, 0, 0, 0, 0, 0))
        for msg, _ in self.link.receive():
            kind = msg.get_type()
            if kind == 'HEARTBEAT' and msg.get_srcSystem() == 1 and msg.autopilot == 12:
                self.armed = bool(msg.base_mode & 128)
                if not self.modes or self.modes[-1][1] != msg.custom_mode:
                    self.modes.append((now, msg.custom_mode))
            elif kind == 'STATUSTEXT':
                self.texts.append((now, msg.text))

    def first(self, custom_mode, after):
        return next((t for t, m in self.modes if m == custom_mode and t >= after), None)


def main(what, params, out_path):
    values = load_params_file(params, 'pvtol_bridge')
    values['url'] = 'udpin:127.0.0.1:14550'
    bridge = make_bridge(values)
    asked_modes = []
    set_mode = bridge.sender.set_mode

    def counting(custom_mode):
        asked_modes.append((clock.now(), custom_mode))
        set_mode(custom_mode)
    bridge.sender.set_mode = counting
    sc = Scenario.from_file(find_config('paper.yaml'))
    clock = Clock(True)
    monitor = Monitor()
    flight = Flight(bridge, Controller(sc.controller, (0.0, 1.5)), clock,
                    lambda now: monitor.poll(now), lambda line: say(line))
    result = {'what': what}
    try:
        flight.connect(120.0, 'stabilize')
        flight.arm(60.0)
        rest = (flight.pose.x, flight.pose.z)
        flight.controller.set_setpoint(rest[0], rest[1] + 1.5)
        t0 = clock.now()
        result['rest'] = rest

        next_tick = [clock.now()]

        def fly(until, command=True):
            """Read the links at 200 Hz; control and tick at 20 Hz (no command: killed)."""
            while clock.now() < until:
                clock.wait_until(clock.now() + 0.005)
                now = clock.now()
                flight.exchange(now)
                if now < next_tick[0]:
                    continue
                next_tick[0] = max(next_tick[0] + 0.05, now - 0.05)
                if command:
                    flight.control(now, now - t0)
                    if not flight.enabled:
                        flight.enable(now)
                if bridge.custom_mode == modes.PX4_POSCTL and 'seen' not in result:
                    result['seen'] = now            # the bridge's own heartbeat shows it
                sent = bridge.tick(now)
                result.setdefault('sent', []).append((now, sent.kind))
        say('taking off')
        fly(t0 + 40.0)
        result['z_before'] = flight.pose.z - rest[1]
        if not bridge.enabled:
            raise RuntimeError(f'the bridge stopped driving: {bridge.failsafe}')
        if what == 'land':
            last = bridge.command[0]
            say('commands stop')
            end = clock.now() + 60.0
            while clock.now() < end and monitor.armed is not False:
                fly(clock.now() + 0.5, command=False)
            land = monitor.first(modes.PX4_LAND, last)
            said = next((t for t, text in monitor.texts
                         if t >= last and text.startswith('Landing at current position')), None)
            result.update(failsafe=bridge.failsafe, land_after=None if said is None
                          else said - last, land_heartbeat_after=None if land is None
                          else land - last, disarmed=monitor.armed is False,
                          z_end=flight.pose.z - rest[1])
        else:
            say('the pilot asks for POSCTL on the second link')
            asked = clock.now()
            mav = monitor.link.mav
            monitor.link.send(mav.command_long_encode(1, 1, 176, 0, 1, 3, 0, 0, 0, 0, 0))
            fly(asked + 5.0, command=True)
            shown_px4 = monitor.first(modes.PX4_POSCTL, asked)
            stopped = next((t for t, kind in result['sent'] if t >= asked and kind == 'none'),
                           None)
            result.update(failsafe=bridge.failsafe, posctl_after=None if shown_px4 is None
                          else shown_px4 - asked, stopped_after=None if stopped is None
                          else stopped - asked, seen_after=result.pop('seen', asked) - asked,
                          modes_asked_after=[m for t, m in asked_modes if t >= asked])
        result['texts'] = [text for _, text in monitor.texts]
        result['modes'] = [(round(t - t0, 2), modes.mode_name('px4', m))
                           for t, m in monitor.modes]
    finally:
        bridge.shutdown(clock.now())
        bridge.link.close()
        monitor.link.close()
    result.pop('sent', None)
    with open(out_path, 'w') as stream:
        json.dump(result, stream)
    return 0


if __name__ == '__main__':
    sys.exit(main(*sys.argv[1:4]))
