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
The autopilot's own parameters: which the bridge reads at connect, and what they set.

The stick mapping must invert what the firmware does, so the values that matter are the
autopilot's, not a copy in a params file that may be stale: with
``autopilot_params: read`` the bridge asks for these with PARAM_REQUEST_READ at connect
and uses the answers (PARAM_VALUE) in place of its configured ones, saying on
/diagnostics what it changed.  Enable waits until all have been read, and is refused
with the names still missing after ``param_timeout``.

ArduCopter (names of 4.x; RCn for the configured channels):

==================  ===========================  =========================================
bridge parameter    autopilot parameter          conversion
==================  ===========================  =========================================
hover_throttle      MOT_THST_HOVER               (seed of the estimate; curve's mid stick)
throttle_min, ...   RCn_MIN, RCn_MAX, RCn_DZ,    as is (RCn_TRIM for pitch and roll)
                    RCn_REVERSED
angle_max           ANGLE_MAX                    centidegrees -> rad
angle_boost         ATC_ANGLE_BOOST              != 0
rate_max            ACRO_RP_RATE                 deg/s -> rad/s
rate_expo           ACRO_RP_EXPO                 as is
level_gain          ACRO_BAL_PITCH, ACRO_TRAINER ACRO_BAL_PITCH if ACRO_TRAINER != 0, else 0
==================  ===========================  =========================================

With ``command_interface: attitude_target`` GUID_OPTIONS and GUID_TIMEOUT are read too:
enable is refused unless GUID_OPTIONS has bit 3 (8: the thrust field is thrust), and
GUID_TIMEOUT is shown on /diagnostics.  ACRO_THR_MID, when positive, replaces
MOT_THST_HOVER as the curve's mid stick in ACRO (``ModeAcro::throttle_hover``); it is
read too.

PX4 (names of main, 2026-03-02; ``PX4_STICKS`` for MANUAL_CONTROL, ``PX4_OFFBOARD``
too with attitude targets):

==================  ===========================  =========================================
bridge parameter    autopilot parameter          conversion
==================  ===========================  =========================================
hover_throttle      MPC_THR_HOVER                (seed of the estimate; STABILIZED's h)
angle_max           MPC_MAN_TILT_MAX             degrees -> rad
rate_max            MC_ACRO_P_MAX                deg/s -> rad/s
angle_boost         (none)                       false: PX4 never divides by cos(tilt)
rate_expo           (none)                       0: the bridge flies only linear ACRO
level_gain          (none)                       0: PX4's ACRO has no trainer
==================  ===========================  =========================================

The others are read for the command paths (MPC_THR_CURVE, MPC_MANTHR_MIN, MPC_THR_MAX,
COM_SPOOLUP_TIME: PX4's throttle curve; MC_ACRO_*: ACRO's rates; COM_RC_IN_MODE:
whether MANUAL_CONTROL counts; MAV_FWDEXTSP: whether SET_ATTITUDE_TARGET does) and to
show on /diagnostics what PX4 does when the bridge stops (COM_RC_LOSS_T, NAV_RCL_ACT,
COM_RCL_EXCEPT, COM_FAIL_ACT_T, COM_OF_LOSS_T, COM_OBL_RC_ACT, COM_RC_STICK_OV,
COM_RC_OVERRIDE).  PX4 sends an integer parameter *bytewise*: the int32's four bytes in
PARAM_VALUE's float field (``mavlink_parameters.cpp``; MAV_PROTOCOL_CAPABILITY_PARAM_
ENCODE_BYTEWISE), so ``decode`` reads them back by ``param_type``; ArduPilot sends the
value converted to a float.  Pure: dicts in, dicts out.
"""

import math
import struct

from pvtol_control.nodes.paramspec import ParamError, validate


#: PX4's parameters every PX4 bridge reads (the sticks' meaning, the RC-loss rules).
PX4_STICKS = ('MPC_THR_HOVER', 'MPC_MAN_TILT_MAX', 'MPC_THR_CURVE', 'MPC_MANTHR_MIN',
              'MPC_THR_MAX', 'COM_SPOOLUP_TIME', 'MC_ACRO_R_MAX', 'MC_ACRO_P_MAX',
              'MC_ACRO_Y_MAX', 'MC_ACRO_EXPO', 'MC_ACRO_SUPEXPO', 'COM_RC_IN_MODE',
              'COM_RC_LOSS_T', 'NAV_RCL_ACT', 'COM_RCL_EXCEPT', 'COM_FAIL_ACT_T',
              'COM_RC_STICK_OV', 'COM_RC_OVERRIDE')
#: and with ``command_interface: attitude_target`` (OFFBOARD).
PX4_OFFBOARD = ('COM_OF_LOSS_T', 'COM_OBL_RC_ACT', 'MAV_FWDEXTSP')
#: MAV_PARAM_TYPE -> the struct format of the integer PX4 packs bytewise into the float.
_BYTEWISE = {1: '<B', 2: '<b', 3: '<H', 4: '<h', 5: '<I', 6: '<i'}


def decode(profile, value, param_type):
    """
    Return the value a PARAM_VALUE carries: PX4's integers are sent bytewise.

    ``value`` is the float field as received, ``param_type`` its MAV_PARAM_TYPE.  For
    PX4 an integer type means the float's four bytes are the integer's (little endian,
    the smaller types in the low bytes); ArduPilot converts integers to floats.
    """
    fmt = _BYTEWISE.get(param_type)
    if profile != 'px4' or fmt is None:
        return float(value)
    raw = struct.pack('<f', value)
    return float(struct.unpack(fmt, raw[:struct.calcsize(fmt)])[0])


def encode(profile, value, param_type):
    """Return the float field of a PARAM_VALUE/PARAM_SET for ``value`` (``decode``'s inverse)."""
    fmt = _BYTEWISE.get(param_type)
    if profile != 'px4' or fmt is None:
        return float(value)
    size = struct.calcsize(fmt)
    raw = struct.pack(fmt, int(value)) + bytes(4 - size)
    return struct.unpack('<f', raw)[0]


def wanted(profile, values):
    """Return the autopilot parameter names to read for ``profile`` and the bridge ``values``."""
    if profile == 'px4':
        extra = PX4_OFFBOARD if values.get('command_interface') == 'attitude_target' else ()
        return PX4_STICKS + extra
    names = ['MOT_THST_HOVER', 'ANGLE_MAX', 'ATC_ANGLE_BOOST', 'ACRO_RP_RATE', 'ACRO_RP_EXPO',
             'ACRO_BAL_PITCH', 'ACRO_TRAINER', 'ACRO_THR_MID']
    if values.get('command_interface') == 'attitude_target':
        names += ['GUID_OPTIONS', 'GUID_TIMEOUT']
    t = values['throttle_channel']
    names += [f'RC{t}_{k}' for k in ('MIN', 'MAX', 'DZ', 'REVERSED')]
    for axis in ('pitch', 'roll'):
        n = values[f'{axis}_channel']
        names += [f'RC{n}_{k}' for k in ('MIN', 'TRIM', 'MAX', 'DZ', 'REVERSED')]
    return tuple(names)


def _conversions(profile, values):
    """Map autopilot name -> (bridge name, convert(read) -> value)."""
    if profile == 'px4':
        return {'MPC_THR_HOVER': ('hover_throttle', float),
                'MPC_MAN_TILT_MAX': ('angle_max', lambda v: math.radians(v)),
                'MC_ACRO_P_MAX': ('rate_max', lambda v: math.radians(v))}
    out = {'MOT_THST_HOVER': ('hover_throttle', float),
           'ANGLE_MAX': ('angle_max', lambda v: math.radians(v / 100.0)),
           'ATC_ANGLE_BOOST': ('angle_boost', lambda v: v != 0.0),
           'ACRO_RP_RATE': ('rate_max', lambda v: math.radians(v)),
           'ACRO_RP_EXPO': ('rate_expo', float)}
    t = values['throttle_channel']
    out.update({f'RC{t}_MIN': ('throttle_min', round), f'RC{t}_MAX': ('throttle_max', round),
                f'RC{t}_DZ': ('throttle_dead_zone', round),
                f'RC{t}_REVERSED': ('throttle_reversed', lambda v: v != 0.0)})
    for axis in ('pitch', 'roll'):
        n = values[f'{axis}_channel']
        for kind in ('MIN', 'TRIM', 'MAX'):
            out[f'RC{n}_{kind}'] = (f'{axis}_{kind.lower()}', round)
        out[f'RC{n}_DZ'] = (f'{axis}_dead_zone', round)
        out[f'RC{n}_REVERSED'] = (f'{axis}_reversed', lambda v: v != 0.0)
    return out


def apply(profile, specs, values, read):
    """
    Return (values with the autopilot's parameters in force, [(name, old, new), ...]).

    ``read`` maps autopilot parameter names to the floats PARAM_VALUE carried.  A value
    the bridge would refuse (out of its range) raises ParamError naming the autopilot
    parameter, since flying with a mapping that does not match is not safe.
    """
    conversions = _conversions(profile, values)
    proposed = dict(values)
    sources = {}
    for name, value in read.items():
        if name not in conversions or not math.isfinite(value):
            continue
        target, convert = conversions[name]
        proposed[target] = convert(float(f'{value:.7g}'))   # PARAM_VALUE is a float32
        sources[target] = name
    if profile == 'px4' and read:
        # what PX4 does not have: angle boost, ACRO's expo (refused unless 0), its trainer
        for name, value in (('angle_boost', False), ('rate_expo', 0.0), ('level_gain', 0.0)):
            proposed[name] = value
            sources[name] = 'PX4 (no angle boost, linear ACRO, no trainer)'
    if profile != 'px4' and 'ACRO_TRAINER' in read and 'ACRO_BAL_PITCH' in read:
        proposed['level_gain'] = (float(read['ACRO_BAL_PITCH'])
                                  if read['ACRO_TRAINER'] != 0.0 else 0.0)
        sources['level_gain'] = 'ACRO_BAL_PITCH/ACRO_TRAINER'
    for name in ('angle_max', 'rate_max', 'rate_expo', 'hover_throttle', 'level_gain'):
        if name in sources and isinstance(proposed[name], int):
            proposed[name] = float(proposed[name])
    try:
        merged = validate(specs, proposed)
    except ParamError as error:
        raise ParamError(f"the autopilot's parameters cannot be used: {error} "
                         f'(from {", ".join(sorted(set(sources.values())))})') from None
    changes = [(k, values[k], merged[k]) for k in sources if merged[k] != values[k]]
    return merged, changes


def acro_hover(read):
    """
    Return ACRO_THR_MID when it is set (positive), else None.

    The firmware takes any positive value as ACRO's mid stick; one outside 0.05..0.95 is
    no hover throttle the bridge can invert (the curve is not defined at 1): ValueError
    saying so, which refuses enable in ACRO.
    """
    value = read.get('ACRO_THR_MID')
    if value is None or not math.isfinite(value) or value <= 0.0:
        return None
    if not 0.05 <= value <= 0.95:
        raise ValueError(f'ACRO_THR_MID is {value:g}: ACRO would use it as its mid-stick '
                         'throttle, and the bridge inverts only 0.05..0.95 (set it to the '
                         'hover throttle, or 0 to use MOT_THST_HOVER)')
    return value
