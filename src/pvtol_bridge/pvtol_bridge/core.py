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
The bridge core: cmd_accel in, RC overrides out; telemetry in, pose and imu out.

Pure logic over a link object (``link.MavlinkLink`` or a test double with ``send`` and
``receive``): no rclpy, no clock.  Every decision takes ``now`` [s] from the caller,
so the watchdogs are unit-tested without sleeping.  One ``tick(now)`` per period of
``rate_hz`` (20 Hz) sends at most one override frame.

Safety rules (DESIGN.md, SAFETY CONTRACT):

- Overrides are sent only while the link is up (a vehicle heartbeat within
  ``link_timeout``), the operator has enabled the bridge, and the last command is
  younger than ``command_timeout``.  Channels the bridge does not drive are sent as
  *ignore* (65535 on 1-8, 0 on the MAVLink 2 extensions 9-18).
- Disable, stale commands, link loss and shutdown run ``failsafe_action``.  ``land``
  (the default; see ``params``) asks for LAND and holds hover throttle with the pitch
  stick centred until a heartbeat shows LAND, then releases the channels; ``release``
  releases at once (0 on 1-8, 65534 on 9-18; PX4: MANUAL_CONTROL stops).  A failsafe
  latches: only a new enable request drives again.
- Arming only on request, only while not enabled, with the throttle held at minimum
  (the bridge sends throttle-min overrides while it arms).
- Non-finite commands are dropped before the mapping; PWM is clamped by ``rc_mapping``.
- Telemetry and heartbeats from a system other than the locked vehicle are ignored.
"""

from dataclasses import dataclass
import math
import os
from typing import NamedTuple

from pvtol_bridge import rc_mapping
from pvtol_bridge.params import BRIDGE_PARAMS, FAILSAFE_ACTIONS, PROFILES
from pvtol_control import frames
from pvtol_control.paramspec import build, defaults, ParamError, validate

os.environ.setdefault('MAVLINK20', '1')

from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402, I100

IGNORE = 65535            #: channels 1-8 (and 9-18): leave as is
RELEASE = 0               #: channels 1-8: back to the RC receiver
EXT_IGNORE = 0            #: channels 9-18: leave as is
EXT_RELEASE = 65534       #: channels 9-18: back to the RC receiver
N_CHANNELS = 18
COPTER_LAND = 9           #: ArduCopter custom_mode of LAND
PX4_LAND = (4 << 16) | (6 << 24)   #: PX4 custom_mode AUTO.LAND
COPTER_MODES = {0: 'STABILIZE', 1: 'ACRO', 2: 'ALT_HOLD', 3: 'AUTO', 5: 'LOITER', 6: 'RTL',
                9: 'LAND'}
ARMED_FLAG = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
ARM_SETTLE = 0.2          #: [s] of throttle-min overrides before the arm command


#: Field defaults come from the parameter table, their one place.
_DEFAULT = defaults(BRIDGE_PARAMS)


@dataclass(frozen=True)
class BridgeConfig:
    """The bridge core's settings (see ``params.BRIDGE_PARAMS`` for meaning and defaults)."""

    profile: str = _DEFAULT['profile']
    source_system: int = _DEFAULT['source_system']
    source_component: int = _DEFAULT['source_component']
    target_system: int = _DEFAULT['target_system']
    target_component: int = _DEFAULT['target_component']
    rate_hz: float = _DEFAULT['rate_hz']
    command_timeout: float = _DEFAULT['command_timeout']
    link_timeout: float = _DEFAULT['link_timeout']
    failsafe_action: str = _DEFAULT['failsafe_action']
    release_duration: float = _DEFAULT['release_duration']
    arm_timeout: float = _DEFAULT['arm_timeout']
    attitude_rate_hz: float = _DEFAULT['attitude_rate_hz']
    position_rate_hz: float = _DEFAULT['position_rate_hz']

    def __post_init__(self):
        """Refuse settings outside the known choices."""
        if self.profile not in PROFILES:
            raise ParamError(f'profile {self.profile!r} not in {PROFILES}')
        if self.failsafe_action not in FAILSAFE_ACTIONS:
            raise ParamError(f'failsafe_action {self.failsafe_action!r} not in '
                             f'{FAILSAFE_ACTIONS}')


