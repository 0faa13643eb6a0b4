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
PX4's MANUAL_CONTROL (69): the adapter's sticks as a pilot's, in STABILIZED or ACRO.

x is the pitch stick in [-1000, 1000] (positive: nose down), y the roll (positive:
right), z the throttle in [0, 1000], r the yaw (0) [facts.md, PX4
mavlink_receiver.cpp].  With ``COM_RC_IN_MODE`` 1 (PX4 SITL's start-up) MANUAL_CONTROL
is the vehicle's RC: STABILIZED (or MANUAL) reads the pitch stick as a tilt (full stick
MPC_MAN_TILT_MAX), ACRO as a body rate.

Release: the stream stops.  PX4 then runs its own RC-loss rules (COM_RC_LOSS_T, then
NAV_RCL_ACT): there is no per-channel hand-back as with ArduPilot's override.
"""

from pvtol_bridge import rc_mapping
from pvtol_bridge.interface import StickPath
from pvtol_bridge.sender import mavlink, Sent


class ManualControl(StickPath):
    """MANUAL_CONTROL in the pilot's STABILIZED or ACRO (see the module docstring)."""

    kind = 'manual'

    def encode(self, sticks, reason):
        """Send the sticks as MANUAL_CONTROL x, y, z (y 0 without the out-of-plane hold)."""
        x, y, z = rc_mapping.to_manual_control(sticks)
        if not self.vehicle.config.cross.enabled:
            y = 0
        self.sender.send(mavlink.MAVLink_manual_control_message(
            self.sender.target[0], x, y, z, 0, 0))
        return Sent('manual', (x, y, z, 0), reason)

    def release(self, custom_mode):
        """Send nothing: stopping the stream is PX4's release."""
        return Sent('none', (), 'released (MANUAL_CONTROL stopped)')
