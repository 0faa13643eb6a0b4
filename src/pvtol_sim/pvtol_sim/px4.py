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
What PX4 (main of 2026-03-02) does, for the MAVLink vehicle simulator (``autopilot: px4``).

Written from PX4's source (paths under src/ of PX4-Autopilot 02e73e3b6f), never from
the bridge's encoder (``pvtol_bridge.manual_control``, ``attitude_target``), so that a
closed loop between the two can disagree the way PX4 would; the airframe is PX4's SIH
quad (``SIH_AIRFRAME``), with the constants that the source does not fix measured on
PX4 SITL with SIH (``airframe.Airframe``, the numbers there).

The flight controller (``Px4Copter``), per axis (pitch, and roll for the out-of-plane
motion), small angles:

- MANUAL_CONTROL (``mavlink/mavlink_receiver.cpp`` ``handle_message_manual_control``):
  pitch = x / 1000 (positive nose *down*), roll = y / 1000, yaw = r / 1000, throttle
  = z / 500 - 1; an axis out of range reads 0 (z < 0 is mid stick).  With
  COM_RC_IN_MODE 0 or 4 it is not the RC; the stream is valid for COM_RC_LOSS_T
  (``manual_control/ManualControlSelector.cpp``);
- STABILIZED (``mc_att_control/mc_att_control_main.cpp`` ``generate_attitude_setpoint``
  and ``throttle_curve``): tilt = (roll, -pitch) * MPC_MAN_TILT_MAX, the vector's norm
  limited; thrust through MPC_THR_CURVE 0: piecewise linear through (-1, m), (0, h),
  (1, MPC_THR_MAX), m slewed at 0.05 /s to 0 while landed and MPC_MANTHR_MIN in the air,
  h slewed at 0.05 /s from MPC_THR_HOVER to the hover-thrust estimate once that is
  valid, the whole capped by 0 for COM_SPOOLUP_TIME after arming and then by a value
  rising at 0.5 /s; no angle boost;
- ACRO (``mc_rate_control/MulticopterRateControl.cpp``): rates = (roll, -pitch) *
  MC_ACRO_R_MAX / P_MAX through ``superexpo``; thrust = (throttle + 1) / 2;
- OFFBOARD (``handle_message_set_attitude_target``): only with MAV_FWDEXTSP, addressed
  to us or 0 (system *and* component); every message with an attitude or the roll and
  pitch rates is the offboard stream in any mode; the setpoint is taken only in
  OFFBOARD: a quaternion flown by the attitude loop, or rates by the rate loop (a rate
  left NaN is not controlled); the thrust straight to the mixer;
- the attitude loop (``AttitudeControl.cpp``): rate = MC_PITCH_P (4) * error, limited
  to MC_PITCHRATE_MAX (220 deg/s); the rate loop and the motors are one first-order
  lag ``Airframe.rate_tau`` (measured) with a bound on the angular acceleration;
- the hover-thrust estimator (``mc_hover_thrust_estimator``): runs armed and in the air
  (not landed, more than 1 m up), is valid ``hte_valid_after`` s later (measured), and
  then is the true hover thrust, within MPC_THR_HOVER -+ HTE_THR_RANGE;
