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
The bridge core: cmd_accel in, RC overrides or attitude targets out, pose and imu back.

Pure logic over a link object (``link.MavlinkLink`` or a test double with ``send`` and
``receive``): no rclpy, no clock.  Every decision takes ``now`` [s] from the caller,
so the watchdogs are unit-tested without sleeping.  One ``tick(now)`` per period of
``rate_hz`` (20 Hz) sends at most one override frame.

The core is the state machine; the vehicle adapter that makes a real autopilot present
the paper's model (2) to the controller lives in its own modules, each used here:

- ``autopilot``: the autopilot's RC setup, hover, ANGLE_MAX and ACRO parameters, read
  at connect and used in place of the configured ones;
- ``hover``: the hover-thrust estimate, so u1 = 1 means hover on the real vehicle;
- ``attitude``: the attitude-loop inversion, so the pitch acceleration follows u2;
- ``crossaxis``: the out-of-plane hold on the roll channel (outside the paper);
- ``rc_mapping``: sticks to PWM through the autopilot's curve and dead zones;
- ``attitude_target``: the same setpoints as SET_ATTITUDE_TARGET, no sticks
  (``command_interface: attitude_target``);
- ``timesync``: when each telemetry sample was taken, from the autopilot's clock.

Safety rules (DESIGN.md, SAFETY CONTRACT):

- Overrides are sent only while the link is up (a vehicle heartbeat within
  ``link_timeout``), the operator has enabled the bridge, the last command is younger
  than ``command_timeout`` and ATTITUDE and LOCAL_POSITION_NED are younger than
  ``telemetry_timeout``.  Channels the bridge does not drive are sent as *ignore*
  (65535 on 1-8, 0 on the MAVLink 2 extensions 9-18).
- Enable is refused, with the reason, unless the vehicle is armed, in a mode whose
  stick meaning the bridge knows (ArduCopter STABILIZE or ACRO; PX4 STABILIZED or ACRO)
  and, with ``autopilot_params: read``, its parameters have been read.
