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
The shape every command path has: one module per way of talking to the autopilot.

A command path turns the vehicle adapter's output into MAVLink and knows its
autopilot's rules for it; the state machine (``core``) decides *when* it drives,
holds, lands or releases, and never *how*.  Each path answers the same questions:

- ``refusal``: what enable needs beyond the state machine's own checks ('' if met);
- ``start``: begin driving (the mapping and the mode it drives in), or ValueError with
  the reason, having changed nothing;
- ``ask_mode``: while the heartbeat does not show the mode it drives in yet, ask for
  it, or give the reason to stop trying;
- ``drive``: what one driving tick sends for (u1, u2), told whether the heartbeat has
  shown the mode it drives in (``mode_shown``);
- ``throttle_min``: the sticks at rest with the throttle at minimum (arming, holding
  on the ground; stick paths only);
- ``hold_level``: level at the hover estimate while LAND is asked;
- ``begin_release`` / ``release``: hand the vehicle back.

The paths: ``rc_override`` (ArduPilot RC_CHANNELS_OVERRIDE), ``manual_control`` (PX4
MANUAL_CONTROL), ``attitude_target`` (SET_ATTITUDE_TARGET in ArduCopter's
GUIDED_NOGPS or PX4's OFFBOARD).  The two stick paths share ``StickPath``: the same
sticks, encoded differently.
"""

from pvtol_bridge import modes, rc_mapping
from pvtol_bridge.attitude import ANGLE, RATE


class CommandPath:
    """One way of talking to the autopilot (see the module docstring)."""

    kind = ''           #: what ``Sent.kind`` a driving tick has
    streams = ()        #: more streams it needs: (message id, name, rate [Hz]), ...
    observes = ()       #: the message types it reads (``observe``)

    def __init__(self, profile, sender, vehicle, rate_hz):
        self.profile = profile
        self.sender = sender
        self.vehicle = vehicle          #: the adapter.VehicleAdapter
        self.dt = 1.0 / rate_hz
        self.drive_mode = None          #: the custom mode it drives in, once started

    def refusal(self, custom_mode, read):
        """Return why enable is refused in ``custom_mode`` ('' if it is not)."""
        raise NotImplementedError

    def start(self, now, custom_mode, read):
        """Begin driving; return the mapping (angle, rate, direct) or raise ValueError."""
        raise NotImplementedError

    def enabled(self, custom_mode, hover):
        """Return the enable message; ``hover`` says how the hover estimate starts."""
        raise NotImplementedError

    def observe(self, msg, now):
        """Read one message of a type in ``observes`` (the autopilot's own view)."""

    def ask_mode(self, now, waited, statustext):
        """Ask for ``drive_mode`` (not shown yet, ``waited`` s after enable); '' or why not."""
        return ''

    def drive(self, now, u1, u2, reason, mode_shown=True):
        """Send what one driving tick sends for u1, u2; return the Sent with ``reason``."""
        raise NotImplementedError

    def throttle_min(self, now, reason):
        """Send the sticks at rest with the throttle at minimum; return the Sent."""
        raise NotImplementedError

    def hold_level(self, now):
        """Send level at the hover estimate (while LAND is asked); return the Sent."""
        raise NotImplementedError

    def hand_back(self):
        """Hand what this path drives back at once (another path takes over)."""

    def begin_release(self, mode_back):
        """Release from now on (a failsafe); ``mode_back``: the mode to hand back in, or None."""

    def release(self, custom_mode):
        """Send what hands the vehicle back this tick; return the Sent."""
        raise NotImplementedError

    def status(self):
        """Return this path's state for /diagnostics."""
        return {}


class StickPath(CommandPath):
    """The sticks of a pilot, encoded by ``encode``: RC override or MANUAL_CONTROL."""

    def __init__(self, profile, sender, vehicle, rate_hz):
        super().__init__(profile, sender, vehicle, rate_hz)
        self._curve = None      #: the throttle curve chosen at ``start``

    @property
    def curve(self):
        """Return the throttle curve in force (before ``start``: the mapping's)."""
        return self._curve or self.vehicle.config.mapping

    def encode(self, now, sticks, reason):
        """Send ``sticks`` at ``now``; return the Sent."""
        raise NotImplementedError

    def curve_for(self, meaning, read):
        """Return the throttle curve the autopilot uses where the stick means ``meaning``."""
        return self.vehicle.config.mapping

    def refusal(self, custom_mode, read):
        """Enable needs a mode whose stick meaning is known, and a mapping that fits it."""
        meaning = modes.stick_meaning(self.profile, custom_mode)
        name = modes.mode_name(self.profile, custom_mode)
        if meaning is None:
            return (f'flight mode {name}: the bridge knows what the sticks mean only in '
                    'STABILIZE (angle) and ACRO (rate)')
        wanted = self.vehicle.config.pitch_mapping
        if wanted in (ANGLE, RATE) and wanted != meaning:
            return (f'pitch_mapping {wanted} does not fit {name}, where the stick is '
                    f'{"a lean angle" if meaning == ANGLE else "a body rate"}')
        return ''

    def start(self, now, custom_mode, read):
        """Drive in the pilot's mode, with its stick meaning and throttle curve."""
        meaning = modes.stick_meaning(self.profile, custom_mode)
        wanted = self.vehicle.config.pitch_mapping
        self._curve = self.curve_for(meaning, read)
        self.drive_mode = custom_mode
        return meaning if wanted == 'auto' else wanted

    def enabled(self, custom_mode, hover):
        """Return 'enabled: <mapping> mapping in <mode>, hover ...'."""
        return (f'enabled: {self.vehicle.mapping} mapping in '
                f'{modes.mode_name(self.profile, custom_mode)}, {hover}')

    def boost(self):
        """Whether the autopilot divides the throttle by cos(tilt) (angle boost)."""
        return self.vehicle.config.angle_boost and self.vehicle.mapping == ANGLE

    def drive(self, now, u1, u2, reason, mode_shown=True):
        """Send the sticks of the adapter for u1, u2 (in the pilot's mode: always shown)."""
        sticks = self.vehicle.sticks(now, self.dt, u1, u2, self.curve, self.boost())
        return self.encode(now, sticks, reason)

    def throttle_min(self, now, reason):
        """Send throttle at minimum, pitch and roll centred."""
        return self.encode(now, rc_mapping.Sticks(0.0, 0.0, 0.0), reason)

    def hold_level(self, now):
        """Send the hover estimate's throttle, pitch and roll centred."""
        throttle = rc_mapping.throttle_for_output(self.curve, self.vehicle.hover_output(now))
        return self.encode(now, rc_mapping.Sticks(throttle, 0.0, 0.0),
                           'landing: LAND requested, hover held')
