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
What ArduCopter (4.7.0-dev) does, for the MAVLink vehicle simulator (``autopilot: ardupilot``).

Written from the firmware's source, function by function (files under ArduCopter/ and
libraries/), independently of the bridge's encoder (``pvtol_bridge.rc_mapping``,
``pvtol_bridge.attitude``), so that a closed loop between the two can disagree the
way the real firmware would.  The airframe constants that the source does not fix
(``airframe.Airframe``) were measured on ArduCopter SITL (quad, copter.parm) with pitch
steps, ACRO rate pulses and a throttle search, and are written down there with the
numbers.

The flight controller (``ArduCopter``), per axis (pitch, and roll for the out-of-plane
motion), small angles:

- RC: ``RC_Channel::norm_input_dz`` for roll/pitch, ``pwm_to_range_dz`` truncated to
  an integer ``control_in`` for the throttle;
- STABILIZE (``ModeStabilize::run``): lean angle = stick * ANGLE_MAX
  (``rc_input_to_roll_pitch_rad``), shaped by ``input_shaping_angle`` (the sqrt
  controller with 1/ATC_INPUT_TC and ATC_ACCEL_P_MAX), so the attitude *target*
  moves smoothly; throttle through ``get_pilot_desired_throttle`` with angle boost
  (``get_throttle_boosted``: divided by cos of the tilt);
- ACRO (``ModeAcro::get_pilot_desired_rates_rads``): rate = ACRO_RP_RATE *
  ``input_expo``(stick, ACRO_RP_EXPO), plus, with ACRO_TRAINER (default 2), the
  levelling -ACRO_BAL_PITCH * target angle; slewed by ``input_shaping_ang_vel``;
  throttle without angle boost;
- the attitude controller (``attitude_controller_run_quat``): rate target = target
  rate (feed-forward) + ``sqrt_controller``(target - attitude, ATC_ANG_PIT_P,
  accel/2); the rate loop (PID + motors + airframe) is one first-order lag
  ``Airframe.rate_tau`` with a bound on the angular acceleration;
- MOT_THST_HOVER shapes the throttle curve only: in manual-throttle modes the
  firmware never learns it (``Copter::update_throttle_hover`` returns early), so the
  throttle that hovers is ``Airframe.hover_throttle``, another number;
- GUIDED / GUIDED_NOGPS (``GCS_MAVLINK_Copter::handle_message_set_attitude_target``,
  ``ModeGuided::set_angle``, ``angle_control_run``): SET_ATTITUDE_TARGET only in those
  modes; the throttle-ignore bit, a quaternion off unit length (1e-3) or body rates
  given only in part re-initialise the mode (level, climb rate 0) and are refused; a
  quaternion is flown as STABILIZE's lean angles (``input_quaternion``: the same input
  shaping), rates as ACRO's without the trainer; the thrust is a climb rate (0.5 =
  hold, WPNAV_SPEED_UP/DN at the ends) unless GUID_OPTIONS bit 3 (8), then the
  throttle output with angle boost; after GUID_TIMEOUT without a message: level, climb
  rate 0; a positive thrust or climb rate spools the motors up;
- motors: spool-up over MOT_SPOOL_TIME once the throttle is above zero
  (``set_throttle_zero_flag``), thrust following the output with ``thrust_tau``.

Around it, the firmware's rules as the vehicle meets them over MAVLink
(``ArduPilotFirmware``, in the shape of ``firmware.Firmware``):

- RC input (``RcInput``): ``GCS_MAVLINK::handle_rc_channels_override``
  (libraries/GCS_MAVLink/GCS_Common.cpp) takes RC_CHANNELS_OVERRIDE only from
  MAV_GCS_SYSID (``gcs_system_id``), addressed to it or to 0; on channels 1-8 65535
  ignores a channel and 0 releases it, on 9-18 0 and 65535 ignore and 65534 releases;
  ``RC_Channel::set_override`` / ``has_override`` (libraries/RC_Channel/RC_Channel.cpp):
  each override expires after RC_OVERRIDE_TIME (0 disables overrides, -1 never
  expires); it takes effect ``rc_latency`` after it arrives (measured on SITL);
  under the overrides, with ``rc_receiver``, a radio with nobody on the sticks;
  MANUAL_CONTROL (``GCS_MAVLINK::handle_manual_control``, overrides too) is not
  modelled;
- modes: the HEARTBEAT's custom mode is the mode number (STABILIZE 0, ACRO 1, LAND 9,
  GUIDED_NOGPS 20), autopilot ARDUPILOTMEGA; MAV_CMD_DO_SET_MODE takes param2 as the
  mode (``GCS_MAVLINK::handle_command_do_set_mode``), MAV_CMD_NAV_LAND switches to
  LAND;
- arming (``AP_Arming_Copter::arm_checks``, ``Mode::allows_arming``): LAND does not
  arm; GCS arming in the guided modes skips the stick checks; otherwise arming is
  refused without RC input or with the throttle above zero;
- radio failsafe (``Copter::read_radio``, radio.cpp; ``Copter::failsafe_radio_on_event``,
  events.cpp): with FS_THR_ENABLE not 0, RC_FS_TIMEOUT after the RC input is gone, LAND
  (every action: RTL is not modelled), unless a guided mode continues with FS_OPTIONS
  bit 2;