def configs_from_params(values):
    """Return (BridgeConfig, RcMapping, all validated values) from a parameter dict."""
    merged = validate(BRIDGE_PARAMS, values)
    try:
        mapping = rc_mapping.RcMapping.from_params(merged)
    except ValueError as error:
        raise ParamError(str(error)) from None
    return build(BridgeConfig, BRIDGE_PARAMS, merged), mapping, merged


class PoseSample(NamedTuple):
    """A planar pose in ROS units: time [s], x, z [m], pitch [rad], vx, vz [m/s]."""

    t: float
    x: float
    z: float
    pitch: float
    vx: float
    vz: float


class ImuSample(NamedTuple):
    """A pitch measurement in ROS units: time [s], pitch [rad], pitch rate [rad/s]."""

    t: float
    pitch: float
    pitch_rate: float


class Sent(NamedTuple):
    """What a tick sent: kind ('override', 'release', 'manual', 'none') and values."""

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


class Bridge:
    """The bridge's state machine, driven by ``poll``, ``tick`` and the requests."""

    def __init__(self, config, mapping, link):
        self.config = config
        self.mapping = mapping
        self.link = link
        self.target = (config.target_system, config.target_component) \
            if config.target_system else None
        self.target_address = None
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
        self._arm = None               #: (want, started, last sent) of a pending request
        self._land_since = None
        self._land_sent = None
        self._release_until = None
        self._yaw = 0.0
        self._yaw0 = None
        self._attitude = None          #: (t, pitch, pitch_rate) ROS
        self._rx = {}                  #: message type -> last receive time
        self._requested = {}           #: message id -> last request time
        self._last_override = None
        self._residual = (0.0, 0.0)   #: rounding errors carried to the next frame
        self.last_sent = Sent('none', (), 'not started')

    # ---------------------------------------------------------------- inputs

    def set_command(self, now, accel_z, pitch_accel):
        """
        Take a cmd_accel (specific thrust [m/s^2], pitch acceleration [rad/s^2]).

        Non-finite values are dropped (and counted); the previous command ages out.
        """
        if not (math.isfinite(accel_z) and math.isfinite(pitch_accel) and math.isfinite(now)):
            self.rejected_commands += 1
            return False
        self.command = (now, frames.u1_from_thrust_accel(accel_z), pitch_accel)
        return True

    def link_up(self, now):
        """Whether a heartbeat of the locked vehicle arrived within ``link_timeout``."""
        return (self.target is not None and self.last_heartbeat_rx is not None
                and now - self.last_heartbeat_rx <= self.config.link_timeout)

    def command_fresh(self, now):
        """Whether the last command is younger than ``command_timeout``."""
        return (self.command is not None
                and now - self.command[0] <= self.config.command_timeout)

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
            self.target_address = address
            pin = getattr(self.link, 'pin', None)
            if pin is not None:
                pin(address)
        self._rx[kind] = now
        if kind == 'HEARTBEAT':
            if msg.type == mavlink.MAV_TYPE_GCS:
                return None
            self.last_heartbeat_rx = now
            self.armed = bool(msg.base_mode & ARMED_FLAG)
            self.custom_mode = msg.custom_mode
        elif kind == 'ATTITUDE':
            if not all(map(math.isfinite, (msg.pitch, msg.pitchspeed, msg.yaw))):
                return None
            self._yaw = msg.yaw
            pitch, rate = -msg.pitch, -msg.pitchspeed
            self._attitude = (now, pitch, rate)
            return ImuSample(now, pitch, rate)
        elif kind == 'LOCAL_POSITION_NED':
            values = (msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz)
            if self._attitude is None or not all(map(math.isfinite, values)):
                return None
            yaw0 = self._yaw if self._yaw0 is None else self._yaw0
            x, z = plane_position(msg.x, msg.y, msg.z, yaw0)
            vx, vz = plane_position(msg.vx, msg.vy, msg.vz, yaw0)
            return PoseSample(now, x, z, self._attitude[1], vx, vz)
        elif kind == 'STATUSTEXT':
            self.statustext = msg.text
        elif kind == 'COMMAND_ACK':
            self.last_ack = (msg.command, msg.result)
        return None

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
        if not self.link_up(now):
            return False, 'refused: no vehicle heartbeat (link down)'
        if not self.armed:
            return False, 'refused: the vehicle is not armed (call ~/arm first)'
        if self._arm is not None:
            return False, 'refused: an arm request is in progress'
        if not self.command_fresh(now):
            return False, 'refused: no fresh cmd_accel (is the controller running?)'
        if self.mapping.pitch_mapping == 'rate' and not self._attitude_fresh(now):
            return False, 'refused: the rate mapping needs ATTITUDE and none is fresh'
        self.enabled = True
        self.failsafe = None
        self._yaw0 = self._yaw
        self._land_since = self._release_until = None
        self.state = 'driving'
        return True, 'enabled'

    def request_arm(self, on, now):
        """Arm (throttle held at minimum) or disarm; return (ok, message)."""
        if not self.link_up(now):
            return False, 'refused: no vehicle heartbeat (link down)'
        if on:
            if self.enabled:
                return False, 'refused: disable first (arming needs the throttle at minimum)'
            if self.armed:
                return True, 'already armed'
            self._arm = (True, now, None)
            self.state = 'arming'
            return True, 'arming: throttle held at minimum, waiting for the heartbeat'
        if self.enabled:
            self._failsafe('disarm requested', now)
        self._arm = (False, now, None)
        return True, 'disarm requested'

    # ------------------------------------------------------------------ tick

    def tick(self, now):
        """Run one period: heartbeat, stream requests, watchdogs, one override frame."""
        if self.last_heartbeat_tx is None or now - self.last_heartbeat_tx >= 1.0:
            self.link.send(mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                mavlink.MAV_STATE_ACTIVE, 3))
            self.last_heartbeat_tx = now
        up = self.link_up(now)
        if up:
            self._request_streams(now)
        if self.enabled:
            if not up:
                self._failsafe('link lost: no heartbeat for '
                               f'{self._age(now, self.last_heartbeat_rx):.2f} s', now)
            elif not self.command_fresh(now):
                age = self._age(now, self.command[0] if self.command else None)
                self._failsafe(f'cmd_accel stale ({age:.2f} s)', now)
            elif self.mapping.pitch_mapping == 'rate' and not self._attitude_fresh(now):
                self._failsafe('ATTITUDE stale (rate mapping)', now)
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

    def _attitude_fresh(self, now):
        return self._attitude is not None and now - self._attitude[0] <= 0.5

    def _failsafe(self, reason, now):
        was_driving = self.state in ('driving', 'holding', 'arming')
        self.enabled = False
        self.failsafe = reason
        if not was_driving:
            return
        if self.config.failsafe_action == 'land' and self.armed:
            self.state = 'landing'
            self._land_since = now
            self._land_sent = None
        else:
            self.state = 'releasing'
            self._release_until = now + self.config.release_duration

    def _request_streams(self, now):
        cfg = self.config
        for msg_id, name, rate in ((mavlink.MAVLINK_MSG_ID_ATTITUDE, 'ATTITUDE',
                                    cfg.attitude_rate_hz),
                                   (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                                    'LOCAL_POSITION_NED', cfg.position_rate_hz)):
            seen = self._rx.get(name)
            if seen is not None and now - seen <= max(0.5, 5.0 / rate):
                continue
            last = self._requested.get(msg_id)
            if last is not None and now - last < 2.0:
                continue
            self._requested[msg_id] = now
            self._command_long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1.0e6 / rate)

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
        if now - started > self.config.arm_timeout:
            self._arm = None
            self.failsafe = (f'{"arm" if want else "disarm"} not confirmed within '
                             f'{self.config.arm_timeout:g} s ({self.statustext or "no reason"})')
            if want:
                self.state = 'releasing'
                self._release_until = now + self.config.release_duration
            return
        settle = ARM_SETTLE if want else 0.0   # let throttle-min overrides arrive first
        if now - started >= settle and (last is None or now - last >= 0.5):
            self._command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0 if want else 0.0)
            self._arm = (want, started, now)

    def _throttle_min_sticks(self):
        return rc_mapping.Sticks(0.0, 0.0)

    def _hover_sticks(self):
        return rc_mapping.Sticks(rc_mapping.encode(self.mapping, 1.0, 0.0).throttle, 0.0)

    def _command_sticks(self):
        _, u1, u2 = self.command
        rate = self._attitude[2] if self._attitude is not None else 0.0
        return rc_mapping.encode(self.mapping, u1, u2, rate)

    def _send_sticks(self, sticks, reason):
        if self.config.profile == 'px4':
            x, z = rc_mapping.to_manual_control(sticks)
            self.link.send(mavlink.MAVLink_manual_control_message(
                self.target[0], x, 0, z, 0, 0))
            return Sent('manual', (x, 0, z, 0), reason)
        m = self.mapping
        exact_throttle, exact_pitch = rc_mapping.to_pwm(m, sticks, exact=True)
        r_throttle, r_pitch = self._residual
        throttle, r_throttle = rc_mapping.quantize(m.throttle, exact_throttle, r_throttle)
        pitch, r_pitch = rc_mapping.quantize(m.pitch, exact_pitch, r_pitch)
        self._residual = (r_throttle, r_pitch)
        values = override_frame({self.mapping.throttle.number: throttle,
                                 self.mapping.pitch.number: pitch})
        self._send_override(values)
        self._last_override = values
        return Sent('override', values, reason)

    def _send_override(self, values):
        self.link.send(mavlink.MAVLink_rc_channels_override_message(
            self.target[0], self.target[1], *values))

    def _send_release(self):
        if self.target is None:
            return Sent('none', (), 'no vehicle')
        if self.config.profile == 'px4':
            return Sent('none', (), 'released (MANUAL_CONTROL stopped)')
        values = release_frame((self.mapping.throttle.number, self.mapping.pitch.number))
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
            return self._send_sticks(self._command_sticks(), 'driving')
        if state in ('arming', 'holding'):
            if not up:
                self._failsafe('link lost while armed and holding', now)
                return self._output(now, up)
            return self._send_sticks(self._throttle_min_sticks(), state + ': throttle at minimum')
        if state == 'landing':
            if self._landed_mode() or not self.armed or not up \
                    or now - self._land_since > 3.0:
                self.state = 'releasing'
                self._release_until = now + self.config.release_duration
                return self._output(now, up)
            if self._land_sent is None or now - self._land_sent >= 0.25:
                self._send_land()
                self._land_sent = now
            return self._send_sticks(self._hover_sticks(), 'landing: LAND requested, hover held')
        if state == 'releasing':
            if now > self._release_until:
                self.state = 'idle'
                return Sent('none', (), 'released')
            return self._send_release()
        return Sent('none', (), 'idle')

    def status(self, now):
        """Return the state as a flat dict for /diagnostics."""
        mode = self.custom_mode
        return {
            'link': 'up' if self.link_up(now) else 'down',
            'target_system': self.target[0] if self.target else 0,
            'heartbeat_age': self._age(now, self.last_heartbeat_rx),
            'armed': self.armed,
            'mode': COPTER_MODES.get(mode, str(mode)) if self.config.profile == 'ardupilot'
            else str(mode),
            'enabled': self.enabled,
            'override': self.state,
            'failsafe': self.failsafe or '',
            'failsafe_action': self.config.failsafe_action,
            'command_age': self._age(now, self.command[0] if self.command else None),
            'rejected_commands': self.rejected_commands,
            'foreign_messages': self.foreign_messages,
            'bad_frames': getattr(self.link, 'bad_frames', 0),
            'statustext': self.statustext,
            'last_sent': self.last_sent.kind,
        }
