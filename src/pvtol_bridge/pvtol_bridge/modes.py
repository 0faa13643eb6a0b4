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
The autopilots' flight modes: their numbers, names, and what the sticks mean in each.

A heartbeat's ``custom_mode`` is the flight mode.  ArduCopter numbers its modes
(``mode.h``: STABILIZE 0, ACRO 1, ALT_HOLD 2, GUIDED 4, LOITER 5, LAND 9, GUIDED_NOGPS
20); PX4 packs its main mode into bits 16-23 and its sub mode into bits 24-31
(``px4_custom_mode.h``; main: 1 MANUAL, 2 ALTCTL, 3 POSCTL, 4 AUTO, 5 ACRO, 6 OFFBOARD,
7 STABILIZED; AUTO's sub modes: 2 TAKEOFF, 3 LOITER (Hold, also the first 5 s of a
failsafe), 4 MISSION, 5 RTL, 6 LAND).  DO_SET_MODE (176) asks for one: param1
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, param2 the mode (PX4: param2 main, param3 sub).
PX4 answers it twice, 0 (accepted) from its MAVLink receiver at once and then the
commander's real result (1, temporarily rejected, when the mode cannot run): only the
heartbeat says which mode is in force.  Pure: numbers in, names out.
"""

from pvtol_bridge.attitude import ANGLE, RATE

COPTER_STABILIZE, COPTER_ACRO, COPTER_LAND = 0, 1, 9   #: ArduCopter custom modes
COPTER_MODES = {0: 'STABILIZE', 1: 'ACRO', 2: 'ALT_HOLD', 3: 'AUTO', 4: 'GUIDED', 5: 'LOITER',
                6: 'RTL', 9: 'LAND', 20: 'GUIDED_NOGPS'}
PX4_LAND = (4 << 16) | (6 << 24)   #: PX4 custom_mode AUTO.LAND
PX4_STABILIZED, PX4_ACRO, PX4_POSCTL = 7 << 16, 5 << 16, 3 << 16   #: PX4 custom modes
PX4_MAIN_MODES = {1: 'MANUAL', 2: 'ALTCTL', 3: 'POSCTL', 4: 'AUTO', 5: 'ACRO', 6: 'OFFBOARD',
                  7: 'STABILIZED', 8: 'RATTITUDE', 10: 'TERMINATION'}
PX4_AUTO_MODES = {1: 'READY', 2: 'TAKEOFF', 3: 'LOITER', 4: 'MISSION', 5: 'RTL', 6: 'LAND',
                  8: 'FOLLOW_TARGET', 9: 'PRECLAND'}
#: The modes a bench or SITL asks for before arming (``pilot_mode``), by profile.
PILOT_MODES = {'ardupilot': {'STABILIZE': COPTER_STABILIZE, 'ACRO': COPTER_ACRO},
               'px4': {'STABILIZE': PX4_STABILIZED, 'STABILIZED': PX4_STABILIZED,
                       'ACRO': PX4_ACRO}}


def px4_main(custom_mode):
    """Return PX4's main mode (bits 16-23) of a heartbeat's ``custom_mode``."""
    return (custom_mode >> 16) & 0xFF


def mode_name(profile, custom_mode):
    """Return a readable name of a heartbeat's custom mode."""
    if custom_mode is None:
        return 'unknown'
    if profile == 'px4':
        main = px4_main(custom_mode)
        if main == 4:
            sub = (custom_mode >> 24) & 0xFF
            return f'AUTO.{PX4_AUTO_MODES.get(sub, sub)}'
        return PX4_MAIN_MODES.get(main, str(custom_mode))
    return COPTER_MODES.get(custom_mode, str(custom_mode))


def stick_meaning(profile, custom_mode):
    """Return what the pitch stick means in ``custom_mode``: 'angle', 'rate' or None."""
    if custom_mode is None:
        return None
    if profile == 'px4':
        main = px4_main(custom_mode)
        return ANGLE if main in (1, 7) else RATE if main == 5 else None
    return {COPTER_STABILIZE: ANGLE, COPTER_ACRO: RATE}.get(custom_mode)


def set_mode_params(profile, custom_mode):
    """Return DO_SET_MODE's param2.. for a heartbeat's ``custom_mode`` (PX4: main, sub)."""
    if profile == 'px4':
        return (px4_main(custom_mode), (custom_mode >> 24) & 0xFF)
    return (custom_mode,)


def land_mode(profile):
    """Return the custom mode a landing vehicle shows: LAND, or PX4's AUTO.LAND."""
    return PX4_LAND if profile == 'px4' else COPTER_LAND


def pilot_mode(profile, name):
    """
    Return the custom mode of a pilot's ``name`` (STABILIZE or ACRO; PX4: STABILIZED).

    None if the bridge does not ask for that mode (it asks only for the two whose stick
    meaning it knows).
    """
    return PILOT_MODES[profile].get(name.upper())