- GCS failsafe (``Copter::failsafe_gcs_check``, ``failsafe_gcs_on_event``, events.cpp;
  GCS_MAVLINK ``sysid_mygcs_seen``): only once the GCS (MAV_GCS_SYSID) has been heard,
  its HEARTBEAT or an RC_CHANNELS_OVERRIDE taken restarting the clock; checked at 3 Hz
  (``three_hz_loop``); FS_GCS_TIMEOUT after the last, with FS_GCS_ENABLE not 0: the
  overrides are cleared (``RC_Channels::clear_overrides``), then disarmed: only
  announced; on the ground: disarm; in LAND: it goes on landing; with FS_OPTIONS bit 4
  (16, the firmware's default) in a mode a pilot flies (STABILIZE, ACRO, ALT_HOLD,
  LOITER: ``!is_autopilot()``): "Continuing Pilot Control", nothing else; otherwise
  LAND (every action: RTL, SmartRTL and Brake need a position the simulator does not
  model as ArduCopter's, so they land as ArduCopter does without one).  Heard again:
  "GCS Failsafe Cleared";
- land detector (``Copter::update_land_detector``, land_detector.cpp:
  LAND_DETECTOR_TRIGGER_SEC; ``ModeLand::run`` disarms on land_complete): in LAND, a
  second on the ground disarms;
- PARAM_VALUE (``GCS_MAVLINK::handle_param_request_read``): ``CopterParams``, the RC
  calibration, MAV_GCS_SYSID, RC_OVERRIDE_TIME and ``SITL_PARAMS`` (the failsafes, the
  mode switch, RCMAP, external navigation: what ``pvtol_bridge.preflight`` reads);
  PARAM_SET (``handle_param_set``) of any of them changes it and answers PARAM_VALUE
  (an unknown name or a non-finite value: no answer, as ArduPilot); RCMAP and the
  external-navigation sources change only what is answered (ArduPilot needs a reboot
  for them);
- the pilot (SITL's radio on UDP 5501: ``RcInput.pilot``): the receiver's sticks and
  the mode switch on channel 5 (``RC_Channel::read_mode_switch``: six positions,
  FLTMODE1..6 of copter.parm, a mode changes only when the position does);
- ALT_HOLD and LOITER, for a safety pilot (mode_althold.cpp, mode_loiter.cpp): the
  throttle stick is a climb rate (``Copter::get_pilot_desired_climb_rate``: THR_DZ
  around mid stick, PILOT_SPEED_UP); ALT_HOLD leans as STABILIZE, LOITER holds the
  position it was entered at (a PD here, stiff as ArduCopter's; its integrators are
  not modelled).

Signs are the firmware's (FRD: pitch positive nose up, roll positive right wing down).
The flight controller is pure: the caller steps it with ``dt`` and the airframe state.
"""

from collections import deque
from dataclasses import dataclass, fields, replace
import math

from pvtol_control.nodes.paramspec import ParamError
from pvtol_sim.airframe import Airframe
from pvtol_sim.firmware import ACCEPTED, DENIED, Firmware, WARNING
from pymavlink.dialects.v20 import ardupilotmega as mavlink

STABILIZE, ACRO, ALT_HOLD, GUIDED, LOITER, LAND, GUIDED_NOGPS = 0, 1, 2, 4, 5, 9, 20
PILOT_CLIMB_MODES = (ALT_HOLD, LOITER)
#: copter.parm's FLTMODE1..6 (CIRCLE, LAND, RTL, AUTO, LOITER, STABILIZE), channel 5
FLTMODES = (7, 9, 6, 3, 5, 0)
FLTMODE_CHANNEL = 5
PILOT_MODES = (STABILIZE, ACRO, ALT_HOLD, LOITER)   #: not ``is_autopilot()`` (mode.h)
#: The parameters the vehicle answers and takes beyond the flight controller's: copter.parm's
#: values (Tools/autotest/default_params/copter.parm), else the firmware's defaults
#: (ArduCopter/Parameters.cpp, config.h; AP_RCMapper, RC_Channels_VarInfo.h, AP_VisualOdom,
#: AP_NavEKF_Source, AP_GPS).  FS_GCS_ENABLE, FS_GCS_TIMEOUT and FS_THR_ENABLE come from the
#: vehicle parameters (fs_gcs_enable, ...); FLTMODE_CH and FLTMODE1..6 are the mode switch.
SITL_PARAMS = {'FS_THR_ENABLE': 1, 'FS_GCS_ENABLE': 0, 'FS_GCS_TIMEOUT': 5.0,
               'FLTMODE_CH': FLTMODE_CHANNEL,
               **{f'FLTMODE{i}': mode for i, mode in enumerate(FLTMODES, start=1)},
               'RCMAP_ROLL': 1, 'RCMAP_PITCH': 2, 'RCMAP_THROTTLE': 3, 'RCMAP_YAW': 4,
               'RC_OPTIONS': 32, 'VISO_TYPE': 0, 'EK3_SRC1_POSXY': 3, 'EK3_SRC1_VELXY': 3,
               'EK3_SRC1_POSZ': 1, 'EK3_SRC1_YAW': 1, 'GPS1_TYPE': 1, 'VISO_DELAY_MS': 10}
#: What docs/indoors.md sets for a tracker without GPS (``indoors``): the acceptance's
INDOOR_PARAMS = {'VISO_TYPE': 1, 'EK3_SRC1_POSXY': 6, 'EK3_SRC1_VELXY': 6, 'EK3_SRC1_POSZ': 6,
                 'GPS1_TYPE': 0, 'VISO_DELAY_MS': 15}
#: CopterParams field of each parameter PARAM_SET may change, with the field's unit
COPTER_FIELDS = {'MOT_THST_HOVER': ('mot_thst_hover', 1.0), 'ANGLE_MAX': ('angle_max_cd', 1.0),
                 'ATC_INPUT_TC': ('atc_input_tc', 1.0),
                 'ATC_ACCEL_P_MAX': ('atc_accel_max_cdss', 1.0),
                 'ATC_ANG_PIT_P': ('atc_ang_p', 1.0), 'ATC_ANGLE_BOOST': ('atc_angle_boost', 1.0),
                 'ACRO_RP_RATE': ('acro_rp_rate', 1.0), 'ACRO_RP_EXPO': ('acro_rp_expo', 1.0),
                 'ACRO_TRAINER': ('acro_trainer', 1.0), 'ACRO_BAL_PITCH': ('acro_bal', 1.0),
                 'ACRO_THR_MID': ('acro_thr_mid', 1.0), 'MOT_SPOOL_TIME': ('mot_spool_time', 1.0),
                 'GUID_OPTIONS': ('guid_options', 1.0), 'GUID_TIMEOUT': ('guid_timeout', 1.0),
                 'FS_OPTIONS': ('fs_options', 1.0), 'WPNAV_SPEED_UP': ('wpnav_speed_up', 0.01),
                 'WPNAV_SPEED_DN': ('wpnav_speed_dn', 0.01)}
RC_FIELDS = {'MIN': 'low', 'TRIM': 'trim', 'MAX': 'high', 'DZ': 'dead_zone', 'REVERSED': 'reverse'}
GCS_CHECK_PERIOD = 1.0 / 3.0  #: the GCS failsafe's check (three_hz_loop) [s]
FS_GCS_CONTINUE_PILOT = 16    #: FS_OPTIONS bit 4: continue in pilot-controlled modes on GCS
FS_CONTINUE_LANDING = 8       #: FS_OPTIONS bit 3
LOITER_KP, LOITER_KD = 1.0, 2.0     #: [1/s^2], [1/s] the position hold's PD
GUIDED_MODES = (GUIDED, GUIDED_NOGPS)
THRUST_AS_THRUST = 8          #: GUID_OPTIONS bit 3
CONTINUE_IF_GUIDED = 4        #: FS_OPTIONS bit 2: the radio failsafe leaves GUIDED alone


@dataclass(frozen=True)
class RcChannel:
    """An RC input channel's calibration (RCn_MIN, TRIM, MAX, DZ, REVERSED)."""

    low: int = 1000
    trim: int = 1500
    high: int = 2000
    dead_zone: int = 20
    reverse: bool = False


@dataclass(frozen=True)
class CopterParams:
    """The firmware parameters that shape the response (copter.parm / firmware defaults)."""

    roll: RcChannel = RcChannel()
    pitch: RcChannel = RcChannel()
    throttle: RcChannel = RcChannel(1000, 1000, 2000, 30)
    mot_thst_hover: float = 0.39         #: copter.parm (firmware default 0.35)
    angle_max_cd: float = 3000.0         #: ANGLE_MAX [cdeg]
    atc_input_tc: float = 0.15           #: ATC_INPUT_TC [s]
    atc_accel_max_cdss: float = 110000.0  #: ATC_ACCEL_P_MAX / R_MAX [cdeg/s^2]
    atc_ang_p: float = 4.5               #: ATC_ANG_PIT_P / RLL_P
    atc_angle_boost: bool = True         #: ATC_ANGLE_BOOST
    acro_rp_rate: float = 360.0          #: ACRO_RP_RATE [deg/s]
    acro_rp_expo: float = 0.3            #: ACRO_RP_EXPO
    acro_trainer: int = 2                #: ACRO_TRAINER (0 off, 1 levelling, 2 limited)
    acro_bal: float = 1.0                #: ACRO_BAL_PITCH / ROLL
    acro_thr_mid: float = 0.0            #: ACRO_THR_MID (0: use MOT_THST_HOVER)
    mot_spool_time: float = 0.5          #: MOT_SPOOL_TIME [s]
    guid_options: int = 0                #: GUID_OPTIONS (bit 3, 8: thrust is thrust)
    guid_timeout: float = 3.0            #: GUID_TIMEOUT [s]
    wpnav_speed_up: float = 2.5          #: WPNAV_SPEED_UP [m/s]
    wpnav_speed_dn: float = 1.5          #: WPNAV_SPEED_DN [m/s]
    fs_options: int = 16                 #: FS_OPTIONS (default 16, bit 4; bit 2, 4: guided)
    thr_dz: int = 100                    #: THR_DZ: the climb-rate dead band around mid stick
    pilot_speed_up: float = 2.5          #: PILOT_SPEED_UP [m/s] (PILOT_SPEED_DN 0: the same)

    def param_values(self, channels=(1, 2, 3)):
        """Return the parameters by firmware name, as PARAM_VALUE would carry them."""
        roll_n, pitch_n, thr_n = channels
        out = {'MOT_THST_HOVER': self.mot_thst_hover, 'ANGLE_MAX': self.angle_max_cd,
               'ATC_INPUT_TC': self.atc_input_tc, 'ATC_ACCEL_P_MAX': self.atc_accel_max_cdss,
               'ATC_ANG_PIT_P': self.atc_ang_p, 'ATC_ANGLE_BOOST': float(self.atc_angle_boost),
               'ACRO_RP_RATE': self.acro_rp_rate, 'ACRO_RP_EXPO': self.acro_rp_expo,
               'ACRO_TRAINER': float(self.acro_trainer), 'ACRO_BAL_PITCH': self.acro_bal,
               'ACRO_BAL_ROLL': self.acro_bal, 'ACRO_THR_MID': self.acro_thr_mid,
               'MOT_SPOOL_TIME': self.mot_spool_time, 'GUID_OPTIONS': float(self.guid_options),
               'GUID_TIMEOUT': self.guid_timeout, 'FS_OPTIONS': float(self.fs_options),
               'WPNAV_SPEED_UP': self.wpnav_speed_up * 100.0,
               'WPNAV_SPEED_DN': self.wpnav_speed_dn * 100.0}
        for n, ch in ((roll_n, self.roll), (pitch_n, self.pitch), (thr_n, self.throttle)):
            out.update({f'RC{n}_MIN': float(ch.low), f'RC{n}_TRIM': float(ch.trim),
                        f'RC{n}_MAX': float(ch.high), f'RC{n}_DZ': float(ch.dead_zone),
                        f'RC{n}_REVERSED': float(ch.reverse)})
        return out


def clamp(value, low, high):
    """Return ``value`` limited to [low, high]."""
    return low if value < low else high if value > high else value


def norm_input_dz(ch, pwm):
    """``RC_Channel::norm_input_dz``: a centred stick in [-1, 1], 0 in the dead zone."""
    dz_min = ch.trim - ch.dead_zone
    dz_max = ch.trim + ch.dead_zone
    sign = -1.0 if ch.reverse else 1.0
    if pwm < dz_min and dz_min > ch.low:
        ret = sign * (pwm - dz_min) / (dz_min - ch.low)
    elif pwm > dz_max and ch.high > dz_max:
        ret = sign * (pwm - dz_max) / (ch.high - dz_max)
    else:
        ret = 0.0
    return clamp(ret, -1.0, 1.0)


def throttle_control_in(ch, pwm):
    """``pwm_to_range_dz`` into the int16 ``control_in``: the throttle as 0..1000."""
    r_in = clamp(int(pwm), ch.low, ch.high)
    if ch.reverse:
        r_in = ch.high - (r_in - ch.low)
    low = ch.low + ch.dead_zone
    if r_in > low:
        return int(1000.0 * (r_in - low) / (ch.high - low))
    return 0


def throttle_mid(ch):
    """``RC_Channel::get_control_mid``: control_in at mid stick (integer arithmetic)."""
    r_in = (ch.low + ch.high) // 2
    low = ch.low + ch.dead_zone
    return 1000 * (r_in - low) // (ch.high - low)


def pilot_climb_rate(params, pwm):
    """``Copter::get_pilot_desired_climb_rate``: the climb rate [m/s] of RC3 ``pwm``."""
    control = clamp(throttle_control_in(params.throttle, pwm), 0, 1000)
    mid = throttle_mid(params.throttle)
    top, bottom = mid + params.thr_dz, mid - params.thr_dz
    if control < bottom:
        return params.pilot_speed_up * (control - bottom) / bottom
    if control > top:
        return params.pilot_speed_up * (control - top) / (1000.0 - top)
    return 0.0


def mode_switch_position(pwm):
    """``RC_Channel::read_mode_switch``: the switch position 0..5 of a channel 5 ``pwm``."""
    for position, top in enumerate((1230, 1360, 1490, 1620, 1749)):
        if pwm <= top:
            return position
    return 5


def pilot_throttle(ch, pwm, hover):
    """``Mode::get_pilot_desired_throttle``: throttle output in [0, 1] from the RC3 PWM."""
    mid = throttle_mid(ch)
    if mid <= 0:
        mid = 500
    control = clamp(throttle_control_in(ch, pwm), 0, 1000)
    if control < mid:
        t = control * 0.5 / mid
    else:
        t = 0.5 + (control - mid) * 0.5 / (1000 - mid)
    expo = clamp(-(hover - 0.5) / 0.375, -0.5, 1.0)
    return t * (1.0 - expo) + expo * t * t * t


def input_expo(x, expo):
    """``input_expo`` (AP_Math/control.cpp)."""
    x = clamp(x, -1.0, 1.0)
    if expo < 0.95:
        return (1.0 - expo) * x / (1.0 - expo * abs(x))
    return x


def sqrt_controller(error, p, second_ord_lim, dt):
    """``sqrt_controller`` (AP_Math/control.cpp), scalar form."""
    if second_ord_lim <= 0.0:
        rate = error * p
    elif p == 0.0:
        rate = math.copysign(math.sqrt(2.0 * second_ord_lim * abs(error)), error) \
            if error else 0.0
    else:
        linear = second_ord_lim / (p * p)
        if error > linear:
            rate = math.sqrt(2.0 * second_ord_lim * (error - linear / 2.0))
        elif error < -linear:
            rate = -math.sqrt(2.0 * second_ord_lim * (-error - linear / 2.0))
        else:
            rate = error * p
    if dt > 0.0:
        return clamp(rate, -abs(error) / dt, abs(error) / dt)
    return rate


def input_shaping_ang_vel(target, desired, accel_max, dt, input_tc=0.0):
    """``AC_AttitudeControl::input_shaping_ang_vel``: slew toward a rate."""
    if input_tc > 0.0:
        desired = target + sqrt_controller(desired - target, 1.0 / max(input_tc, 0.01),
                                           0.0, dt) * dt
    if accel_max > 0.0:
        step = accel_max * dt
        return clamp(desired, target - step, target + step)
    return desired


def input_shaping_angle(error, input_tc, accel_max, target_rate, dt, desired_rate=0.0):
    """``AC_AttitudeControl::input_shaping_angle``: the rate that closes an angle error."""
    desired = sqrt_controller(error, 1.0 / max(input_tc, 0.01), accel_max, dt) + desired_rate
    return input_shaping_ang_vel(target_rate, desired, accel_max, dt)


class Axis:
    """One roll/pitch axis: attitude target, attitude controller and rate loop."""

    def __init__(self, params, airframe):
        self.params = params
        self.airframe = airframe
        self.target = 0.0        #: attitude target [rad]
        self.target_rate = 0.0   #: target (feed-forward) rate [rad/s]

    @property
    def accel_max(self):
        """Return ATC_ACCEL_P_MAX in rad/s^2."""
        return math.radians(self.params.atc_accel_max_cdss / 100.0)

    def reset(self, angle):
        """``reset_target_and_rate``: the target jumps to the attitude, no rate."""
        self.target = angle
        self.target_rate = 0.0

    def angle_input(self, angle, dt, rate_ff=0.0):
        """``input_euler_angle_roll_pitch_euler_rate_yaw`` / ``input_quaternion`` (FF on)."""
        p = self.params
        self.target_rate = input_shaping_angle(angle - self.target, p.atc_input_tc,
                                               self.accel_max, self.target_rate, dt, rate_ff)
        self.target += self.target_rate * dt

    def rate_input(self, rate, dt):
        """``input_rate_bf_roll_pitch_yaw`` for this axis (ACRO_RP_RATE_TC 0)."""
        self.target_rate = input_shaping_ang_vel(self.target_rate, rate, self.accel_max, dt)
        self.target += self.target_rate * dt

    def acceleration(self, angle, rate, dt):
        """Angular acceleration [rad/s^2] the rate loop gives at (angle, rate)."""
        p, a = self.params, self.airframe
        limit = clamp(self.accel_max / 2.0, math.radians(40.0), math.radians(720.0))
        rate_target = self.target_rate + sqrt_controller(self.target - angle, p.atc_ang_p,
                                                         limit, dt)
        return clamp((rate_target - rate) / a.rate_tau, -a.accel_limit, a.accel_limit)


class GuidedTarget:
    """The guided attitude state (``guided_angle_state``): what the last message set."""

    def __init__(self, time, roll=0.0, pitch=0.0):
        self.time = time            #: update_time_ms [s]
        self.angles = (roll, pitch)  #: (roll, pitch) [rad], or None: fly ``rates``
        self.rates = (0.0, 0.0)     #: body (roll, pitch) rates [rad/s]
        self.use_thrust = False
        self.thrust = 0.0           #: throttle output [-1, 1] (use_thrust)
        self.climb = 0.0            #: climb rate [m/s] (not use_thrust)


def quaternion_is_unit(q):
    """``Quaternion::is_unit_length``: |1 - |q|^2| < 1e-3."""
    return abs(1.0 - sum(v * v for v in q)) < 1e-3


def quaternion_roll_pitch(q):
    """Return (roll, pitch) [rad] of a unit quaternion (w, x, y, z)."""
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(clamp(2.0 * (w * y - z * x), -1.0, 1.0))
    return roll, pitch


class ArduCopter:
    """The flight controller in STABILIZE, ACRO, GUIDED(_NOGPS) and LAND, stepped by the caller."""

    def __init__(self, params=None, airframe=None):
        self.params = params or CopterParams()
        self.airframe = airframe or Airframe()
        self.pitch = Axis(self.params, self.airframe)
        self.roll = Axis(self.params, self.airframe)
        self.mode = STABILIZE
        self.armed = False
        self.spool = 0.0              #: 0 shut down .. 1 throttle unlimited
        self.thrust = 0.0             #: thrust / weight the motors give
        self.output = 0.0             #: throttle output commanded [0, 1]
        self._nonzero_since = None
        self._zero_since = None
        self.time = 0.0
        self.land_speed = 0.5          #: LAND_SPEED [m/s]
        self.guided = GuidedTarget(0.0)
        self.attitude_targets = 0      #: SET_ATTITUDE_TARGET taken
        self.refused_targets = 0       #: refused (mode, bits, quaternion)

    def set_params(self, params):
        """Fly with ``params`` from now on (a PARAM_SET): the axes read them too."""
        self.params = self.pitch.params = self.roll.params = params

    def set_mode(self, mode, attitude=(0.0, 0.0)):
        """Enter ``mode``; the targets start at the attitude (guided: level, climb 0)."""
        if mode != self.mode:
            self.mode = mode
            self.roll.reset(attitude[0])
            self.pitch.reset(attitude[1])
            self.guided = GuidedTarget(self.time)     # angle_control_start

    def set_attitude_target(self, type_mask, q, rates, thrust):
        """
        Take a SET_ATTITUDE_TARGET; return whether it was used.

        ``q`` (w, x, y, z), ``rates`` body (roll, pitch, yaw) [rad/s], ``thrust`` as sent;
        the rules of ``handle_message_set_attitude_target``.
        """
        p = self.params
        if self.mode not in GUIDED_MODES:
            self.refused_targets += 1
            return False
        rate_bits = type_mask & 0b111
        attitude_ignored = bool(type_mask & 0b10000000)
        if (type_mask & 0b1000000 or rate_bits not in (0, 0b111)
                or (attitude_ignored and rate_bits)
                or not all(math.isfinite(v) for v in (*q, *rates, thrust))
                or not (attitude_ignored or quaternion_is_unit(q))):
            self.guided = GuidedTarget(self.time)     # mode_guided.init(true): level, climb 0
            self.refused_targets += 1
            return False
        g = GuidedTarget(self.time)
        g.angles = None if attitude_ignored else quaternion_roll_pitch(q)
        if rate_bits == 0:
            g.rates = (rates[0], rates[1])
        if p.guid_options & THRUST_AS_THRUST:
            g.use_thrust = True
            g.thrust = clamp(thrust, -1.0, 1.0)
        else:
            t = clamp(thrust, 0.0, 1.0)
            g.climb = (t - 0.5) * 2.0 * (p.wpnav_speed_up if t > 0.5 else p.wpnav_speed_dn)
        self.guided = g
        self.attitude_targets += 1
        return True

    def _guided_input(self, dt, climb_throttle):
        """``angle_control_run``: feed the axes; return (throttle, positive, boost)."""
        p, g = self.params, self.guided
        if self.time - g.time > p.guid_timeout:        # timeout: level, climb rate 0
            g.angles, g.rates, g.use_thrust, g.climb = (0.0, 0.0), (0.0, 0.0), False, 0.0
        if g.angles is None:
            self.roll.rate_input(g.rates[0], dt)
            self.pitch.rate_input(g.rates[1], dt)
        else:
            self.roll.angle_input(g.angles[0], dt, g.rates[0])
            self.pitch.angle_input(g.angles[1], dt, g.rates[1])
        if g.use_thrust:
            return g.thrust, g.thrust > 0.0, p.atc_angle_boost
        climb = clamp(g.climb, -p.wpnav_speed_dn, p.wpnav_speed_up)
        throttle = climb_throttle(climb) if climb_throttle is not None else 0.0
        return throttle, climb > 0.0 or self.spool >= 1.0, True

    def hover_param(self):
        """Return the curve's mid-stick throttle (``ModeAcro::throttle_hover`` in ACRO)."""
        p = self.params
        if self.mode == ACRO and p.acro_thr_mid > 0.0:
            return p.acro_thr_mid
        return p.mot_thst_hover

    def pilot_throttle(self, pwm):
        """Throttle output the pilot asks with ``pwm`` on RC3 (before boost and spool)."""
        return pilot_throttle(self.params.throttle, pwm, self.hover_param())

    def _acro_rate(self, axis, stick):
        p = self.params
        rate = math.radians(p.acro_rp_rate) * input_expo(stick, p.acro_rp_expo)
        if p.acro_trainer != 0:
            level_max = math.radians(30.0)
            angle = axis.target
            rate -= clamp(angle, -level_max, level_max) * p.acro_bal
            if p.acro_trainer == 2:
                limit = math.radians(p.angle_max_cd / 100.0)
                overshoot = math.radians(10.0)
                gain = math.radians(p.acro_rp_rate) / overshoot
                if angle > limit:
                    rate += sqrt_controller(limit - angle, gain, axis.accel_max, 0.0)
                elif angle < -limit:
                    rate += sqrt_controller(-limit - angle, gain, axis.accel_max, 0.0)
        return rate

    def update(self, dt, rc, attitude, rates, climb_throttle=None, hold=None):
        """
        Run one loop of ``dt`` s; return (thrust / weight, pitch accel, roll accel).

        ``rc``: (roll, pitch, throttle) PWM, None where there is no input; ``attitude``
        (roll, pitch) [rad] and ``rates`` (roll rate, pitch rate) [rad/s], FRD.
        ``climb_throttle(rate)``: the throttle output the climb-rate controller asks
        for ``rate`` [m/s] (LAND, guided without thrust, ALT_HOLD, LOITER); ``hold``:
        the (roll, pitch) [rad] that hold LOITER's position.
        """
        p, a = self.params, self.airframe
        self.time += dt
        roll_pwm, pitch_pwm, thr_pwm = rc
        if not self.armed:
            self.spool = 0.0
            self.output = 0.0
            self.roll.reset(attitude[0])
            self.pitch.reset(attitude[1])
        else:
            if self.mode == LAND:
                throttle = climb_throttle(-self.land_speed) if climb_throttle else 0.0
                self.roll.angle_input(0.0, dt)
                self.pitch.angle_input(0.0, dt)
                boost = True
                zero = False
            elif self.mode in GUIDED_MODES:
                throttle, positive, boost = self._guided_input(dt, climb_throttle)
                zero = not positive
                boost = boost and p.atc_angle_boost
            elif self.mode in PILOT_CLIMB_MODES:
                control = throttle_control_in(p.throttle, thr_pwm) if thr_pwm else 0
                zero = control <= 0
                climb = pilot_climb_rate(p, thr_pwm) if thr_pwm else 0.0
                throttle = climb_throttle(climb) if climb_throttle else 0.0
                amax = math.radians(min(p.angle_max_cd / 100.0, 85.0))
                if self.mode == LOITER and hold is not None:
                    roll_t, pitch_t = (clamp(a, -amax, amax) for a in hold)
                else:
                    roll_t = amax * norm_input_dz(p.roll, roll_pwm) if roll_pwm else 0.0
                    pitch_t = amax * norm_input_dz(p.pitch, pitch_pwm) if pitch_pwm else 0.0
                self.pitch.angle_input(pitch_t, dt)
                self.roll.angle_input(roll_t, dt)
                boost = p.atc_angle_boost
            else:
                control = throttle_control_in(p.throttle, thr_pwm) if thr_pwm else 0
                zero = control <= 0
                roll_s = norm_input_dz(p.roll, roll_pwm) if roll_pwm else 0.0
                pitch_s = norm_input_dz(p.pitch, pitch_pwm) if pitch_pwm else 0.0
                throttle = self.pilot_throttle(thr_pwm) if thr_pwm else 0.0
                if self.mode == ACRO:
                    self.roll.rate_input(self._acro_rate(self.roll, roll_s), dt)
                    self.pitch.rate_input(self._acro_rate(self.pitch, pitch_s), dt)
                    boost = False
                else:
                    amax = math.radians(min(p.angle_max_cd / 100.0, 85.0))
                    self.pitch.angle_input(amax * pitch_s, dt)
                    self.roll.angle_input(amax * roll_s, dt)
                    boost = p.atc_angle_boost
            if zero:
                if self._zero_since is None:
                    self._zero_since = self.time
            else:
                self._zero_since = None
            idle = self._zero_since is not None and self.time - self._zero_since > 0.4
            step = dt / max(p.mot_spool_time, 1e-3)
            self.spool = clamp(self.spool + (-step if idle else step), 0.0, 1.0)
            if idle:
                throttle = 0.0
                if self.spool <= 0.0:      # GROUND_IDLE: targets follow the attitude
                    self.roll.reset(attitude[0])
                    self.pitch.reset(attitude[1])
            if boost:                      # get_throttle_boosted
                cos_tilt = math.cos(attitude[0]) * math.cos(attitude[1])
                throttle = throttle * clamp(10.0 * cos_tilt, 0.0, 1.0) \
                    / clamp(cos_tilt, 0.1, 1.0)
            self.output = clamp(throttle, 0.0, 1.0) * self.spool
        wanted = self.output / a.hover_throttle
        self.thrust += (wanted - self.thrust) * (1.0 - math.exp(-dt / a.thrust_tau))
        if not self.armed:
            return self.thrust, 0.0, 0.0
        return (self.thrust, self.pitch.acceleration(attitude[1], rates[1], dt),
                self.roll.acceleration(attitude[0], rates[0], dt))


# ------------------------------------------------------------ the firmware's rules

MODE_NAMES = {STABILIZE: 'STABILIZE', ACRO: 'ACRO', ALT_HOLD: 'ALT_HOLD', LOITER: 'LOITER',
              LAND: 'LAND', GUIDED_NOGPS: 'GUIDED_NOGPS'}


def copter_params(values):
    """
    Return the CopterParams of validated vehicle parameter ``values``.

    Roll and pitch (RC1, RC2) share rc_min, rc_trim, rc_max and rc_dead_zone; the
    throttle (RC3) has its trim at rc_min and its own throttle_dead_zone.
    """
    centred = RcChannel(values['rc_min'], values['rc_trim'], values['rc_max'],
                        values['rc_dead_zone'])
    throttle = RcChannel(values['rc_min'], values['rc_min'], values['rc_max'],
                         values['throttle_dead_zone'])
    for name, ch in (('roll/pitch', centred), ('throttle', throttle)):
        if not ch.low < ch.trim + ch.dead_zone < ch.high and name != 'throttle':
            raise ParamError(f'{name}: rc_trim and rc_dead_zone do not fit in rc_min..rc_max')
        if not ch.low + ch.dead_zone < ch.high:
            raise ParamError(f'{name}: the dead zone covers rc_min..rc_max')
    return CopterParams(
        roll=centred, pitch=centred, throttle=throttle,
        mot_thst_hover=values['mot_thst_hover'], angle_max_cd=values['angle_max_deg'] * 100.0,
        acro_trainer=values['acro_trainer'], guid_options=values['guid_options'],
        guid_timeout=values['guid_timeout'], fs_options=values['fs_options'])


def flight_controller(config, params, airframe):
    """Return an ArduCopter in the boot ``config.mode`` (the mode switch), LAND_SPEED set."""
    copter = ArduCopter(params, airframe)
    copter.mode = ACRO if config.mode == 'acro' else STABILIZE
    copter.land_speed = config.land_speed
    return copter


class RcInput:
    """
    The RC input the firmware reads: the GCS's overrides over an optional receiver.

    ``config``: gcs_system_id, system_id, rc_override_time, rc_latency and rc_receiver;
    ``params``: the channels' calibration (the receiver's sticks at rest).  It counts
    and logs the overrides it takes (``accepted``, ``rejected``, ``log``) and reports
    each throttle override or release to ``log_event(now, kind, detail)``.  The GCS's
    system id and RC_OVERRIDE_TIME start at the config's and follow PARAM_SET
    (``gcs_system_id``, ``override_time``).
    """

    ROLL, PITCH, THROTTLE = 1, 2, 3   #: RCMAP defaults

    def __init__(self, config, params, log_event):
        self.config = config
        self.params = params
        self.log_event = log_event
        self.accepted = 0
        self.rejected = 0
        self.log = deque(maxlen=10000)   #: (time, sender system id, 18 values)
        #: the pilot's radio (SITL's UDP 5501): channel -> PWM over the sticks at rest
        self.pilot = {}
        self._pending = deque()      #: (apply time, channel, pwm or 0)
        self._overrides = {}         #: channel -> (pwm, time set)
        self._live = False           #: whether the throttle override was in force
        self.gcs_system_id = config.gcs_system_id   #: MAV_GCS_SYSID
        self.override_time = config.rc_override_time   #: RC_OVERRIDE_TIME [s]

    def handle(self, msg, now):
        """Take an RC_CHANNELS_OVERRIDE (``handle_rc_channels_override``); True if taken."""
        cfg = self.config
        if msg.get_srcSystem() != self.gcs_system_id \
                or msg.target_system not in (0, cfg.system_id):
            self.rejected += 1
            return False
        self.accepted += 1
        values = tuple(getattr(msg, f'chan{i}_raw') for i in range(1, 19))
        throttle = values[self.THROTTLE - 1]
        if throttle != 65535:
            self.log_event(now, 'release' if throttle == 0 else 'override')
        self.log.append((now, msg.get_srcSystem(), values))
        for i, value in enumerate(values, start=1):
            if i <= 8:
                if value == 65535:
                    continue
                pwm = value
            else:
                if value in (0, 65535):
                    continue
                pwm = 0 if value == 65534 else value
            self._pending.append((now + cfg.rc_latency, i, pwm))
        return True

    def clear_overrides(self):
        """Drop every override, pending ones too (``RC_Channels::clear_overrides``)."""
        self._pending.clear()
        self._overrides.clear()

    def pwm(self, channel, now):
        """Return the PWM of ``channel`` in force at ``now``: override, receiver, or None."""
        pwm = self.override(channel, now)
        return self._receiver(channel) if pwm is None else pwm

    def override(self, channel, now):
        """Return the override PWM of ``channel`` not yet expired (RC_OVERRIDE_TIME), or None."""
        self._apply_pending(now)
        entry = self._overrides.get(channel)
        timeout = self.override_time
        if entry is None or timeout == 0.0:
            return None
        pwm, t = entry
        if timeout > 0.0 and now - t >= timeout:
            return None
        return pwm

    def note_expiry(self, now):
        """Report the throttle override expiring (RC_OVERRIDE_TIME), once each time."""
        live = self.override(self.THROTTLE, now) is not None
        if self._live and not live and self.THROTTLE in self._overrides:
            self.log_event(now, 'override_expired',
                           f'RC_OVERRIDE_TIME {self.override_time:g} s')
        self._live = live

    def _receiver(self, channel):
        """Return the radio's PWM of ``channel``: the pilot's, or the sticks at rest; None."""
        if not (self.config.rc_receiver or self.config.rc_in_port):
            return None
        if channel in self.pilot:
            return self.pilot[channel]
        p = self.params
        return {self.ROLL: p.roll.trim, self.PITCH: p.pitch.trim,
                self.THROTTLE: p.throttle.low, FLTMODE_CHANNEL: 1800}.get(channel)

    def _apply_pending(self, now):
        while self._pending and self._pending[0][0] <= now + 1e-12:
            t, channel, pwm = self._pending.popleft()
            if pwm == 0:
                self._overrides.pop(channel, None)
            else:
                self._overrides[channel] = (pwm, t)


class LandDetector:
    """In LAND, armed: disarm after more than a second on the ground (land_detector.cpp)."""

    def __init__(self):
        self._since = None

    def update(self, now, copter, body):
        """Return True when it has just disarmed ``copter`` (``body``: the airframe)."""
        if copter.mode != LAND or not copter.armed:
            return False
        if not body.on_ground():
            self._since = None
        elif self._since is None:
            self._since = now
        elif now - self._since > 1.0:      # the land detector's second
            copter.armed = False
            self._since = None
            return True
        return False


class ArduPilotFirmware(Firmware):
    """ArduCopter's rules around its flight controller (see the module doc)."""

    NAMES = MODE_NAMES
    copter_params = staticmethod(copter_params)

    def __init__(self, config, params, airframe, body, host):
        super().__init__(flight_controller(config, params, airframe), config, body, host)
        self.rc = RcInput(config, params, host.log_event)
        self.lander = LandDetector()
        self._rc_lost_since = None
        self._switch = None          #: the mode switch's last position
        self._loiter_at = None       #: LOITER's position: (x, y) [m]
        #: the parameters answered beyond the flight controller's (``SITL_PARAMS``)
        self.store = dict(SITL_PARAMS, FS_GCS_ENABLE=config.fs_gcs_enable,
                          FS_GCS_TIMEOUT=config.fs_gcs_timeout,
                          FS_THR_ENABLE=config.fs_thr_enable)
        self.gcs_seen = None         #: when the GCS was last heard (sysid_mygcs_seen)
        self.gcs_failsafe = False    #: the GCS failsafe in force
        self._gcs_check_at = None    #: the GCS failsafe's next check (3 Hz)

    def heartbeat(self):
        """Return (MAV_AUTOPILOT_ARDUPILOTMEGA, the mode number)."""
        return mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, self.copter.mode

    def mode_command(self, msg, now):
        """DO_SET_MODE: param2 is the mode number."""
        mode = int(msg.param2) if math.isfinite(msg.param2) else -1
        return ACCEPTED if self.set_mode(mode, 'GCS') else DENIED

    def land_command(self, now):
        """NAV_LAND: switch to LAND."""
        return ACCEPTED if self.set_mode(LAND, 'GCS') else DENIED

    def rc_override(self, msg, now):
        """RC_CHANNELS_OVERRIDE: the RC input takes it (``RcInput.handle``); the GCS is heard."""
        if self.rc.handle(msg, now):
            self.gcs_seen = now

    def gcs_heartbeat(self, system, now):
        """Hear the GCS in a HEARTBEAT from ``system`` if that is MAV_GCS_SYSID."""
        if system == self.rc.gcs_system_id:
            self.gcs_seen = now

    def manual_control(self, msg, now):
        """MANUAL_CONTROL: not modelled, ignored (ArduPilot turns it into overrides)."""

    def prearm_refusal(self, now):
        """LAND does not arm; GCS arming in guided skips the sticks; else throttle at zero."""
        copter = self.copter
        if copter.mode == LAND:
            return 'Arm: Mode not armable'
        if copter.mode in GUIDED_MODES:       # GCS arming, no stick checks
            return None
        throttle = self.rc.pwm(self.rc.THROTTLE, now)
        if throttle is None:
            return 'PreArm: no RC input (throttle)'
        if throttle_control_in(copter.params.throttle, throttle) > 0:
            return 'Arm: Throttle too high'
        return None

    def clear_failsafes(self):
        """Forget the failsafes and the RC loss (on arming)."""
        super().clear_failsafes()
        self._rc_lost_since = None

    def _mode_switch(self, now):
        """Follow the pilot's mode switch (FLTMODE_CH): a new position selects its FLTMODE."""
        channel = int(self.store['FLTMODE_CH'])
        pwm = self.rc.pwm(channel, now) if channel > 0 else None
        if pwm is None:
            return
        position = mode_switch_position(pwm)
        if self._switch is not None and position != self._switch:
            self.set_mode(int(self.store[f'FLTMODE{position + 1}']), 'RC')
        self._switch = position

    def position_hold(self):
        """Return LOITER's (roll, pitch) [rad] toward where it was entered, or None."""
        if self.copter.mode != LOITER:
            self._loiter_at = None
            return None
        x, vx = self.body.plant.ros_state()[:2]
        y, vy, _ = self.body.cross_state()
        if self._loiter_at is None:
            self._loiter_at = (x, y)
        ax = -(LOITER_KP * (x - self._loiter_at[0]) + LOITER_KD * vx)
        ay = -(LOITER_KP * (y - self._loiter_at[1]) + LOITER_KD * vy)
        g = 9.80665
        return math.atan(ay / g), -math.atan(ax / g)    # FRD: nose down accelerates +x

    def inputs(self, now):
        """Return the sticks in force; the GCS failsafe; the radio failsafe (RC_FS_TIMEOUT)."""
        self._mode_switch(now)
        self._gcs_check(now)
        rc, copter = self.rc, self.copter
        throttle = rc.pwm(rc.THROTTLE, now)
        rc.note_expiry(now)
        if throttle is None and copter.armed and copter.mode != LAND \
                and self.store['FS_THR_ENABLE'] != 0:
            if self._rc_lost_since is None:
                self._rc_lost_since = now
                self.host.log_event(now, 'rc_lost', 'no RC input (overrides gone, no receiver)')
            if now - self._rc_lost_since >= self.config.rc_fs_timeout \
                    and self.failsafe != 'radio':
                self.failsafe = 'radio'
                if copter.mode in GUIDED_MODES \
                        and copter.params.fs_options & CONTINUE_IF_GUIDED:
                    self.host.statustext('Radio Failsafe - Continuing Guided Mode', WARNING)
                else:
                    self.set_mode(LAND, 'Radio Failsafe')
        elif throttle is not None:
            self._rc_lost_since = None
            if self.failsafe == 'radio':
                self.failsafe = ''
        return (rc.pwm(rc.ROLL, now), rc.pwm(rc.PITCH, now), throttle)

    def land_detector(self, now):
        """In LAND, a second on the ground disarms (``LandDetector``)."""
        if self.lander.update(now, self.copter, self.body):
            self.host.statustext('Land complete: disarmed')

    def _gcs_check(self, now):
        """``failsafe_gcs_check`` at 3 Hz: FS_GCS_TIMEOUT after the GCS was last heard."""
        if self._gcs_check_at is not None and now < self._gcs_check_at:
            return
        self._gcs_check_at = now + GCS_CHECK_PERIOD
        if self.store['FS_GCS_ENABLE'] == 0 or self.gcs_seen is None:
            return
        late = now - self.gcs_seen > self.store['FS_GCS_TIMEOUT']
        if not late and self.gcs_failsafe:
            self.gcs_failsafe = False
            if self.failsafe == 'gcs':
                self.failsafe = ''
            self.host.statustext('GCS Failsafe Cleared', WARNING)
        elif late and not self.gcs_failsafe:
            self.gcs_failsafe = True
            self._gcs_failsafe_on(now)

    def _gcs_failsafe_on(self, now):
        """``failsafe_gcs_on_event``: clear the overrides, then what the mode allows."""
        copter, options = self.copter, self.copter.params.fs_options
        self.rc.clear_overrides()
        self.host.log_event(now, 'gcs_failsafe', f'FS_GCS_ENABLE {self.store["FS_GCS_ENABLE"]:g}')
        if not copter.armed:
            self.host.statustext('GCS Failsafe', WARNING)
            return
        self.failsafe = self.failsafe or 'gcs'
        if self.body.on_ground() and copter.mode != LAND:      # should_disarm_on_failsafe
            copter.armed = False
            self.host.statustext('GCS Failsafe - Disarming', WARNING)
        elif copter.mode == LAND:
            self.host.statustext('GCS Failsafe - Continuing Landing' if options &
                                 FS_CONTINUE_LANDING else 'GCS Failsafe', WARNING)
        elif options & FS_GCS_CONTINUE_PILOT and copter.mode in PILOT_MODES:
            self.host.statustext('GCS Failsafe - Continuing Pilot Control', WARNING)
        else:
            self.host.statustext('GCS Failsafe', WARNING)
            self.set_mode(LAND, 'GCS Failsafe')

    def indoors(self):
        """Take INDOOR_PARAMS: the EKF on the tracker's ODOMETRY, no GPS."""
        self.store.update(INDOOR_PARAMS)

    def vision_settings(self):
        """Return (VISO_TYPE not 0, VISO_DELAY_MS [s])."""
        return self.store['VISO_TYPE'] != 0, self.store['VISO_DELAY_MS'] * 1e-3

    def param_values(self):
        """``CopterParams.param_values`` with RC1-3, MAV_GCS_SYSID, RC_OVERRIDE_TIME, the store."""
        rc = self.rc
        values = self.copter.params.param_values((rc.ROLL, rc.PITCH, rc.THROTTLE))
        values['MAV_GCS_SYSID'] = float(rc.gcs_system_id)
        values['RC_OVERRIDE_TIME'] = rc.override_time
        values.update({name: float(value) for name, value in self.store.items()})
        return values

    def set_param(self, name, msg):
        """
        PARAM_SET (``handle_param_set``): set ``name`` to ``msg.param_value``; its new value.

        None (no answer) for a name it does not have or a value that is not finite.
        Integer parameters are rounded (``AP_Param::set_float``).
        """
        value = msg.param_value
        if not math.isfinite(value):
            return None
        rc, copter = self.rc, self.copter
        if name == 'MAV_GCS_SYSID':
            rc.gcs_system_id = int(round(value))
        elif name == 'RC_OVERRIDE_TIME':
            rc.override_time = float(value)
        elif name in COPTER_FIELDS:
            field, unit = COPTER_FIELDS[name]
            kind = {f.name: f.type for f in fields(CopterParams)}[field]
            new = value * unit
            new = bool(new) if kind is bool else int(round(new)) if kind is int else float(new)
            copter.set_params(replace(copter.params, **{field: new}))
        elif name[:2] == 'RC' and '_' in name and name[2:name.index('_')].isdigit() \
                and name.split('_', 1)[1] in RC_FIELDS:
            number, kind = int(name[2:name.index('_')]), name.split('_', 1)[1]
            axes = {rc.ROLL: 'roll', rc.PITCH: 'pitch', rc.THROTTLE: 'throttle'}
            if number not in axes:
                return None
            channel = getattr(copter.params, axes[number])
            new = bool(value) if kind == 'REVERSED' else int(round(value))
            params = replace(copter.params, **{axes[number]: replace(
                channel, **{RC_FIELDS[kind]: new})})
            copter.set_params(params)
            rc.params = params
        elif name in self.store:
            self.store[name] = float(value) if name == 'FS_GCS_TIMEOUT' else int(round(value))
        else:
            return None
        return self.param_values()[name]