- Disable, stale commands or telemetry, link loss and shutdown run ``failsafe_action``.
  ``land`` (the default; see ``params``) asks for LAND and holds the estimated hover
  throttle with the sticks centred until a heartbeat shows LAND, then releases the
  channels; ``release`` releases at once (0 on 1-8, 65534 on 9-18; PX4: MANUAL_CONTROL
  stops).  A mode change that the bridge did not ask for (the pilot's switch) releases
  at once, whatever ``failsafe_action`` says: the pilot has taken over.  A failsafe
  latches: only a new enable request drives again.
- Ages are judged by a running bridge: a tick that comes more than ``command_timeout``
  after the previous one (the bridge's own process stalled, its queued inputs unread)
  sends nothing and judges the inputs on the next tick, after the queue has been read.
- Arming only on request, only while not enabled, with the throttle held at minimum
  (the bridge sends throttle-min overrides while it arms).
- ``command_interface: attitude_target``: enable hands the sticks back, asks for
  GUIDED_NOGPS (PX4: streams ``offboard_lead`` first, then asks for OFFBOARD) and
  streams SET_ATTITUDE_TARGET each tick; refused, with the reason, unless GUID_OPTIONS
  (read from the autopilot) has bit 3 and the vehicle is in a mode a pilot flies.  A
  mode other than the one before enable or the one asked ends it as the pilot's
  switch does; not in the mode within ``mode_timeout``: ``failsafe_action``.  The
  failsafe ``land`` asks for LAND holding level at the hover estimate, then stops the
  stream; ``release`` stops the stream and asks for the mode of before enable.
- Non-finite commands are dropped before the mapping; PWM is clamped by ``rc_mapping``;
  an attitude target never asks beyond full stick (+-ANGLE_MAX, +-ACRO_RP_RATE) and its
  thrust stays in [0, 1].
- Telemetry and heartbeats from a system other than the locked vehicle are ignored; so
  are frames with the vehicle's id from a new address while the address the stream is
  pinned to still sends heartbeats (within ``link_timeout``): only a vehicle that went
  silent there can move the stream (counted as ``address_conflicts``).  With signing
  on, unsigned or wrongly signed frames never get here (``link``).
"""

from dataclasses import dataclass, replace
import math
import os
from typing import NamedTuple

from pvtol_bridge import attitude_target as target, autopilot, rc_mapping
from pvtol_bridge.attitude import ANGLE, AxisModel, bounded, DIRECT, hold_stick, hold_target
from pvtol_bridge.attitude import PitchAdapter, RATE
from pvtol_bridge.crossaxis import cross_plane, CrossAxisConfig, CrossAxisHold
from pvtol_bridge.hover import GRAVITY, HoverConfig, HoverEstimator
from pvtol_bridge.params import AUTOPILOT_PARAMS, BRIDGE_PARAMS, COMMAND_INTERFACES
from pvtol_bridge.params import FAILSAFE_ACTIONS, PROFILES
from pvtol_bridge.timesync import BootClock
from pvtol_control.core import frames
from pvtol_control.nodes.paramspec import build, defaults, ParamError, validate

os.environ.setdefault('MAVLINK20', '1')

from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402, I100

IGNORE = 65535            #: channels 1-8 (and 9-18): leave as is
RELEASE = 0               #: channels 1-8: back to the RC receiver
EXT_IGNORE = 0            #: channels 9-18: leave as is
EXT_RELEASE = 65534       #: channels 9-18: back to the RC receiver
N_CHANNELS = 18
COPTER_STABILIZE, COPTER_ACRO, COPTER_LAND = 0, 1, 9   #: ArduCopter custom modes
COPTER_MODES = {0: 'STABILIZE', 1: 'ACRO', 2: 'ALT_HOLD', 3: 'AUTO', 4: 'GUIDED', 5: 'LOITER',
                6: 'RTL', 9: 'LAND', 20: 'GUIDED_NOGPS'}
PX4_LAND = (4 << 16) | (6 << 24)   #: PX4 custom_mode AUTO.LAND
PX4_MAIN_MODES = {1: 'MANUAL', 2: 'ALTCTL', 3: 'POSCTL', 4: 'AUTO', 5: 'ACRO', 6: 'OFFBOARD',
                  7: 'STABILIZED'}
ARMED_FLAG = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
ARM_SETTLE = 0.2          #: [s] of throttle-min overrides before the arm command
PARAM_RETRY = 1.0         #: [s] between PARAM_REQUEST_READ rounds


#: Field defaults come from the parameter table, their one place.
_DEFAULT = defaults(BRIDGE_PARAMS)


@dataclass(frozen=True)
class BridgeConfig:
    """The bridge core's settings (see ``params.BRIDGE_PARAMS`` for meaning and defaults)."""

    profile: str = _DEFAULT['profile']
    command_interface: str = _DEFAULT['command_interface']
    mode_timeout: float = _DEFAULT['mode_timeout']
    offboard_lead: float = _DEFAULT['offboard_lead']
    source_system: int = _DEFAULT['source_system']
    source_component: int = _DEFAULT['source_component']
    target_system: int = _DEFAULT['target_system']
    target_component: int = _DEFAULT['target_component']
    rate_hz: float = _DEFAULT['rate_hz']
    command_timeout: float = _DEFAULT['command_timeout']
    link_timeout: float = _DEFAULT['link_timeout']
    telemetry_timeout: float = _DEFAULT['telemetry_timeout']
    failsafe_action: str = _DEFAULT['failsafe_action']
    release_duration: float = _DEFAULT['release_duration']
    arm_timeout: float = _DEFAULT['arm_timeout']
    attitude_rate_hz: float = _DEFAULT['attitude_rate_hz']
    position_rate_hz: float = _DEFAULT['position_rate_hz']
    autopilot_params: str = _DEFAULT['autopilot_params']
    param_timeout: float = _DEFAULT['param_timeout']

    def __post_init__(self):
        """Refuse settings outside the known choices."""
        if self.profile not in PROFILES:
            raise ParamError(f'profile {self.profile!r} not in {PROFILES}')
        if self.failsafe_action not in FAILSAFE_ACTIONS:
            raise ParamError(f'failsafe_action {self.failsafe_action!r} not in '
                             f'{FAILSAFE_ACTIONS}')
        if self.autopilot_params not in AUTOPILOT_PARAMS:
            raise ParamError(f'autopilot_params {self.autopilot_params!r} not in '
                             f'{AUTOPILOT_PARAMS}')
        if self.command_interface not in COMMAND_INTERFACES:
            raise ParamError(f'command_interface {self.command_interface!r} not in '
                             f'{COMMAND_INTERFACES}')
        if (self.attitude_target and self.profile == 'ardupilot'
                and self.autopilot_params != 'read'):
            raise ParamError('command_interface attitude_target on ardupilot needs '
                             'autopilot_params: read (the bridge must see GUID_OPTIONS)')

    @property
    def attitude_target(self):
        """Whether the bridge sends SET_ATTITUDE_TARGET rather than sticks."""
        return self.command_interface == 'attitude_target'


@dataclass(frozen=True)
class Adapter:
    """The vehicle adapter's settings: RC mapping, attitude models, hover, out-of-plane."""

    mapping: rc_mapping.RcMapping
    pitch_mapping: str
    angle: AxisModel
    rate: AxisModel
    direct: AxisModel
    angle_boost: bool
    hover_pitch: float
    hover_roll: float
    horizontal_drag: float
    hover: HoverConfig
    cross: CrossAxisConfig

    @classmethod
    def from_params(cls, p):
        """Build from validated bridge parameters; ValueError/ParamError says what is wrong."""
        common = {'limit': p['pitch_limit'], 'sync_time': p['pitch_sync_time'],
                  'angle_max': p['angle_max'], 'rate_max': p['rate_max'],
                  'expo': p['rate_expo'], 'k_level': p['level_gain'],
                  'accel_max': p['pitch_accel_max'], 'trim': p['hover_pitch']}
        return cls(
            rc_mapping.RcMapping.from_params(p), p['pitch_mapping'],
            AxisModel(ANGLE, lead1=p['angle_lead1'], lead2=p['angle_lead2'], **common),
            AxisModel(RATE, lead1=p['rate_lead'], lead2=0.0, **common),
            AxisModel(DIRECT, **common),
            p['angle_boost'], p['hover_pitch'], p['hover_roll'],
            p['horizontal_drag'] if p['drag_compensation'] else 0.0,
            HoverConfig(enabled=p['hover_estimation'], bound=p['hover_range'],
                        search_start=p['hover_search_start'],
                        search_rate=p['hover_search_rate'], drift=p['hover_drift'],
                        thrust_delay=p['thrust_delay'], vertical_drag=p['vertical_drag'],
                        drag_compensation=p['drag_compensation']),
            CrossAxisConfig(enabled=p['out_of_plane_hold'], kp=p['out_of_plane_kp'],
                            kd=p['out_of_plane_kd'], max_angle=p['out_of_plane_max_angle']))

    def model(self, mapping):
        """Return the pitch AxisModel of ``mapping`` (angle, rate or direct)."""
        return {ANGLE: self.angle, RATE: self.rate, DIRECT: self.direct}[mapping]

    def roll_model(self, mapping):
        """Return the roll AxisModel of ``mapping``: the pitch's, the hover roll its trim."""
        return replace(self.model(mapping), trim=self.hover_roll)


def configs_from_params(values):
    """Return (BridgeConfig, Adapter, all validated values) from a parameter dict."""
    merged = validate(BRIDGE_PARAMS, values)
    try:
        adapter = Adapter.from_params(merged)
    except ValueError as error:
        raise ParamError(str(error)) from None
    config = build(BridgeConfig, BRIDGE_PARAMS, merged)
    if config.attitude_target and adapter.pitch_mapping == DIRECT:
        raise ParamError('pitch_mapping direct is a stick mapping: with command_interface '
                         'attitude_target use auto (an attitude quaternion), angle or rate')
    return config, adapter, merged


class PoseSample(NamedTuple):
    """
    A planar pose in ROS units: time [s], x, z [m], pitch [rad], vx, vz [m/s].

    The time is when the autopilot took the sample, on the caller's clock (from its
    ``time_boot_ms``, ``timesync.BootClock``), never later than its arrival.
    """

    t: float
    x: float
    z: float
    pitch: float
    vx: float
    vz: float
    y: float = 0.0      #: across the plane [m] (the out-of-plane hold's; not the paper's)


class ImuSample(NamedTuple):
    """A pitch measurement in ROS units: sample time [s], pitch [rad], pitch rate [rad/s]."""

    t: float
    pitch: float
    pitch_rate: float


class Attitude(NamedTuple):
    """ATTITUDE as received (FRD, MAVLink signs) and its receive time."""

    t: float
    roll: float
    pitch: float
    yaw: float
    roll_rate: float
    pitch_rate: float


class Position(NamedTuple):
    """LOCAL_POSITION_NED as received and its receive time."""

    t: float
    north: float
    east: float
    down: float
    v_north: float
    v_east: float
    v_down: float


class ProbeInput(NamedTuple):
    """What ``calibrate`` puts in place of the adapter while it flies a step test."""

    pitch_stick: float = None     #: the pitch stick [-1, 1], autopilot sign; None: adapter's
    thrust_scale: float = None    #: multiplies the thrust the adapter asks; None: 1


class Sent(NamedTuple):
    """What a tick sent: kind (override, release, manual, target, mode, none), values."""

    kind: str
    values: tuple
    reason: str


def override_frame(driven):
    """Return the 18 RC_CHANNELS_OVERRIDE values for ``driven`` {channel: pwm}; others ignore."""
    values = [IGNORE] * 8 + [EXT_IGNORE] * 10
    for channel, pwm in driven.items():
        values[channel - 1] = pwm
    return tuple(values)


def release_frame(channels):
    """Return the 18 values that hand ``channels`` back to the RC receiver; others ignore."""
    return override_frame({c: (RELEASE if c <= 8 else EXT_RELEASE) for c in channels})


def plane_position(north, east, down, yaw0):
    """Planar (x, z) [m] of a NED position, x along the held heading ``yaw0``."""
    return north * math.cos(yaw0) + east * math.sin(yaw0), -down


def mode_name(profile, custom_mode):
    """Return a readable name of a heartbeat's custom mode."""
    if custom_mode is None:
        return 'unknown'
    if profile == 'px4':
        return PX4_MAIN_MODES.get((custom_mode >> 16) & 0xFF, str(custom_mode))
    return COPTER_MODES.get(custom_mode, str(custom_mode))


#: Modes enable may switch from to the attitude-target mode (a pilot's, or it already).
TARGET_FROM = {'ardupilot': (0, 1, 2, 4, target.GUIDED_NOGPS),
               'px4': tuple(m << 16 for m in (1, 2, 3, 5, 7)) + (target.PX4_OFFBOARD,)}


def target_mode(profile):
    """Return the custom mode SET_ATTITUDE_TARGET is flown in: GUIDED_NOGPS or OFFBOARD."""
    return target.PX4_OFFBOARD if profile == 'px4' else target.GUIDED_NOGPS


def stick_meaning(profile, custom_mode):
    """Return what the pitch stick means in ``custom_mode``: 'angle', 'rate' or None."""
    if custom_mode is None:
        return None
    if profile == 'px4':
        main = (custom_mode >> 16) & 0xFF
        return ANGLE if main in (1, 7) else RATE if main == 5 else None
    return {COPTER_STABILIZE: ANGLE, COPTER_ACRO: RATE}.get(custom_mode)


class Bridge:
    """The bridge's state machine, driven by ``poll``, ``tick`` and the requests."""

    def __init__(self, config, adapter, link, values=None):
        self.config = config
        self.adapter = adapter
        self.link = link
        self.values = validate(BRIDGE_PARAMS, values or {})   #: configured parameters
        self.values_in_force = self.values   #: with the autopilot's, once read
        self.target = (config.target_system, config.target_component) \
            if config.target_system else None
        self.target_address = None
        self._address_heartbeat = None  #: the last vehicle heartbeat from target_address
        self.address_conflicts = 0      #: frames of the vehicle's id from another address
        self.last_heartbeat_rx = None
        self.last_heartbeat_tx = None
        self.armed = False
        self.custom_mode = None
        self.enabled = False
        self.failsafe = None           #: why the last failsafe ran (None: never)
        self.state = 'idle'            #: idle, arming, holding, driving, landing, releasing
        self.command = None            #: (t, u1, u2) of the last finite cmd_accel
        self.rejected_commands = 0
        self.foreign_messages = 0
        self.statustext = ''
        self.last_ack = None
        self.hover = HoverEstimator(adapter.hover, adapter.mapping.hover_throttle)
        self.pitch = PitchAdapter(adapter.angle)
        self.cross = CrossAxisHold(adapter.cross)
        self.mapping_in_force = None   #: angle, rate or direct while driving
        self.params_read = {}          #: autopilot parameter name -> value
        self.param_changes = []        #: (bridge name, configured, autopilot's)
        self.param_error = ''
        self._params_wanted = autopilot.wanted(config.profile, self.values)
        self._params_since = None
        self._params_asked = None
        self._params_applied = False
        self._arm = None               #: (want, started, last sent) of a pending request
        self._arm_first_frame = None   #: when the first throttle-min frame of it went out
        self._land_since = None
        self._land_sent = None
        self._release_until = None
        self._release_channels = ()
        self._yaw0 = None
        self._drive_mode = None
        self._mode_before = None       #: the mode at enable (release goes back to it)
        self._mode_confirmed = False   #: the heartbeat has shown the mode the bridge drives in
        self._mode_asked = None        #: when the attitude-target mode was last requested
        self._enabled_at = None
        self._release_mode = None      #: attitude_target release: the mode to ask for
        self._release_target = False   #: the failsafe stops attitude targets (not sticks)
        self._curve = adapter.mapping
        self.probe_input = None        #: a ProbeInput while ``calibrate`` flies a test
        self.landed_state = None       #: EXTENDED_SYS_STATE landed_state, if streamed
        self.boot_clock = BootClock()  #: the autopilot's time_boot_ms on our clock
        self.attitude = None           #: the last Attitude
        self.position = None           #: the last Position
        self._rx = {}                  #: message type -> last receive time
        self._requested = {}           #: message id -> last request time
        self._residual = (0.0, 0.0, 0.0)   #: rounding errors carried to the next frame
        self.last_sent = Sent('none', (), 'not started')
        self._last_tick = None
        self.tick_gap_max = 0.0        #: the longest time between two ticks [s]
        self.command_gap_max = 0.0     #: the longest time between two commands since enable
        self.stalls = 0                #: ticks deferred because the bridge itself stalled

    def plane_pitch(self):
        """
        Return the pitch [rad, ROS] the controller sees: the tilt model (2) would need.

        The autopilot's pitch less the calibrated ``hover_pitch`` (the pitch it reports
        while its thrust points straight up) is the tilt of the thrust in the plane,
        ROS sign (nose down positive).  Model (2) has no drag; the real vehicle needs
        more tilt to keep moving (x'' = g tan(tilt) - horizontal_drag vx), so with
        ``drag_compensation`` the controller sees the tilt that gives the same
        acceleration without drag, atan(tan(tilt) - horizontal_drag vx / g), and the
        bridge adds the difference back when it sends the pitch.
        """
        if self.attitude is None:
            return 0.0
        tilt = -(self.attitude.pitch - self.adapter.hover_pitch)
        return tilt - self._drag_tilt(tilt)

    def plane_pitch_rate(self):
        """Return the rate of ``plane_pitch`` [rad/s, ROS]: the gyro's, less the drag tilt's."""
        if self.attitude is None:
            return 0.0
        rate = -self.attitude.pitch_rate
        c = self.adapter.horizontal_drag
        if not c:
            return rate
        # d/dt atan(c vx / g) ~ c x'' / g, and model (2) gives x'' = g tan(plane_pitch)
        return rate - c * math.tan(max(-1.0, min(1.0, self.plane_pitch())))

    def _drag_tilt(self, tilt):
        """Return the part of ``tilt`` that only holds the drag of the motion in the plane."""
        c = self.adapter.horizontal_drag
        if not c or self.position is None:
            return 0.0
        p = self.position
        yaw = self.plane_heading
        vx = p.v_north * math.cos(yaw) + p.v_east * math.sin(yaw)
        vx = max(-5.0, min(5.0, vx))
        return tilt - math.atan(math.tan(tilt) - c * vx / GRAVITY)

    @property
    def plane_heading(self):
        """Return the heading [rad] the flight plane is held along (the yaw at enable)."""
        if self._yaw0 is not None:
            return self._yaw0
        return self.attitude.yaw if self.attitude is not None else 0.0

    @property
    def hover_seed(self):
        """Return where the hover estimate starts: ``hover_seed``, or the curve's hover."""
        return self.values['hover_seed'] or self.mapping.hover_throttle

    @property
    def mapping(self):
        """Return the RC mapping in force (the autopilot's values once read)."""
        return self.adapter.mapping

    def reconfigure(self, values):
        """Take new bridge parameters (the autopilot's values stay in force); ParamError."""
        config, adapter, merged = configs_from_params(values)
        if self.params_read:
            merged, _ = autopilot.apply(config.profile, BRIDGE_PARAMS, merged, self.params_read)
            config, adapter, merged = configs_from_params(merged)
        self.config, self.adapter, self.values = config, adapter, validate(BRIDGE_PARAMS, values)
        self.values_in_force = merged
        self.hover.config = adapter.hover
        self.cross.config = adapter.cross
        if self.mapping_in_force is not None:
            self.pitch.model = adapter.model(self.mapping_in_force)

    # ---------------------------------------------------------------- inputs

    def set_command(self, now, accel_z, pitch_accel):
        """
        Take a cmd_accel (specific thrust [m/s^2], pitch acceleration [rad/s^2]).

        Non-finite values are dropped (and counted); the previous command ages out.
        """
        try:        # Python floats: a numpy float32 would carry its precision into the state
            accel_z, pitch_accel, now = float(accel_z), float(pitch_accel), float(now)
        except (TypeError, ValueError, OverflowError):
            self.rejected_commands += 1
            return False
        if not (math.isfinite(accel_z) and math.isfinite(pitch_accel) and math.isfinite(now)):
            self.rejected_commands += 1
            return False
        if self.enabled and self.command is not None:
            self.command_gap_max = max(self.command_gap_max, now - self.command[0])
        self.command = (now, frames.u1_from_thrust_accel(accel_z), pitch_accel)
        return True

    def _address_alive(self, now):
        """Whether the pinned address sent a heartbeat within ``link_timeout``."""
        return (self._address_heartbeat is not None
                and now - self._address_heartbeat <= self.config.link_timeout)

    def link_up(self, now):
        """Whether a heartbeat of the locked vehicle arrived within ``link_timeout``."""
        return (self.target is not None and self.last_heartbeat_rx is not None
                and now - self.last_heartbeat_rx <= self.config.link_timeout)

    def command_fresh(self, now):
        """Whether the last command is younger than ``command_timeout``."""
        return (self.command is not None
                and now - self.command[0] <= self.config.command_timeout)

    def telemetry_fresh(self, now):
        """Whether ATTITUDE and LOCAL_POSITION_NED are younger than ``telemetry_timeout``."""
        limit = self.config.telemetry_timeout
        return (self.attitude is not None and self.position is not None
                and now - self.attitude.t <= limit and now - self.position.t <= limit)

    @property
    def params_ready(self):
        """Whether the autopilot's parameters are in force (or not wanted)."""
        return self.config.autopilot_params == 'configured' or self._params_applied

    def poll(self, now):
        """Read what the link has received; return the new Pose/Imu samples, oldest first."""
        out = []
        for message, address in self.link.receive():
            sample = self.handle(message, address, now)
            if sample is not None:
                out.append(sample)
        return out

    def handle(self, msg, address, now):
        """Handle one received message; return a PoseSample/ImuSample or None."""
        kind = msg.get_type()
        src = msg.get_srcSystem()
        if self.target is None:
            if kind == 'HEARTBEAT' and msg.type != mavlink.MAV_TYPE_GCS \
                    and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID:
                self.target = (src, msg.get_srcComponent())
            else:
                return None
        if src != self.target[0]:
            self.foreign_messages += 1
            return None
        if address is not None and address != self.target_address:
            if self.target_address is not None and self._address_alive(now):
                # The vehicle's id from a second address while the first still speaks:
                # a spoof, or a second route.  Neither may steer the stream or the state.
                self.address_conflicts += 1
                return None
            self.target_address = address
            pin = getattr(self.link, 'pin', None)
            if pin is not None:
                pin(address)
        if address is not None and kind == 'HEARTBEAT':
            self._address_heartbeat = now
        self._rx[kind] = now
        if kind == 'HEARTBEAT':
            if msg.type == mavlink.MAV_TYPE_GCS:
                return None
            self.last_heartbeat_rx = now
            self.armed = bool(msg.base_mode & ARMED_FLAG)
            self.custom_mode = msg.custom_mode
            if self.state == 'driving' and self.custom_mode == self._drive_mode:
                self._mode_confirmed = True
            elif self.state == 'driving' and (self._mode_confirmed
                                              or self.custom_mode != self._mode_before):
                self._failsafe(f'mode changed to {mode_name(self.config.profile, msg.custom_mode)}'
                               ' (not by the bridge): channels released to the pilot', now,
                               release=True)
        elif kind == 'ATTITUDE':
            values = (msg.roll, msg.pitch, msg.yaw, msg.rollspeed, msg.pitchspeed)
            if not all(map(math.isfinite, values)):
                return None
            self.attitude = Attitude(now, *values)
            taken = self.boot_clock.stamp(now, msg.time_boot_ms)
            return ImuSample(taken, self.plane_pitch(), self.plane_pitch_rate())
        elif kind == 'LOCAL_POSITION_NED':
            values = (msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz)
            if self.attitude is None or not all(map(math.isfinite, values)):
                return None
            self.position = Position(now, *values)
            yaw0 = self.attitude.yaw if self._yaw0 is None else self._yaw0
            x, z = plane_position(msg.x, msg.y, msg.z, yaw0)
            vx, vz = plane_position(msg.vx, msg.vy, msg.vz, yaw0)
            if self.state == 'driving':
                tilt = math.acos(max(-1.0, min(1.0, self._cos_tilt())))
                self.hover.measure(now, z, vz, tilt)
            taken = self.boot_clock.stamp(now, msg.time_boot_ms)
            y = cross_plane(msg.x, msg.y, yaw0)
            return PoseSample(taken, x, z, self.plane_pitch(), vx, vz, y)
        elif kind == 'PARAM_VALUE':
            self._param_value(msg)
        elif kind == 'EXTENDED_SYS_STATE':
            self.landed_state = msg.landed_state
        elif kind == 'STATUSTEXT':
            self.statustext = msg.text
        elif kind == 'COMMAND_ACK':
            self.last_ack = (msg.command, msg.result)
        return None

    def _param_value(self, msg):
        name = msg.param_id
        if isinstance(name, bytes):
            name = name.decode('ascii', errors='replace')
        name = name.rstrip('\x00')
        if name in self._params_wanted and math.isfinite(msg.param_value):
            self.params_read[name] = float(msg.param_value)

    # -------------------------------------------------------------- requests

    def request_enable(self, on, now):
        """Enable (drive the vehicle from cmd_accel) or disable; return (ok, message)."""
        if not on:
            if self.enabled:
                self._failsafe('disabled by request', now)
                return True, f'disabled: {self.config.failsafe_action}'
            return True, 'already disabled'
        if self.enabled:
            return True, 'already enabled'
        why = self._enable_refusal(now)
        if why:
            return False, f'refused: {why}'
        cfg = self.config
        if cfg.attitude_target:
            meaning = None
            mapping = ANGLE if self.adapter.pitch_mapping == 'auto' \
                else self.adapter.pitch_mapping
        else:
            meaning = stick_meaning(cfg.profile, self.custom_mode)
            mapping = meaning if self.adapter.pitch_mapping == 'auto' \
                else self.adapter.pitch_mapping
        try:
            curve = self._curve_for(meaning)
        except ValueError as error:     # an autopilot value the curve cannot take
            return False, f'refused: {error}'
        on_ground = (self.state == 'holding'
                     or self.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND)
        att, pos = self.attitude, self.position
        if cfg.attitude_target and cfg.profile == 'ardupilot' \
                and self.state in ('holding', 'arming'):
            self._send_override(release_frame(self._driven_channels()))   # sticks back
        self.enabled = True
        self.failsafe = None
        self.command_gap_max = 0.0
        self._yaw0 = att.yaw
        self._mode_before = self.custom_mode
        self._drive_mode = target_mode(cfg.profile) if cfg.attitude_target \
            else self.custom_mode
        self._mode_confirmed = self.custom_mode == self._drive_mode
        self._mode_asked = None
        self._enabled_at = now
        self.mapping_in_force = mapping
        self.pitch.model = self._axis_model(mapping)
        self.pitch.reset(self.plane_pitch(), self.plane_pitch_rate())
        self.cross.reset(cross_plane(pos.north, pos.east, self._yaw0))
        self._curve = curve
        self.hover.start(now, self.hover_seed, on_ground, -pos.down, -pos.v_down)
        self._land_since = self._release_until = None
        self._residual = (0.0, 0.0, 0.0)
        self.state = 'driving'
        name = mode_name(cfg.profile, self.custom_mode)
        search = 'search from the ground' if on_ground else 'estimate'
        if cfg.attitude_target:
            kind = 'an attitude quaternion' if mapping == ANGLE else 'body rates'
            return True, (f'enabled: SET_ATTITUDE_TARGET with {kind} ({mapping} model), '
                          f'{mode_name(cfg.profile, self._drive_mode)} requested from {name}, '
                          f'hover {search} from {self.hover_seed:.3f}')
        return True, f'enabled: {mapping} mapping in {name}, hover {search} from ' \
                     f'{self.hover_seed:.3f}'

    def _axis_model(self, mapping, roll=False):
        """
        Return the AxisModel of ``mapping`` for the interface in force.

        Attitude targets in GUIDED_NOGPS / OFFBOARD have no ACRO trainer: the rate
        model's levelling is 0 there.
        """
        model = self.adapter.roll_model(mapping) if roll else self.adapter.model(mapping)
        if self.config.attitude_target and mapping == RATE:
            model = replace(model, k_level=0.0)
        return model

    def _enable_refusal(self, now):
        if not self.link_up(now):
            return 'no vehicle heartbeat (link down)'
        if not self.armed:
            return 'the vehicle is not armed (call ~/arm first)'
        if self._arm is not None:
            return 'an arm request is in progress'
        if not self.command_fresh(now):
            return 'no fresh cmd_accel (is the controller running?)'
        if not self.telemetry_fresh(now):
            return ('no fresh ATTITUDE and LOCAL_POSITION_NED (the autopilot needs a position '
                    'estimate; SITL takes about 40 s after boot)')
        if self.param_error:
            return self.param_error
        if not self.params_ready:
            return f'autopilot parameters not read yet ({self._params_missing()})'
        name = mode_name(self.config.profile, self.custom_mode)
        if self.config.attitude_target:
            return self._target_refusal(name)
        meaning = stick_meaning(self.config.profile, self.custom_mode)
        if meaning is None:
            return (f'flight mode {name}: the bridge knows what the sticks mean only in '
                    'STABILIZE (angle) and ACRO (rate)')
        wanted = self.adapter.pitch_mapping
        if wanted in (ANGLE, RATE) and wanted != meaning:
            return (f'pitch_mapping {wanted} does not fit {name}, where the stick is '
                    f'{"a lean angle" if meaning == ANGLE else "a body rate"}')
        return ''

    def _params_missing(self):
        missing = [n for n in self._params_wanted if n not in self.params_read]
        return (f'{len(missing)} missing: {", ".join(missing[:4])}'
                f'{"..." if len(missing) > 4 else ""}')

    def _target_refusal(self, name):
        cfg = self.config
        if self.custom_mode not in TARGET_FROM[cfg.profile]:
            allowed = ', '.join(mode_name(cfg.profile, m) for m in TARGET_FROM[cfg.profile])
            return (f'flight mode {name}: attitude_target switches to '
                    f'{mode_name(cfg.profile, target_mode(cfg.profile))} only from {allowed}')
        if cfg.profile == 'ardupilot':
            return target.guid_options_refusal(self.params_read.get('GUID_OPTIONS'))
        return ''

    def _curve_for(self, meaning):
        acro_mid = autopilot.acro_hover(self.params_read)
        if meaning == RATE and acro_mid is not None and self.config.profile == 'ardupilot':
            return rc_mapping.RcMapping(self.mapping.throttle, self.mapping.pitch,
                                        self.mapping.roll, acro_mid, self.mapping.throttle_curve)
        return self.mapping

    def set_probe_input(self, probe_input):
        """
        Fly a step test (``calibrate``): a ProbeInput in place of the adapter, or None.

        Only while driving, with every watchdog and failsafe as before; a failsafe
        ends it.  While a pitch stick is injected the reference pitch follows the
        measured one, so the adapter takes over smoothly afterwards.
        """
        if probe_input is not None and (self.state != 'driving'
                                        or self.config.attitude_target):
            return False        # calibrate with rc_override: the loop models are the same
        if probe_input is not None and not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                for v in probe_input if v is not None):
            return False        # a non-finite stick or scale must never reach an actuator
        self.probe_input = probe_input
        return True

    def request_mode(self, name, now):
        """
        Ask the autopilot for a flight mode (ArduCopter: STABILIZE or ACRO) while not driving.

        For a bench or SITL: on a real vehicle the pilot's mode switch decides.  Returns
        (ok, message); the heartbeat shows when the mode is in force.
        """
        modes = {'STABILIZE': COPTER_STABILIZE, 'ACRO': COPTER_ACRO}
        if self.config.profile != 'ardupilot' or name.upper() not in modes:
            return False, f'refused: mode {name!r} (the bridge asks only for STABILIZE or ACRO)'
        if not self.link_up(now):
            return False, 'refused: no vehicle heartbeat (link down)'
        if self.enabled:
            return False, 'refused: disable first'
        self._command_long(mavlink.MAV_CMD_DO_SET_MODE,
                           mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, modes[name.upper()])
        return True, f'{name.upper()} requested'

    def request_arm(self, on, now):
        """Arm (throttle held at minimum) or disarm; return (ok, message)."""
        if not self.link_up(now):
            return False, 'refused: no vehicle heartbeat (link down)'
        if on:
            if self.enabled:
                return False, 'refused: disable first (arming needs the throttle at minimum)'
            if self.armed:
                return True, 'already armed'
            if self.param_error:
                return False, f'refused: {self.param_error}'
            self._arm = (True, now, None)
            self._arm_first_frame = None
            self.state = 'arming'
            if not self.params_ready:
                return True, (f'arming: waiting for the autopilot parameters '
                              f'({self._params_missing()}), then throttle at minimum')
            return True, 'arming: throttle held at minimum, waiting for the heartbeat'
        if self.enabled:
            self._failsafe('disarm requested', now)
        self._arm = (False, now, None)
        return True, 'disarm requested'

    # ------------------------------------------------------------------ tick

    def tick(self, now):
        """Run one period: heartbeat, stream and parameter requests, watchdogs, one frame."""
        if self.last_heartbeat_tx is None or now - self.last_heartbeat_tx >= 1.0:
            self.link.send(mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                mavlink.MAV_STATE_ACTIVE, 3))
            self.last_heartbeat_tx = now
        up = self.link_up(now)
        if up:
            self._request_streams(now)
            self._request_params(now)
        gap = None if self._last_tick is None else now - self._last_tick
        self._last_tick = now
        if gap is not None:
            self.tick_gap_max = max(self.tick_gap_max, gap)
        if self.enabled and gap is not None and gap > self.config.command_timeout:
            # The bridge itself did not run: a command or sample may wait in its queue.
            # Judge the inputs one tick later, and send nothing stale meanwhile.
            self.stalls += 1
            self.last_sent = Sent('none', (), f'bridge stalled {gap:.2f} s: inputs judged '
                                  'next tick')
            return self.last_sent
        if self.enabled:
            if not up:
                self._failsafe('link lost: no heartbeat for '
                               f'{self._age(now, self.last_heartbeat_rx):.2f} s', now)
            elif not self.command_fresh(now):
                age = self._age(now, self.command[0] if self.command else None)
                self._failsafe(f'cmd_accel stale ({age:.2f} s)', now)
            elif not self.telemetry_fresh(now):
                self._failsafe('telemetry stale (ATTITUDE or LOCAL_POSITION_NED older than '
                               f'{self.config.telemetry_timeout:g} s)', now)
        if self.enabled and not self._mode_confirmed:
            self._ask_target_mode(now)
        if self._arm is not None and up:
            self._tick_arm(now)
        sent = self._output(now, up)
        self.last_sent = sent
        return sent

    def shutdown(self, now):
        """Run the failsafe at once (the caller is going away); send it a few times."""
        if self.enabled or self.state in ('driving', 'holding', 'arming', 'landing'):
            self._failsafe('shutdown', now)
            if self.config.failsafe_action == 'land':
                for _ in range(3):
                    self._send_land()
            for _ in range(3):
                self._send_release()
        self.state = 'idle'

    # ------------------------------------------------------------- internals

    @staticmethod
    def _age(now, t):
        return math.inf if t is None else now - t

    def _cos_tilt(self):
        att = self.attitude
        return math.cos(att.pitch) * math.cos(att.roll) if att is not None else 1.0

    def _driven_channels(self):
        m = self.mapping
        if self.adapter.cross.enabled:
            return m.channels
        return m.channels[:2]

    def _failsafe(self, reason, now, release=False):
        was_driving = self.state in ('driving', 'holding', 'arming')
        self.enabled = False
        self.probe_input = None
        self.failsafe = reason
        self.hover.stop()
        self._release_mode = None
        self.mapping_in_force = None
        if not was_driving:
            return
        self._release_channels = self._driven_channels()
        self._release_target = self.config.attitude_target and self.state == 'driving'
        if self.config.failsafe_action == 'land' and self.armed and not release:
            self.state = 'landing'
            self._land_since = now
            self._land_sent = None
        else:
            self.state = 'releasing'
            self._release_until = now + self.config.release_duration
            if self._release_target and not release \
                    and self._mode_before not in (None, self._drive_mode):
                self._release_mode = self._mode_before   # hand back to the pilot's mode

    def _mode_command(self, custom_mode):
        """Send DO_SET_MODE for a heartbeat's ``custom_mode`` (PX4: main and sub mode)."""
        if self.config.profile == 'px4':
            params = ((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF)
        else:
            params = (custom_mode,)
        self._command_long(mavlink.MAV_CMD_DO_SET_MODE,
                           mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, *params)

    def _ask_target_mode(self, now):
        """Ask for GUIDED_NOGPS / OFFBOARD until the heartbeat shows it, or give up."""
        cfg = self.config
        waited = now - self._enabled_at
        name = mode_name(cfg.profile, self._drive_mode)
        if waited > cfg.mode_timeout:
            self._failsafe(f'{name} not entered within {cfg.mode_timeout:g} s of enable '
                           f'({self.statustext or "no status text"})', now)
            return
        if cfg.profile == 'px4' and waited < cfg.offboard_lead:
            return          # PX4 takes OFFBOARD only once the setpoint stream runs
        if self._mode_asked is None or now - self._mode_asked >= 0.5:
            self._mode_command(self._drive_mode)
            self._mode_asked = now

    def _request_streams(self, now):
        cfg = self.config
        for msg_id, name, rate in ((mavlink.MAVLINK_MSG_ID_ATTITUDE, 'ATTITUDE',
                                    cfg.attitude_rate_hz),
                                   (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                                    'LOCAL_POSITION_NED', cfg.position_rate_hz),
                                   (mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
                                    'EXTENDED_SYS_STATE', 2.0)):
            seen = self._rx.get(name)
            if seen is not None and now - seen <= max(0.5, 5.0 / rate):
                continue
            last = self._requested.get(msg_id)
            if last is not None and now - last < 2.0:
                continue
            self._requested[msg_id] = now
            self._command_long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1.0e6 / rate)

    def _request_params(self, now):
        if self.config.autopilot_params != 'read' or self._params_applied or self.param_error:
            return
        missing = [n for n in self._params_wanted if n not in self.params_read]
        if not missing:
            try:
                merged, self.param_changes = autopilot.apply(
                    self.config.profile, BRIDGE_PARAMS, self.values, self.params_read)
                _, adapter, _ = configs_from_params(merged)
            except (ParamError, ValueError) as error:
                self.param_error = str(error)
                return
            self.adapter = adapter
            self.values_in_force = merged
            self.hover.seed = self.values['hover_seed'] or adapter.mapping.hover_throttle
            self.hover.config = adapter.hover
            self.cross.config = adapter.cross
            self._params_applied = True
            return
        if self._params_since is None:
            self._params_since = now
        if now - self._params_since > self.config.param_timeout:
            self.param_error = (f'the autopilot did not send {", ".join(missing)} within '
                                f'{self.config.param_timeout:g} s (autopilot_params: '
                                'configured uses the params file instead)')
            return
        if self._params_asked is not None and now - self._params_asked < PARAM_RETRY:
            return
        self._params_asked = now
        for name in missing:
            self.link.send(mavlink.MAVLink_param_request_read_message(
                self.target[0], self.target[1], name.encode('ascii'), -1))

    def _command_long(self, command, *params):
        p = list(params) + [0.0] * (7 - len(params))
        self.link.send(mavlink.MAVLink_command_long_message(
            self.target[0], self.target[1], command, 0, *p))

    def _tick_arm(self, now):
        want, started, last = self._arm
        if want == self.armed:
            self._arm = None
            if want:
                self.state = 'holding'
            return
        if want and not self.params_ready:
            # The throttle minimum is the autopilot's RCn_MIN: nothing goes out before it
            # is read, and arm_timeout counts from then.
            if self.param_error:
                self._arm = None
                self.failsafe = f'arm not sent: {self.param_error}'
                self.state = 'idle'
            else:
                self._arm = (want, now, last)
            return
        if now - started > self.config.arm_timeout:
            self._arm = None
            self.failsafe = (f'{"arm" if want else "disarm"} not confirmed within '
                             f'{self.config.arm_timeout:g} s ({self.statustext or "no reason"})')
            if want:
                self.state = 'releasing'
                self._release_channels = self._driven_channels()
                self._release_until = now + self.config.release_duration
            return
        if want:    # let throttle-min overrides arrive first: ARM_SETTLE after the first
            first = self._arm_first_frame
            if first is None or now - first < ARM_SETTLE:
                return
        if last is None or now - last >= 0.5:
            self._command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0 if want else 0.0)
            self._arm = (want, started, now)

    def _hover_sticks(self, now):
        out = self.hover.hover(now)
        return rc_mapping.Sticks(rc_mapping.throttle_for_output(self._curve, out), 0.0, 0.0)

    def _drag_offset(self):
        """Return (offset, offset rate) of the tilt that holds the drag (``plane_pitch``)."""
        tilt = -(self.attitude.pitch - self.adapter.hover_pitch)
        return (self._drag_tilt(tilt),
                self.adapter.horizontal_drag * math.tan(self.pitch.theta))

    def _cross_angle(self, airborne):
        """Return the out-of-plane hold's roll [rad, autopilot sign], or None (off, ground)."""
        pos = self.position
        if not airborne:
            self.cross.reset(cross_plane(pos.north, pos.east, self._yaw0))
            return None
        if not self.adapter.cross.enabled:
            return None
        c, s = math.cos(self._yaw0), math.sin(self._yaw0)
        y = -pos.north * s + pos.east * c
        vy = -pos.v_north * s + pos.v_east * c
        return self.cross.step(y, vy)

    def _thrust_output(self, now, u1, boost):
        """
        Return the throttle output [0, 1] that gives the body thrust u1 of model (2).

        u1 = 1 is the hover estimate's throttle (with the climb drag's term); ``boost``:
        the autopilot divides the output by cos(tilt) itself, so it is multiplied here.
        """
        thrust = self.hover.thrust(now, u1, -self.position.v_down)
        test = self.probe_input
        if test is not None and test.thrust_scale is not None:
            thrust *= test.thrust_scale
        cos_tilt = self._cos_tilt()
        out = thrust * self.hover.hover(now) * (cos_tilt if boost else 1.0)
        out = min(max(out, 0.0), 1.0)
        self.hover.command(now, out if boost else out * cos_tilt)
        return out

    def _command_sticks(self, now):
        """Turn u1, u2 of model (2) into the sticks of this autopilot (the adapter)."""
        _, u1, u2 = self.command
        att = self.attitude
        dt = 1.0 / self.config.rate_hz
        airborne = self.hover.airborne
        test = self.probe_input
        if test is not None and test.pitch_stick is not None:
            pitch = max(-1.0, min(1.0, test.pitch_stick))
            self.pitch.reset(self.plane_pitch(), self.plane_pitch_rate())
        elif airborne:
            pitch = self.pitch.step(dt, u2, self.plane_pitch(), *self._drag_offset())
        else:
            pitch = self.pitch.hold(self.plane_pitch(), self.plane_pitch_rate())
        angle = self._cross_angle(airborne)
        roll = 0.0
        if angle is not None and self.mapping_in_force != DIRECT:
            roll = hold_stick(self._axis_model(self.mapping_in_force, roll=True), angle,
                              att.roll)
        boost = self.adapter.angle_boost and self.mapping_in_force == ANGLE
        out = self._thrust_output(now, u1, boost)
        return rc_mapping.Sticks(rc_mapping.throttle_for_output(self._curve, out), pitch,
                                 max(-1.0, min(1.0, roll)))

    def _target_boost(self):
        """Whether the autopilot boosts a target's thrust (ArduCopter: ATC_ANGLE_BOOST)."""
        return self.config.profile == 'ardupilot' and self.adapter.angle_boost

    def _command_target(self, now):
        """
        Turn u1, u2 of model (2) into a SET_ATTITUDE_TARGET (the same adapter, no sticks).

        ``angle``: the attitude (roll of the out-of-plane hold, pitch of the loop
        inversion, yaw held at enable) as a quaternion; ``rate``: the body rates that
        the rate model gives, roll and yaw steered back to their targets.
        """
        _, u1, u2 = self.command
        att = self.attitude
        dt = 1.0 / self.config.rate_hz
        airborne = self.hover.airborne
        mapping = self.mapping_in_force
        if airborne:
            pitch = self.pitch.target(dt, u2, self.plane_pitch(), *self._drag_offset())
        else:
            self.pitch.hold(self.plane_pitch(), self.plane_pitch_rate())
            pitch = 0.0
        angle = self._cross_angle(airborne)
        roll = 0.0
        if airborne:
            roll = hold_target(self._axis_model(mapping, roll=True),
                               0.0 if angle is None else angle, att.roll)
        out = self._thrust_output(now, u1, self._target_boost())
        pitch = bounded(self.pitch.model, pitch)
        roll = bounded(self._axis_model(mapping, roll=True), roll)
        if mapping == ANGLE:
            return target.angle_target(roll, pitch, self._yaw0, out)
        return target.rate_target(roll, pitch, target.yaw_hold_rate(att.yaw, self._yaw0), out)

    def _hover_target(self, now):
        """Return the level attitude target at the hover estimate (while LAND is asked)."""
        return target.angle_target(self.adapter.hover_roll, self.adapter.hover_pitch,
                                   self.plane_heading, self.hover.hover(now))

    def _send_target(self, value, reason):
        self.link.send(mavlink.MAVLink_set_attitude_target_message(
            int(max(0.0, self._last_tick or 0.0) * 1000.0) & 0xFFFFFFFF,   # our time, ms
            self.target[0], self.target[1],
            value.type_mask, value.q, value.body_roll_rate, value.body_pitch_rate,
            value.body_yaw_rate, value.thrust))
        return Sent('target', (value.type_mask, *value.q, *value[2:]), reason)

    def _send_sticks(self, sticks, reason):
        m = self.mapping
        if self.config.profile == 'px4':
            x, y, z = rc_mapping.to_manual_control(sticks)
            if not self.adapter.cross.enabled:
                y = 0
            self.link.send(mavlink.MAVLink_manual_control_message(
                self.target[0], x, y, z, 0, 0))
            return Sent('manual', (x, y, z, 0), reason)
        r_throttle, r_pitch, r_roll = self._residual
        throttle, r_throttle = rc_mapping.quantize(
            m.throttle, rc_mapping.throttle_pwm(m.throttle, sticks.throttle, exact=True),
            r_throttle)
        pitch, r_pitch = rc_mapping.quantize_centred(m.pitch, sticks.pitch, r_pitch)
        roll, r_roll = rc_mapping.quantize_centred(m.roll, sticks.roll, r_roll)
        self._residual = (r_throttle, r_pitch, r_roll)
        pwm = (throttle, pitch, roll)
        driven = {m.throttle.number: pwm[0], m.pitch.number: pwm[1]}
        if self.adapter.cross.enabled:
            driven[m.roll.number] = pwm[2]
        values = override_frame(driven)
        self._send_override(values)
        return Sent('override', values, reason)

    def _send_override(self, values):
        self.link.send(mavlink.MAVLink_rc_channels_override_message(
            self.target[0], self.target[1], *values))

    def _send_release(self):
        if self.target is None:
            return Sent('none', (), 'no vehicle')
        if self._release_target:
            if self._release_mode is None or self.custom_mode == self._release_mode:
                self._release_mode = None
                return Sent('none', (), 'released (SET_ATTITUDE_TARGET stopped)')
            self._mode_command(self._release_mode)
            return Sent('mode', (self._release_mode,), 'released: '
                        f'{mode_name(self.config.profile, self._release_mode)} requested')
        if self.config.profile == 'px4':
            return Sent('none', (), 'released (MANUAL_CONTROL stopped)')
        values = release_frame(self._release_channels or self._driven_channels())
        self._send_override(values)
        return Sent('release', values, 'released')

    def _send_land(self):
        if self.target is None:
            return
        if self.config.profile == 'px4':
            self._command_long(mavlink.MAV_CMD_NAV_LAND)
        else:
            self._command_long(mavlink.MAV_CMD_DO_SET_MODE,
                               mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, COPTER_LAND)

    def _landed_mode(self):
        return self.custom_mode == (PX4_LAND if self.config.profile == 'px4' else COPTER_LAND)

    def _output(self, now, up):
        if self.target is None:
            return Sent('none', (), 'no vehicle yet')
        state = self.state
        if state == 'driving':
            if self.config.attitude_target:
                why = 'driving' if self._mode_confirmed else \
                    f'driving: {mode_name(self.config.profile, self._drive_mode)} requested'
                return self._send_target(self._command_target(now), why)
            return self._send_sticks(self._command_sticks(now), 'driving')
        if state in ('arming', 'holding'):
            if not up:
                self._failsafe('link lost while armed and holding', now)
                return self._output(now, up)
            if state == 'arming' and not self.params_ready:
                return Sent('none', (), 'arming: waiting for the autopilot parameters')
            if state == 'arming' and self._arm_first_frame is None:
                self._arm_first_frame = now
            return self._send_sticks(rc_mapping.Sticks(0.0, 0.0, 0.0),
                                     state + ': throttle at minimum')
        if state == 'landing':
            if self._landed_mode() or not self.armed or not up \
                    or now - self._land_since > 3.0:
                self.state = 'releasing'
                self._release_until = now + self.config.release_duration
                return self._output(now, up)
            if self._land_sent is None or now - self._land_sent >= 0.25:
                self._send_land()
                self._land_sent = now
            if self._release_target:
                return self._send_target(self._hover_target(now),
                                         'landing: LAND requested, level at hover')
            return self._send_sticks(self._hover_sticks(now),
                                     'landing: LAND requested, hover held')
        if state == 'releasing':
            if now > self._release_until:
                self.state = 'idle'
                return Sent('none', (), 'released')
            return self._send_release()
        return Sent('none', (), 'idle')

    def status(self, now):
        """Return the state as a flat dict for /diagnostics."""
        status = {
            'link': 'up' if self.link_up(now) else 'down',
            'target_system': self.target[0] if self.target else 0,
            'heartbeat_age': self._age(now, self.last_heartbeat_rx),
            'armed': self.armed,
            'mode': mode_name(self.config.profile, self.custom_mode),
            'enabled': self.enabled,
            'override': self.state,
            'failsafe': self.failsafe or '',
            'failsafe_action': self.config.failsafe_action,
            'command_age': self._age(now, self.command[0] if self.command else None),
            'command_gap_max': self.command_gap_max,
            'tick_gap_max': self.tick_gap_max,
            'stalls': self.stalls,
            'telemetry_age': self._age(now, min(self.attitude.t, self.position.t)
                                       if self.attitude and self.position else None),
            'pitch_mapping': self.mapping_in_force or self.adapter.pitch_mapping,
            'command_interface': self.config.command_interface,
            'drive_mode': (mode_name(self.config.profile, self._drive_mode)
                           + ('' if self._mode_confirmed else ' (requested)'))
            if self.enabled else '',
            'guid_options': self.params_read.get('GUID_OPTIONS', math.nan),
            'pitch_reference': self.pitch.theta,
            'pitch_reference_limited': self.pitch.limited,
            'out_of_plane_roll': self.cross.angle,
            'autopilot_params': ('configured' if self.config.autopilot_params == 'configured'
                                 else 'in force' if self._params_applied
                                 else self.param_error or
                                 f'{len(self.params_read)}/{len(self._params_wanted)} read'),
            'autopilot_param_changes': ', '.join(f'{n} {a!r}->{b!r}'
                                                 for n, a, b in self.param_changes),
            'rejected_commands': self.rejected_commands,
            'foreign_messages': self.foreign_messages,
            'address_conflicts': self.address_conflicts,
            'bad_frames': getattr(self.link, 'bad_frames', 0),
            'statustext': self.statustext,
            'last_sent': self.last_sent.kind,
            'boot_clock_offset': self.boot_clock.offset if self.boot_clock.offset is not None
            else math.nan,
            'boot_clock_reboots': self.boot_clock.reboots,
        }
        status.update(self.hover.status(now))
        return status
