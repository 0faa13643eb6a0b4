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
The preflight check: the autopilot settings the bridge's safety rests on (issue 28).

The bridge's watchdogs protect the vehicle only while the bridge runs.  When the bridge
itself stops (its process killed, the companion computer's power, a cable), what the
vehicle does is decided by the autopilot's own settings: how long it keeps the last
sticks, whether its GCS failsafe lands it, what its radio failsafe does, whether the
pilot's mode switch has a way out.  Measured on ArduCopter SITL 4.7 (issue 28), the
bridge killed in a hover with a radio nobody holds: with copter.parm as shipped
(RC_OVERRIDE_TIME 3, FS_GCS_ENABLE 0) the last sticks held 3 s, then the radio's
throttle: it hit the ground at 5.2 m/s; with FS_GCS_ENABLE 5 (Land) and RC_OVERRIDE_TIME
1 < FS_GCS_TIMEOUT 2 the overrides expired first and it fell the same; with
FS_GCS_TIMEOUT 2 < RC_OVERRIDE_TIME 3 but FS_OPTIONS' default 16 the GCS failsafe
"continued pilot control" and it fell; with FS_OPTIONS 0 it landed at 0.49 m/s.

This module is pure (no I/O, no clock): ``names(profile, options)`` lists the
parameters to read, ``check(profile, params, options, armed, origin_set)`` turns what
was read into ``Finding``s (name, value as read, wanted, severity, why, fix), and
``blocking``, ``fixes``, ``table``, ``to_json`` and ``refusal`` present them.  The
command ``python -m pvtol_bridge.preflight`` (``preflight_cmd``) reads the parameters
over MAVLink, prints the table, and with ``--apply`` writes the fixes.

The pilot (``Options.pilot``) decides what is right.  ``absent`` (the default): nobody
holds the sticks (or there is no radio), so when the bridge stops the autopilot must
land by itself, before the last sticks expire.  ``present``: a safety pilot holds the
transmitter, so the sticks must come back to the pilot soon and the pilot's mode
switch must have a way out.

The policy, every rule (B blocks a flight, W warns, - never more than ok; "absent",
"present": the pilot; ArduCopter's sources: ArduCopter/Parameters.cpp, events.cpp,
radio.cpp, mode.h, libraries/GCS_MAVLink/GCS_Common.cpp, RC_Channel/RC_Channels_VarInfo.h,
AP_NavEKF/AP_NavEKF_Source.cpp; PX4's: commander/commander_params.c, failsafe/
failsafe.cpp, manual_control/ManualControlSelector.cpp, ekf2/params_*.yaml):

ArduCopter

=====================  ==  ===============================================================
rule                   B/W why
=====================  ==  ===============================================================
MAV_GCS_SYSID          B   must be the bridge's ``source_system``: overrides from another
(SYSID_MYGCS < 4.7)        system are dropped, and only that system's heartbeats and
                           overrides hold the GCS failsafe off.
RC_OVERRIDE_TIME       B   (RC override) 0 disables overrides; -1 never lets the last
                           sticks go.  Absent: must be >= FS_GCS_TIMEOUT + 0.5 s (the GCS
                           failsafe runs at 3 Hz), or the last sticks expire first and a
                           radio nobody holds drops the throttle (fell at 5.2 m/s).
                           Present: at most 1 s, the stale sticks the pilot cannot
                           correct (3 s at the bridge's 15 deg pitch limit is 12 m);
                           below 0.5 s W (a stall of the bridge hands over mid-flight).
FS_GCS_ENABLE          B/W 5 (Land).  0: nothing lands the vehicle when the bridge stops:
                           B absent, W present.  RTL (1, 2, 3, 6), SmartRTL or Land (4),
                           Brake or Land (7): W, they climb or fly home with a GPS.
FS_GCS_TIMEOUT         W   2 s (its minimum): the vehicle flies the last sticks this long
                           before the GCS failsafe acts.
FS_OPTIONS (bit 4)     B   absent: bit 4 (16, the firmware's default) "continues pilot
                           control" in STABILIZE/ACRO/ALT_HOLD/LOITER: the overrides are
                           cleared and nothing lands it (fell at 5.2 m/s).  Present: ok
                           either way (set: the pilot keeps control; clear: LAND).
FS_OPTIONS (bit 2)     -   attitude targets: set, the radio failsafe leaves GUIDED_NOGPS
                           alone (needed without a receiver); clear, it lands it.
FS_THR_ENABLE          W   present: 0 lets a lost radio go unnoticed.  Absent: an RTL
                           action (1, 2, 4, 6) without FS_OPTIONS bit 3 turns the GCS
                           failsafe's LAND into RTL when there is no receiver.
FLTMODE_CH             B   not one of the bridge's channels (its overrides would switch
                           modes); 0 (no mode switch): B present, W absent.
FLTMODE1..6            B/W a way out (ALT_HOLD, LOITER or POSHOLD): B present, W absent;
                           RC override: a STABILIZE or ACRO position, W.
RCMAP_*                B   the bridge's roll, pitch and throttle channels.
RCn_MIN/TRIM/MAX       B/W what the bridge's stick encoding accepts (``rc_mapping``), B;
                           a span under 600 us or a trim 50 us off centre, W.
RC_OPTIONS             B   (RC override) bit 1 (2) ignores MAVLink overrides.
ANGLE_MAX              B/W against the calibration file's ``angle_max``: smaller by more
                           than 0.5 deg B (every lean comes out smaller than calibrated),
                           larger W (recalibrate, or check the file is this vehicle's).
GUID_OPTIONS           B   (attitude targets) bit 3 (8): thrust is thrust
                           (``attitude_target.guid_options_refusal``).
GUID_TIMEOUT           W   (attitude targets) 0.3..1 s: the last attitude target flies
                           this long after the bridge stops.
VISO_TYPE              B   (tracker) not 0: the pose reaches the EKF.
EK3_SRC1_POSXY         B   (tracker) 6 ExternalNav.
EK3_SRC1_VELXY         B   (tracker) 6 or 0.
EK3_SRC1_POSZ          B/W (tracker) 6; 1 (baro) W: drifts indoors.
EK3_SRC1_YAW           B/W (tracker) 6; 1 (compass) or 3 W: iron indoors.
GPS1_TYPE (GPS_TYPE)   W   (tracker) 0 indoors.
EKF origin             B/W (tracker, state, not a parameter) unset B: no position without
                           it; unknown W.
=====================  ==  ===============================================================

PX4

=====================  ==  ===============================================================
COM_RC_IN_MODE         B/W MANUAL_CONTROL must count (the bridge's sticks, and with
                           attitude targets its kept-alive stream): 0, 4 B.  Absent: 1, 6
                           or 8; the others W (a bound radio may win).  Present: 6 or 8
                           (MAVLink first, the pilot's radio when it stops); 1 B (the
                           radio is ignored: nobody can take over); the others W.
COM_RC_LOSS_T          W   0.2..1 s: PX4 flies the last MANUAL_CONTROL this long.
NAV_RCL_ACT            B/W 3 (Land).  Absent: 2 (Return: climbs to RTL_RETURN_ALT) W;
                           Hold, Terminate, Disarm B.  Present: others W.
COM_OF_LOSS_T          W   (attitude targets) 0.3..1 s.
COM_OBL_RC_ACT         B/W (attitude targets) 4 (Land).  Absent: Position, Altitude,
                           Stabilized need sticks nobody holds, Hold holds until the
                           battery, Terminate and Disarm drop it: B; Return W.  Present:
                           Position, Altitude, Stabilized, Land ok; Return, Hold W;
                           Terminate, Disarm B.
COM_RCL_EXCEPT         W   (attitude targets, absent) bit 2 (4) exempts OFFBOARD from the
                           RC-loss failsafe: only COM_OBL_RC_ACT then covers the bridge.
MAV_FWDEXTSP           B   (attitude targets) 1, or SET_ATTITUDE_TARGET is ignored.
MPC_MAN_TILT_MAX       B/W as ANGLE_MAX.
EKF2_EV_CTRL           B/W (tracker) bits 0, 1 (horizontal, vertical position) B; bit 3
                           (yaw) W.
EKF2_HGT_REF           B/W (tracker) 3 (vision); 1 (GPS, the default) B; 0, 2 W.
EKF2_EV_DELAY          W   (tracker) 0 leaves the tracker's lag uncompensated.
EKF2_GPS_CTRL          W   (tracker) 0 indoors.
EKF2_MAG_TYPE          B/W (tracker) 5 (none); else W: the compass's north is not the
                           room's.  5 without the tracker's yaw (EKF2_EV_CTRL bit 3) B: no
                           heading at all.
=====================  ==  ===============================================================

Both: ``failsafe_action`` (the bridge's own, from its params file) ``release`` with the
pilot absent B (it hands the channels to a radio nobody holds); a vehicle armed during
the check W (fixes are not written while armed).

A parameter the check needs but could not read gets the worst verdict its rule can
give (a block for the rules that can block), saying so.  Where two names exist
(MAV_GCS_SYSID / SYSID_MYGCS, GPS1_TYPE / GPS_TYPE) the one the firmware answers is
used.  ``fix`` is what to write (PARAM_SET) to make the finding ok; it is empty where a
user must decide (which switch position, the RC map, the tracker's lag).
"""

from dataclasses import dataclass, field
import json
import math
import textwrap

from pvtol_bridge import autopilot
from pvtol_bridge.attitude_target import guid_options_refusal, GUID_OPTIONS_THRUST
from pvtol_bridge.modes import COPTER_MODES
from pvtol_bridge.params import POSE_SOURCES
from pvtol_bridge.rc_mapping import Channel, RcMapping

BLOCK, WARN, OK = 'block', 'warn', 'ok'
SEVERITIES = (BLOCK, WARN, OK)
PILOTS = ('absent', 'present')
INTERFACES = ('rc_override', 'manual_control', 'attitude_target')
PROFILES = ('ardupilot', 'px4')

#: Parameters renamed by the firmware: the current name first, then the older one.
GCS_SYSID_NAMES = ('MAV_GCS_SYSID', 'SYSID_MYGCS')     #: ArduPilot 4.7 / before
GPS_TYPE_NAMES = ('GPS1_TYPE', 'GPS_TYPE')             #: ArduPilot 4.6 / before
ALTERNATIVES = {GCS_SYSID_NAMES[0]: GCS_SYSID_NAMES[1], GCS_SYSID_NAMES[1]: GCS_SYSID_NAMES[0],
                GPS_TYPE_NAMES[0]: GPS_TYPE_NAMES[1], GPS_TYPE_NAMES[1]: GPS_TYPE_NAMES[0]}

# ArduCopter (ArduCopter/defines.h, Parameters.cpp, events.cpp)
FS_GCS_LAND = 5
FS_GCS_ACTIONS = {0: 'off', 1: 'RTL', 2: 'RTL', 3: 'SmartRTL or RTL', 4: 'SmartRTL or Land',
                  5: 'Land', 6: 'DO_LAND_START or RTL', 7: 'Brake or Land'}
FS_THR_LAND = 3
FS_THR_ACTIONS = {0: 'off', 1: 'RTL', 2: 'RTL', 3: 'Land', 4: 'SmartRTL or RTL',
                  5: 'SmartRTL or Land', 6: 'DO_LAND_START or RTL', 7: 'Brake or Land'}
FS_THR_RTL = (1, 2, 4, 6)
FS_OPT_GUIDED_RC = 4             #: FS_OPTIONS bit 2: continue in guided on RC failsafe
FS_OPT_LANDING = 8               #: bit 3: continue landing on any failsafe
FS_OPT_PILOT_GCS = 16            #: bit 4: continue in pilot-controlled modes on GCS failsafe
RC_OPT_NO_OVERRIDES = 2          #: RC_OPTIONS bit 1: ignore MAVLink overrides
GCS_TIMEOUT = 2.0                #: FS_GCS_TIMEOUT wanted: its minimum (range 2..120 s)
GCS_CHECK_MARGIN = 0.5           #: the GCS failsafe runs at 3 Hz (three_hz_loop) [s]
OVERRIDE_TIME_ALONE = 3.0        #: RC_OVERRIDE_TIME to write, pilot absent (the default)
OVERRIDE_TIME_PILOT = 1.0        #: the longest with a safety pilot [s]
OVERRIDE_TIME_MIN = 0.5          #: shorter: a stall of the bridge hands over mid-flight
GUID_TIMEOUT_RANGE = (0.3, 1.0)  #: [s]
PILOT_FLOWN = {0: 'STABILIZE', 1: 'ACRO'}
WAY_OUT = {2: 'ALT_HOLD', 5: 'LOITER', 16: 'POSHOLD'}
MODE_NAMES = {**COPTER_MODES, 7: 'CIRCLE', 16: 'POSHOLD', 17: 'BRAKE', 21: 'SMART_RTL'}
FLTMODES = tuple(f'FLTMODE{i}' for i in range(1, 7))
EXTERNAL_NAV = 6
TRIM_OFF_CENTRE = 50             #: [us]
SPAN_MIN = 600                   #: [us]
ANGLE_TOLERANCE = 0.5            #: [deg]

# PX4 (commander_params.c, ManualControlSelector.cpp, ekf2 params)
RC_IN_MODES = {0: 'RC only', 1: 'MAVLink only', 2: 'fallback', 3: 'keep first', 4: 'off',
               5: 'RC first', 6: 'MAVLink first', 7: 'RC first', 8: 'MAVLink first'}
RCL_ACTIONS = {1: 'Hold', 2: 'Return', 3: 'Land', 5: 'Terminate', 6: 'Disarm'}
RCL_LAND = 3
OBL_ACTIONS = {0: 'Position', 1: 'Altitude', 2: 'Stabilized', 3: 'Return', 4: 'Land',
               5: 'Hold', 6: 'Terminate', 7: 'Disarm'}
OBL_LAND = 4
RCL_EXCEPT_OFFBOARD = 4          #: COM_RCL_EXCEPT bit 2
RC_LOSS_RANGE = (0.2, 1.0)       #: COM_RC_LOSS_T [s]
OF_LOSS_RANGE = (0.3, 1.0)       #: COM_OF_LOSS_T [s]
EV_HPOS, EV_VPOS, EV_YAW = 1, 2, 8   #: EKF2_EV_CTRL bits 0, 1, 3
MAG_NONE = 5                        #: EKF2_MAG_TYPE: the magnetometer is not used
#: Parameters the firmware takes only at boot (ArduPilot @RebootRequired, PX4
#: reboot_required): after writing one, reboot the autopilot.
REBOOT = ('RCMAP_ROLL', 'RCMAP_PITCH', 'RCMAP_THROTTLE', 'VISO_TYPE', 'GPS1_TYPE', 'GPS_TYPE',
          'EKF2_HGT_REF', 'EKF2_EV_DELAY', 'EKF2_MAG_TYPE')
HGT_REFS = {0: 'baro', 1: 'GPS', 2: 'range', 3: 'vision'}
HGT_VISION = 3


@dataclass(frozen=True)
class Options:
    """
    What the check needs to know of the bridge and the flight.

    ``source_system``: the bridge's MAVLink system id; ``command_interface``:
    rc_override (PX4: MANUAL_CONTROL; ``manual_control`` is the same), or
    attitude_target; ``pilot``: absent or present (see the module doc); ``pose_source``:
    autopilot or tracker; ``angle_max_deg``: the calibration file's angle_max [deg]
    (None: no file to compare); ``rc_channels``: the bridge's (roll, pitch, throttle)
    channels; ``failsafe_action``: the bridge's (land or release).
    """

    source_system: int = 255
    command_interface: str = 'rc_override'
    pilot: str = 'absent'
    pose_source: str = 'autopilot'
    angle_max_deg: float = None
    rc_channels: tuple = (1, 2, 3)
    failsafe_action: str = 'land'

    def __post_init__(self):
        """Refuse what the check cannot judge (ValueError, with the reason)."""
        for name, allowed in (('command_interface', INTERFACES), ('pilot', PILOTS),
                              ('pose_source', POSE_SOURCES),
                              ('failsafe_action', ('land', 'release'))):
            if getattr(self, name) not in allowed:
                raise ValueError(f'{name} {getattr(self, name)!r} is not one of {allowed}')
        if len(self.rc_channels) != 3 or len(set(self.rc_channels)) != 3:
            raise ValueError(f'rc_channels must be three channels, got {self.rc_channels!r}')
        if self.angle_max_deg is not None and not (
                math.isfinite(self.angle_max_deg) and self.angle_max_deg > 0.0):
            raise ValueError(f'angle_max_deg must be positive, got {self.angle_max_deg!r}')

    @property
    def targets(self):
        """Return whether the bridge flies attitude targets: GUIDED_NOGPS, OFFBOARD."""
        return self.command_interface == 'attitude_target'

    @property
    def alone(self):
        """Return whether nobody holds the sticks (pilot absent)."""
        return self.pilot == 'absent'

    @classmethod
    def from_values(cls, values, pilot='absent', angle_max=None):
        """
        Build from the bridge's parameter ``values`` (``params.BRIDGE_PARAMS`` names).

        ``angle_max`` [rad]: the calibration file's, if it gives one (the bridge's
        default is no calibration); ``pose_source`` is taken when the values have it.
        """
        return cls(source_system=values.get('source_system', 255),
                   command_interface=values.get('command_interface', 'rc_override'),
                   pilot=pilot, pose_source=values.get('pose_source', 'autopilot'),
                   angle_max_deg=None if angle_max is None else math.degrees(angle_max),
                   rc_channels=(values.get('roll_channel', 1), values.get('pitch_channel', 2),
                                values.get('throttle_channel', 3)),
                   failsafe_action=values.get('failsafe_action', 'land'))


class Reading(float):
    """A value as read (a float), with the name of what it selects, shown beside it."""

    def __new__(cls, value, label):
        """Return ``value`` as a float that carries ``label`` (e.g. 5 'Land')."""
        reading = super().__new__(cls, value)
        reading.label = label
        return reading


@dataclass(frozen=True)
class Finding:
    """
    One checked setting.

    ``name``: the parameter (or the check's name); ``value``: as read (a number, a
    ``Reading`` where the number selects something, a few values as text, or None when
    it could not be read); ``wanted``: what it should be,
    as text; ``severity``: block, warn or ok; ``why``: what happens to the vehicle
    otherwise (for ok: what it ensures); ``fix``: parameter -> value to write (empty
    where a user must decide).
    """

    name: str
    value: object
    wanted: str
    severity: str
    why: str
    fix: dict = field(default_factory=dict)


def _fmt(value):
    """Return a parameter value as text: integers without a decimal point."""
    if value is None:
        return '-'
    if isinstance(value, str):
        return value
    if isinstance(value, Reading):
        return f'{_fmt(float(value))} ({value.label})'
    if math.isfinite(value) and value == int(value):
        return str(int(value))
    return f'{value:.4g}'


def _bits(value):
    return int(value) if value is not None and math.isfinite(value) else 0


class _Context:
    """What the rules read: the profile, the values read, the options and the state."""

    def __init__(self, profile, params, options, armed, origin_set):
        self.profile = profile
        self.params = {k: float(v) for k, v in params.items()
                       if v is not None and math.isfinite(float(v))}
        self.options = options
        self.armed = armed
        self.origin_set = origin_set

    def get(self, name):
        """Return the value read of ``name`` (or of its older or newer name), or None."""
        if name in self.params:
            return self.params[name]
        other = ALTERNATIVES.get(name)
        return self.params.get(other) if other else None

    def read_name(self, names):
        """Return which of ``names`` was read (the first if none was)."""
        return next((n for n in names if n in self.params), names[0])


def _missing(name, worst, wanted, why):
    return Finding(name, None, wanted, worst,
                   f'not read from the autopilot (it did not answer PARAM_REQUEST_READ); '
                   f'{why}')


# ---------------------------------------------------------------- ArduCopter


def _gcs_sysid(c):
    name = c.read_name(GCS_SYSID_NAMES)
    value = c.get(name)
    want = c.options.source_system
    why = ('RC overrides from any other system are dropped, and only its heartbeats and '
           'overrides hold the GCS failsafe off')
    if value is None:
        return [_missing(name, BLOCK, str(want), why)]
    if int(value) != want:
        return [Finding(name, value, str(want), BLOCK,
                        f'{why}: the bridge sends as system {want}', {name: want})]
    return [Finding(name, value, str(want), OK, f'the bridge (system {want}) is the GCS')]


def _override_time(c):
    if c.options.targets:
        return []
    o, name = c.options, 'RC_OVERRIDE_TIME'
    value, gcs_t = c.get(name), c.get('FS_GCS_TIMEOUT')
    write = OVERRIDE_TIME_ALONE if o.alone else OVERRIDE_TIME_PILOT
    if o.alone:
        floor = (gcs_t if gcs_t is not None else GCS_TIMEOUT) + GCS_CHECK_MARGIN
        wanted = f'>= FS_GCS_TIMEOUT+{GCS_CHECK_MARGIN:g} ({_fmt(floor)})'
    else:
        wanted = f'{OVERRIDE_TIME_MIN:g}..{OVERRIDE_TIME_PILOT:g}'
    if value is None:
        return [_missing(name, BLOCK, wanted, 'it decides how long the last sticks fly the '
                         'vehicle after the bridge stops')]
    if value == 0.0:
        return [Finding(name, value, wanted, BLOCK, '0 disables RC overrides: the bridge '
                        'cannot fly the vehicle', {name: write})]
    if value < 0.0:
        return [Finding(name, value, wanted, BLOCK, '-1 never times out: after the bridge '
                        'stops its last sticks fly the vehicle until a failsafe clears them',
                        {name: write})]
    if o.alone:
        if gcs_t is None:
            return [Finding(name, value, wanted, BLOCK, 'FS_GCS_TIMEOUT was not read, so '
                            'whether the GCS failsafe acts before the last sticks expire is '
                            'unknown')]
        if value >= floor:
            return [Finding(name, value, wanted, OK, 'the GCS failsafe acts before the last '
                            'sticks expire')]
        fix = {}
        if gcs_t > GCS_TIMEOUT:
            fix['FS_GCS_TIMEOUT'] = GCS_TIMEOUT
        if value < GCS_TIMEOUT + GCS_CHECK_MARGIN:
            fix[name] = OVERRIDE_TIME_ALONE
        return [Finding(name, value, wanted, BLOCK,
                        f'the last sticks expire {_fmt(value)} s after the bridge stops, '
                        f'before the GCS failsafe at {_fmt(gcs_t)} s, and a radio nobody '
                        'holds drops the throttle (measured: fell at 5.2 m/s)', fix)]
    if value > OVERRIDE_TIME_PILOT:
        return [Finding(name, value, wanted, BLOCK,
                        f'for {_fmt(value)} s after the bridge stops its last sticks fly the '
                        "vehicle and the pilot's sticks do nothing (3 s at a 15 deg lean is "
                        '12 m)', {name: OVERRIDE_TIME_PILOT})]
    if value < OVERRIDE_TIME_MIN:
        return [Finding(name, value, wanted, WARN, 'a stall of the bridge this long hands the '
                        'sticks to the radio in mid-flight', {name: OVERRIDE_TIME_PILOT})]
    return [Finding(name, value, wanted, OK, 'the sticks come back to the pilot within '
                    f'{_fmt(value)} s of the bridge stopping')]


def _fs_gcs_enable(c):
    name, value = 'FS_GCS_ENABLE', c.get('FS_GCS_ENABLE')
    wanted = f'{FS_GCS_LAND} (Land)'
    if value is None:
        return [_missing(name, BLOCK if c.options.alone else WARN, wanted,
                         'it decides whether the vehicle lands when the bridge stops')]
    action = FS_GCS_ACTIONS.get(int(value), 'unknown (treated as RTL)')
    shown = Reading(value, action)
    if int(value) == FS_GCS_LAND:
        return [Finding(name, shown, wanted, OK, 'the GCS failsafe lands the vehicle where '
                        'it is when the bridge stops (measured: touched down at 0.49 m/s)')]
    if int(value) == 0:
        return [Finding(name, shown, wanted, BLOCK if c.options.alone else WARN,
                        'no GCS failsafe: nothing lands the vehicle when the bridge stops '
                        '(measured: the last sticks, then the radio: fell at 5.2 m/s)',
                        {name: FS_GCS_LAND})]
    return [Finding(name, shown, wanted, WARN, f'{action}: with a GPS it climbs to RTL_ALT or '
                    'flies elsewhere, without one it lands; the bridge wants LAND where it '
                    'is', {name: FS_GCS_LAND})]


def _fs_gcs_timeout(c):
    name, value = 'FS_GCS_TIMEOUT', c.get('FS_GCS_TIMEOUT')
    wanted = _fmt(GCS_TIMEOUT)
    if value is None:
        return [_missing(name, WARN, wanted, 'the vehicle flies the last sticks this long '
                         'before the GCS failsafe')]
    if value > GCS_TIMEOUT:
        return [Finding(name, value, wanted, WARN, f'the vehicle flies the last sticks (or '
                        f'attitude target) for {_fmt(value)} s after the bridge stops before '
                        'the GCS failsafe acts', {name: GCS_TIMEOUT})]
    if value < GCS_TIMEOUT:
        return [Finding(name, value, wanted, WARN, 'below its range (2..120 s): with '
                        "attitude targets the bridge's 2 Hz heartbeat is all that holds it "
                        'off', {name: GCS_TIMEOUT})]
    return [Finding(name, value, wanted, OK, 'the GCS failsafe acts 2 s after the bridge '
                    'stops')]


def _fs_options(c):
    name, value = 'FS_OPTIONS', c.get('FS_OPTIONS')
    out = []
    if value is None:
        return [_missing(f'{name} (bit 4)', BLOCK if c.options.alone else OK, 'bit 4 clear',
                         'bit 4 (16) keeps the GCS failsafe from landing in STABILIZE/ACRO')]
    bits = _bits(value)
    if c.options.alone:
        if bits & FS_OPT_PILOT_GCS:
            out.append(Finding(f'{name} (bit 4)', value, f'bit 4 (16) clear: {bits & ~16}',
                               BLOCK, 'bit 4 "continues pilot control" in STABILIZE, ACRO, '
                               'ALT_HOLD and LOITER: the GCS failsafe clears the overrides and '
                               'nothing lands it (measured: fell at 5.2 m/s)',
                               {name: bits & ~FS_OPT_PILOT_GCS}))
        else:
            out.append(Finding(f'{name} (bit 4)', value, 'bit 4 (16) clear', OK,
                               'the GCS failsafe acts in the pilot-controlled modes too'))
    else:
        out.append(Finding(f'{name} (bit 4)', value, 'either', OK,
                           'set: the GCS failsafe leaves the pilot in control in STABILIZE/'
                           'ACRO; clear: it switches to LAND' if bits & FS_OPT_PILOT_GCS else
                           'clear: the GCS failsafe switches to LAND FS_GCS_TIMEOUT after the '
                           'bridge stops, while the pilot flies (switch out of it)'))
    if c.options.targets:
        out.append(Finding(f'{name} (bit 2)', value, 'set without an RC receiver', OK,
                           'set: the radio failsafe leaves GUIDED_NOGPS alone, the GCS '
                           'failsafe must land it' if bits & FS_OPT_GUIDED_RC else
                           'clear: the radio failsafe lands GUIDED_NOGPS, at once when there '
                           'is no receiver (set bit 2, 4, only then)'))
    return out


def _fs_thr_enable(c):
    name, value = 'FS_THR_ENABLE', c.get('FS_THR_ENABLE')
    wanted = f'{FS_THR_LAND} (Land)' if c.options.alone else 'not 0'
    if value is None:
        return [_missing(name, WARN, wanted, 'the radio failsafe')]
    action = FS_THR_ACTIONS.get(int(value), 'unknown (Land)')
    shown = Reading(value, action)
    if not c.options.alone:
        if int(value) == 0:
            return [Finding(name, shown, wanted, WARN, 'no radio failsafe: a radio lost while '
                            'the pilot flies goes unnoticed', {name: FS_THR_LAND})]
        return [Finding(name, shown, wanted, OK, f'a lost radio: {action}')]
    landing = _bits(c.get('FS_OPTIONS')) & FS_OPT_LANDING
    if int(value) in FS_THR_RTL and not landing:
        return [Finding(name, shown, wanted, WARN, 'without a receiver the radio failsafe that '
                        "follows the GCS failsafe's LAND turns it into RTL (with a GPS it "
                        'climbs to RTL_ALT)', {name: FS_THR_LAND})]
    return [Finding(name, shown, wanted, OK, 'the radio failsafe does not undo the GCS '
                    "failsafe's LAND")]


def _mode_switch(c):
    o, out = c.options, []
    channel = c.get('FLTMODE_CH')
    if channel is None:
        out.append(_missing('FLTMODE_CH', BLOCK, 'not ' + '/'.join(map(str, o.rc_channels)),
                            "the pilot's mode switch"))
    elif int(channel) in o.rc_channels:
        out.append(Finding('FLTMODE_CH', channel, 'not ' + '/'.join(map(str, o.rc_channels)),
                           BLOCK, f'channel {int(channel)} is one the bridge overrides: its '
                           'sticks would switch flight modes'))
    elif int(channel) == 0:
        out.append(Finding('FLTMODE_CH', channel, 'a free channel (5)',
                           WARN if o.alone else BLOCK, 'no mode switch: the pilot has no way '
                           'out', {'FLTMODE_CH': 5}))
    else:
        out.append(Finding('FLTMODE_CH', channel, 'not ' + '/'.join(map(str, o.rc_channels)),
                           OK, f'the mode switch is channel {int(channel)}'))
    values = [c.get(n) for n in FLTMODES]
    if any(v is None for v in values):
        missing = ', '.join(n for n, v in zip(FLTMODES, values) if v is None)
        return out + [_missing('FLTMODE1..6', BLOCK if not o.alone else WARN,
                               'a way out (ALT_HOLD/LOITER)', f'{missing}: the switch '
                               'positions')]
    modes = [int(v) for v in values]
    shown = ' '.join(map(str, modes))
    positions = 'positions ' + ' '.join(MODE_NAMES.get(m, str(m)) for m in modes) + ': '
    wanted = 'ALT_HOLD/LOITER' + ('' if o.targets else ', STABILIZE/ACRO')
    if not any(m in WAY_OUT for m in modes):
        out.append(Finding('FLTMODE1..6', shown, wanted, WARN if o.alone else BLOCK,
                           positions + 'no ALT_HOLD, LOITER or POSHOLD: the safety pilot has '
                           'no way to take over from the bridge (put one on the switch)'))
    elif not o.targets and not any(m in PILOT_FLOWN for m in modes):
        out.append(Finding('FLTMODE1..6', shown, wanted, WARN, positions + 'no STABILIZE or '
                           'ACRO: the bridge can ask for the mode, but after a takeover the '
                           'pilot cannot hand the vehicle back'))
    else:
        out.append(Finding('FLTMODE1..6', shown, wanted, OK, positions + 'the pilot can take '
                           'over (ALT_HOLD/LOITER) and hand back'))
    return out


def _rc_calibration(c):
    o, out = c.options, []
    roll_n, pitch_n, thr_n = o.rc_channels
    for axis, want in (('ROLL', roll_n), ('PITCH', pitch_n), ('THROTTLE', thr_n)):
        name = f'RCMAP_{axis}'
        value = c.get(name)
        if value is None:
            out.append(_missing(name, BLOCK, str(want), f"the autopilot's {axis.lower()} "
                                'channel'))
        elif int(value) != want:
            out.append(Finding(name, value, str(want), BLOCK, f'the bridge drives the '
                               f'{axis.lower()} on channel {want}, which the autopilot does '
                               f"not read as its {axis.lower()} (change the bridge's "
                               f'{axis.lower()}_channel, or RCMAP and reboot)'))
        else:
            out.append(Finding(name, value, str(want), OK, f'the {axis.lower()} is channel '
                               f'{want}'))
    channels, readings = {}, {}
    for axis, n in (('roll', roll_n), ('pitch', pitch_n), ('throttle', thr_n)):
        kinds = ('MIN', 'MAX') if axis == 'throttle' else ('MIN', 'TRIM', 'MAX')
        got = {k: c.get(f'RC{n}_{k}') for k in kinds + ('DZ', 'REVERSED')}
        label = f'RC{n} ({axis})'
        missing = [f'RC{n}_{k}' for k in kinds + ('DZ',) if got[k] is None]
        if missing:
            out.append(_missing(label, BLOCK, 'MIN < TRIM < MAX', ', '.join(missing) +
                                ': the stick encoding needs them'))
            continue
        low, high = int(round(got['MIN'])), int(round(got['MAX']))
        trim = low if axis == 'throttle' else int(round(got['TRIM']))
        channels[axis] = Channel(n, low, trim, high, max(0, int(round(got['DZ']))),
                                 bool(got['REVERSED']))
        readings[axis] = (label, '/'.join(_fmt(got[k]) for k in kinds))
    errors = _encoding_errors(channels, o.rc_channels)
    for axis, ch in channels.items():
        label, shown = readings[axis]
        wanted = 'MIN < MAX' if axis == 'throttle' else 'MIN < TRIM < MAX'
        if axis in errors:
            out.append(Finding(label, shown, wanted, BLOCK, 'the bridge cannot encode its '
                               f'sticks with this calibration ({errors[axis]})'))
        elif ch.high - ch.low < SPAN_MIN:
            out.append(Finding(label, shown, wanted, WARN, f'a span of {ch.high - ch.low} us: '
                               'an uncalibrated radio? The bridge trusts these numbers'))
        elif axis != 'throttle' and abs(ch.trim - (ch.low + ch.high) / 2) > TRIM_OFF_CENTRE:
            out.append(Finding(label, shown, wanted, WARN, 'the trim is off centre: the two '
                               'halves of the stick have different gains (recalibrate the '
                               'radio?)'))
        else:
            out.append(Finding(label, shown, wanted, OK, 'the calibration the bridge encodes '
                               'its sticks with'))
    if not o.targets:
        value = c.get('RC_OPTIONS')
        if value is None:
            out.append(_missing('RC_OPTIONS', BLOCK, 'bit 1 clear', 'bit 1 ignores '
                                'MAVLink overrides'))
        elif _bits(value) & RC_OPT_NO_OVERRIDES:
            out.append(Finding('RC_OPTIONS', value, 'bit 1 (2) clear', BLOCK, 'bit 1 ignores '
                               'MAVLink overrides: the bridge cannot fly the vehicle',
                               {'RC_OPTIONS': _bits(value) & ~RC_OPT_NO_OVERRIDES}))
        else:
            out.append(Finding('RC_OPTIONS', value, 'bit 1 (2) clear', OK,
                               'MAVLink overrides are taken'))
    return out


def _encoding_errors(channels, numbers):
    """
    Return axis -> why the bridge's stick encoding (``rc_mapping.RcMapping``) refuses it.

    ``RcMapping`` names the first axis it refuses; that axis is replaced by a sound
    channel and the rest checked again, so each axis gets its own verdict.
    """
    sound = {axis: Channel(n, 1000, 1000 if axis == 'throttle' else 1500, 2000, 0)
             for axis, n in zip(('roll', 'pitch', 'throttle'), numbers)}
    trial = dict(sound, **channels)
    errors = {}
    for _ in range(3):
        try:
            RcMapping(trial['throttle'], trial['pitch'], trial['roll'])
            return errors
        except ValueError as problem:
            axis = str(problem).split(':')[0]
            if axis not in sound or axis in errors:
                return dict(errors, throttle=str(problem))
            errors[axis] = str(problem)
            trial[axis] = sound[axis]
    return errors


def _angle_max(c):
    o = c.options
    if c.profile == 'px4':
        name, scale = 'MPC_MAN_TILT_MAX', 1.0
    else:
        name, scale = 'ANGLE_MAX', 100.0
    value = c.get(name)
    if o.angle_max_deg is None:
        if value is None:
            return [_missing(name, WARN, 'as calibrated', 'the lean at full stick')]
        return [Finding(name, value, 'as calibrated', OK, f'{_fmt(value / scale)} deg at full '
                        'stick (no calibration file to compare)')]
    want = o.angle_max_deg * scale
    wanted = _fmt(round(want, 1))
    if value is None:
        return [_missing(name, BLOCK, wanted, 'the lean at full stick the calibration assumed')]
    have = value / scale
    if have < o.angle_max_deg - ANGLE_TOLERANCE:
        return [Finding(name, value, wanted, BLOCK, f'the calibration assumed '
                        f'{o.angle_max_deg:.1f} deg at full stick, the autopilot gives '
                        f'{have:.1f}: every lean comes out smaller than calibrated, and the '
                        'lean for wind and trim may not be there', {name: round(want, 1)})]
    if have > o.angle_max_deg + ANGLE_TOLERANCE:
        return [Finding(name, value, wanted, WARN, f'{have:.1f} deg, the calibration was '
                        f'flown with {o.angle_max_deg:.1f}: the bridge maps with the '
                        "autopilot's, but check the file is this vehicle's (or recalibrate)")]
    return [Finding(name, value, wanted, OK, 'as the calibration was flown')]


def _guided(c):
    if not c.options.targets:
        return []
    out = []
    value = c.get('GUID_OPTIONS')
    if value is None:
        out.append(_missing('GUID_OPTIONS', BLOCK, 'bit 3 (8) set',
                            guid_options_refusal(None)))
    else:
        refusal = guid_options_refusal(value)
        if refusal:
            out.append(Finding('GUID_OPTIONS', value, 'bit 3 (8) set', BLOCK, refusal,
                               {'GUID_OPTIONS': _bits(value) | GUID_OPTIONS_THRUST}))
        else:
            out.append(Finding('GUID_OPTIONS', value, 'bit 3 (8) set', OK,
                               'the thrust of SET_ATTITUDE_TARGET is thrust'))
    low, high = GUID_TIMEOUT_RANGE
    value, wanted = c.get('GUID_TIMEOUT'), f'{low:g}..{high:g}'
    if value is None:
        out.append(_missing('GUID_TIMEOUT', WARN, wanted, 'the last attitude target flies '
                            'this long'))
    elif value > high:
        out.append(Finding('GUID_TIMEOUT', value, wanted, WARN, f'the last attitude target '
                           f'flies the vehicle for {_fmt(value)} s after the bridge stops '
                           '(then level, climb rate 0: it does not land)',
                           {'GUID_TIMEOUT': high}))
    elif value < low:
        out.append(Finding('GUID_TIMEOUT', value, wanted, WARN, 'a stall of the bridge this '
                           'long levels the vehicle in mid-flight', {'GUID_TIMEOUT': high}))
    else:
        out.append(Finding('GUID_TIMEOUT', value, wanted, OK, 'the last attitude target goes '
                           f'within {_fmt(value)} s'))
    return out


def _external_nav(c):
    if c.options.pose_source != 'tracker':
        return []
    out = []
    value = c.get('VISO_TYPE')
    if value is None:
        out.append(_missing('VISO_TYPE', BLOCK, 'not 0 (1 MAVLink)', 'the pose into the EKF'))
    elif int(value) == 0:
        out.append(Finding('VISO_TYPE', value, 'not 0 (1 MAVLink)', BLOCK, "the tracker's pose "
                           'never reaches the EKF', {'VISO_TYPE': 1}))
    else:
        out.append(Finding('VISO_TYPE', value, 'not 0 (1 MAVLink)', OK, 'the EKF takes the '
                           "tracker's pose"))
    sources = (('EK3_SRC1_POSXY', (EXTERNAL_NAV,), (), 'the horizontal position'),
               ('EK3_SRC1_VELXY', (EXTERNAL_NAV, 0), (), 'the horizontal velocity'),
               ('EK3_SRC1_POSZ', (EXTERNAL_NAV,), (1,), 'the height (1, baro: drifts '
                'indoors)'),
               ('EK3_SRC1_YAW', (EXTERNAL_NAV,), (1, 3), 'the heading (a compass near iron '
                'indoors)'))
    for name, good, tolerable, what in sources:
        value = c.get(name)
        wanted = ' or '.join(map(str, good)) + (' (ExternalNav)' if 0 not in good else '')
        if value is None:
            out.append(_missing(name, BLOCK, wanted, what))
        elif int(value) in good:
            out.append(Finding(name, value, wanted, OK, f'{what}: from the tracker'))
        elif int(value) in tolerable:
            out.append(Finding(name, value, wanted, WARN, f'{what} not from the tracker',
                               {name: EXTERNAL_NAV}))
        else:
            out.append(Finding(name, value, wanted, BLOCK, f'{what} from a source there is '
                               'none of indoors: the EKF has no position', {name: EXTERNAL_NAV}))
    name = c.read_name(GPS_TYPE_NAMES)
    value = c.get(name)
    if value is None:
        out.append(_missing(name, WARN, '0', 'a GPS indoors'))
    elif int(value) != 0:
        out.append(Finding(name, value, '0', WARN, 'a GPS indoors: its poor fixes can reach '
                           'the EKF and the arming checks', {name: 0}))
    else:
        out.append(Finding(name, value, '0', OK, 'no GPS'))
    if c.origin_set is None:
        out.append(Finding('EKF origin', 'unknown', 'set', WARN, 'not seen '
                           '(GPS_GLOBAL_ORIGIN): without an origin the EKF estimates no '
                           'position (SET_GPS_GLOBAL_ORIGIN)'))
    elif not c.origin_set:
        out.append(Finding('EKF origin', 'unset', 'set', BLOCK, 'without an origin the EKF '
                           'estimates no position: send SET_GPS_GLOBAL_ORIGIN'))
    else:
        out.append(Finding('EKF origin', 'set', 'set', OK, 'the EKF can estimate a position'))
    return out


# ----------------------------------------------------------------------- PX4


def _rc_in_mode(c):
    o, name = c.options, 'COM_RC_IN_MODE'
    value = c.get(name)
    good = (1, 6, 8) if o.alone else (6, 8)
    write = 1 if o.alone else 6
    wanted = ' or '.join(map(str, good))
    if value is None:
        return [_missing(name, BLOCK, wanted, "whether MANUAL_CONTROL is PX4's sticks")]
    v = int(value)
    shown = Reading(value, RC_IN_MODES.get(v, 'unknown'))
    if v in (0, 4) or v not in RC_IN_MODES:
        return [Finding(name, shown, wanted, BLOCK, "MANUAL_CONTROL is ignored: the bridge's "
                        'sticks (and with attitude targets its kept-alive stream) do nothing',
                        {name: write})]
    if v in good:
        return [Finding(name, shown, wanted, OK, 'MANUAL_CONTROL is the sticks' +
                        ('' if o.alone else ", the pilot's radio when it stops"))]
    if not o.alone and v == 1:
        return [Finding(name, shown, wanted, BLOCK, "the pilot's radio is ignored: nobody can "
                        'take over from the bridge, or after it stops', {name: write})]
    return [Finding(name, shown, wanted, WARN, 'a bound radio can win over MANUAL_CONTROL '
                    '(or never take over when it stops)', {name: write})]


def _rc_loss_t(c):
    name, value = 'COM_RC_LOSS_T', c.get('COM_RC_LOSS_T')
    low, high = RC_LOSS_RANGE
    wanted = f'{low:g}..{high:g}'
    if value is None:
        return [_missing(name, WARN, wanted, 'PX4 flies the last MANUAL_CONTROL this long')]
    if value > high:
        return [Finding(name, value, wanted, WARN, f'PX4 flies the last MANUAL_CONTROL for '
                        f'{_fmt(value)} s after the bridge stops', {name: 0.5})]
    if value < low:
        return [Finding(name, value, wanted, WARN, 'a stall of the bridge this long is an '
                        'RC loss', {name: 0.5})]
    return [Finding(name, value, wanted, OK, f'the sticks are lost {_fmt(value)} s after the '
                    'bridge stops')]


def _nav_rcl_act(c):
    name, value = 'NAV_RCL_ACT', c.get('NAV_RCL_ACT')
    wanted = f'{RCL_LAND} (Land)'
    if value is None:
        return [_missing(name, BLOCK if c.options.alone else WARN, wanted,
                         'what PX4 does when the sticks are lost')]
    v = int(value)
    action = RCL_ACTIONS.get(v, 'unknown')
    shown = Reading(value, action)
    if v == RCL_LAND:
        return [Finding(name, shown, wanted, OK, 'losing the sticks (the bridge stopping) '
                        'lands the vehicle, after COM_FAIL_ACT_T of Hold')]
    if not c.options.alone or v == 2:
        return [Finding(name, shown, wanted, WARN, f'{action} when the sticks are lost' +
                        (': climbs to RTL_RETURN_ALT and flies home' if v == 2 else ''),
                        {name: RCL_LAND})]
    return [Finding(name, shown, wanted, BLOCK, f'{action} when the bridge stops: '
                    + ('it holds until the battery is flat' if v == 1 else 'it falls'),
                    {name: RCL_LAND})]


def _offboard(c):
    if not c.options.targets:
        return []
    o, out = c.options, []
    low, high = OF_LOSS_RANGE
    value, wanted = c.get('COM_OF_LOSS_T'), f'{low:g}..{high:g}'
    if value is None:
        out.append(_missing('COM_OF_LOSS_T', BLOCK, wanted, 'the offboard-loss failsafe'))
    elif value > high:
        out.append(Finding('COM_OF_LOSS_T', value, wanted, WARN, 'PX4 flies the last attitude '
                           f'target for {_fmt(value)} s after the bridge stops',
                           {'COM_OF_LOSS_T': high}))
    elif value < low:
        out.append(Finding('COM_OF_LOSS_T', value, wanted, WARN, 'a stall of the bridge this '
                           'long is an offboard loss', {'COM_OF_LOSS_T': high}))
    else:
        out.append(Finding('COM_OF_LOSS_T', value, wanted, OK, 'the offboard loss comes '
                           f'{_fmt(value)} s after the bridge stops'))
    name, value = 'COM_OBL_RC_ACT', c.get('COM_OBL_RC_ACT')
    wanted = f'{OBL_LAND} (Land)'
    if value is None:
        out.append(_missing(name, BLOCK, wanted, 'what PX4 does when the bridge stops'))
    else:
        v = int(value)
        action = OBL_ACTIONS.get(v, 'unknown')
        shown = Reading(value, action)
        if v == OBL_LAND:
            out.append(Finding(name, shown, wanted, OK, 'the offboard loss lands the vehicle'))
        elif v in (6, 7) or v not in OBL_ACTIONS:
            out.append(Finding(name, shown, wanted, BLOCK, f'{action}: the vehicle falls',
                               {name: OBL_LAND}))
        elif o.alone and v in (0, 1, 2, 5):
            out.append(Finding(name, shown, wanted, BLOCK, f'{action} ' + (
                'holds until the battery is flat' if v == 5 else 'needs sticks nobody holds '
                '(PX4 then falls back to NAV_RCL_ACT only if the sticks are gone too)'),
                {name: OBL_LAND}))
        elif not o.alone and v in (0, 1, 2):
            out.append(Finding(name, shown, wanted, OK, f"{action}: the pilot's sticks "
                               '(Position needs a position estimate)'))
        else:
            out.append(Finding(name, shown, wanted, WARN, f'{action} when the bridge stops' +
                               (': climbs to RTL_RETURN_ALT' if v == 3 else ''),
                               {name: OBL_LAND}))
    name, value = 'COM_RCL_EXCEPT', c.get('COM_RCL_EXCEPT')
    wanted = 'bit 2 (4) clear' if o.alone else 'either'
    if value is None:
        out.append(_missing(name, WARN, wanted, 'whether OFFBOARD has the RC-loss failsafe'))
    elif o.alone and _bits(value) & RCL_EXCEPT_OFFBOARD:
        out.append(Finding(name, value, wanted, WARN, 'OFFBOARD is exempt from the RC-loss '
                           'failsafe: only the offboard loss (COM_OBL_RC_ACT) covers the '
                           'bridge stopping', {name: _bits(value) & ~RCL_EXCEPT_OFFBOARD}))
    else:
        out.append(Finding(name, value, wanted, OK, 'losing the sticks is a failsafe in '
                           'OFFBOARD too' if not _bits(value) & RCL_EXCEPT_OFFBOARD else
                           'the pilot covers OFFBOARD'))
    value = c.get('MAV_FWDEXTSP')
    if value is None:
        out.append(_missing('MAV_FWDEXTSP', BLOCK, '1', 'SET_ATTITUDE_TARGET is taken only '
                            'with it'))
    elif int(value) != 1:
        out.append(Finding('MAV_FWDEXTSP', value, '1', BLOCK, 'PX4 ignores SET_ATTITUDE_TARGET',
                           {'MAV_FWDEXTSP': 1}))
    else:
        out.append(Finding('MAV_FWDEXTSP', value, '1', OK, 'SET_ATTITUDE_TARGET is taken'))
    return out


def _ekf2_vision(c):
    if c.options.pose_source != 'tracker':
        return []
    out = []
    name, value = 'EKF2_EV_CTRL', c.get('EKF2_EV_CTRL')
    wanted = 'bits 0, 1, 3 (11)'
    if value is None:
        out.append(_missing(name, BLOCK, wanted, 'which of the pose EKF2 fuses'))
    else:
        bits = _bits(value)
        fix = {name: bits | EV_HPOS | EV_VPOS | EV_YAW}
        if bits & (EV_HPOS | EV_VPOS) != EV_HPOS | EV_VPOS:
            out.append(Finding(name, value, wanted, BLOCK, "EKF2 does not fuse the tracker's "
                               'position (bit 0 horizontal, bit 1 vertical)', fix))
        elif not bits & EV_YAW:
            out.append(Finding(name, value, wanted, WARN, 'the heading from the magnetometer '
                               'indoors (bit 3: from the tracker)', fix))
        else:
            out.append(Finding(name, value, wanted, OK, "EKF2 fuses the tracker's position "
                               'and heading'))
    name, value = 'EKF2_HGT_REF', c.get('EKF2_HGT_REF')
    wanted = f'{HGT_VISION} (vision)'
    if value is None:
        out.append(_missing(name, BLOCK, wanted, 'the height reference'))
    else:
        v = int(value)
        shown = Reading(value, HGT_REFS.get(v, 'unknown'))
        if v == HGT_VISION:
            out.append(Finding(name, shown, wanted, OK, 'the height from the tracker'))
        elif v in (0, 2):
            out.append(Finding(name, shown, wanted, WARN, 'the height from the '
                               f'{HGT_REFS[v]}, not the tracker', {name: HGT_VISION}))
        else:
            out.append(Finding(name, shown, wanted, BLOCK, 'the height from a GPS there is '
                               'none of indoors (reboot after changing it)', {name: HGT_VISION}))
    name, value = 'EKF2_EV_DELAY', c.get('EKF2_EV_DELAY')
    if value is None:
        out.append(_missing(name, WARN, "the tracker's lag [ms]", 'the lag EKF2 compensates'))
    elif value <= 0.0:
        out.append(Finding(name, value, "the tracker's lag [ms]", WARN, "the tracker's lag is "
                           'not compensated: set the measured one'))
    else:
        out.append(Finding(name, value, "the tracker's lag [ms]", OK, f'{_fmt(value)} ms'))
    name, value = 'EKF2_GPS_CTRL', c.get('EKF2_GPS_CTRL')
    if value is None:
        out.append(_missing(name, WARN, '0', 'a GPS indoors'))
    elif int(value) != 0:
        out.append(Finding(name, value, '0', WARN, 'EKF2 fuses a GPS indoors', {name: 0}))
    else:
        out.append(Finding(name, value, '0', OK, 'no GPS'))
    out += _ekf2_mag_type(c)
    return out


def _ekf2_mag_type(c):
    # the heading indoors is the tracker's: EKF2_EV_CTRL's own fix always sets bit 3
    ev = c.get('EKF2_EV_CTRL')
    bits = _bits(ev) if ev is not None else 0
    name, value = 'EKF2_MAG_TYPE', c.get('EKF2_MAG_TYPE')
    wanted = f'{MAG_NONE} (none)'
    if value is None:
        return [_missing(name, WARN, wanted, 'whether the compass gives the heading too')]
    if int(value) != MAG_NONE:
        return [Finding(name, value, wanted, WARN, "the compass's north is not the room's, "
                        'and near steel it is off too: the heading from the tracker alone '
                        '(reboot after changing it)', {name: MAG_NONE})]
    if ev is not None and not bits & EV_YAW:
        return [Finding(name, value, wanted, BLOCK, 'no heading at all: neither the compass '
                        "nor the tracker's yaw (EKF2_EV_CTRL bit 3)",
                        {'EKF2_EV_CTRL': bits | EV_HPOS | EV_VPOS | EV_YAW})]
    return [Finding(name, value, wanted, OK, 'the heading from the tracker alone')]


# ---------------------------------------------------------------------- both


def _bridge(c):
    out = []
    if c.options.failsafe_action == 'release' and c.options.alone:
        out.append(Finding('failsafe_action', 'release', 'land', BLOCK, "the bridge's own "
                           'failsafe hands the channels to a radio nobody holds: the vehicle '
                           "falls (set failsafe_action: land in the bridge's params file)"))
    if c.armed:
        out.append(Finding('armed', 'yes', 'disarmed', WARN, 'checked on an armed vehicle: '
                           'fixes are not written while armed'))
    return out


ARDUPILOT_RULES = (_gcs_sysid, _override_time, _fs_gcs_enable, _fs_gcs_timeout, _fs_options,
                   _fs_thr_enable, _mode_switch, _rc_calibration, _angle_max, _guided,
                   _external_nav, _bridge)
PX4_RULES = (_rc_in_mode, _rc_loss_t, _nav_rcl_act, _offboard, _angle_max, _ekf2_vision,
             _bridge)


def names(profile, options):
    """
    Return the autopilot parameter names the check reads for ``profile`` and ``options``.

    Both names of a renamed parameter are listed (the firmware answers one):
    ``missing`` says which still matter.
    """
    if profile not in PROFILES:
        raise ValueError(f'profile {profile!r} is not one of {PROFILES}')
    o = options
    if profile == 'px4':
        out = ['COM_RC_IN_MODE', 'COM_RC_LOSS_T', 'NAV_RCL_ACT', 'MPC_MAN_TILT_MAX']
        if o.targets:
            out += list(autopilot.PX4_OFFBOARD) + ['COM_RCL_EXCEPT']
        if o.pose_source == 'tracker':
            out += ['EKF2_EV_CTRL', 'EKF2_HGT_REF', 'EKF2_EV_DELAY', 'EKF2_GPS_CTRL',
                    'EKF2_MAG_TYPE']
        return tuple(out)
    out = list(GCS_SYSID_NAMES)
    if not o.targets:
        out += ['RC_OVERRIDE_TIME', 'RC_OPTIONS']
    out += ['FS_GCS_ENABLE', 'FS_GCS_TIMEOUT', 'FS_OPTIONS', 'FS_THR_ENABLE', 'FLTMODE_CH']
    out += list(FLTMODES) + ['RCMAP_ROLL', 'RCMAP_PITCH', 'RCMAP_THROTTLE']
    roll, pitch, throttle = o.rc_channels
    bridge = {'command_interface': 'attitude_target' if o.targets else 'rc_override',
              'roll_channel': roll, 'pitch_channel': pitch, 'throttle_channel': throttle}
    read = autopilot.wanted(profile, bridge)
    out += [n for n in read if n[:2] == 'RC' and n[2:3].isdigit()]   # the bridge's RCn_*
    out.append('ANGLE_MAX')
    if o.targets:
        out += ['GUID_OPTIONS', 'GUID_TIMEOUT']
    if o.pose_source == 'tracker':
        out += ['VISO_TYPE', 'EK3_SRC1_POSXY', 'EK3_SRC1_VELXY', 'EK3_SRC1_POSZ',
                'EK3_SRC1_YAW'] + list(GPS_TYPE_NAMES)
    return tuple(out)


def missing(profile, options, read):
    """Return the names of ``names`` not read yet, a renamed one counting as read."""
    return tuple(n for n in names(profile, options)
                 if n not in read and ALTERNATIVES.get(n) not in read)


def check(profile, params, options=Options(), armed=False, origin_set=None):
    """
    Return the findings (``Finding``) of every rule for what the autopilot answered.

    ``params`` maps names to the values PARAM_VALUE carried (PX4's integers decoded:
    ``autopilot.decode``); ``armed``: the heartbeat's armed flag; ``origin_set``: whether
    the EKF has an origin (ArduPilot with a tracker; None: unknown).
    """
    if profile not in PROFILES:
        raise ValueError(f'profile {profile!r} is not one of {PROFILES}')
    c = _Context(profile, params, options, armed, origin_set)
    out = []
    for rule in PX4_RULES if profile == 'px4' else ARDUPILOT_RULES:
        out.extend(rule(c))
    return out


def blocking(findings):
    """Return the findings that block a flight (an empty list: nothing does)."""
    return [f for f in findings if f.severity == BLOCK]


def fixes(findings):
    """
    Return parameter -> value of every fix of the findings not ok, merged.

    Two findings asking different values of one parameter raise ValueError (the rules
    are written so that they never do).
    """
    out = {}
    for f in findings:
        if f.severity == OK:
            continue
        for name, value in f.fix.items():
            if name in out and out[name] != value:
                raise ValueError(f'{name}: two fixes disagree ({out[name]} and {value})')
            out[name] = value
    return out


def exit_status(findings):
    """Return the command's exit status for the findings: 1 if any blocks, else 0."""
    return 1 if blocking(findings) else 0


def text(finding):
    """Return one line for ``finding`` (a log line, a /diagnostics value)."""
    fix = ', '.join(f'{k}={_fmt(v)}' for k, v in finding.fix.items())
    return (f'{finding.severity}: {finding.name} {_fmt(finding.value)} (wanted '
            f'{finding.wanted}): {finding.why}' + (f'; fix: {fix}' if fix else ''))


def refusal(findings):
    """Return why enable must be refused ('' if nothing blocks): the blocking findings."""
    return '; '.join(f'preflight: {f.name} {_fmt(f.value)} (wanted {f.wanted}): {f.why}'
                     for f in blocking(findings))


def table(findings, width=132):
    """
    Return the findings as a fixed-width table, blocking first, then a summary line.

    Columns: NAME, VALUE, WANTED, VERDICT, then WHY/FIX (the fix first, wrapped to
    ``width``).
    """
    order = {s: i for i, s in enumerate(SEVERITIES)}
    rows = sorted(findings, key=lambda f: order[f.severity])
    heads = ('NAME', 'VALUE', 'WANTED', 'VERDICT')
    cols = [[f.name for f in rows], [_fmt(f.value) for f in rows], [f.wanted for f in rows],
            [f.severity.upper() for f in rows]]
    widths = [max([len(h)] + [len(v) for v in col]) for h, col in zip(heads, cols)]
    widths = [min(w, cap) for w, cap in zip(widths, (20, 24, 28, 7))]
    lead = sum(widths) + 2 * len(widths)
    rest = max(40, width - lead)

    def cells(values):
        return ''.join(str(v)[:w].ljust(w) + '  ' for v, w in zip(values, widths))
    lines = [cells(heads) + 'WHY / FIX', '-' * (lead + rest)]
    for i, f in enumerate(rows):
        fix = ', '.join(f'{k}={_fmt(v)}' for k, v in f.fix.items())
        body = (f'fix {fix}: ' if fix and f.severity != OK else '') + f.why
        wrapped = textwrap.wrap(body, rest) or ['']
        lines.append(cells([col[i] for col in cols]) + wrapped[0])
        lines.extend(' ' * lead + line for line in wrapped[1:])
    counts = {s: sum(f.severity == s for f in findings) for s in SEVERITIES}
    verdict = ('a flight is blocked' if counts[BLOCK] else 'nothing blocks a flight')
    lines.append(f'{counts[BLOCK]} block, {counts[WARN]} warn, {counts[OK]} ok: {verdict}')
    return '\n'.join(lines)


def to_json(findings, context=None):
    """
    Return the findings as JSON text: blocking, counts, fixes, findings (and ``context``).

    Each finding: name, value (a number as read, text, or null), shown (the value as
    the table shows it), wanted, severity, why, fix.
    """
    doc = dict(context or {})
    doc.update({
        'blocking': bool(blocking(findings)),
        'counts': {s: sum(f.severity == s for f in findings) for s in SEVERITIES},
        'fixes': fixes(findings),
        'findings': [{'name': f.name, 'value': f.value, 'shown': _fmt(f.value),
                      'wanted': f.wanted, 'severity': f.severity, 'why': f.why,
                      'fix': dict(f.fix)}
                     for f in findings]})
    return json.dumps(doc, indent=2)


__all__ = ['Options', 'Finding', 'Reading', 'names', 'missing', 'check', 'blocking', 'fixes',
           'exit_status', 'text', 'refusal', 'table', 'to_json', 'BLOCK', 'WARN', 'OK']


if __name__ == '__main__':     # python -m pvtol_bridge.preflight: the command (I/O)
    import sys

    from pvtol_bridge.preflight_cmd import main
    sys.exit(main())
