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
What the bridge sends the autopilot, in one place, and the record of what a tick sent.

Every command path and the state machine send through one ``Sender``: it knows the
link, the vehicle the bridge locked on (``target``: system, component) and the
autopilot's dialect of the few commands they share (DO_SET_MODE, LAND, arming, the
stream requests).  Pure: it calls ``link.send`` and reads no clock.
"""

import os
from typing import NamedTuple

from pvtol_bridge import modes

os.environ.setdefault('MAVLINK20', '1')

from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402, I100


class Sent(NamedTuple):
    """What a tick sent: kind (override, release, manual, target, mode, none), values."""

    kind: str
    values: tuple
    reason: str


NOTHING = Sent('none', (), 'no vehicle')


class Sender:
    """The link to the locked vehicle and the autopilot's dialect of the shared commands."""

    def __init__(self, link, profile):
        self.link = link
        self.profile = profile
        self.target = None      #: (system, component) of the vehicle, once locked

    def send(self, message):
        """Send one MAVLink message."""
        self.link.send(message)

    def command_long(self, command, *params):
        """Send COMMAND_LONG ``command`` with up to seven params (the rest 0) to the vehicle."""
        p = list(params) + [0.0] * (7 - len(params))
        self.send(mavlink.MAVLink_command_long_message(
            self.target[0], self.target[1], command, 0, *p))

    def set_mode(self, custom_mode):
        """Ask for the flight mode of a heartbeat's ``custom_mode`` (DO_SET_MODE)."""
        self.command_long(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                          *modes.set_mode_params(self.profile, custom_mode))

    def land(self):
        """Ask the vehicle to land: PX4 NAV_LAND (AUTO.LAND), ArduCopter the LAND mode."""
        if self.target is None:
            return
        if self.profile == 'px4':
            self.command_long(mavlink.MAV_CMD_NAV_LAND)
        else:
            self.set_mode(modes.COPTER_LAND)
