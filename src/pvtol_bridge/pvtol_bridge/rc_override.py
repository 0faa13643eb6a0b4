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
ArduPilot's RC override: the adapter's sticks as RC_CHANNELS_OVERRIDE (70) PWM.

The bridge flies as a pilot would, in the pilot's STABILIZE (the pitch stick is a
lean angle) or ACRO (a body rate): the autopilot's own mode, never switched by the
bridge.  Each tick sends one frame with the throttle, pitch and (with the out-of-plane
hold) roll channels; every other channel is *ignore* (65535 on 1-8, 0 on the MAVLink 2
extensions 9-18), so the pilot's mode switch stays theirs.  PWM goes through
``rc_mapping`` (the autopilot's curve and dead zones, clamped to RCn_MIN..MAX), with
the rounding error of each channel carried to the next frame so the mean is exact.
In ACRO with ACRO_THR_MID set, that is the curve's mid stick
(``ModeAcro::throttle_hover``).

Release: 0 on 1-8 and 65534 on 9-18 hand each driven channel back to the RC receiver
(repeated for ``release_duration``); the firmware otherwise holds the last overrides
for RC_OVERRIDE_TIME (3 s) [facts.md].
"""

from pvtol_bridge import autopilot, rc_mapping
from pvtol_bridge.attitude import RATE
from pvtol_bridge.interface import StickPath
from pvtol_bridge.sender import mavlink, Sent

IGNORE = 65535            #: channels 1-8 (and 9-18): leave as is
RELEASE = 0               #: channels 1-8: back to the RC receiver
EXT_IGNORE = 0            #: channels 9-18: leave as is
EXT_RELEASE = 65534       #: channels 9-18: back to the RC receiver
N_CHANNELS = 18


def override_frame(driven):
    """Return the 18 RC_CHANNELS_OVERRIDE values for ``driven`` {channel: pwm}; others ignore."""
    values = [IGNORE] * 8 + [EXT_IGNORE] * 10
    for channel, pwm in driven.items():
        values[channel - 1] = pwm
    return tuple(values)


def release_frame(channels):
    """Return the 18 values that hand ``channels`` back to the RC receiver; others ignore."""
    return override_frame({c: (RELEASE if c <= 8 else EXT_RELEASE) for c in channels})


class RcOverride(StickPath):
    """RC_CHANNELS_OVERRIDE in the pilot's STABILIZE or ACRO (see the module docstring)."""

    kind = 'override'

    def __init__(self, profile, sender, vehicle, rate_hz):
        super().__init__(profile, sender, vehicle, rate_hz)
        self._residual = (0.0, 0.0, 0.0)   #: rounding errors carried to the next frame
        self._release_channels = ()

    def curve_for(self, meaning, read):
        """Return the curve: in ACRO, ACRO_THR_MID is its mid stick when set; ValueError if bad."""
        acro_mid = autopilot.acro_hover(read)
        m = self.vehicle.config.mapping
        if meaning == RATE and acro_mid is not None:
            return rc_mapping.RcMapping(m.throttle, m.pitch, m.roll, acro_mid, m.throttle_curve)
        return m

    def start(self, now, custom_mode, read):
        """Drive in the pilot's mode; the rounding errors start at 0."""
        mapping = super().start(now, custom_mode, read)
        self._residual = (0.0, 0.0, 0.0)
        return mapping

    def driven_channels(self):
        """Return the channels the bridge drives: throttle, pitch (and roll with the hold)."""
        m = self.vehicle.config.mapping
        return m.channels if self.vehicle.config.cross.enabled else m.channels[:2]

    def send(self, values):
        """Send one RC_CHANNELS_OVERRIDE of 18 ``values``."""
        system, component = self.sender.target
        self.sender.send(mavlink.MAVLink_rc_channels_override_message(system, component,
                                                                      *values))

    def encode(self, now, sticks, reason):
        """Send the sticks as PWM, each channel's rounding error carried to the next frame."""
        m = self.vehicle.config.mapping
        r_throttle, r_pitch, r_roll = self._residual
        throttle, r_throttle = rc_mapping.quantize(
            m.throttle, rc_mapping.throttle_pwm(m.throttle, sticks.throttle, exact=True),
            r_throttle)
        pitch, r_pitch = rc_mapping.quantize_centred(m.pitch, sticks.pitch, r_pitch)
        roll, r_roll = rc_mapping.quantize_centred(m.roll, sticks.roll, r_roll)
        self._residual = (r_throttle, r_pitch, r_roll)
        driven = {m.throttle.number: throttle, m.pitch.number: pitch}
        if self.vehicle.config.cross.enabled:
            driven[m.roll.number] = roll
        values = override_frame(driven)
        self.send(values)
        return Sent('override', values, reason)

    def begin_release(self, mode_back):
        """Remember which channels to hand back (the ones driven now)."""
        self._release_channels = self.driven_channels()

    def hand_back(self):
        """Release the driven channels at once (another path takes over)."""
        self.send(release_frame(self.driven_channels()))

    def release(self, custom_mode):
        """Send 0 / 65534 on the channels the bridge drove."""
        values = release_frame(self._release_channels or self.driven_channels())
        self.send(values)
        return Sent('release', values, 'released')
