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
A MAVLink vehicle simulator: a firmware model and an airframe behind a UDP endpoint.

It stands in for a real autopilot, so it models the autopilot and never the bridge's
own mapping: the bridge has to find out the truth through the protocol, as it must on
a real vehicle.  Three parts, each in its module:

- the firmware, after ``autopilot``: ``ardupilot`` (the default: what ArduCopter 4.7
  does, written from the firmware's source: the sticks through its attitude loops and
  throttle curve, the RC overrides, the radio failsafe, arming, GUIDED_NOGPS's attitude
  targets) or ``px4`` (what PX4 main of 2026-03-02 does, written from its source:
  MANUAL_CONTROL in STABILIZED and ACRO with PX4's throttle curve and hover-thrust
  estimate, OFFBOARD's attitude targets, its mode acks, land detector and failsafes);
  both in the shape of ``firmware.Firmware``;
- the airframe, ``airframe``: the SITL quad's constants (measured on SITL; with
  ``autopilot: px4`` PX4's SIH quad's, ``px4.SIH_AIRFRAME``, for every parameter the
  files and overrides leave unset) and its physics: model (2) in the plane, on its
  legs on the ground, the ground zone's creep, drag, the cross-plane axis and its
  disturbance, the AHRS's bias (the place for
  SITL's wind model);
- this module, the wiring: the parameters (``VEHICLE_PARAMS``, the
  ``pvtol_mavlink_vehicle`` section), the link, each message handed to the firmware,
  the telemetry streams, the event log and the command line.

The wiring, as facts.md and the firmware's source give it:

