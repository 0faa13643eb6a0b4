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
The bridge's test doubles, shared by its unit tests: a fake link and message builders.

Messages are packed and parsed back, so their headers are real; time is an argument.
"""

import os

from pvtol_bridge.core import Bridge, configs_from_params

os.environ.setdefault('MAVLINK20', '1')

from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402, I100

G = 9.80665


class FakeLink:
    """Records what the bridge sends; delivers what the test queues."""

    def __init__(self):
        self.sent = []
        self.inbox = []
        self.pinned = None

    def send(self, message):
        self.sent.append(message)

    def receive(self):
        out, self.inbox = self.inbox, []
        return out

    def pin(self, address):
        self.pinned = address

    def of(self, kind):
        return [m for m in self.sent if m.get_type() == kind]


def wire(message, system=1, component=1):
    """Pack ``message`` as sent by ``system`` and parse it back (so the header is real)."""
    tx = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    rx = mavlink.MAVLink(None)
    return rx.parse_buffer(message.pack(tx))[0]


def heartbeat(armed=False, mode=0, system=1):
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (128 if armed else 0)
    return wire(mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, base, mode, 4, 3),
        system)


def attitude(pitch=0.0, rate=0.0, yaw=0.0, roll=0.0, system=1, boot_ms=0):
    return wire(mavlink.MAVLink_attitude_message(boot_ms, roll, pitch, yaw, 0.0, rate, 0.0),
                system)


def position(n, e, d, vn=0.0, ve=0.0, vd=0.0, system=1, boot_ms=0):
    return wire(mavlink.MAVLink_local_position_ned_message(boot_ms, n, e, d, vn, ve, vd),
                system)


def param_value(name, value, system=1):
    return wire(mavlink.MAVLink_param_value_message(name.encode(), value, 9, 30, 0), system)


def make(**kw):
    """Return a bridge built from parameters (the autopilot's not read unless asked)."""
    kw.setdefault('autopilot_params', 'configured')
    config, adapter, values = configs_from_params(kw)
    link = FakeLink()
    return Bridge(config, adapter, link, values), link


def telemetry(t, pitch=0.0, yaw=0.0, down=0.0, vd=0.0, armed=None, mode=0, stamped=False):
    """
    Queue ATTITUDE and LOCAL_POSITION_NED (and a heartbeat) as received at ``t``.

    ``stamped``: their time_boot_ms is ``t`` (the autopilot's clock runs with ours);
    otherwise 0, as many of the older tests have it.
    """
    boot = int(round(t * 1000.0)) if stamped else 0
    inbox = [(attitude(pitch, yaw=yaw, boot_ms=boot), None),
             (position(0.0, 0.0, down, vd=vd, boot_ms=boot), None)]
    if armed is not None:
        inbox.insert(0, (heartbeat(armed=armed, mode=mode), None))
    return inbox


def flying(mode=0, **kw):
    """Return a bridge that has locked, armed (on the ground) and enabled at t = 1.0."""
    bridge, link = make(**kw)
    link.inbox = [(heartbeat(mode=mode), ('127.0.0.1', 5760))] + telemetry(0.0)
    bridge.poll(0.0)
    assert bridge.request_arm(True, 0.0)[0]
    for i in range(6):
        bridge.tick(0.05 * i)
    link.inbox = telemetry(0.3, armed=True, mode=mode)
    bridge.poll(0.3)
    bridge.tick(0.3)
    assert bridge.state == 'holding'
    for i in range(7, 21):                  # the bridge runs at 20 Hz up to the enable
        link.inbox = telemetry(0.05 * i)
        bridge.poll(0.05 * i)
        bridge.tick(0.05 * i)
    bridge.set_command(1.0, G, 0.0)
    ok, why = bridge.request_enable(True, 1.0)
    assert ok, why
    link.sent.clear()
    return bridge, link


def run(bridge, link, t0, t1, command=None):
    """Run the bridge at 20 Hz from ``t0`` to ``t1`` with fresh telemetry; return the last."""
    sent, t = None, t0
    while t <= t1 + 1e-9:
        link.inbox = telemetry(t)
        bridge.poll(t)
        if command is not None:
            bridge.set_command(t, *command)
        sent = bridge.tick(t)
        t += 0.05
    return sent


def values_of(frame):
    return [getattr(frame, f'chan{i}_raw') for i in range(1, 19)]