- AUTO modes and POSCTL (``flight_mode_manager``, ``mc_pos_control``): level with the
  horizontal velocity braked, a PI climb-rate loop on MPC_THR_HOVER / the estimate:
  LAND at MPC_LAND_SPEED (MPC_LAND_CRWL below 1 m), Hold and POSCTL at 0 (POSCTL: the
  throttle stick's climb rate), RTL up at 1 m/s to RTL_RETURN_ALT, then LAND.  These
  are sketches of PX4's, enough to see what a failsafe does, not its trajectories.

Around it, PX4's rules as the vehicle meets them over MAVLink (``Px4Firmware``):

- modes (``commander/px4_custom_mode.h``): the HEARTBEAT's custom_mode is main << 16 |
  sub << 24, autopilot PX4; DO_SET_MODE takes param2 main and param3 sub and is
  acknowledged twice (``mavlink_receiver.cpp`` 0 at once, then ``Commander.cpp`` the
  result): armed, a mode that cannot run (STABILIZED, ACRO, ALTCTL, POSCTL without the
  sticks, OFFBOARD without its stream; ``ModeUtil/mode_requirements.cpp``) is refused
  with 1 (TEMPORARILY_REJECTED); disarmed every mode is taken; NAV_LAND is AUTO.LAND;
- arming (``Commander::arm``): a mode that needs the sticks needs them, STABILIZED
  and ACRO with the throttle low (< -0.8: "Arming denied: high throttle"), OFFBOARD
  its stream; disarming is refused unless landed (or forced);
- the land detector (``land_detector/MulticopterLandDetector.cpp``): maybe landed with
  the thrust at most MPC_MANTHR_MIN + 0.01 (AUTO.LAND: the PI's), still, on the
  ground; landed 1/3 s later, not landed at once; "Takeoff detected" when landed
  goes false; disarmed after COM_DISARM_LAND (2 s) landed after a take-off, after
  COM_SPOOLUP_TIME + COM_DISARM_PRFLT (11 s) without one (``handleAutoDisarm``);
- failsafes (``commander/failsafe/failsafe.cpp``, ``framework.cpp``): the sticks seen
  while armed and then lost for COM_RC_LOSS_T, in any mode (COM_RCL_EXCEPT 0) but
  AUTO.LAND (which only warns): NAV_RCL_ACT 2 (Return) after COM_FAIL_ACT_T (5 s) of
  Hold ("Failsafe activated: entering Hold for 5 seconds"); the offboard stream lost
  for COM_OF_LOSS_T in OFFBOARD: COM_OBL_RC_ACT 0, 1, 2 (POSCTL, ALTCTL, STABILIZED)
  with the sticks, else the RC-loss action (``Failsafe::checkModeFallback``); 3 RTL, 4
  AUTO.LAND, 5 Hold; Return and Land also when the RC-loss Hold began in OFFBOARD (they
  take precedence over Hold, ``framework.h``; 6 and 7, Terminate and Disarm, are not
  modelled: the RC-loss action); sticks that move faster than COM_RC_STICK_OV (30 %/s, 0.1 s
  filtered, ``MovingDiff.hpp``) in an AUTO mode: POSCTL ("Pilot took over using
  sticks", COM_RC_OVERRIDE bit 0);
- streams: EXTENDED_SYS_STATE's landed state, ATTITUDE_TARGET (the attitude setpoint
  and its thrust, ``streams/ATTITUDE_TARGET.hpp``);
- PARAM_VALUE: PX4's names, integers sent bytewise (``mavlink_parameters.cpp``);
  PARAM_SET only addressed to our own system id, its type that of the parameter
  (INT32 bytewise, REAL32), else no answer (PX4's PARAM_ERROR is not modelled);
- RC_CHANNELS_OVERRIDE: counted as ``ardupilot.RcInput`` takes it, never flown.

Signs are the firmware's (FRD: pitch positive nose up, roll positive right wing down).
"""

from dataclasses import dataclass, fields, replace
import math
import struct

from pvtol_control.core import frames
from pvtol_sim import ardupilot
from pvtol_sim.firmware import ACCEPTED, DENIED, Firmware, UNSUPPORTED, WARNING
from pymavlink.dialects.v20 import ardupilotmega as mavlink

MANUAL, ALTCTL, POSCTL, ACRO, OFFBOARD, STABILIZED = (m << 16 for m in (1, 2, 3, 5, 6, 7))
AUTO = 4
LOITER, RTL, LAND = ((AUTO << 16) | (sub << 24) for sub in (3, 5, 6))
NAMES = {MANUAL: 'MANUAL', ALTCTL: 'ALTCTL', POSCTL: 'POSCTL', ACRO: 'ACRO',
         OFFBOARD: 'OFFBOARD', STABILIZED: 'STABILIZED', LOITER: 'AUTO.LOITER',
         RTL: 'AUTO.RTL', LAND: 'AUTO.LAND'}
MODES = {name: mode for mode, name in NAMES.items()}
MANUAL_THRUST = (MANUAL, STABILIZED, ACRO)     #: the modes where the throttle is thrust
NEEDS_STICKS = (MANUAL, STABILIZED, ACRO, ALTCTL, POSCTL)
TEMPORARILY_REJECTED = mavlink.MAV_RESULT_TEMPORARILY_REJECTED

#: The vehicle parameters of PX4's SIH quad (airframe 10040_sihsim_quadx, sih_params.c)
#: and of PX4's EKF2 on it, where they differ from the vehicle simulator's defaults (SITL's
#: quad): 1 kg on four 5 N rotors (hover thrust 1.0 * 9.808 / 20 = 0.490), a linear drag
#: SIH_KDV 1.0 N/(m/s) on the velocity in the world frame (``generate_force_and_torques``),
#: not on the air through the rotors; no creep off the ground (the ground cancels a net
#: downward force: ``equations_of_motion``).  Measured on SIH (2026-12-18): the hover
#: attitude (pitch -1.5, roll 0.3 degrees), and PX4's EKF2 against SIH's ground truth
#: (HIL_STATE_QUATERNION) in four 95 s flights: LOCAL_POSITION_NED's horizontal velocity
#: off by 0.12-0.33 m/s rms (correlated over 3-5 s), its horizontal position by
#: 0.08-0.22 m (3-5 s), the vertical velocity by 0.09 m/s (correlated over 1.3 s: the
#: noise's one correlation time here is the horizontal's).  The position's error is not
#: modelled here (``horizontal_position_error`` 0): as an independent random walk of
#: 0.15 m it made the simulated flights drift 2.6 m where the SITL flights drifted 0.8,
#: so it would test a harsher estimator than PX4's, not PX4's.  EKF2's pitch against the
#: truth (three flights): off by -1.6 to +0.4 degrees on average (boot to boot), around
#: that by 0.46-0.82 degrees std correlated over 8-11 s.  ATTITUDE's pitch rate against
#: the truth's (vehicle_angular_velocity and its ground truth, in the ulog of a 95 s
#: flight on the tracker, 2026-12-22): 0.035 rad/s rms, mostly above 2 Hz (``rate_noise``,
#: white here).  EKF2's pitch is that gyro integrated: the AHRS here integrates the rate
#: error it reports, leaking over ``ahrs_wander_tc`` 10 s, which wanders 0.6 degrees
#: (``Body.gyro_error``; 2026-12-21 the wander was an independent ``ahrs_pitch_wander_deg``
#: 0.6, under which the bridge's correction rate could not have helped).  With GPS, EKF2's
#: velocity follows its own tilt error until GPS corrects it, which hides the force from
#: the bridge's estimate longer than here (SIH's hold 0.15-0.28 m, docs/px4.md).
SIH_AIRFRAME = {'hover_throttle': 0.4904, 'rate_tau': 0.05, 'thrust_tau': 0.05,
                'drag': 1.0, 'vertical_drag': 1.0, 'quadratic_drag': 0.0,
                'drag_through_rotors': False, 'ground_zone': 0.0,
                'ahrs_pitch_bias_deg': -1.5, 'ahrs_roll_bias_deg': 0.3,
                'ahrs_pitch_wander_deg': 0.0, 'ahrs_wander_tc': 10.0,
                'velocity_noise': 0.09, 'horizontal_velocity_noise': 0.25,
                'vision_velocity_noise': 0.05,
                'velocity_noise_tc': 3.5, 'position_noise': 0.005,
                'horizontal_position_error': 0.0, 'position_error_tc': 4.0,
                'attitude_noise': 0.0005, 'rate_noise': 0.035,
                'cross_disturbance': 0.0, 'cross_gust': 0.0}


@dataclass(frozen=True)
class Px4Params:
    """PX4's parameters that shape the response (defaults of main, 2026-03-02; SITL's start-up)."""

    mpc_thr_hover: float = 0.5        #: MPC_THR_HOVER
    mpc_thr_curve: int = 0            #: MPC_THR_CURVE (0: rescale to the estimate)
    mpc_manthr_min: float = 0.08      #: MPC_MANTHR_MIN
    mpc_thr_max: float = 1.0          #: MPC_THR_MAX
    mpc_thr_min: float = 0.12         #: MPC_THR_MIN
    mpc_man_tilt_max: float = 35.0    #: MPC_MAN_TILT_MAX [deg]
    mc_pitch_p: float = 4.0           #: MC_PITCH_P (and MC_ROLL_P)
    mc_pitchrate_max: float = 220.0   #: MC_PITCHRATE_MAX (and ROLL) [deg/s]
    mc_acro_p_max: float = 100.0      #: MC_ACRO_P_MAX (and R) [deg/s]
    mc_acro_y_max: float = 100.0      #: MC_ACRO_Y_MAX [deg/s]
    mc_acro_expo: float = 0.0         #: MC_ACRO_EXPO
    mc_acro_supexpo: float = 0.0      #: MC_ACRO_SUPEXPO
    com_spoolup_time: float = 1.0     #: COM_SPOOLUP_TIME [s]
    com_rc_in_mode: int = 1           #: COM_RC_IN_MODE (SITL's rcS: 1, MAVLink only)
    com_rc_loss_t: float = 0.5        #: COM_RC_LOSS_T [s]
    nav_rcl_act: int = 2              #: NAV_RCL_ACT (2: Return)
    com_rcl_except: int = 0           #: COM_RCL_EXCEPT
    com_fail_act_t: float = 5.0       #: COM_FAIL_ACT_T [s]
    com_of_loss_t: float = 1.0        #: COM_OF_LOSS_T [s]
    com_obl_rc_act: int = 0           #: COM_OBL_RC_ACT (0: Position)
    com_rc_override: int = 1          #: COM_RC_OVERRIDE (bit 0: auto modes)
    com_rc_stick_ov: float = 30.0     #: COM_RC_STICK_OV [%]
    com_disarm_land: float = 2.0      #: COM_DISARM_LAND [s]
    com_disarm_prflt: float = 10.0    #: COM_DISARM_PRFLT [s]
    mpc_land_speed: float = 0.7       #: MPC_LAND_SPEED [m/s]
    mpc_land_crwl: float = 0.3        #: MPC_LAND_CRWL [m/s]
    hte_thr_range: float = 0.2        #: HTE_THR_RANGE
    mav_fwdextsp: int = 1             #: MAV_FWDEXTSP
    rtl_return_alt: float = 30.0      #: RTL_RETURN_ALT [m] (rc.mc_defaults)
    man_deadzone: float = 0.1         #: MAN_DEADZONE
    ekf2_ev_ctrl: int = 0             #: EKF2_EV_CTRL (external vision fusion bits)
    ekf2_hgt_ref: int = 1             #: EKF2_HGT_REF (1: GPS)
    ekf2_ev_delay: float = 0.0        #: EKF2_EV_DELAY [ms]
    ekf2_gps_ctrl: int = 7            #: EKF2_GPS_CTRL
    ekf2_mag_type: int = 0            #: EKF2_MAG_TYPE (0 automatic, 5 none)

    def param_values(self):
        """Return them by PX4's names (ints stay int: PX4 sends those bytewise)."""
        out = {}
        for name, value in vars(self).items():
            out[name.upper()] = value
        out['MC_ROLL_P'] = self.mc_pitch_p
        out['MC_ROLLRATE_MAX'] = self.mc_pitchrate_max
        out['MC_ACRO_R_MAX'] = self.mc_acro_p_max
        out['MC_ACRO_EXPO_Y'] = 0.0
        out['MC_ACRO_SUPEXPOY'] = 0.0
        return out


def px4_params(values):
    """Return the Px4Params of validated vehicle parameter ``values``."""
    return Px4Params(mpc_thr_hover=values['mpc_thr_hover'],
                     mpc_man_tilt_max=values['mpc_man_tilt_max'],
                     com_rc_loss_t=values['com_rc_loss_t'],
                     com_of_loss_t=values['com_of_loss_t'],
                     com_rcl_except=values['com_rcl_except'])


def clamp(value, low, high):
    """Return ``value`` limited to [low, high]."""
    return low if value < low else high if value > high else value


def superexpo(x, expo, superexpo_):
    """``math::superexpo`` (lib/mathlib/math/Functions.hpp)."""
    x = clamp(x, -1.0, 1.0)
    e = clamp(expo, 0.0, 1.0)
    g = clamp(superexpo_, 0.0, 0.99)
    return ((1.0 - e) * x + e * x * x * x) * (1.0 - g) / (1.0 - abs(x) * g)


def interpolate3(x, ys):
    """``math::interpolateNXY`` at x in [-1, 1] through (-1, y0), (0, y1), (1, y2)."""
    x = clamp(x, -1.0, 1.0)
    y0, y1, y2 = ys
    return y0 + (x + 1.0) * (y1 - y0) if x <= 0.0 else y1 + x * (y2 - y1)


class Slew:
    """``SlewRate``: a value that moves toward its target at most ``rate`` per second."""

    def __init__(self, rate, value=0.0):
        self.rate = rate
        self.value = value

    def update(self, target, dt):
        """Step toward ``target``; return the value."""
        step = self.rate * dt
        self.value += clamp(target - self.value, -step, step)
        return self.value


class ManualInput:
    """The sticks as PX4 holds them: the last valid MANUAL_CONTROL and when it came."""

    def __init__(self):
        self.time = None
        self.roll = self.pitch = self.yaw = 0.0
        self.throttle = -1.0
        self._diff = [0.0, 0.0, 0.0, 0.0]     #: MovingDiff's filtered rates of change
        self._last = None                    #: (time, roll, pitch, yaw, throttle)

    def valid(self, now, timeout):
        """Whether a sample arrived within ``timeout`` (COM_RC_LOSS_T)."""
        return self.time is not None and now < self.time + timeout

    def take(self, msg, now):
        """Decode one MANUAL_CONTROL (``handle_message_manual_control``)."""
        self.pitch = msg.x / 1000.0 if -1000 <= msg.x <= 1000 else 0.0
        self.roll = msg.y / 1000.0 if -1000 <= msg.y <= 1000 else 0.0
        self.throttle = msg.z / 500.0 - 1.0 if 0 <= msg.z <= 1000 else 0.0
        self.yaw = msg.r / 1000.0 if -1000 <= msg.r <= 1000 else 0.0
        values = (self.roll, self.pitch, self.yaw, self.throttle)
        if self._last is not None and now > self._last[0]:
            dt = now - self._last[0]
            alpha = dt / (0.1 + dt)                   # AlphaFilter, tau 0.1 s
            for i, (v, old) in enumerate(zip(values, self._last[1:])):
                self._diff[i] += alpha * ((v - old) / dt - self._diff[i])
        self._last = (now, *values)
        self.time = now

    def moving(self, threshold):
        """``sticks_moving``: any axis changing faster than ``threshold`` per second."""
        return any(abs(d) > threshold for d in self._diff)


class Axis:
    """One roll/pitch axis: the attitude loop's P, the rate loop as a first-order lag."""

    def __init__(self, params, airframe):
        self.params = params
        self.airframe = airframe
        self.rate_sp = 0.0

    def attitude(self, target, angle):
        """Set the rate setpoint of the attitude loop for ``target`` (``AttitudeControl``)."""
        p = self.params
        limit = math.radians(p.mc_pitchrate_max)
        self.rate_sp = clamp(p.mc_pitch_p * (target - angle), -limit, limit)

    def acceleration(self, rate):
        """Return the angular acceleration [rad/s^2] the rate loop gives at ``rate``."""
        a = self.airframe
        return clamp((self.rate_sp - rate) / a.rate_tau, -a.accel_limit, a.accel_limit)


class Px4Copter:
    """PX4's multicopter controllers in the modes the vehicle simulator flies (module doc)."""

    def __init__(self, params, airframe, mode=STABILIZED):
        self.params = params
        self.airframe = airframe
        self.mode = mode
        self.armed = False
        self.armed_at = None
        self.time = 0.0
        self.pitch = Axis(params, airframe)
        self.roll = Axis(params, airframe)
        self.thrust = 0.0             #: thrust / weight the motors give
        self.output = 0.0             #: collective thrust commanded [0, 1]
        self.minimum = Slew(0.05, 0.0)                   #: m of STABILIZED's curve
        self.centre = Slew(0.05, params.mpc_thr_hover)   #: h of STABILIZED's curve
        self.maximum = Slew(0.5, 0.0)                    #: the spool-up cap
        self.landed = True
        self.maybe_landed = True
        self.in_air_since = None       #: the hover-thrust estimator runs from then
        self.offboard = None           #: the setpoint flown in OFFBOARD (attitude or rates)
        self.attitude_setpoint = None  #: (roll, pitch, thrust) reported (ATTITUDE_TARGET)
        self.attitude_targets = 0      #: SET_ATTITUDE_TARGET taken in OFFBOARD
        self.refused_targets = 0       #: not (mode, target, MAV_FWDEXTSP)
        self._climb_i = 0.0
        self._last_setpoint = None     #: the last attitude setpoint flown

    def set_mode(self, mode, attitude=(0.0, 0.0)):
        """
        Enter ``mode`` (the climb loop's integrator restarts).

        OFFBOARD flies the last attitude setpoint until its first own one arrives
        (mc_att_control keeps the newest ``vehicle_attitude_setpoint``).
        """
        if mode != self.mode:
            self.mode = mode
            self._climb_i = 0.0
            if mode == OFFBOARD:
                last = self._last_setpoint
                self.offboard = None if last is None else ('attitude', *last)

    # ------------------------------------------------------------- estimator

    def hover_estimate(self):
        """Return the hover-thrust estimate in force, or None while it is not valid."""
        p = self.params
        if self.in_air_since is None or self.time - self.in_air_since < \
                self.airframe.hte_valid_after:
            return None
        return clamp(self.airframe.hover_throttle, max(p.mpc_thr_hover - p.hte_thr_range, 0.0),
                     min(p.mpc_thr_hover + p.hte_thr_range, 0.9))

    def hover_thrust(self):
        """Return the hover thrust the position controller uses (the estimate, or the param)."""
        estimate = self.hover_estimate()
        return self.params.mpc_thr_hover if estimate is None else estimate

    # ---------------------------------------------------------------- modes

    def _stabilized(self, sticks, attitude):
        p = self.params
        tilt_max = math.radians(p.mpc_man_tilt_max)
        v = (sticks.roll * tilt_max, -sticks.pitch * tilt_max)
        norm = math.hypot(*v)
        if norm > tilt_max:
            v = (v[0] * tilt_max / norm, v[1] * tilt_max / norm)
        self.roll.attitude(v[0], attitude[0])
        self.pitch.attitude(v[1], attitude[1])
        centre = p.mpc_thr_hover if p.mpc_thr_curve == 2 else self.centre.value
        if p.mpc_thr_curve == 1:
            thrust = self.minimum.value + (sticks.throttle + 1.0) / 2.0 \
                * (p.mpc_thr_max - self.minimum.value)
        else:
            thrust = interpolate3(sticks.throttle, (self.minimum.value, centre, p.mpc_thr_max))
        thrust = min(thrust, self.maximum.value)
        self.attitude_setpoint = (v[0], v[1], thrust)
        return thrust

    def _acro(self, sticks):
        p = self.params
        rmax = math.radians(p.mc_acro_p_max)
        self.roll.rate_sp = superexpo(sticks.roll, p.mc_acro_expo, p.mc_acro_supexpo) * rmax
        self.pitch.rate_sp = superexpo(-sticks.pitch, p.mc_acro_expo, p.mc_acro_supexpo) * rmax
        return (sticks.throttle + 1.0) / 2.0

    def _offboard(self, attitude):
        sp = self.offboard
        if sp is None:                       # OFFBOARD without a setpoint yet: level, idle
            self.roll.attitude(0.0, attitude[0])
            self.pitch.attitude(0.0, attitude[1])
            return 0.0
        kind, a, b, thrust = sp
        if kind == 'attitude':
            self.roll.attitude(a, attitude[0])
            self.pitch.attitude(b, attitude[1])
            self.attitude_setpoint = (a, b, thrust)
        else:
            self.roll.rate_sp = a if math.isfinite(a) else self.roll.rate_sp
            self.pitch.rate_sp = b if math.isfinite(b) else self.pitch.rate_sp
        return thrust

    def _auto(self, dt, climb, vz, velocity, attitude):
        """Level with the velocity braked, a PI on the climb rate (module docstring)."""
        vx, vy = velocity
        limit = math.radians(20.0)
        # FRD: a nose-up pitch brakes a forward motion, a left roll a rightward one
        self.pitch.attitude(clamp(math.atan(1.0 * vx / frames.GRAVITY), -limit, limit),
                            attitude[1])
        self.roll.attitude(clamp(-math.atan(1.0 * vy / frames.GRAVITY), -limit, limit),
                           attitude[0])
        error = climb - vz
        self._climb_i = clamp(self._climb_i + 1.0 * error * dt, -3.0, 3.0)
        accel = 4.0 * error + self._climb_i
        cos_tilt = max(math.cos(attitude[0]) * math.cos(attitude[1]), 0.5)
        thrust = self.hover_thrust() * (1.0 + accel / frames.GRAVITY) / cos_tilt
        thrust = clamp(thrust, self.params.mpc_thr_min, self.params.mpc_thr_max)
        self.attitude_setpoint = (0.0, 0.0, thrust)
        return thrust

    # ----------------------------------------------------------------- loop

    def update(self, dt, sticks, attitude, rates, vz, velocity, height):
        """
        Run one loop of ``dt`` s; return (thrust / weight, pitch accel, roll accel), FRD.

        ``sticks``: the ManualInput in force (or None without a valid stream);
        ``attitude`` (roll, pitch) and ``rates`` FRD; ``vz`` [m/s, up]; ``velocity``
        (forward, right) [m/s]; ``height`` above the ground [m] (SIH's range sensor).
        """
        p, a = self.params, self.airframe
        self.time += dt
        mode = self.mode
        self.attitude_setpoint = None
        if not self.armed:
            output = 0.0
            self.roll.rate_sp = self.pitch.rate_sp = 0.0
            self.maximum.value = 0.0
        else:
            spooled = self.time - self.armed_at > p.com_spoolup_time
            if spooled:
                self.maximum.update(1.0, dt)
            else:
                self.maximum.value = 0.0
            self.minimum.update(0.0 if self.landed else p.mpc_manthr_min, dt)
            estimate = self.hover_estimate()
            self.centre.update(p.mpc_thr_hover if estimate is None else estimate, dt)
            if mode in (STABILIZED, MANUAL):
                output = self._stabilized(sticks, attitude) if sticks else 0.0
            elif mode == ACRO:
                output = self._acro(sticks) if sticks else 0.0
            elif mode == OFFBOARD:
                output = self._offboard(attitude)
            else:
                climb = 0.0
                if mode == LAND:
                    climb = -(p.mpc_land_crwl if height < 1.0 else p.mpc_land_speed)
                elif mode == RTL:
                    climb = 1.0
                elif mode in (POSCTL, ALTCTL) and sticks is not None:
                    s = sticks.throttle
                    dz = p.man_deadzone
                    s = 0.0 if abs(s) < dz else (s - math.copysign(dz, s)) / (1.0 - dz)
                    climb = s * (3.0 if s > 0.0 else 1.5)   # MPC_Z_VEL_MAX_UP / _DN
                output = self._auto(dt, climb, vz, velocity, attitude)
                if mode == LAND and self.landed:
                    output = 0.0
                if not spooled:
                    output = 0.0
        if self.attitude_setpoint is not None:
            self._last_setpoint = self.attitude_setpoint
        self.output = clamp(output, 0.0, 1.0) if math.isfinite(output) else 0.0
        wanted = self.output / a.hover_throttle
        self.thrust += (wanted - self.thrust) * (1.0 - math.exp(-dt / a.thrust_tau))
        if not self.armed:
            return self.thrust, 0.0, 0.0
        return (self.thrust, self.pitch.acceleration(rates[1]),
                self.roll.acceleration(rates[0]))


def flight_controller(config, params, airframe):
    """Return a Px4Copter in the boot ``config.mode`` (where the pilot left it)."""
    return Px4Copter(params, airframe, ACRO if config.mode == 'acro' else STABILIZED)


class Px4Firmware(Firmware):
    """PX4's rules around its controllers (see the module doc)."""

    NAMES = NAMES
    copter_params = staticmethod(px4_params)
    BYTEWISE = True        #: PARAM_VALUE carries integers bytewise
    #: SIH's downward range sensor, DISTANCE_SENSOR's (min, max) [m]: SIH_DISTSNSR_MIN 0 and
    #: _MAX 100, exact (height / cos(tilt)), published at 50 Hz (``simulator_sih``)
    RANGE_SENSOR = (0.0, 100.0)

    def __init__(self, config, params, airframe, body, host):
        super().__init__(flight_controller(config, params, airframe), config, body, host)
        self.params = params
        self.rc = ardupilot.RcInput(config, ardupilot.CopterParams(), host.log_event)
        self.sticks = ManualInput()
        self._offboard_at = None       #: when the last offboard setpoint came
        self._sticks_while_armed = False   #: MANUAL_CONTROL seen since arming
        self._failsafe_since = None    #: when the RC-loss Hold began
        self._failsafe_from = None     #: the mode the RC-loss Hold began in
        self._maybe_since = None
        self._landed_since = None
        self._taken_off = False
        self.warnings = []

    # ------------------------------------------------------------- inputs

    def sticks_valid(self, now):
        """Whether MANUAL_CONTROL is PX4's RC now (COM_RC_IN_MODE, COM_RC_LOSS_T)."""
        p = self.params
        return p.com_rc_in_mode not in (0, 4) and self.sticks.valid(now, p.com_rc_loss_t)

    def offboard_valid(self, now):
        """Whether the offboard stream is alive (``offboardCheck.cpp``, COM_OF_LOSS_T)."""
        return self._offboard_at is not None and now < self._offboard_at + \
            self.params.com_of_loss_t

    def manual_control(self, msg, now):
        """MANUAL_CONTROL: PX4's sticks (``ManualInput.take``)."""
        if self.params.com_rc_in_mode in (0, 4):
            return
        self.sticks.take(msg, now)
        if self.copter.armed:
            self._sticks_while_armed = True

    def attitude_target(self, msg, now):
        """SET_ATTITUDE_TARGET (``handle_message_set_attitude_target``)."""
        copter = self.copter
        if not self.params.mav_fwdextsp or msg.target_component not in (0, 1):
            copter.refused_targets += 1
            return
        mask = msg.type_mask
        attitude = not mask & 128
        rates = not mask & 1 and not mask & 2
        if not (attitude or rates):
            copter.refused_targets += 1
            return
        self._offboard_at = now
        if copter.mode != OFFBOARD:
            copter.refused_targets += 1
            return
        thrust = 0.0 if mask & 64 else msg.thrust
        if attitude:
            q = tuple(msg.q)
            norm = math.sqrt(sum(v * v for v in q))
            if not (math.isfinite(norm) and norm > 0.0):
                copter.refused_targets += 1
                return
            roll, pitch = ardupilot.quaternion_roll_pitch(tuple(v / norm for v in q))
            copter.offboard = ('attitude', roll, pitch, thrust)
        else:
            roll = msg.body_roll_rate if not mask & 1 else math.nan
            pitch = msg.body_pitch_rate if not mask & 2 else math.nan
            copter.offboard = ('rates', roll, pitch, thrust)
        copter.attitude_targets += 1

    def rc_override(self, msg, now):
        """RC_CHANNELS_OVERRIDE: counted as ArduPilot's RC input takes it, never flown."""
        self.rc.handle(msg, now)

    # -------------------------------------------------------------- modes

    def heartbeat(self):
        """Return (MAV_AUTOPILOT_PX4, main << 16 | sub << 24)."""
        return mavlink.MAV_AUTOPILOT_PX4, self.copter.mode

    def can_run(self, mode, now):
        """Whether ``mode`` can run now (``mode_requirements.cpp``, ``modeCheck.cpp``)."""
        if mode in NEEDS_STICKS:
            return self.sticks_valid(now)
        if mode == OFFBOARD:
            return self.offboard_valid(now)
        return True

    def mode_command(self, msg, now):
        """DO_SET_MODE: the receiver's ack 0 first, then the commander's (module doc)."""
        self.host.command_ack(mavlink.MAV_CMD_DO_SET_MODE, ACCEPTED)
        if not (math.isfinite(msg.param2) and math.isfinite(msg.param3)):
            return DENIED
        main, sub = int(msg.param2), int(msg.param3)
        mode = (main << 16) | (sub << 24 if main == AUTO else 0)
        if mode not in NAMES:
            return UNSUPPORTED
        if self.copter.armed and not self.can_run(mode, now):
            self.host.statustext(f'Switching to {NAMES[mode]} is currently not available',
                                 mavlink.MAV_SEVERITY_CRITICAL)
            return TEMPORARILY_REJECTED
        self._failsafe_since = None
        self.failsafe = ''
        self.set_mode(mode, 'GCS')
        return ACCEPTED

    def land_command(self, now):
        """NAV_LAND: AUTO.LAND ("Landing at current position")."""
        self._failsafe_since = None
        self.set_mode(LAND, 'Landing at current position')
        return ACCEPTED

    # -------------------------------------------------------------- arming

    def prearm_refusal(self, now):
        """Return why arming is refused: the mode's requirements, STABILIZED's low throttle."""
        mode = self.copter.mode
        if not self.can_run(mode, now):
            return 'Arming denied: Resolve system health failures first'
        if mode in MANUAL_THRUST and self.sticks.throttle >= -0.8:
            return 'Arming denied: high throttle'
        return None

    def arm_command(self, arm, force, now):
        """Arm (``prearm_refusal``); disarm only landed unless forced (``Commander::disarm``)."""
        copter = self.copter
        if not arm:
            if not copter.armed:
                return ACCEPTED
            if not (force or copter.landed or copter.maybe_landed):
                self.host.statustext('Disarming denied: not landed',
                                     mavlink.MAV_SEVERITY_CRITICAL)
                return DENIED
            self._disarm('Disarmed by external command')
            return ACCEPTED
        if copter.armed:
            return ACCEPTED
        refusal = self.prearm_refusal(now)
        if refusal is not None:
            self.host.statustext(refusal, mavlink.MAV_SEVERITY_CRITICAL)
            return DENIED
        copter.armed = True
        copter.armed_at = copter.time
        self.clear_failsafes()
        self._sticks_while_armed = self.sticks_valid(now)
        self._taken_off = False
        self._landed_since = None
        self.host.statustext('Armed by external command')
        return ACCEPTED

    def _disarm(self, why):
        copter = self.copter
        copter.armed = False
        copter.in_air_since = None
        self.host.statustext(why)
        self.host.log_event(self.host.now, 'disarm', why)

    def clear_failsafes(self):
        """Forget the failsafes (on arming)."""
        super().clear_failsafes()
        self._failsafe_since = None

    # ---------------------------------------------------------- failsafes

    def _failsafes(self, now):
        """RC loss, offboard loss and the pilot's sticks (module docstring)."""
        p, copter = self.params, self.copter
        if not copter.armed:
            return
        mode = copter.mode
        sticks = self.sticks_valid(now)
        act = p.com_obl_rc_act
        if mode == OFFBOARD and not self.offboard_valid(now):
            manual = {0: POSCTL, 1: ALTCTL, 2: STABILIZED}.get(act)
            if sticks and manual is not None:
                self.failsafe = 'offboard'
                self.set_mode(manual, f'Failsafe: offboard loss, {NAMES[manual]}')
                return
            if act in (3, 4, 5):
                self.failsafe = 'offboard'
                target = {3: RTL, 4: LAND, 5: LOITER}[act]
                self.set_mode(target, f'Failsafe: offboard loss, {NAMES[target]}')
                return
            self._rc_loss(now)
            return
        if self.failsafe == 'rc' and self._failsafe_from == OFFBOARD and act in (3, 4) \
                and mode == LOITER and not self.offboard_valid(now):
            self.failsafe = 'offboard'      # Return and Land take precedence over Hold
            target = RTL if act == 3 else LAND
            self.set_mode(target, f'Failsafe: offboard loss, {NAMES[target]}')
            return
        if not sticks and self._sticks_while_armed and not p.com_rcl_except:
            if mode == LAND:
                if self.failsafe != 'rc':
                    self.failsafe = 'rc'
                    self.host.statustext('Manual control lost: already landing', WARNING)
                return
            self._rc_loss(now)
            return
        if sticks and mode in (LOITER, RTL, LAND) and p.com_rc_override & 1 \
                and self._failsafe_since is None \
                and self.sticks.moving(0.01 * p.com_rc_stick_ov):
            self.set_mode(POSCTL, 'Pilot took over using sticks')
        if self.failsafe == 'rc' and mode == LOITER and self._failsafe_since is not None \
                and now - self._failsafe_since >= p.com_fail_act_t:
            self.set_mode(RTL, 'Failsafe: Return')

    def _rc_loss(self, now):
        p = self.params
        if self.failsafe != 'rc':
            self.failsafe = 'rc'
            self._failsafe_since = now
            self._failsafe_from = self.copter.mode
            self.host.statustext(f'Failsafe activated: entering Hold for '
                                 f'{int(p.com_fail_act_t)} seconds', WARNING)
            self.set_mode(LOITER, 'Failsafe: manual control lost')
        elif self.copter.mode == LOITER and now - self._failsafe_since >= p.com_fail_act_t:
            if p.nav_rcl_act == 2:
                self.set_mode(RTL, 'Failsafe: Return')
            elif p.nav_rcl_act == 3:
                self.set_mode(LAND, 'Failsafe: Land')

    # ------------------------------------------------------ land detector

    def land_detector(self, now):
        """Maybe landed, landed, take-off and the auto-disarms (module docstring)."""
        p, copter, body = self.params, self.copter, self.body
        if not copter.armed:
            copter.landed = copter.maybe_landed = True
            self._maybe_since = None
            return
        if copter.mode in (MANUAL, STABILIZED, ACRO, OFFBOARD):
            low = copter.output <= p.mpc_manthr_min + 0.01
        else:           # climb-rate control: ground contact needs a commanded descent
            low = copter.mode == LAND
        still = abs(body.climb_rate()) < (0.25 * (2.5 if copter.landed else 1.0))
        on_ground = body.plant.ros_state()[2] < 0.05
        copter.maybe_landed = low and still and on_ground
        if copter.maybe_landed:
            if self._maybe_since is None:
                self._maybe_since = now
        else:
            self._maybe_since = None
        was = copter.landed     # the hysteresis delays false -> true only
        copter.landed = copter.maybe_landed and (was or now - self._maybe_since >= 1.0 / 3.0)
        if was and not copter.landed:
            self.host.statustext('Takeoff detected')
            self._taken_off = True
        elif copter.landed and not was:
            self.host.statustext('Landing detected')
        if copter.landed:
            copter.in_air_since = None
            if self._landed_since is None:
                self._landed_since = now
        else:
            self._landed_since = None
            if copter.in_air_since is None and body.plant.ros_state()[2] > 1.0:
                copter.in_air_since = copter.time
        if self._taken_off:
            if self._landed_since is not None and now - self._landed_since >= p.com_disarm_land:
                self._disarm('Disarmed: landing')
        elif copter.time - copter.armed_at >= p.com_spoolup_time + p.com_disarm_prflt:
            self._disarm('Disarmed: preflight inaction')

    def landed(self):
        """Return what the land detector says (EXTENDED_SYS_STATE: on the ground)."""
        return self.copter.landed

    # ------------------------------------------------------------ streams

    def indoors(self):
        """EKF2 on external vision only (position, height, velocity, yaw), no GPS nor compass."""
        self.params = replace(self.params, ekf2_ev_ctrl=15, ekf2_hgt_ref=3, ekf2_gps_ctrl=0,
                              ekf2_ev_delay=15.0, ekf2_mag_type=5)

    def vision_settings(self):
        """Return (EKF2_EV_CTRL bit 0, EKF2_EV_DELAY [s])."""
        return bool(self.params.ekf2_ev_ctrl & 1), self.params.ekf2_ev_delay * 1e-3

    def param_values(self):
        """PX4's parameters by name (``Px4Params.param_values``)."""
        return self.params.param_values()

    def set_param(self, name, msg):
        """
        PARAM_SET (``mavlink_parameters.cpp``): our system id only, the parameter's type.

        An integer comes bytewise in the float field (MAV_PARAM_TYPE_INT32); returns the
        new value, or None (no answer) for another target, a type mismatch, a name it
        does not have (the aliases MC_ROLL_P, ... included) or a value not finite.
        """
        if msg.target_system != self.config.system_id:
            return None
        kinds = {f.name.upper(): f for f in fields(Px4Params)}
        spec = kinds.get(name)
        if spec is None:
            return None
        if spec.type is int:
            if msg.param_type != mavlink.MAV_PARAM_TYPE_INT32:
                return None
            value = struct.unpack('<i', struct.pack('<f', msg.param_value))[0]
        else:
            if msg.param_type != mavlink.MAV_PARAM_TYPE_REAL32 \
                    or not math.isfinite(msg.param_value):
                return None
            value = float(msg.param_value)
        params = replace(self.params, **{spec.name: value})
        copter = self.copter
        self.params = copter.params = copter.pitch.params = copter.roll.params = params
        return value

    def attitude_target_report(self):
        """Return (roll, pitch, thrust) of the attitude setpoint (ATTITUDE_TARGET), or None."""
        return self.copter.attitude_setpoint

    # --------------------------------------------------------------- loop

    def step(self, now, dt):
        """Run one loop of ``dt`` s; return (thrust / weight, pitch accel, roll accel), FRD."""
        copter, body = self.copter, self.body
        self.rc.note_expiry(now)
        self.land_detector(now)
        self._failsafes(now)
        _, vx, z, vz, _, _ = body.plant.ros_state()
        velocity = (vx, body.cross_state()[1])
        sticks = self.sticks if self.sticks_valid(now) else None
        thrust, pitch_acc, roll_acc = copter.update(dt, sticks, body.ahrs_attitude(),
                                                    body.rates(), vz, velocity, max(z, 0.0))
        if not (math.isfinite(thrust) and math.isfinite(pitch_acc) and math.isfinite(roll_acc)):
            return 0.0, 0.0, 0.0
        return thrust, pitch_acc, roll_acc


__all__ = ['Px4Firmware', 'Px4Copter', 'Px4Params', 'NAMES', 'MODES', 'SIH_AIRFRAME']