- HEARTBEAT at 1 Hz with the armed flag and the firmware's autopilot and custom mode;
- each message is handed to the firmware: RC_CHANNELS_OVERRIDE as it comes (the
  firmware checks sender and target; one from ``gcs_system_id`` pins a listening link
  to its sender), the others only when addressed to our system id or to 0:
  SET_ATTITUDE_TARGET, MANUAL_CONTROL, COMMAND_LONG (arm/disarm, 400: 21196 in param2
  forces a disarm; DO_SET_MODE, 176; NAV_LAND, 21; each acknowledged),
  PARAM_REQUEST_READ (answered with PARAM_VALUE for the parameters the firmware
  models) and PARAM_SET (SITL's SIM_WIND_*, else the firmware's ``set_param``: the
  new value echoed in PARAM_VALUE; each PARAM_SET is kept in ``param_sets``); every
  HEARTBEAT goes to the firmware (ArduPilot's GCS failsafe hears its GCS by them);
- ATTITUDE, LOCAL_POSITION_NED and EXTENDED_SYS_STATE (landed or in the air) only at
  the intervals SET_MESSAGE_INTERVAL (511) asks (none by default, like SRn_ rates of
  0), and ATTITUDE_TARGET where the firmware has an attitude setpoint (PX4), in
  NED/FRD, with small noise like SITL's EKF outputs; the flight plane lies
  along the heading ``yaw``; DISTANCE_SENSOR (facing down, the true height over
  cos(tilt)) where the firmware has a range sensor (``RANGE_SENSOR``: PX4's SIH);
- optional MAVLink 2 signing: with a key, unsigned frames are dropped by the parser;
- the event log (``events``, ``--event-log``): each override, release and attitude
  target that reaches the firmware, each mode change and RC loss, each override
  expiring, the GCS failsafe and each parameter a PARAM_SET changed.

The link is the bridge's transport (``pvtol_bridge.link``: a pymavlink connection,
signing, defensive parsing); nothing else of the bridge is used, and the firmware and
airframe modules import nothing of it.

Its defaults make a bridge that trusts MOT_THST_HOVER and feeds u2 to the pitch stick
fail the way it failed on SITL: it climbs far above the setpoint and its pitch stick
limit-cycles (``test/test_vehicle_adapter.py`` keeps that so).

Pure timing: ``poll(now)`` and ``step(now)`` take the time from the caller, so the
same object runs in real time (``main``) or in lockstep with the bridge, faster than
real time (``pvtol_sim.mavlink_runner``).  Run it alone with
``python -m pvtol_sim.mavlink_vehicle`` (no ROS needed).
"""

import argparse
from collections import deque
from dataclasses import dataclass, replace
import functools
import json
import math
import operator
import os
import random
import socket
import struct
import sys
import time

from pvtol_bridge.link import LinkError, load_signing_key, MavlinkLink
from pvtol_control.nodes.configfiles import find_config
from pvtol_control.nodes.paramspec import build, defaults, load_params_file, ParamError, ParamSpec
from pvtol_control.nodes.paramspec import validate
from pvtol_sim import ardupilot, px4
from pvtol_sim.airframe import Airframe, Body, markov_step
from pvtol_sim.params import NODE_NAME as SIM_NODE, SIM_PARAMS
from pvtol_sim.plant import SimConfig
from pvtol_sim.vision import VisionInput

os.environ.setdefault('MAVLINK20', '1')

from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402, I100

NODE_NAME = 'pvtol_mavlink_vehicle'

#: The firmware of each ``autopilot``.
FIRMWARES = {'ardupilot': ardupilot.ArduPilotFirmware, 'px4': px4.Px4Firmware}
FORCE_MAGIC = 21196
_AF = Airframe()
_CP = ardupilot.CopterParams()

#: SITL's wind parameters a PARAM_SET may change in flight -> the wind.WindConfig field.
SIM_WIND_PARAMS = {'SIM_WIND_SPD': 'speed', 'SIM_WIND_DIR': 'direction',
                   'SIM_WIND_TURB': 'turbulence', 'SIM_WIND_TC': 'tc', 'SIM_WIND_T': 'wind_type',
                   'SIM_WIND_T_ALT': 'type_alt'}


def _param_name(param_id):
    """Return a PARAM_* message's param_id as text, without its padding."""
    if isinstance(param_id, bytes):
        param_id = param_id.decode('ascii', errors='replace')
    return param_id.rstrip('\x00')


VEHICLE_PARAMS = (
    ParamSpec('url', 'udpout:127.0.0.1:14550',
              'pymavlink connection (like SITL: udpout to where the GCS listens)',
              read_only=True),
    ParamSpec('system_id', 1, 'our MAVLink system id (SYSID_THISMAV)', 1, 254, read_only=True),
    ParamSpec('component_id', 1, 'our MAVLink component id', 1, 255, read_only=True),
    ParamSpec('gcs_system_id', 255, 'overrides are accepted only from this system '
              '(SYSID_MYGCS / MAV_GCS_SYSID)', 1, 255),
    ParamSpec('autopilot', 'ardupilot', 'the firmware whose rules the vehicle follows: '
              'ardupilot (ArduCopter 4.7) or px4 (PX4 main of 2026-03-02 on its SIH quad)',
              read_only=True, choices=('ardupilot', 'px4')),
    ParamSpec('com_of_loss_t', 1.0, 'px4: COM_OF_LOSS_T, OFFBOARD needs a setpoint this '
              'recent to be entered, and fails safe when the stream stops this long [s]',
              0.1, 60.0),
    ParamSpec('mpc_thr_hover', 0.5, "px4: MPC_THR_HOVER, STABILIZED's mid stick until the "
              'hover-thrust estimate is valid (SIH hovers at 0.490)', 0.1, 0.9),
    ParamSpec('mpc_man_tilt_max', 35.0, 'px4: MPC_MAN_TILT_MAX [deg]', 5.0, 80.0),
    ParamSpec('com_rc_loss_t', 0.5, 'px4: COM_RC_LOSS_T, MANUAL_CONTROL is lost after this '
              'long [s]', 0.1, 60.0),
    ParamSpec('com_rcl_except', 0, 'px4: COM_RCL_EXCEPT (bit 1 auto modes, bit 2 offboard: '
              'no RC-loss failsafe there)', 0, 7),
    ParamSpec('hte_valid_after', 4.0, "px4: how long after the vehicle passes 1 m PX4's "
              'hover-thrust estimate becomes valid and moves the mid stick (SIH: measured) [s]',
              0.0, 60.0),
    ParamSpec('mode', 'stabilize', 'flight mode at boot (where the mode switch is)',
              choices=('stabilize', 'acro')),
    ParamSpec('rc_override_time', 3.0, 'RC_OVERRIDE_TIME [s]: 0 disables overrides, '
              '-1 never expires', -1.0, 120.0),
    ParamSpec('rc_receiver', False, 'a radio receiver with nobody on the sticks (throttle at '
              'minimum, roll and pitch centred) under the overrides, as SITL has; false: no '
              'RC input once the overrides are gone (the radio failsafe follows)'),
    ParamSpec('rc_in_port', 0, "the pilot's radio, as SITL's: UDP on 127.0.0.1 at this port "
              'takes datagrams of 8 or 16 little-endian uint16 PWM values (channels 1-8 or '
              '1-16) and holds the last; implies rc_receiver (SITL: 5501; 0: none)', 0, 65535,
              read_only=True),
    ParamSpec('rc_fs_timeout', 1.0, 'RC_FS_TIMEOUT: radio failsafe (LAND) this long after '
              'the RC input is gone [s]', 0.1, 10.0),
    ParamSpec('rc_latency', 0.02, 'from an override arriving to the firmware using it '
              '(measured on SITL with the telemetry delay) [s]', 0.0, 0.5),
    ParamSpec('rc_min', 1000, 'RCn_MIN of roll, pitch and throttle (copter.parm) [us]',
              800, 2200),
    ParamSpec('rc_trim', 1500, 'RCn_TRIM of roll and pitch [us]', 800, 2200),
    ParamSpec('rc_max', 2000, 'RCn_MAX of roll, pitch and throttle [us]', 800, 2200),
    ParamSpec('rc_dead_zone', 20, 'RC1_DZ and RC2_DZ (roll, pitch) [us]', 0, 400),
    ParamSpec('throttle_dead_zone', 30, 'RC3_DZ [us]', 0, 400),
    ParamSpec('mot_thst_hover', _CP.mot_thst_hover,
              'MOT_THST_HOVER: the mid stick of the throttle curve (never learned in manual '
              'modes)', 0.1, 0.9),
    ParamSpec('hover_throttle', _AF.hover_throttle,
              'the throttle output that really hovers (SITL quad: 0.361)', 0.1, 0.9),
    ParamSpec('angle_max_deg', _CP.angle_max_cd / 100.0, 'ANGLE_MAX [deg]', 10.0, 80.0),
    ParamSpec('acro_trainer', _CP.acro_trainer, 'ACRO_TRAINER (0 off, 1, 2 limited)', 0, 2),
    ParamSpec('rate_tau', _AF.rate_tau, 'closed rate loop time constant (SITL: 0.025) [s]',
              0.001, 1.0),
    ParamSpec('thrust_tau', _AF.thrust_tau, 'thrust lag behind the throttle output [s]',
              0.001, 1.0),
    ParamSpec('loop_rate_hz', 400.0, 'the firmware loop and physics rate (SCHED_LOOP_RATE) '
              '[Hz]', 50.0, 2000.0, read_only=True),
    ParamSpec('ahrs_pitch_bias_deg', 0.03, 'the attitude the autopilot reports less the true '
              'one, pitch (SITL quad: calibrate finds it hovering still at +0.03) [deg]',
              -5.0, 5.0),
    ParamSpec('ahrs_roll_bias_deg', 0.05, 'the same for roll (SITL quad: +0.05) [deg]',
              -5.0, 5.0),
    ParamSpec('ahrs_pitch_wander_deg', 0.0, 'std of a slow error of the pitch the autopilot '
              'believes, around its bias, apart from its gyro (SITL: none seen; PX4 SIH: '
              'its gyro integrated, rate_noise) [deg]', 0.0, 5.0),
    ParamSpec('ahrs_wander_tc', 10.0, 'correlation time of that error, and how fast the AHRS '
              "corrects its gyro's integrated error [s]", 0.1, 600.0),
    ParamSpec('drag', 0.241, "the rotors' momentum drag on the velocity through the air, "
              'along the body x and y axes, at hover thrust (scales with sqrt(thrust); SITL '
              "quad: SIM_Frame's mdrag_coef 0.2 gives 0.241) [1/s]", 0.0, 10.0),
    ParamSpec('vertical_drag', 0.241, 'the same along the body z axis (SITL applies the same '
              'momentum drag there) [1/s]', 0.0, 10.0),
    ParamSpec('drag_through_rotors', True, "the drag acts on the air's velocity through the "
              "rotors, per body axis, scaled by sqrt(thrust) (SITL's quad); false: on the "
              "velocity in the world frame, whatever the thrust (PX4's SIH)"),
    ParamSpec('quadratic_drag', 0.0336, "the body's drag, areaCd rho / (2 mass), per body "
              "axis on the square of the air's speed (SITL quad: SIM_Frame's refSpd 15.08 m/s "
              'at refAngle 45 deg) [1/m]', 0.0, 1.0),
    ParamSpec('wind_speed', 0.0, 'SIM_WIND_SPD [m/s]', 0.0, 50.0),
    ParamSpec('wind_direction', 180.0, 'SIM_WIND_DIR: where the wind blows from [deg, true]',
              -360.0, 360.0),
    ParamSpec('wind_turbulence', 0.0, 'SIM_WIND_TURB [m/s]', 0.0, 20.0),
    ParamSpec('wind_tc', 5.0, 'SIM_WIND_TC: wind changes pass a low-pass of cutoff 1/tc '
              '[s]', 0.0, 60.0),
    ParamSpec('wind_type', 0, 'SIM_WIND_T: 0 scales the wind by sqrt(height / wind_type_alt) '
              'below wind_type_alt, 1 constant with height, 2 linear in height', 0, 2),
    ParamSpec('wind_type_alt', 60.0, 'SIM_WIND_T_ALT [m]', 0.1, 1000.0),
    ParamSpec('ground_zone', 0.13, 'height below which a vehicle that took off creeps before '
              'it flies free (SITL quad: 0.13) [m]', 0.0, 1.0),
    ParamSpec('ground_spring', 4.0, 'in the ground zone: downward pull per metre of height '
              '(SITL quad: 4) [1/s^2]', 0.0, 100.0),
    ParamSpec('ground_damping', 6.0, 'in the ground zone: damping of the climb rate (SITL '
              'quad: 6) [1/s]', 0.0, 100.0),
    ParamSpec('cross_disturbance', 0.01,
              'constant acceleration across the flight plane [m/s^2]', -5.0, 5.0),
    ParamSpec('cross_gust', 0.01,
              'random walk of the cross-plane acceleration [m/s^2/sqrt(s)]', 0.0, 5.0),
    ParamSpec('velocity_noise', 0.0024, 'std of the telemetry velocity noise (SITL hovering: '
              '0.0024) [m/s]', 0.0, 1.0),
    ParamSpec('velocity_noise_tc', 10.0, "correlation time of the velocity noise: SITL's EKF "
              'velocity is smooth, 0.00016 m/s from one 40 Hz sample to the next for 0.0024 m/s '
              'std (0: white) [s]', 0.0, 600.0),
    ParamSpec('horizontal_velocity_noise', 0.0024, 'the same std along and across the plane '
              "(PX4 SIH's EKF: 0.12-0.33 m/s, its vertical 0.09) [m/s]", 0.0, 1.0),
    ParamSpec('vision_velocity_noise', 0.0024, 'without GPS, on the tracker: the std of the '
              "horizontal velocity's error (PX4 SIH's EKF2 on vision: 0.05 m/s rms along the "
              'plane, against 0.25 with its GPS) [m/s]', 0.0, 5.0),
    ParamSpec('position_noise', 0.002, 'std of the telemetry position noise [m]', 0.0, 1.0),
    ParamSpec('horizontal_position_error', 0.0, 'std of a slow error of the horizontal '
              "position, an estimator's wander (PX4 SIH's EKF against its ground truth: "
              '0.08-0.22 m, correlated over 3-5 s) [m]', 0.0, 5.0),
    ParamSpec('position_error_tc', 4.0, 'correlation time of that error [s]', 0.1, 600.0),
    ParamSpec('attitude_noise', 0.0005, 'std of the telemetry attitude noise [rad]', 0.0, 0.1),
    ParamSpec('rate_noise', 0.0005, "std of the telemetry body rates' noise (PX4 SIH's gyro "
              'against its truth: 0.035 rad/s) [rad/s]', 0.0, 1.0),
    ParamSpec('yaw', 0.0, 'heading of the flight plane (NED yaw) [rad]', -math.pi, math.pi),
    ParamSpec('guid_options', 0, 'GUID_OPTIONS: bit 3 (8) reads the thrust of '
              'SET_ATTITUDE_TARGET as thrust, else as a climb rate', 0, 65535),
    ParamSpec('guid_timeout', 3.0, 'GUID_TIMEOUT: without an attitude target for this long '
              'GUIDED_NOGPS levels and holds the climb rate at 0 [s]', 0.1, 5.0),
    ParamSpec('fs_options', 0, 'FS_OPTIONS: bit 2 (4) lets GUIDED(_NOGPS) continue on the '
              'radio failsafe, bit 4 (16) the pilot-controlled modes on the GCS failsafe '
              '(default: as the preflight check sets it; copter.parm and the firmware: 16)',
              0, 65535),
    ParamSpec('fs_gcs_enable', 5, 'FS_GCS_ENABLE: the GCS failsafe (0 off, as copter.parm '
              'has it; 5 Land, as the preflight check sets it; every other action lands here '
              'too)', 0, 7),
    ParamSpec('fs_gcs_timeout', 2.0, 'FS_GCS_TIMEOUT: the GCS failsafe this long after the '
              'last HEARTBEAT or override from gcs_system_id (the preflight check sets 2; '
              'copter.parm 5) [s]', 0.5, 120.0),
    ParamSpec('fs_thr_enable', 3, 'FS_THR_ENABLE: the radio failsafe (0 off; copter.parm 1; '
              'the preflight check 3; every action lands here)', 0, 7),
    ParamSpec('gps', True, 'the autopilot has a GPS (SITL: SIM_GPS1_ENABLE); false: indoors, '
              "its position only from a tracker's ODOMETRY (``vision``), and its parameters "
              'as docs/indoors.md sets them (VISO_TYPE 1, EK3_SRC1_* 6, GPS1_TYPE 0; PX4 '
              'EKF2_EV_CTRL 15, EKF2_HGT_REF 3, EKF2_GPS_CTRL 0)', read_only=True),
    ParamSpec('land_speed', 0.5, 'LAND descent rate (LAND_SPEED) [m/s]', 0.05, 5.0),
    ParamSpec('heartbeat_rate_hz', 1.0, 'heartbeat rate [Hz]', 0.1, 50.0),
    ParamSpec('seed', 1, 'seed of the noise and disturbance', 0, 2**31 - 1),
    ParamSpec('signing_key_file', '', 'MAVLink 2 signing key file; empty: off', read_only=True),
    ParamSpec('signing_key_env', '', 'environment variable with the signing key; empty: off',
              read_only=True),
)


#: Field defaults come from the parameter table, their one place.
_DEFAULT = defaults(VEHICLE_PARAMS)


@dataclass(frozen=True)
class VehicleConfig:
    """The simulated autopilot's MAVLink settings (see ``VEHICLE_PARAMS``)."""

    system_id: int = _DEFAULT['system_id']
    component_id: int = _DEFAULT['component_id']
    gcs_system_id: int = _DEFAULT['gcs_system_id']
    mode: str = _DEFAULT['mode']
    autopilot: str = _DEFAULT['autopilot']
    com_of_loss_t: float = _DEFAULT['com_of_loss_t']
    rc_override_time: float = _DEFAULT['rc_override_time']
    fs_gcs_enable: int = _DEFAULT['fs_gcs_enable']
    fs_gcs_timeout: float = _DEFAULT['fs_gcs_timeout']
    fs_thr_enable: int = _DEFAULT['fs_thr_enable']
    rc_receiver: bool = _DEFAULT['rc_receiver']
    rc_in_port: int = _DEFAULT['rc_in_port']
    rc_fs_timeout: float = _DEFAULT['rc_fs_timeout']
    rc_latency: float = _DEFAULT['rc_latency']
    loop_rate_hz: float = _DEFAULT['loop_rate_hz']
    ahrs_pitch_bias_deg: float = _DEFAULT['ahrs_pitch_bias_deg']
    ahrs_roll_bias_deg: float = _DEFAULT['ahrs_roll_bias_deg']
    ahrs_pitch_wander_deg: float = _DEFAULT['ahrs_pitch_wander_deg']
    ahrs_wander_tc: float = _DEFAULT['ahrs_wander_tc']
    drag: float = _DEFAULT['drag']
    vertical_drag: float = _DEFAULT['vertical_drag']
    quadratic_drag: float = _DEFAULT['quadratic_drag']
    drag_through_rotors: bool = _DEFAULT['drag_through_rotors']
    wind_speed: float = _DEFAULT['wind_speed']
    wind_direction: float = _DEFAULT['wind_direction']
    wind_turbulence: float = _DEFAULT['wind_turbulence']
    wind_tc: float = _DEFAULT['wind_tc']
    wind_type: int = _DEFAULT['wind_type']
    wind_type_alt: float = _DEFAULT['wind_type_alt']
    ground_zone: float = _DEFAULT['ground_zone']
    ground_spring: float = _DEFAULT['ground_spring']
    ground_damping: float = _DEFAULT['ground_damping']
    cross_disturbance: float = _DEFAULT['cross_disturbance']
    cross_gust: float = _DEFAULT['cross_gust']
    velocity_noise: float = _DEFAULT['velocity_noise']
    velocity_noise_tc: float = _DEFAULT['velocity_noise_tc']
    horizontal_velocity_noise: float = _DEFAULT['horizontal_velocity_noise']
    vision_velocity_noise: float = _DEFAULT['vision_velocity_noise']
    position_noise: float = _DEFAULT['position_noise']
    horizontal_position_error: float = _DEFAULT['horizontal_position_error']
    position_error_tc: float = _DEFAULT['position_error_tc']
    attitude_noise: float = _DEFAULT['attitude_noise']
    rate_noise: float = _DEFAULT['rate_noise']
    yaw: float = _DEFAULT['yaw']
    land_speed: float = _DEFAULT['land_speed']
    gps: bool = _DEFAULT['gps']
    heartbeat_rate_hz: float = _DEFAULT['heartbeat_rate_hz']
    seed: int = _DEFAULT['seed']


def _reads(path, what):
    """Return a read-only property of ``self.<path>`` (dotted), documented as ``what``."""
    return property(operator.attrgetter(path), doc=f'Return {what}.')


class Vehicle:
    """The simulated autopilot and airframe behind a link, stepped by the caller's clock."""

    def __init__(self, config, make_firmware, sim_config, link, now=0.0):
        """``make_firmware(body, host)``: the firmware (``firmware.Firmware``) for the body."""
        self.config = config
        self.sim = sim_config
        self.link = link
        self.h = 1.0 / config.loop_rate_hz
        self.boot = now
        self.now = now
        self.statustexts = []
        self.commands = []           #: (time, command id, result) of each COMMAND_LONG
        self.param_requests = 0
        self.param_sets = []         #: (time, name, value) of every PARAM_SET for us
        self._velocity_noise_at = None
        self._vnoise = [0.0, 0.0, 0.0]
        self._position_error_at = None
        self._perror = [0.0, 0.0]
        self._intervals = {}         #: message name -> interval [s]
        self._fused_at = None        #: when the estimator last had the tracker's pose
        self._last_sent = {}
        self._physics_time = now
        self.events = deque(maxlen=10000)   #: (time, kind, detail): what the firmware saw
        self._rng = random.Random(config.seed)   #: the gust's and the telemetry noise's
        self.body = Body(config, sim_config, self._rng)
        self.firmware = make_firmware(self.body, self)
        if not config.gps:
            self.firmware.indoors()
        #: the external-nav input (ODOMETRY, SET_GPS_GLOBAL_ORIGIN): the position without GPS
        self.vision = VisionInput(config.autopilot, *self.firmware.vision_settings(),
                                  gps=config.gps)
        self._radio = None           #: the pilot's radio socket (``rc_in_port``)
        if config.rc_in_port:
            self._radio = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self._radio.bind(('127.0.0.1', config.rc_in_port))
            self._radio.setblocking(False)

    # ---------------------------------------------- what the runner and tests read

    copter = _reads('firmware.copter', "the firmware's flight controller (ardupilot.ArduCopter)")
    plant = _reads('body.plant', "the airframe's plane motion (pvtol_sim.plant.Plant)")
    armed = _reads('firmware.copter.armed', 'whether the motors are armed')
    mode = _reads('firmware.copter.mode', "the flight controller's mode number")
    failsafe = _reads('firmware.failsafe', "the failsafe in force ('' none)")
    accepted_overrides = _reads('firmware.rc.accepted', 'RC_CHANNELS_OVERRIDE taken')
    rejected_overrides = _reads('firmware.rc.rejected', 'RC_CHANNELS_OVERRIDE refused')
    override_log = _reads('firmware.rc.log', 'overrides taken: (time, sender, 18 values)')

    def rc(self, channel, now):
        """Return the PWM of ``channel`` in force at ``now``: override, receiver, or None."""
        return self.firmware.rc.pwm(channel, now)

    def cross_state(self):
        """Return the cross-plane (position, velocity, roll) [m, m/s, rad]."""
        return self.body.cross_state()

    # ------------------------------------------------- what the firmware sends

    def log_event(self, now, kind, detail=''):
        """Record what reaches the firmware: each frame, mode change and RC loss."""
        self.events.append((now, kind, detail))

    def command_ack(self, command, result):
        """Send a COMMAND_ACK now (a firmware that acknowledges twice: PX4's DO_SET_MODE)."""
        self.link.send(mavlink.MAVLink_command_ack_message(command, result))

    def statustext(self, text, severity=mavlink.MAV_SEVERITY_INFO):
        """Send a STATUSTEXT (and keep its text)."""
        self.statustexts.append(text)
        self.link.send(mavlink.MAVLink_statustext_message(severity, text.encode()[:50]))

    # ---------------------------------------------------------------- dispatch

    def poll(self, now):
        """Hand every message that has arrived to the firmware."""
        self.now = now
        firmware = self.firmware
        self._read_radio()
        for msg, address in self.link.receive():
            kind = msg.get_type()
            if kind == 'RC_CHANNELS_OVERRIDE':
                firmware.rc_override(msg, now)
                if msg.get_srcSystem() == firmware.rc.gcs_system_id:
                    self.link.pin(address)
            elif kind == 'HEARTBEAT':
                firmware.gcs_heartbeat(msg.get_srcSystem(), now)
            elif kind == 'COMMAND_LONG':
                self._command(msg, now)
            elif kind == 'PARAM_REQUEST_READ':
                self._param(msg)
            elif kind == 'PARAM_SET':
                self._param_set(msg, now)
            elif kind == 'SET_ATTITUDE_TARGET':
                if self._for_us(msg):
                    self.log_event(now, 'target')
                    firmware.attitude_target(msg, now)
            elif kind == 'MANUAL_CONTROL':
                if msg.target in (0, self.config.system_id):
                    firmware.manual_control(msg, now)
            elif kind == 'ODOMETRY':
                self.vision.enabled, self.vision.delay = self.firmware.vision_settings()
                self.vision.on_odometry(now, msg)
            elif kind == 'SET_GPS_GLOBAL_ORIGIN':
                if msg.target_system in (0, self.config.system_id):
                    self.vision.on_origin(msg)

    def _read_radio(self):
        """Take the pilot's datagrams (SITL's AP_RCProtocol_UDP: 8 or 16 uint16, LE)."""
        while self._radio is not None:
            try:
                data = self._radio.recv(64)
            except (BlockingIOError, OSError):
                return
            if len(data) not in (16, 32):
                continue
            pwm = struct.unpack(f'<{len(data) // 2}H', data)
            self.firmware.rc.pilot.update(
                {channel: value for channel, value in enumerate(pwm, start=1) if value})

    def close(self):
        """Close the link and the radio."""
        self.link.close()
        if self._radio is not None:
            self._radio.close()
            self._radio = None

    def _for_us(self, msg):
        return msg.target_system in (0, self.config.system_id)

    def _command(self, msg, now):
        if not self._for_us(msg):
            return
        c = msg.command
        firmware = self.firmware
        if c == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            result = firmware.arm_command(msg.param1 > 0.5, msg.param2 == FORCE_MAGIC, now)
        elif c == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            result = self._set_interval(msg)
        elif c == mavlink.MAV_CMD_DO_SET_MODE:
            result = firmware.mode_command(msg, now)
        elif c == mavlink.MAV_CMD_NAV_LAND:
            result = firmware.land_command(now)
        else:
            result = mavlink.MAV_RESULT_UNSUPPORTED
        self.commands.append((now, c, result))
        self.link.send(mavlink.MAVLink_command_ack_message(c, result))

    def _param_set(self, msg, now):
        """
        Handle PARAM_SET: SITL's SIM_WIND_* change the wind in flight, the rest the firmware.

        SIM_WIND_* as SITL's do; the others go to the firmware (``set_param``), whose
        new value is echoed in PARAM_VALUE.
        """
        name = _param_name(msg.param_id)
        if not self._for_us(msg):
            return
        self.param_sets.append((now, name, msg.param_value))
        if self.set_sim_param(name, msg.param_value):
            self.link.send(mavlink.MAVLink_param_value_message(
                name.encode(), float(msg.param_value), mavlink.MAV_PARAM_TYPE_REAL32, 0, 0))
        elif self.firmware.set_param(name, msg) is not None:
            self.log_event(now, 'param_set', name)
            self._send_param(name)

    def set_sim_param(self, name, value):
        """Set one of SITL's SIM_WIND_* parameters now; False if it is not one (or bad)."""
        field = SIM_WIND_PARAMS.get(name)
        if field is None or not math.isfinite(value):
            return False
        wind = self.body.wind
        wind.config = replace(wind.config, **{field: int(value) if field == 'wind_type'
                                              else float(value)})
        return True

    def _param(self, msg):
        name = _param_name(msg.param_id)
        if not self._for_us(msg) or name not in self.firmware.param_values():
            return
        self.param_requests += 1
        self._send_param(name)

    def _send_param(self, name):
        """Send the PARAM_VALUE of ``name`` (PX4: integers bytewise)."""
        values = self.firmware.param_values()
        names = sorted(values)
        value, kind = values[name], mavlink.MAV_PARAM_TYPE_REAL32
        if getattr(self.firmware, 'BYTEWISE', False) and isinstance(value, int):
            # PX4 (mavlink_parameters.cpp): the int32's bytes in the float field
            kind = mavlink.MAV_PARAM_TYPE_INT32
            value = struct.unpack('<f', struct.pack('<i', value))[0]
        self.link.send(mavlink.MAVLink_param_value_message(
            name.encode('ascii'), float(value), kind, len(names), names.index(name)))

    # -------------------------------------------------------------------- loop

    def step(self, now):
        """Advance the firmware and physics to ``now``; send the heartbeat and telemetry due."""
        self.now = now
        while self._physics_time + self.h <= now + 1e-9:
            self._physics_time += self.h
            thrust, pitch_acc, roll_acc = self.firmware.step(self._physics_time, self.h)
            self.body.advance(self.h, thrust, pitch_acc, roll_acc)
        self._send_due(now)

    # --------------------------------------------------------------- telemetry

    def _set_interval(self, msg):
        """SET_MESSAGE_INTERVAL: param1 the message id, param2 the interval [us]."""
        names = {mavlink.MAVLINK_MSG_ID_ATTITUDE: 'ATTITUDE',
                 mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 'LOCAL_POSITION_NED',
                 mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 'EXTENDED_SYS_STATE',
                 mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET: 'ATTITUDE_TARGET',
                 mavlink.MAVLINK_MSG_ID_DISTANCE_SENSOR: 'DISTANCE_SENSOR'}
        name = names.get(int(msg.param1)) if math.isfinite(msg.param1) else None
        if name is None or not math.isfinite(msg.param2):
            return mavlink.MAV_RESULT_UNSUPPORTED
        interval = msg.param2 * 1e-6
        if interval > 0.0:
            self._intervals[name] = interval
        else:
            self._intervals.pop(name, None)
        return mavlink.MAV_RESULT_ACCEPTED

    def _due(self, name, interval, now):
        last = self._last_sent.get(name)
        if last is not None and now - last < interval - 1e-9:
            return False
        self._last_sent[name] = now if last is None or now - last > 2 * interval \
            else last + interval
        return True

    def _noise(self, std):
        return self._rng.gauss(0.0, std) if std > 0.0 else 0.0

    def _velocity_noise(self, now):
        """Return the telemetry velocity noise (x, y, z) now: ``velocity_noise`` correlated."""
        cfg = self.config
        stds = (cfg.horizontal_velocity_noise, cfg.horizontal_velocity_noise,
                cfg.velocity_noise)
        tc, last = cfg.velocity_noise_tc, self._velocity_noise_at
        self._velocity_noise_at = now
        if tc <= 0.0 or last is None:
            self._vnoise = [self._noise(std) for std in stds]
            return self._vnoise
        self._vnoise = [markov_step(n, now - last, tc, std, self._noise)
                        for n, std in zip(self._vnoise, stds)]
        return self._vnoise

    def estimate_error(self):
        """Return the slow error (along, across) [m] of the position it reports now."""
        return tuple(self._perror)

    def _position_error(self, now):
        """Return the slow horizontal position error (x, y) now (``horizontal_position_error``)."""
        cfg = self.config
        last, self._position_error_at = self._position_error_at, now
        if cfg.horizontal_position_error <= 0.0:
            return 0.0, 0.0
        if last is None:
            self._perror = [self._noise(cfg.horizontal_position_error) for _ in range(2)]
        else:
            self._perror = [markov_step(e, now - last, cfg.position_error_tc,
                                        cfg.horizontal_position_error, self._noise)
                            for e in self._perror]
        return tuple(self._perror)

    def _send_due(self, now):
        cfg = self.config
        boot_ms = int((now - self.boot) * 1000.0) & 0xFFFFFFFF
        if self._due('HEARTBEAT', 1.0 / cfg.heartbeat_rate_hz, now):
            base = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                    | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
                    | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED)
            if self.armed:
                base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
            autopilot, custom_mode = self.firmware.heartbeat()
            self.link.send(mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_QUADROTOR, autopilot, base, custom_mode,
                mavlink.MAV_STATE_ACTIVE if self.armed
                else mavlink.MAV_STATE_STANDBY, 3))
        x, vx, z, vz, pitch, rate = self.plant.ros_state()
        yc, vyc, _ = self.body.cross_state()
        roll_rate, pitch_rate = self.body.rates()
        yaw = cfg.yaw
        interval = self._intervals.get('ATTITUDE')
        an, rn = cfg.attitude_noise, cfg.rate_noise
        if interval is not None and self._due('ATTITUDE', interval, now):
            roll, pitch_frd = self.body.ahrs_attitude()
            noise = [self._noise(std) for std in (an, an, rn, rn)]   # the draws' order
            self.link.send(mavlink.MAVLink_attitude_message(
                boot_ms, roll + noise[0], pitch_frd + noise[1], yaw,
                roll_rate + noise[2], pitch_rate + noise[3], 0.0))
            self.body.gyro_error(noise[3], interval)     # into the AHRS's pitch
        interval = self._intervals.get('EXTENDED_SYS_STATE')
        if interval is not None and self._due('EXTENDED_SYS_STATE', interval, now):
            self.link.send(mavlink.MAVLink_extended_sys_state_message(
                mavlink.MAV_VTOL_STATE_MC, mavlink.MAV_LANDED_STATE_ON_GROUND
                if self.firmware.landed() else mavlink.MAV_LANDED_STATE_IN_AIR))
        interval = self._intervals.get('ATTITUDE_TARGET')
        report = getattr(self.firmware, 'attitude_target_report', None)
        setpoint = report() if report is not None else None
        if interval is not None and setpoint is not None \
                and self._due('ATTITUDE_TARGET', interval, now):
            roll_sp, pitch_sp, thrust = setpoint
            self.link.send(mavlink.MAVLink_attitude_target_message(
                boot_ms, 0, _quaternion(roll_sp, pitch_sp, yaw), 0.0, 0.0, 0.0, thrust))
        interval = self._intervals.get('DISTANCE_SENSOR')
        sensor = self.firmware.RANGE_SENSOR
        if interval is not None and sensor is not None \
                and self._due('DISTANCE_SENSOR', interval, now):
            low, high = sensor
            roll = self.body.cross_state()[2]
            beam = max(z, 0.0) / max(math.cos(pitch) * math.cos(roll), 0.1)
            self.link.send(mavlink.MAVLink_distance_sensor_message(
                boot_ms, round(100 * low), round(100 * high),
                65535 if beam > high else round(100 * beam), mavlink.MAV_DISTANCE_SENSOR_LASER,
                0, mavlink.MAV_SENSOR_ROTATION_PITCH_270, 0))
        interval = self._intervals.get('LOCAL_POSITION_NED')
        if interval is not None and not cfg.gps:
            # the EKF fuses the pose with its IMU: the velocity is as good as with a GPS
            estimate = self.vision.estimate(now)
            if estimate is not None:
                self._fused_at = now
            since = self._fused_at if self._fused_at is not None else self.boot
            drift = self.vision.dead_reckoning(now, since) if estimate is None else (0.0, 0.0)
            if drift is not None and self._due('LOCAL_POSITION_NED', interval, now):
                c, s = math.cos(yaw), math.sin(yaw)
                n, e, d = estimate[0] if estimate is not None else (
                    x * c - yc * s, x * s + yc * c, -z)
                nx, ny, nz = self._velocity_noise(now)
                scale = cfg.vision_velocity_noise / max(cfg.horizontal_velocity_noise, 1e-9)
                vx, vyc, vz = vx + nx * scale, vyc + ny * scale, vz + nz
                self.link.send(mavlink.MAVLink_local_position_ned_message(
                    boot_ms, n, e, d, vx * c - vyc * s + drift[0],
                    vx * s + vyc * c + drift[1], -vz))
        elif interval is not None and self._due('LOCAL_POSITION_NED', interval, now):
            c, s = math.cos(yaw), math.sin(yaw)
            pn = cfg.position_noise
            ex, ey = self._position_error(now)
            x, yc, z = x + ex + self._noise(pn), yc + ey + self._noise(pn), z + self._noise(pn)
            nx, ny, nz = self._velocity_noise(now)
            vx, vyc, vz = vx + nx, vyc + ny, vz + nz
            self.link.send(mavlink.MAVLink_local_position_ned_message(
                boot_ms, x * c - yc * s, x * s + yc * c, -z, vx * c - vyc * s,
                vx * s + vyc * c, -vz))


