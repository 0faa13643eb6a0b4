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
The bridge's safety state machine: cmd_accel in, one command path out, pose and imu back.

Pure logic over a link object (``link.MavlinkLink`` or a test double with ``send`` and
``receive``): no rclpy, no clock.  Every decision takes ``now`` [s] from the caller,
so the watchdogs are unit-tested without sleeping.  One ``tick(now)`` per period of
``rate_hz`` (20 Hz) sends at most one frame.

This module decides *when* the bridge drives; *how* is elsewhere, each its own module:

- the command paths (``interface``): ``rc_override`` (ArduPilot RC_CHANNELS_OVERRIDE),
  ``manual_control`` (PX4 MANUAL_CONTROL), ``attitude_target`` (SET_ATTITUDE_TARGET in
  GUIDED_NOGPS / OFFBOARD) — what enable needs, one driving tick, the LAND hold, the
  release;
- the vehicle adapter (``adapter``) that makes a real autopilot present the paper's
  model (2): ``telemetry`` (pose and imu in the plane, trim and drag), ``hover``,
  ``attitude``, ``crossaxis``; ``autopilot`` (the parameters read at connect),
  ``modes`` (flight modes), ``timesync``.

The states, the events and every transition are one table, ``machine.TABLE``
(docs/bridge.md shows it): this module observes the vehicle, the requests and the
watchdogs, names what happened as a ``machine.Event`` and carries out the row
(``_fire``), and each tick sends what the state sends (``_output``).  A failsafe
(disable, cmd_accel older than ``command_timeout``, ATTITUDE or LOCAL_POSITION_NED
older than ``telemetry_timeout``, no vehicle heartbeat for ``link_timeout``, a disarm,
the mode not entered within the path's time, a mode the bridge did not ask for)
lands or releases as ``machine.failsafe_choice`` says.  It latches: only a new enable
drives again, and never while LAND is asked (``landing``).

Safety rules (DESIGN.md, SAFETY CONTRACT):

- The bridge drives only while the link is up, the operator has enabled it, and the
  command and the telemetry are fresh.  Enable is refused, with the reason, unless
  the vehicle is armed, the command path accepts the mode (``refusal``) and, with
  ``autopilot_params: read``, the autopilot's parameters are in force.
- ``land`` (the default; see ``params``) asks for LAND and holds level at the hover
  estimate until a heartbeat shows LAND, then releases; ``release`` releases at once.
- Ages are judged by a running bridge: a tick that comes more than ``command_timeout``
  after the previous one (the bridge's own process stalled, its queued inputs unread)
  sends nothing and judges the inputs on the next tick, after the queue has been read.
- Arming only on request, only while not enabled, with the throttle held at minimum
  (throttle-min sticks ``ARM_SETTLE`` before the arm command; with ``autopilot_params:
  read`` only once the autopilot's RCn_MIN is known).
- Non-finite commands are dropped before the adapter; each path bounds what it sends.
- Telemetry and heartbeats from a system other than the locked vehicle are ignored; so
  are frames with the vehicle's id from a new address while the address the stream is
  pinned to still sends heartbeats (within ``link_timeout``): only a vehicle that went
  silent there can move the stream (counted as ``address_conflicts``).  With signing
  on, unsigned or wrongly signed frames never get here (``link``).
"""

from dataclasses import dataclass
import math
from typing import NamedTuple

from pvtol_bridge import autopilot, machine, modes, preflight, room
from pvtol_bridge.adapter import AdapterConfig, VehicleAdapter
from pvtol_bridge.attitude import DIRECT
from pvtol_bridge.attitude_target import AttitudeTargetPath
from pvtol_bridge.consistency import EstimateCheck
from pvtol_bridge.external_nav import ExternalNav
from pvtol_bridge.machine import Action, Event, State
from pvtol_bridge.manual_control import ManualControl
from pvtol_bridge.params import AUTOPILOT_PARAMS, BRIDGE_PARAMS, COMMAND_INTERFACES
from pvtol_bridge.params import FAILSAFE_ACTIONS, POSE_SOURCES, PREFLIGHT_MODES, PROFILES
from pvtol_bridge.rc_override import RcOverride
from pvtol_bridge.sender import mavlink, NOTHING, Sender, Sent
from pvtol_bridge.tracker import TrackerInput
from pvtol_control.core import frames
from pvtol_control.nodes.paramspec import build, defaults, ParamError, validate

ARMED_FLAG = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
PARAM_RETRY = 1.0         #: [s] between PARAM_REQUEST_READ rounds
#: [s] between the bridge's own HEARTBEATs.  With attitude targets they alone hold
#: ArduCopter's GCS failsafe off (SET_ATTITUDE_TARGET does not; overrides and
#: MANUAL_CONTROL do), and the preflight check asks FS_GCS_TIMEOUT 2 s: at 1 Hz a single
#: lost heartbeat makes a 2 s gap and lands the vehicle, at 2 Hz it takes three in a row.
GCS_HEARTBEAT = 0.5
RANGE_RATE = 20.0         #: [Hz] DISTANCE_SENSOR asked at (``ground``; SIH publishes 50)
RANGE_REQUESTS = 3        #: times it is asked after a silence before it is taken as none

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
    estimate_jump_limit: float = _DEFAULT['estimate_jump_limit']
    preflight: str = _DEFAULT['preflight']
    safety_pilot: str = _DEFAULT['safety_pilot']
    pose_source: str = _DEFAULT['pose_source']
    tracker_timeout: float = _DEFAULT['tracker_timeout']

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
        if self.preflight not in PREFLIGHT_MODES:
            raise ParamError(f'preflight {self.preflight!r} not in {PREFLIGHT_MODES}')
        if self.pose_source not in POSE_SOURCES:
            raise ParamError(f'pose_source {self.pose_source!r} not in {POSE_SOURCES}')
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


def configs_from_params(values):
    """Return (BridgeConfig, AdapterConfig, all validated values) from a parameter dict."""
    merged = validate(BRIDGE_PARAMS, values)
    try:
        adapter = AdapterConfig.from_params(merged)
    except ValueError as error:
        raise ParamError(str(error)) from None
    config = build(BridgeConfig, BRIDGE_PARAMS, merged)
    if config.attitude_target and adapter.pitch_mapping == DIRECT:
        raise ParamError('pitch_mapping direct is a stick mapping: with command_interface '
                         'attitude_target use auto (an attitude quaternion), angle or rate')
    return config, adapter, merged


class Transition(NamedTuple):
    """The last transition: when, from, on which event, to, and why (/diagnostics)."""

    t: float
    before: State
    event: Event
    after: State
    reason: str

    def __str__(self):
        """Return 'driving --command_stale--> landing: cmd_accel stale (0.16 s)'."""
        return (f'{self.before} --{self.event}--> {self.after}'
                + (f': {self.reason}' if self.reason else ''))


class ProbeInput(NamedTuple):
    """What ``calibrate`` puts in place of the adapter while it flies a step test."""

    pitch_stick: float = None     #: the pitch stick [-1, 1], autopilot sign; None: adapter's
    thrust_scale: float = None    #: multiplies the thrust the adapter asks; None: 1


class Bridge:
    """The bridge's state machine, driven by ``poll``, ``tick`` and the requests."""

    def __init__(self, config, adapter, link, values=None):
        self.config = config
        self.link = link
        self.values = validate(BRIDGE_PARAMS, values or {})   #: configured parameters
        self.values_in_force = self.values   #: with the autopilot's, once read
        self.adapter = VehicleAdapter(adapter, no_trainer=config.attitude_target)
        v = self.values
        #: the motion-capture pose (``pose_source: tracker``), else None
        self.tracker = None
        if config.pose_source == 'tracker':
            plane = room.Plane(v['tracker_origin_x'], v['tracker_origin_y'],
                               v['tracker_origin_z'], v['tracker_yaw']) \
                if v['tracker_plane'] == 'room' else None
            self.tracker = TrackerInput(config.tracker_timeout, config.estimate_jump_limit,
                                        v['tracker_velocity_window'], plane,
                                        v['tracker_origin_z'], v['tracker_cross_window'],
                                        v['tracker_pitch_time'])
            self.adapter.telemetry.tracking = True
            self.adapter.telemetry.autopilot_velocity = v['tracker_velocity'] == 'autopilot'
            self.adapter.telemetry.velocity_tolerance = v['tracker_velocity_tolerance']
        #: the position against its velocity: a watchdog (``consistency``)
        self.estimate = EstimateCheck(config.estimate_jump_limit)
        self.sender = Sender(link, config.profile)
        #: the tracker's pose into the autopilot's EKF (with a tracker)
        self.external_nav = ExternalNav(self.sender, v['tracker_forward_rate_hz'],
                                        (v['ekf_origin_latitude'], v['ekf_origin_longitude'],
                                         v['ekf_origin_altitude']))
        stick_path = ManualControl if config.profile == 'px4' else RcOverride
        #: the sticks of the profile: arming and holding on the ground use them
        self.sticks = stick_path(config.profile, self.sender, self.adapter, config.rate_hz)
        #: the path that drives (``command_interface``)
        self.path = AttitudeTargetPath(config.profile, self.sender, self.adapter,
                                       config.rate_hz, config.mode_timeout,
                                       config.offboard_lead) \
            if config.attitude_target else self.sticks
        self._active = self.sticks     #: the path that sent last (the failsafe's)
        if config.target_system:
            self.sender.target = (config.target_system, config.target_component)
        self.target_address = None
        self._address_heartbeat = None  #: the last vehicle heartbeat from target_address
        self.address_conflicts = 0      #: frames of the vehicle's id from another address
        self.last_heartbeat_rx = None
        self.last_heartbeat_tx = None
        self.armed = False
        self.custom_mode = None
        self.failsafe = None           #: why the last failsafe ran (None: never)
        self.arm_error = ''            #: why the last arm request failed ('' none)
        self.state = State.IDLE        #: ``machine.State``
        self.transition = None         #: the last Transition (None: none yet)
        self.command = None            #: (t, u1, u2) of the last finite cmd_accel
        self.rejected_commands = 0
        self.foreign_messages = 0
        self.statustext = ''
        self.last_ack = None
        self.params_read = {}          #: autopilot parameter name -> value
        self.param_changes = []        #: (bridge name, configured, autopilot's)
        self.param_error = ''
        self._params_wanted = autopilot.wanted(config.profile, self.values)
        #: the preflight check's view of the bridge, and the names it reads with them
        self._preflight_options = preflight.Options.from_values(
            self.values, config.safety_pilot, self.values['angle_max'])
        self._preflight_wanted = preflight.names(config.profile, self._preflight_options) \
            if config.autopilot_params == 'read' else ()
        self.preflight = None          #: the preflight check's findings, once run
        self._params_since = None
        self._params_asked = None
        self._params_applied = False
        self._arm = None               #: (want, started, last sent) of a pending request
        self._arm_first_frame = None   #: when the first throttle-min frame of it went out
        self._land_since = None
        self._land_sent = None
        self._release_until = None
        self._mode_before = None       #: the mode at enable (release goes back to it)
        self._mode_confirmed = False   #: the heartbeat has shown the mode the bridge drives in
        self._enabled_at = None
        self._starting = (None, False)  #: (mapping, on the ground) of the enable in progress
        self.landed_state = None       #: EXTENDED_SYS_STATE landed_state, if streamed
        self.position_count = 0        #: LOCAL_POSITION_NED received (the EKF has a position)
        self.last_position = None      #: its last (v_north, v_east, v_down), as received
        self._rx = {}                  #: message type -> last receive time
        self._requested = {}           #: message id -> last request time
        self._unanswered = {}          #: message type -> stream requests since it came
        self.last_sent = Sent('none', (), 'not started')
        self._last_tick = None
        self.tick_gap_max = 0.0        #: the longest time between two ticks [s]
        self.command_gap_max = 0.0     #: the longest time between two commands since enable
        self.stalls = 0                #: ticks deferred because the bridge itself stalled

    # ----------------------------------------------------------------- views

    @property
    def enabled(self):
        """Whether the bridge drives (the state is driving)."""
        return self.state == State.DRIVING

    @property
    def target(self):
        """Return the (system, component) of the locked vehicle, or None."""
        return self.sender.target

    @property
    def telemetry(self):
        """Return the adapter's telemetry.PlaneTelemetry."""
        return self.adapter.telemetry

    @property
    def attitude(self):
        """Return the last ATTITUDE (telemetry.Attitude) or None."""
        return self.adapter.telemetry.attitude

    @property
    def position(self):
        """Return the last LOCAL_POSITION_NED (telemetry.Position) or None."""
        return self.adapter.telemetry.position

    @property
    def hover(self):
        """Return the hover estimate (hover.HoverEstimator)."""
        return self.adapter.hover

    @property
    def pitch(self):
        """Return the attitude-loop inversion (attitude.PitchAdapter)."""
        return self.adapter.pitch

    @property
    def plane_heading(self):
        """Return the heading [rad] the flight plane is held along (the yaw at enable)."""
        return self.adapter.telemetry.heading

    @property
    def mapping(self):
        """Return the RC mapping in force (the autopilot's values once read)."""
        return self.adapter.config.mapping

    @property
    def mapping_in_force(self):
        """Return the pitch mapping while driving (angle, rate, direct), else None."""
        return self.adapter.mapping

    @property
    def probe_input(self):
        """Return the ProbeInput of a step test, or None."""
        return self.adapter.probe_input

    @property
    def hover_seed(self):
        """Return where the hover estimate starts: ``hover_seed``, or the curve's hover."""
        return self.values['hover_seed'] or self.mapping.hover_throttle

    @property
    def params_ready(self):
        """Whether the autopilot's parameters are in force (or not wanted)."""
        return self.config.autopilot_params == 'configured' or self._params_applied

    @property
    def checked(self):
        """Whether the parameters are in force and (``preflight: enforce``) the check has run."""
        return self.params_ready and (not self._preflight_wanted or self.preflight is not None
                                      or self.config.preflight != 'enforce')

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
        return self.adapter.telemetry.fresh(now, self.config.telemetry_timeout)

    def reconfigure(self, values):
        """Take new bridge parameters (the autopilot's values stay in force); ParamError."""
        config, adapter, merged = configs_from_params(values)
        if self.params_read:
            merged, _ = autopilot.apply(config.profile, BRIDGE_PARAMS, merged, self.params_read)
            config, adapter, merged = configs_from_params(merged)
        self.config, self.values = config, validate(BRIDGE_PARAMS, values)
        self.values_in_force = merged
        self.adapter.configure(adapter)
        self.estimate.limit = config.estimate_jump_limit
        if self.tracker is not None:
            self.tracker.configure(config.tracker_timeout, config.estimate_jump_limit,
                                   merged['tracker_velocity_window'],
                                   merged['tracker_cross_window'])
            self.adapter.telemetry.autopilot_velocity = merged['tracker_velocity'] == 'autopilot'
            self.adapter.telemetry.velocity_tolerance = merged['tracker_velocity_tolerance']
        self.external_nav.rate_hz = merged['tracker_forward_rate_hz']
        # failsafe_action and angle_max are rules of the check: judge them anew
        self._preflight_options = preflight.Options.from_values(
            self.values, config.safety_pilot, self.values['angle_max'])
        if self.preflight is not None:
            self._run_preflight()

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

    def set_tracker_pose(self, now, taken, position, q):
        """
        Take a tracker pose (``pose_source: tracker``); return its PoseSample or None.

        ``taken``: when the tracker took it, on our clock [s]; ``position`` (east,
        north, up) [m] and ``q`` (w, x, y, z) in the room's ENU/FLU.  A refused sample
        (``tracker``: not finite, not newer, a jump) changes nothing and is counted; an
        accepted one is forwarded to the autopilot (``external_nav``).
        """
        if self.tracker is None:
            return None
        pose = self.tracker.on_pose(now, taken, position, q)
        if pose is None:
            return None
        self.external_nav.offer(now, pose)
        sample = self.adapter.telemetry.on_tracker(now, pose)
        if sample is not None and self.state == State.DRIVING:
            self.adapter.measure(now, sample)
        return sample

    def poll(self, now):
        """Read what the link has received; return the new Pose/Imu samples, oldest first."""
        out = []
        for message, address in self.link.receive():
            sample = self.handle(message, address, now)
            if sample is not None:
                out.append(sample)
        return out

    def _address_alive(self, now):
        """Whether the pinned address sent a heartbeat within ``link_timeout``."""
        return (self._address_heartbeat is not None
                and now - self._address_heartbeat <= self.config.link_timeout)

    def _accept(self, msg, address, now):
        """Whether a message is the locked vehicle's from its address (locks and pins)."""
        kind = msg.get_type()
        src = msg.get_srcSystem()
        if self.target is None:
            if kind == 'HEARTBEAT' and msg.type != mavlink.MAV_TYPE_GCS \
                    and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID:
                self.sender.target = (src, msg.get_srcComponent())
            else:
                return False
        if src != self.target[0]:
            self.foreign_messages += 1
            return False
        if address is not None and address != self.target_address:
            if self.target_address is not None and self._address_alive(now):
                # The vehicle's id from a second address while the first still speaks:
                # a spoof, or a second route.  Neither may steer the stream or the state.
                self.address_conflicts += 1
                return False
            self.target_address = address
            pin = getattr(self.link, 'pin', None)
            if pin is not None:
                pin(address)
        if address is not None and kind == 'HEARTBEAT':
            self._address_heartbeat = now
        return True

    def handle(self, msg, address, now):
        """Handle one received message; return a PoseSample/ImuSample or None."""
        if not self._accept(msg, address, now):
            return None
        kind = msg.get_type()
        self._rx[kind] = now
        self._unanswered.pop(kind, None)
        if kind == 'HEARTBEAT':
            if msg.type != mavlink.MAV_TYPE_GCS:
                self._heartbeat(msg, now)
        elif kind == 'ATTITUDE':
            sample = self.adapter.telemetry.on_attitude(now, msg)
            if self.tracker is not None and sample is not None:
                self._align_tracker(sample.t, msg.pitch)
            return sample
        elif kind == 'LOCAL_POSITION_NED':
            self.position_count += 1
            self.last_position = (msg.vx, msg.vy, msg.vz)
            pose = self.adapter.telemetry.on_position(now, msg)
            if pose is not None:
                self.estimate.measure(pose.t, (msg.x, msg.y, msg.z), (msg.vx, msg.vy, msg.vz))
            if pose is not None and self.state == State.DRIVING:
                self.adapter.measure(now, pose)
            return pose
        elif kind == 'PARAM_VALUE':
            self._param_value(msg)
        elif kind == 'EXTENDED_SYS_STATE':
            self.landed_state = msg.landed_state
        elif kind == 'DISTANCE_SENSOR':
            self.adapter.ground.on_distance(now, msg)
        elif kind == 'STATUSTEXT':
            self.statustext = msg.text
        elif kind == 'COMMAND_ACK':
            self.last_ack = (msg.command, msg.result)
        if kind in self.sticks.observes:
            self.sticks.observe(msg, now)   # what the stick path reads of the autopilot
        return None

    def _align_tracker(self, taken, pitch):
        """Correct the autopilot's pitch by the tracker's (``tracker``: a complementary filter)."""
        tel = self.adapter.telemetry
        tel.pitch_correction = self.tracker.compare(
            taken, pitch, self.state in (State.DRIVING, State.LANDING))
        tel.pitch_correction_rate = self.tracker.correction_rate

    def _heartbeat(self, msg, now):
        self.last_heartbeat_rx = now
        self.armed = bool(msg.base_mode & ARMED_FLAG)
        self.custom_mode = msg.custom_mode
        if self.armed:
            self._fire(Event.ARMED, now, 'the heartbeat shows armed')
        else:
            self._fire(Event.DISARMED, now, 'the heartbeat shows disarmed')
        if self.state != State.DRIVING:
            return
        if self.custom_mode == self.path.drive_mode:
            self._mode_confirmed = True
        elif machine.pilot_took_over(self.custom_mode, self.path.drive_mode,
                                     self._mode_before, self._mode_confirmed):
            name = modes.mode_name(self.config.profile, msg.custom_mode)
            self._fire(Event.PILOT_MODE, now, f'mode changed to {name} (not by the bridge): '
                       'channels released to the pilot')

    def _param_value(self, msg):
        name = msg.param_id
        if isinstance(name, bytes):
            name = name.decode('ascii', errors='replace')
        name = name.rstrip('\x00')
        if name not in self._params_wanted and name not in self._preflight_wanted:
            return
        value = autopilot.decode(self.config.profile, msg.param_value, msg.param_type)
        if math.isfinite(value):
            self.params_read[name] = value

    # -------------------------------------------------------------- requests

    def request_enable(self, on, now):
        """Enable (drive the vehicle from cmd_accel) or disable; return (ok, message)."""
        if not on:
            if self._fire(Event.DISABLE, now, 'disabled by request'):
                return True, f'disabled: {self.config.failsafe_action}'
            return True, 'already disabled'
        if self.enabled:
            return True, 'already enabled'
        why = self._enable_refusal(now)
        if why:
            return False, f'refused: {why}'
        try:
            mapping = self.path.start(now, self.custom_mode, self.params_read)
        except ValueError as error:     # an autopilot value the path cannot take
            return False, f'refused: {error}'
        on_ground = (self.state == State.HOLDING
                     or self.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND)
        self._starting = (mapping, on_ground)
        self._fire(Event.ENABLE, now, 'enable requested')
        search = 'search from the ground' if on_ground else 'estimate'
        return True, self.path.enabled(self.custom_mode,
                                       f'hover {search} from {self.hover_seed:.3f}')

    def _drive(self, now):
        """Start driving (the ENABLE row): the path started, the adapter from the hover."""
        if self.path is not self.sticks and self.transition.before == State.HOLDING:
            self.sticks.hand_back()     # the sticks held the throttle down: hand them back
        self.failsafe = None
        self.command_gap_max = 0.0
        self._mode_before = self.custom_mode
        self._mode_confirmed = self.custom_mode == self.path.drive_mode
        self._enabled_at = now
        if self.tracker is not None:
            self.tracker.hold_plane()
        mapping, on_ground = self._starting
        self.adapter.start(now, mapping, self.hover_seed, on_ground)
        self._land_since = self._release_until = None
        self._active = self.path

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
        if self.tracker is not None and not self.tracker.fresh(now):
            return (f'no fresh tracker pose ({self._tracker_words(now)}; is the '
                    'motion-capture driver publishing on tracker_topic?)')
        if self.tracker is None and self.estimate.fault:
            return f"the autopilot's position estimate is not believed: {self.estimate.fault}"
        if self.param_error:
            return self.param_error
        if not self.params_ready:
            return f'autopilot parameters not read yet ({self._params_missing()})'
        if self._preflight_wanted and self.config.preflight == 'enforce':
            if self.preflight is None:
                waiting = preflight.missing(self.config.profile, self._preflight_options,
                                            self.params_read)
                return (f'the preflight check has not run yet (waiting for {len(waiting)} '
                        'autopilot parameters)')
            why = self._preflight_block()
            if why:
                return why
        if machine.row(self.state, Event.ENABLE) is None:
            return (f'the bridge is {self.state}: LAND was asked (a new enable once LAND '
                    'shows and the release begins, or the vehicle is back in a pilot mode)')
        return self.path.refusal(self.custom_mode, self.params_read)

    def _preflight_block(self):
        """Return why the preflight check refuses arm and enable ('' if it does not)."""
        if self.config.preflight != 'enforce' or not self.preflight:
            return ''
        why = preflight.refusal(self.preflight)
        return (f'{why} (run python -m pvtol_bridge.preflight --apply, or set preflight: warn)'
                if why else '')

    def _preflight_summary(self):
        """Return the preflight check's verdict in a few words, for /diagnostics."""
        if not self._preflight_wanted:
            return 'not run (autopilot_params: configured)'
        if self.preflight is None:
            return 'waiting for the autopilot parameters'
        blocks = len(preflight.blocking(self.preflight))
        warns = sum(f.severity == preflight.WARN for f in self.preflight)
        verdict = 'blocks enable' if blocks and self.config.preflight == 'enforce' else (
            'would block' if blocks else 'ok')
        return f'{verdict}: {blocks} blocking, {warns} warnings ({self.config.preflight})'

    def _params_missing(self):
        missing = [n for n in self._params_wanted if n not in self.params_read]
        return (f'{len(missing)} missing: {", ".join(missing[:4])}'
                f'{"..." if len(missing) > 4 else ""}')

    def set_probe_input(self, probe_input):
        """
        Fly a step test (``calibrate``): a ProbeInput in place of the adapter, or None.

        Only while driving through the sticks, with every watchdog and failsafe as
        before; a failsafe ends it.  While a pitch stick is injected the reference pitch
        follows the measured one, so the adapter takes over smoothly afterwards.
        """
        if probe_input is not None and (self.state != State.DRIVING
                                        or self.path is not self.sticks):
            return False        # calibrate with rc_override: the loop models are the same
        if probe_input is not None and not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                for v in probe_input if v is not None):
            return False        # a non-finite stick or scale must never reach an actuator
        self.adapter.probe_input = probe_input
        return True

    def request_mode(self, name, now):
        """
        Ask the autopilot for a flight mode (STABILIZE or ACRO; PX4 STABILIZED) while not driving.

        For a bench or SITL: on a real vehicle the pilot's mode switch decides.  Returns
        (ok, message); the heartbeat shows when the mode is in force (PX4's first ack
        is always 0, its second the real answer: neither is trusted).
        """
        wanted = modes.pilot_mode(self.config.profile, name)
        if wanted is None:
            return False, f'refused: mode {name!r} (the bridge asks only for STABILIZE or ACRO)'
        if not self.link_up(now):
            return False, 'refused: no vehicle heartbeat (link down)'
        if self.enabled:
            return False, 'refused: disable first'
        self.sender.set_mode(wanted)
        return True, f'{modes.mode_name(self.config.profile, wanted)} requested'

    def request_arm(self, on, now):
        """Arm (throttle held at minimum) or disarm; return (ok, message)."""
        if not self.link_up(now):
            return False, 'refused: no vehicle heartbeat (link down)'
        if not on:
            self._fire(Event.DISARM_REQUESTED, now, 'disarm requested')
            return True, 'disarm requested'
        if self.enabled:
            return False, 'refused: disable first (arming needs the throttle at minimum)'
        if self.armed:
            return True, 'already armed'
        why = self.param_error or self._preflight_block()
        if why:
            return False, f'refused: {why}'
        if self.state == State.ARMING:
            return True, 'arming: already in progress'
        if not self._fire(Event.ARM_REQUESTED, now):
            return False, f'refused: {self.state} (wait for idle)'
        if not self.params_ready:
            return True, (f'arming: waiting for the autopilot parameters '
                          f'({self._params_missing()}), then throttle at minimum')
        return True, 'arming: throttle held at minimum, waiting for the heartbeat'

    # ------------------------------------------------------------------ tick

    def tick(self, now):
        """Run one period: heartbeat, stream and parameter requests, watchdogs, one frame."""
        if self.last_heartbeat_tx is None or now - self.last_heartbeat_tx >= GCS_HEARTBEAT:
            self.sender.send(mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                mavlink.MAV_STATE_ACTIVE, 3))
            self.last_heartbeat_tx = now
        up = self.link_up(now)
        if up:
            self._request_streams(now)
            self._request_params(now)
            if self.tracker is not None:
                seen = self._rx.get('LOCAL_POSITION_NED')   # ArduPilot's EKF needs an origin
                self.external_nav.tick(now, self.config.profile != 'ardupilot'
                                       or (seen is not None and now - seen < 1.0))
                self.external_nav.flush(now)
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
        event = machine.due(self.state, self._facts(now, up))
        if event is not None:
            self._fire(event, now, self._reason(event, now))
        if self.enabled and not self._mode_confirmed:
            why = self.path.ask_mode(now, now - self._enabled_at, self.statustext)
            if why:
                self._fire(Event.MODE_TIMEOUT, now, why)
        if self._arm is not None and up:
            self._tick_arm(now)
        if event == Event.RELEASE_DONE:
            self.last_sent = Sent('none', (), 'released')
        else:
            self.last_sent = self._output(now)
        return self.last_sent

    def _facts(self, now, up):
        """Return what ``machine.due`` judges this tick."""
        arm = self._arm
        return machine.Facts(
            link_up=up,
            command_fresh=self.command_fresh(now),
            telemetry_fresh=self.telemetry_fresh(now),
            tracker_fresh=self.tracker is None or self.tracker.fresh(now),
            estimate_fault=self.tracker is None and bool(self.estimate.fault),
            land_shown=self.custom_mode == modes.land_mode(self.config.profile),
            param_error=bool(self.param_error or self._preflight_block()),
            arm_age=now - arm[1] if arm is not None and arm[0] else 0.0,
            arm_timeout=self.config.arm_timeout,
            land_age=self._age(now, self._land_since),
            release_left=(self._release_until - now) if self._release_until is not None
            else 0.0)

    def _reason(self, event, now):
        """Return the words for an event a tick raised (``machine.due``)."""
        if event == Event.LINK_LOST:
            return f'link lost: no heartbeat for {self._age(now, self.last_heartbeat_rx):.2f} s'
        if event == Event.COMMAND_STALE:
            age = self._age(now, self.command[0] if self.command else None)
            return f'cmd_accel stale ({age:.2f} s)'
        if event == Event.TELEMETRY_STALE:
            return ('telemetry stale (ATTITUDE or LOCAL_POSITION_NED older than '
                    f'{self.config.telemetry_timeout:g} s)')
        if event == Event.TRACKER_STALE:
            return f'tracker pose stale ({self._tracker_words(now)})'
        if event == Event.ESTIMATE_FAULT:
            return f"the autopilot's position estimate is not believed: {self.estimate.fault}"
        if event == Event.ARM_TIMEOUT:
            return (f'arm not confirmed within {self.config.arm_timeout:g} s '
                    f'({self.statustext or "no reason"})')
        if event == Event.PARAMS_REFUSED:
            return f'arm not sent: {self.param_error or self._preflight_block()}'
        if event == Event.LAND_TIMEOUT:
            return f'LAND not shown within {machine.LAND_WAIT:g} s'
        if event == Event.LAND_SHOWN:
            return 'LAND shown'
        return ''

    def _tracker_words(self, now):
        """Return the tracker's age, timeout and last refusal, in words."""
        t = self.tracker
        words = (f'none within tracker_timeout {t.timeout:g} s' if t.last is None else
                 f'{t.age(now):.2f} s old, tracker_timeout {t.timeout:g} s')
        return words + (f'; last refused: {t.refusal}' if t.refusal else '')

    def shutdown(self, now):
        """Run the failsafe at once (the caller is going away); send it a few times."""
        self._fire(Event.SHUTDOWN, now, 'shutdown')

    # ------------------------------------------------------------- internals

    @staticmethod
    def _age(now, t):
        return math.inf if t is None else now - t

    def _fire(self, event, now, reason=''):
        """
        Carry out the table's row for ``event`` in the present state; return whether one ran.

        The one place the state changes: the row's action, the next state (a failsafe's
        chosen by ``machine.failsafe_choice``), the timers of the state entered.
        """
        row = machine.row(self.state, event)
        if row is None:
            return False
        before = self.state
        after, chosen, ask_back = row.after[0], None, False
        if row.action in (Action.STOP, Action.STOP_DISARM, Action.LAND_RELEASE):
            chosen, ask_back = machine.failsafe_choice(self.config.failsafe_action,
                                                       self.armed, event)
            if len(row.after) > 1:
                after = chosen
        self.transition = Transition(now, before, event, after, reason)
        self.state = after
        if before == State.ARMING:
            self._arm = None            # armed, or withdrawn: no arm command goes out after
        if event in (Event.ARM_TIMEOUT, Event.PARAMS_REFUSED):
            self.arm_error = reason
        if after == State.LANDING and before != State.LANDING:
            self._land_since, self._land_sent = now, None
        if after == State.RELEASING and before != State.RELEASING:
            self._release_until = now + self.config.release_duration
        self._do(row.action, before, now, reason, ask_back, chosen == State.LANDING)
        return True

    def _do(self, action, before, now, reason, ask_back, land):
        """Carry out a row's action (``machine.Action``)."""
        if action == Action.ARM:
            self._arm = (True, now, None)
            self._arm_first_frame = None
            self._active = self.sticks
            self.arm_error = ''
        elif action == Action.DISARM:
            self._arm = (False, now, None)
        elif action in (Action.STOP, Action.STOP_DISARM):
            self.failsafe = reason
            self.adapter.stop()
            self._active.begin_release(self._mode_before if ask_back else None)
            if action == Action.STOP_DISARM:
                self._arm = (False, now, None)
        elif action == Action.RELEASE:
            self._active.begin_release(None)
        elif action in (Action.LAND_RELEASE, Action.RELEASE_NOW):
            self.failsafe = reason
            if before in (State.ARMING, State.HOLDING, State.DRIVING):
                self.adapter.stop()
                self._active.begin_release(self._mode_before if ask_back else None)
            if action == Action.LAND_RELEASE and land:
                for _ in range(3):
                    self.sender.land()
            for _ in range(3):
                self._release()
        elif action == Action.DRIVE:
            self._drive(now)

    def _request_streams(self, now):
        cfg = self.config
        streams = [(mavlink.MAVLINK_MSG_ID_ATTITUDE, 'ATTITUDE', cfg.attitude_rate_hz, None),
                   (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 'LOCAL_POSITION_NED',
                    cfg.position_rate_hz, None),
                   (mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 'EXTENDED_SYS_STATE', 2.0, None)]
        streams += [(*stream, None) for stream in self.sticks.streams]
        if self.adapter.config.ground_range:
            # a downward range sensor, if the vehicle has one (``ground``): asked at most
            # RANGE_REQUESTS times after each silence, so one without is not asked forever
            streams.append((mavlink.MAVLINK_MSG_ID_DISTANCE_SENSOR, 'DISTANCE_SENSOR',
                            RANGE_RATE, RANGE_REQUESTS))
        for msg_id, name, rate, most in streams:
            seen = self._rx.get(name)
            if seen is not None and now - seen <= max(0.5, 5.0 / rate):
                continue
            last = self._requested.get(msg_id)
            if last is not None and now - last < 2.0:
                continue
            if most is not None and self._unanswered.get(name, 0) >= most:
                continue
            self._requested[msg_id] = now
            self._unanswered[name] = self._unanswered.get(name, 0) + 1
            self.sender.command_long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1.0e6 / rate)

    def _request_params(self, now):
        if self.config.autopilot_params != 'read' or self.param_error:
            return
        if self._params_applied and (self.preflight is not None or not self._preflight_wanted):
            return
        checks = [] if self.preflight is not None else list(preflight.missing(
            self.config.profile, self._preflight_options, self.params_read))
        missing = [n for n in self._params_wanted if n not in self.params_read]
        if self._params_applied:
            missing = []
        elif not missing:
            try:
                merged, self.param_changes = autopilot.apply(
                    self.config.profile, BRIDGE_PARAMS, self.values, self.params_read)
                _, adapter, _ = configs_from_params(merged)
            except (ParamError, ValueError) as error:
                self.param_error = str(error)
                return
            self.values_in_force = merged
            self.adapter.configure(adapter)
            self.adapter.hover.seed = self.values['hover_seed'] or adapter.mapping.hover_throttle
            self._params_applied = True
        if self._params_applied and not checks:
            self._run_preflight()
            return
        if self._params_since is None:
            self._params_since = now
        if now - self._params_since > self.config.param_timeout:
            if missing:
                self.param_error = (f'the autopilot did not send {", ".join(missing)} within '
                                    f'{self.config.param_timeout:g} s (autopilot_params: '
                                    'configured uses the params file instead)')
            elif self._params_applied:
                self._run_preflight()   # what never came is a finding of its own
            return
        if self._params_asked is not None and now - self._params_asked < PARAM_RETRY:
            return
        self._params_asked = now
        for name in missing + checks:
            self.sender.send(mavlink.MAVLink_param_request_read_message(
                self.target[0], self.target[1], name.encode('ascii'), -1))

    def _run_preflight(self):
        """Judge the autopilot's settings the bridge's safety rests on (``preflight``)."""
        # armed=False: the bridge writes no fix, so the check's armed warning is not its
        self.preflight = preflight.check(self.config.profile, self.params_read,
                                         self._preflight_options, armed=False)

    def _tick_arm(self, now):
        """Send the pending arm (or disarm) command until the heartbeat shows it."""
        want, started, last = self._arm
        if want == self.armed:
            self._arm = None
            return
        if want and not self.checked:
            # The throttle minimum is the autopilot's RCn_MIN, and the preflight check may
            # refuse: nothing goes out before both, and arm_timeout counts from then.
            self._arm = (want, now, last)
            return
        if not want and now - started > self.config.arm_timeout:
            self._arm = None        # an arm's own timeout is the table's (ARM_TIMEOUT)
            self.arm_error = (f'disarm not confirmed within {self.config.arm_timeout:g} s '
                              f'({self.statustext or "no reason"})')
            return
        if want:    # let throttle-min sticks arrive first: ARM_SETTLE after the first
            first = self._arm_first_frame
            if first is None or now - first < machine.ARM_SETTLE:
                return
        if last is None or now - last >= machine.ARM_RESEND:
            self.sender.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0 if want else 0.0)
            self._arm = (want, started, now)

    def _release(self):
        if self.target is None:
            return NOTHING
        return self._active.release(self.custom_mode)

    def _output(self, now):
        """Send what the state sends this tick (no transition is decided here)."""
        if self.target is None:
            return Sent('none', (), 'no vehicle yet')
        state = self.state
        if state == State.DRIVING:
            _, u1, u2 = self.command
            why = 'driving' if self._mode_confirmed else \
                f'driving: {modes.mode_name(self.config.profile, self.path.drive_mode)} requested'
            return self.path.drive(now, u1, u2, why, self._mode_confirmed)
        if state in (State.ARMING, State.HOLDING):
            if state == State.ARMING and not self.checked:
                return Sent('none', (), 'arming: waiting for the autopilot parameters')
            if state == State.ARMING and self._arm_first_frame is None:
                self._arm_first_frame = now
            return self.sticks.throttle_min(now, f'{state}: throttle at minimum')
        if state == State.LANDING:
            if self._land_sent is None or now - self._land_sent >= machine.LAND_RESEND:
                self.sender.land()
                self._land_sent = now
            return self._active.hold_level(now)
        if state == State.RELEASING:
            return self._release()
        return Sent('none', (), 'idle')

    def status(self, now):
        """Return the state as a flat dict for /diagnostics."""
        cfg = self.config
        status = {
            'link': 'up' if self.link_up(now) else 'down',
            'target_system': self.target[0] if self.target else 0,
            'heartbeat_age': self._age(now, self.last_heartbeat_rx),
            'armed': self.armed,
            'mode': modes.mode_name(cfg.profile, self.custom_mode),
            'enabled': self.enabled,
            'state': str(self.state),
            'transition': str(self.transition or ''),
            'failsafe': self.failsafe or '',
            'arm_error': self.arm_error,
            'failsafe_action': cfg.failsafe_action,
            'command_age': self._age(now, self.command[0] if self.command else None),
            'command_gap_max': self.command_gap_max,
            'tick_gap_max': self.tick_gap_max,
            'stalls': self.stalls,
            'telemetry_age': self.adapter.telemetry.age(now),
            'pitch_mapping': self.mapping_in_force or self.adapter.config.pitch_mapping,
            'command_interface': cfg.command_interface,
            'drive_mode': (modes.mode_name(cfg.profile, self.path.drive_mode)
                           + ('' if self._mode_confirmed else ' (requested)'))
            if self.enabled else '',
            'guid_options': self.params_read.get('GUID_OPTIONS', math.nan),
            'autopilot_params': ('configured' if cfg.autopilot_params == 'configured'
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
            'boot_clock_offset': self.telemetry.boot_clock.offset
            if self.telemetry.boot_clock.offset is not None else math.nan,
            'boot_clock_reboots': self.telemetry.boot_clock.reboots,
            'estimate_gap_max': self.estimate.worst,
            'preflight': self._preflight_summary(),
            'pose_source': cfg.pose_source,
        }
        if self.tracker is not None:
            status.update(self.tracker.status(now))
            status['tracker_forwarded'] = self.external_nav.sent
            status['tracker_velocity_rejected'] = self.adapter.telemetry.velocity_rejected
            status['ekf_origin_sends'] = self.external_nav.origin_sends
        for finding in self.preflight or ():
            if finding.severity != preflight.OK:
                status[f'preflight_{finding.name}'] = preflight.text(finding)
        status.update(self.adapter.status(now))
        return status
