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
PX4's rules, as far as facts.md gives them, for the MAVLink vehicle (``autopilot: px4``).

Not written from PX4's source, and nothing of it has met real PX4 (its SITL cannot be
built here): the OFFBOARD rules of facts.md ([PX4 mavlink_receiver.cpp, commander
params]) around ArduCopter's flight controller.  This module is the place to rewrite
from PX4's source (src/modules/commander/, src/modules/mavlink/mavlink_receiver.cpp,
src/modules/mc_att_control/, mc_rate_control/, land_detector/), in the shape of
``firmware.Firmware``, without touching ``ardupilot``.  Today:

- modes (``MODES``, ``NAMES``): HEARTBEAT of autopilot PX4 with its custom mode,
  main mode << 16 | sub mode << 24 (px4_custom_mode.h): STABILIZED (7), ACRO (5),
  OFFBOARD (6) and AUTO.LAND (4, sub 6); MAV_CMD_DO_SET_MODE takes param2 as the main
  and param3 as the sub mode; MAV_CMD_NAV_LAND switches to AUTO.LAND;
- OFFBOARD is entered only while setpoints arrive (SET_ATTITUDE_TARGET, one within
  COM_OF_LOSS_T), and left for AUTO.LAND when they stop for COM_OF_LOSS_T (the
  offboard-loss failsafe; COM_OBL_RC_ACT is not modelled);
- OFFBOARD is flown as ArduCopter's GUIDED_NOGPS: the attitude target's thrust is the
  normalized thrust (GUID_OPTIONS 8), without angle boost, and the offboard-loss rule
  stands in for GUID_TIMEOUT (set past COM_OF_LOSS_T);
- arming by command without stick checks (only AUTO.LAND does not arm); no RC at all,
  so no RC loss to act on; MANUAL_CONTROL, PX4's route for the sticks, is ignored;
  RC_CHANNELS_OVERRIDE is taken, counted and held as ArduPilot's ``ardupilot.RcInput``
  takes it, and never flown (facts.md: PX4 takes it only as a whole input_rc frame
  competing with a real receiver);
- borrowed from ArduCopter until rewritten: the flight controller
  (``ardupilot.ArduCopter``: attitude loops, throttle curve, motors), its parameters
  under ArduPilot's names (MPC_THR_HOVER is mot_thst_hover, MPC_MAN_TILT_MAX
  angle_max_deg), the land detector (``ardupilot.LandDetector``; PX4's disarms after
  COM_DISARM_LAND) and ``firmware.Firmware``'s disarm rule;
