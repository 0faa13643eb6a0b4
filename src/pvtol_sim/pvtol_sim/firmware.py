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
The shape of a simulated firmware: what the MAVLink vehicle asks of ``ardupilot`` and ``px4``.

``mavlink_vehicle`` owns the link: it decodes each message addressed to the vehicle and
hands it to the firmware (``ardupilot.ArduPilotFirmware`` or ``px4.Px4Firmware``, after
the ``autopilot`` parameter), which does what that autopilot does with it; each loop the
firmware turns its inputs into the motors' thrust and torques for the airframe
(``airframe.Body``).  Both have this shape, so that one can be rewritten from its
firmware's source without touching the other:

- a mode switch: ``NAMES`` (the modes it flies, keyed by the flight controller's mode
  numbers), ``heartbeat`` (autopilot type and custom mode), ``mode_command``
  (MAV_CMD_DO_SET_MODE), ``land_command`` (MAV_CMD_NAV_LAND); ``set_mode`` switches and
  announces it;
- a command frame: ``attitude_target`` (SET_ATTITUDE_TARGET), ``rc_override``
  (RC_CHANNELS_OVERRIDE), ``manual_control`` (MANUAL_CONTROL);
- arming: ``arm_command`` (MAV_CMD_COMPONENT_ARM_DISARM), the firmware's checks in
  ``prearm_refusal``;
- failsafes, and what the throttle and attitude inputs become: ``inputs``, each loop;
- parameters: ``param_values``, by the firmware's names (PARAM_VALUE), and ``set_param``
  (PARAM_SET: the new value, or None for no answer);