def _quaternion(roll, pitch, yaw):
    """Return (w, x, y, z) of the rotation yaw, then pitch, then roll (FRD to NED)."""
    cr, sr = math.cos(roll / 2.0), math.sin(roll / 2.0)
    cp, sp = math.cos(pitch / 2.0), math.sin(pitch / 2.0)
    cy, sy = math.cos(yaw / 2.0), math.sin(yaw / 2.0)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


# ----------------------------------------------------------------- building


#: The failsafe settings of ArduCopter SITL's copter.parm as shipped, by this simulator's
#: names: its defaults are those the preflight check sets (``pvtol_bridge.preflight``),
#: so a rehearsal flies a vehicle set up as docs/hardware.md says; these undo that.
COPTER_PARM_FAILSAFES = {'fs_gcs_enable': 0, 'fs_gcs_timeout': 5.0, 'fs_options': 16,
                         'fs_thr_enable': 1}


def vehicle_params(paths=(), overrides=None):
    """
    Return validated (vehicle values, SimConfig) from params files and explicit overrides.

    The firmware and MAVLink settings come from the ``pvtol_mavlink_vehicle`` section,
    then ``overrides``; the plant (initial state, coupling) from the ``pvtol_sim``
    section.  Nothing is read from the bridge's section: the simulated autopilot does
    not know how the bridge was configured, as a real one does not.
    """
    values, sim_values = {}, {}
    for path in paths:
        values.update(load_params_file(path, NODE_NAME))
        sim_values.update(load_params_file(path, SIM_NODE))
    values.update(overrides or {})
    if values.get('autopilot') == 'px4':       # PX4's SIH quad where nothing says otherwise
        values = dict(px4.SIH_AIRFRAME, **values)
    merged = validate(VEHICLE_PARAMS, values)
    sim_merged = validate(SIM_PARAMS, sim_values)
    sim = SimConfig.from_params(sim_merged)
    return merged, sim