- PARAM_VALUE: MPC_THR_HOVER, MPC_MAN_TILT_MAX and COM_OF_LOSS_T.
"""

import dataclasses
import math

from pvtol_sim import ardupilot
from pvtol_sim.ardupilot import ACRO, GUIDED_NOGPS, LAND, STABILIZE
from pvtol_sim.firmware import ACCEPTED, DENIED, Firmware, UNSUPPORTED
from pymavlink.dialects.v20 import ardupilotmega as mavlink

#: The heartbeat's custom_mode (main << 16 | sub << 24) of each mode the flight
#: controller flies; OFFBOARD is flown as its GUIDED_NOGPS (attitude targets).
MODES = {STABILIZE: 7 << 16, ACRO: 5 << 16, LAND: (4 << 16) | (6 << 24),
         GUIDED_NOGPS: 6 << 16}
NAMES = {STABILIZE: 'STABILIZED', ACRO: 'ACRO', LAND: 'AUTO.LAND', GUIDED_NOGPS: 'OFFBOARD'}
AUTO = 4                      #: the main mode whose sub mode counts (AUTO.LAND)


def copter_params(values):
    """
    Return the flight controller's CopterParams of validated vehicle parameter ``values``.

    ArduCopter's (``ardupilot.copter_params``) with OFFBOARD's thrust: the attitude
    setpoint's thrust is the normalized thrust, without angle boost, and the guided
    timeout (5 s) stays past COM_OF_LOSS_T's landing.
    """
    return dataclasses.replace(ardupilot.copter_params(values),
                               guid_options=ardupilot.THRUST_AS_THRUST, guid_timeout=5.0,
                               atc_angle_boost=False)


class Px4Firmware(Firmware):
    """PX4's OFFBOARD rules around ArduCopter's flight controller (see the module doc)."""

    NAMES = NAMES
    copter_params = staticmethod(copter_params)

    def __init__(self, config, params, airframe, body, host):
        # ArduCopter's flight controller stands in for PX4's controllers
        super().__init__(ardupilot.flight_controller(config, params, airframe), config, body,
                         host)
        self.rc = ardupilot.RcInput(config, params, host.log_event)
        self.lander = ardupilot.LandDetector()
        self._last_setpoint = None   #: when the last SET_ATTITUDE_TARGET arrived

    def stream_alive(self, now):
        """Whether a setpoint arrived within COM_OF_LOSS_T."""
        return (self._last_setpoint is not None
                and now - self._last_setpoint <= self.config.com_of_loss_t)

    def heartbeat(self):
        """Return (MAV_AUTOPILOT_PX4, main << 16 | sub << 24)."""
        return mavlink.MAV_AUTOPILOT_PX4, MODES[self.copter.mode]

    def mode_command(self, msg, now):
        """DO_SET_MODE: param2 main mode, param3 sub mode; OFFBOARD needs a stream."""
        if not (math.isfinite(msg.param2) and math.isfinite(msg.param3)):
            return DENIED
        main, sub = int(msg.param2), int(msg.param3)
        wanted = (main << 16) | (sub << 24 if main == AUTO else 0)
        mode = {v: k for k, v in MODES.items()}.get(wanted)
        if mode is None:
            return UNSUPPORTED
        if mode == GUIDED_NOGPS and not self.stream_alive(now):
            self.host.statustext('Switching to Offboard is currently not available',
                                 mavlink.MAV_SEVERITY_CRITICAL)
            return DENIED
        self.set_mode(mode, 'GCS')
        return ACCEPTED

    def land_command(self, now):
        """NAV_LAND: switch to AUTO.LAND."""
        return ACCEPTED if self.set_mode(LAND, 'GCS') else DENIED

    def attitude_target(self, msg, now):
        """SET_ATTITUDE_TARGET: a setpoint of the OFFBOARD stream, flown in OFFBOARD."""
        self._last_setpoint = now
        super().attitude_target(msg, now)

    def rc_override(self, msg, now):
        """RC_CHANNELS_OVERRIDE: taken as ArduPilot's RC input takes it, never flown."""
        self.rc.handle(msg, now)

    def manual_control(self, msg, now):
        """MANUAL_CONTROL (``handle_message_manual_control``): not modelled, ignored."""

    def prearm_refusal(self, now):
        """Arming by command, without stick checks; AUTO.LAND does not arm."""
        return 'Arm: Mode not armable' if self.copter.mode == LAND else None

    def inputs(self, now):
        """No RC at all; OFFBOARD without a setpoint for COM_OF_LOSS_T lands."""
        self.rc.note_expiry(now)
        copter = self.copter
        if copter.mode == GUIDED_NOGPS and copter.armed and not self.stream_alive(now):
            self.failsafe = 'offboard'
            self.set_mode(LAND, 'Offboard loss')
        return (None, None, None)

    def land_detector(self, now):
        """Disarm as ArduCopter's land detector does (``ardupilot.LandDetector``), not PX4's."""
        if self.lander.update(now, self.copter, self.body):
            self.host.statustext('Land complete: disarmed')

    def param_values(self):
        """MPC_THR_HOVER, MPC_MAN_TILT_MAX [deg] and COM_OF_LOSS_T [s]."""
        p = self.copter.params
        return {'MPC_THR_HOVER': p.mot_thst_hover, 'MPC_MAN_TILT_MAX': p.angle_max_cd / 100.0,
                'COM_OF_LOSS_T': self.config.com_of_loss_t}