- the GCS: ``gcs_heartbeat`` (a HEARTBEAT from a system; ArduPilot's GCS failsafe);
- the loop: ``step`` (the land detector, ``inputs``, the flight controller);
- its RC input ``rc``: ``pwm(channel, now)``, and the overrides it took, counted and
  logged (``accepted``, ``rejected``, ``log``); ``ardupilot.RcInput`` for both today.

The flight controller (``copter``) is ``ardupilot.ArduCopter`` for both flavours today:
its attitude loops, throttle curve and guided rules, its modes numbered as ArduCopter's
(``vehicle.mode``).  What this class does itself, both flavours do today: the disarm
rule (refused in the air unless forced), the mode change's announcement, the guided
attitude target, the climb-rate controller of LAND and guided, and a non-finite output
stopping the motors.  The messages a firmware sends go through ``host`` (the vehicle):
``host.statustext(text, severity)``, ``host.log_event(now, kind, detail)``, ``host.now``.
"""

import math

from pvtol_control.core import frames
from pymavlink.dialects.v20 import ardupilotmega as mavlink

ACCEPTED, DENIED = mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_DENIED
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED
INFO, WARNING = mavlink.MAV_SEVERITY_INFO, mavlink.MAV_SEVERITY_WARNING


class Firmware:
    """A simulated autopilot's rules around its flight controller (see the module doc)."""

    #: The modes it flies: flight controller mode number -> the firmware's name.
    NAMES = {}
    #: A downward range sensor's DISTANCE_SENSOR (min, max) [m], or None (none)
    RANGE_SENSOR = None

    def __init__(self, copter, config, body, host):
        self.copter = copter
        self.config = config
        self.body = body
        self.host = host
        self.failsafe = ''          #: the failsafe in force ('' none), by the firmware's name

    # ------------------------------------------------------------ mode switch

    def heartbeat(self):
        """Return (MAV_AUTOPILOT_*, custom_mode) of the HEARTBEAT."""
        raise NotImplementedError

    def mode_command(self, msg, now):
        """Handle MAV_CMD_DO_SET_MODE; return the MAV_RESULT."""
        raise NotImplementedError

    def land_command(self, now):
        """Handle MAV_CMD_NAV_LAND; return the MAV_RESULT."""
        raise NotImplementedError

    def set_mode(self, mode, why):
        """Switch the flight controller to ``mode`` and announce it; False if not flown."""
        if mode not in self.NAMES:
            return False
        if mode != self.copter.mode:
            self.copter.set_mode(mode, self.body.ahrs_attitude())
            name = self.NAMES[mode]
            self.host.statustext(f'Mode {name} ({why})')
            self.host.log_event(self.host.now, 'mode', f'{name} ({why})')
        return True

    # ---------------------------------------------------------- command frames

    def attitude_target(self, msg, now):
        """Handle SET_ATTITUDE_TARGET: the flight controller's guided rules take it."""
        self.copter.set_attitude_target(
            msg.type_mask, tuple(msg.q),
            (msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate), msg.thrust)

    def rc_override(self, msg, now):
        """Handle RC_CHANNELS_OVERRIDE."""
        raise NotImplementedError

    def manual_control(self, msg, now):
        """Handle MANUAL_CONTROL."""
        raise NotImplementedError

    # ----------------------------------------------------------------- arming

    def prearm_refusal(self, now):
        """Return why arming is refused now (the STATUSTEXT), or None to arm."""
        raise NotImplementedError

    def arm_command(self, arm, force, now):
        """Handle MAV_CMD_COMPONENT_ARM_DISARM; ``force``: param2 was 21196."""
        copter = self.copter
        if not arm:
            if not copter.armed:
                return ACCEPTED
            if not (force or self.body.on_ground()):
                self.host.statustext('Disarm: vehicle is flying', WARNING)
                return DENIED
            copter.armed = False
            self.host.statustext('Disarming motors')
            return ACCEPTED
        if copter.armed:
            return ACCEPTED
        refusal = self.prearm_refusal(now)
        if refusal is not None:
            self.host.statustext(refusal, WARNING)
            return DENIED
        copter.armed = True
        self.clear_failsafes()
        self.host.statustext('Arming motors')
        return ACCEPTED

    def clear_failsafes(self):
        """Forget the failsafes (on arming)."""
        self.failsafe = ''

    # ------------------------------------------------------ inputs, failsafes

    def inputs(self, now):
        """Act on the failsafes due; return the (roll, pitch, throttle) PWM in force or None."""
        raise NotImplementedError

    def land_detector(self, now):
        """Disarm once landed where the firmware does."""
        raise NotImplementedError

    def landed(self):
        """Return whether the firmware reports being on the ground (EXTENDED_SYS_STATE)."""
        copter = self.copter
        return self.body.on_ground() and (not copter.armed or copter.output
                                          < 0.5 * copter.airframe.hover_throttle)

    # ------------------------------------------------------------- parameters

    def param_values(self):
        """Return the parameters it answers PARAM_REQUEST_READ for, by firmware name."""
        raise NotImplementedError

    def set_param(self, name, msg):
        """Handle PARAM_SET of ``name``; return the value now in force, or None (no answer)."""
        return None

    def indoors(self):
        """Take the settings of flying without a GPS on a tracker (docs/indoors.md)."""

    def vision_settings(self):
        """Return (external nav on, its lag [s]) as the parameters in force say."""
        return False, 0.0

    def gcs_heartbeat(self, system, now):
        """Take note of a HEARTBEAT from a ground station of ``system`` (nothing by default)."""

    def position_hold(self):
        """Return the (roll, pitch) [rad] a position-holding mode asks now, or None."""
        return None

    # ------------------------------------------------------------------- loop

    def step(self, now, dt):
        """Run one loop of ``dt`` s; return (thrust / weight, pitch accel, roll accel), FRD."""
        copter, body = self.copter, self.body
        vz = body.climb_rate()
        rates = body.rates()
        self.land_detector(now)
        hover = copter.airframe.hover_throttle

        def climb_throttle(climb):     # the climb-rate controller (LAND, guided)
            return hover * (1.0 + 2.0 * (climb - vz) / frames.GRAVITY)
        rc = self.inputs(now)
        thrust, pitch_acc, roll_acc = copter.update(dt, rc, body.ahrs_attitude(), rates,
                                                    climb_throttle, self.position_hold())
        if not (math.isfinite(thrust) and math.isfinite(pitch_acc) and math.isfinite(roll_acc)):
            return 0.0, 0.0, 0.0
        return thrust, pitch_acc, roll_acc