def make_vehicle(values, sim, link=None, now=0.0):
    """Build a Vehicle with the firmware of ``values['autopilot']`` (and its link unless given)."""
    firmware = FIRMWARES[values['autopilot']]
    params = firmware.copter_params(values)
    config = build(VehicleConfig, VEHICLE_PARAMS, values)
    if link is None:
        key = load_signing_key(values['signing_key_file'], values['signing_key_env'])
        link = MavlinkLink(values['url'], config.system_id, config.component_id,
                           signing_key=key)
    make_firmware = functools.partial(firmware, config, params, Airframe.from_values(values))
    return Vehicle(config, make_firmware, sim, link, now)


def build_parser():
    """Build the command line parser."""
    parser = argparse.ArgumentParser(
        prog='python -m pvtol_sim.mavlink_vehicle',
        description='A simulated ArduCopter (the stick handling of the firmware and the '
                    'PVTOL plant) behind MAVLink.')
    parser.add_argument('--params-file', action='append', default=[],
                        help='ROS 2 params file (repeatable): sections pvtol_sim (plant) and '
                             'pvtol_mavlink_vehicle (firmware, MAVLink)')
    parser.add_argument('--url', default=None, help='pymavlink URL (default: the parameter)')
    parser.add_argument('--mode', choices=('stabilize', 'acro'), default=None,
                        help='flight mode at boot (default: the parameter)')
    parser.add_argument('--duration', type=float, default=0.0,
                        help='stop after this many seconds (default: run until Ctrl-C)')
    parser.add_argument('--monotonic-boot', action='store_true',
                        help='time_boot_ms on the monotonic clock of the host (for tests: '
                             'the sample time of every message is then known on this host)')
    parser.add_argument('--event-log', default='',
                        help='append what reaches the firmware (overrides, releases, '
                             'attitude targets, mode changes, RC loss) to this file as JSON '
                             'lines stamped with the host monotonic clock (for fault tests)')
    parser.add_argument('--reboot-after', type=float, default=0.0,
                        help='after this many seconds, restart time_boot_ms from 0 as a '
                             'rebooting autopilot would (the clock only; for tests)')
    return parser


def main(args=None):
    """Run the vehicle in real time until interrupted; returns the exit status."""
    opts = build_parser().parse_args(args)
    try:
        paths = [find_config(p) for p in opts.params_file]
        overrides = {}
        if opts.url:
            overrides['url'] = opts.url
        if opts.mode:
            overrides['mode'] = opts.mode
        values, sim = vehicle_params(paths, overrides)
        for name in ('duration', 'reboot_after'):
            value = getattr(opts, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ParamError(f'--{name.replace("_", "-")} must be 0 or more, got {value!r}')
        start = 0.0 if opts.monotonic_boot else time.monotonic()
        vehicle = make_vehicle(values, sim, now=time.monotonic() - start)
        vehicle.boot = 0.0
    except (ParamError, LinkError, FileNotFoundError) as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    print(f'mavlink_vehicle: system {vehicle.config.system_id} on {values["url"]}, '
          f'GCS {vehicle.config.gcs_system_id}, '
          f'{vehicle.firmware.NAMES[vehicle.mode]}', file=sys.stderr)
    began = time.monotonic()
    rebooted = opts.reboot_after <= 0.0
    log = None
    try:
        if opts.event_log:
            log = open(opts.event_log, 'a', buffering=1)
    except OSError as error:
        print(f'error: --event-log {opts.event_log}: {error.strerror}', file=sys.stderr)
        return 2
    try:
        while opts.duration <= 0.0 or time.monotonic() - began < opts.duration:
            now = time.monotonic() - start
            if not rebooted and time.monotonic() - began >= opts.reboot_after:
                vehicle.boot = now            # time_boot_ms starts again from 0
                rebooted = True
                print('mavlink_vehicle: simulated reboot of the boot clock', file=sys.stderr)
            vehicle.poll(now)
            vehicle.step(now)
            while log is not None and vehicle.events:
                t, kind, detail = vehicle.events.popleft()
                log.write(json.dumps({'t': t + start, 'event': kind, 'detail': detail}) + '\n')
            time.sleep(max(0.0, 0.0025 - (time.monotonic() - start - now)))
    except KeyboardInterrupt:
        pass
    finally:
        vehicle.close()
        if log is not None:
            log.close()
    return 0


if __name__ == '__main__':
    sys.exit(main())
