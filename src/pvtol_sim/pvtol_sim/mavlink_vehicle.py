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
A MAVLink vehicle simulator: the plant model behind a UDP endpoint, like a small ArduCopter.

What it models (ArduCopter 4.x behaviour, from facts.md):

- HEARTBEAT at 1 Hz with the armed flag and the custom mode (STABILIZE 0, ACRO 1,
  LAND 9), autopilot ARDUPILOTMEGA;
- RC_CHANNELS_OVERRIDE accepted only from ``gcs_system_id`` (SYSID_MYGCS) and
  addressed to it or to 0; 65535 ignores a channel (1-8), 0 releases it; on 9-18 0 and
  65535 ignore and 65534 releases; each override expires after ``rc_override_time``
  (RC_OVERRIDE_TIME: 0 disables overrides, -1 never expires);
- no RC receiver: once the overrides have expired the vehicle has no RC input, and
  after ``rc_fs_timeout`` more (RC_FS_TIMEOUT) the radio failsafe switches to LAND,
  which descends at ``land_speed`` with the pitch levelled and disarms on the ground;
- COMMAND_LONG: arm/disarm (400; arming refused unless the throttle input is at
  minimum, disarming refused in the air unless forced with 21196), SET_MESSAGE_INTERVAL
  (511), DO_SET_MODE (176, custom modes 0, 1, 9) and NAV_LAND (21), each acknowledged;
- ATTITUDE and LOCAL_POSITION_NED only at the requested intervals (none by default,
  like SRn_ rates of 0), in NED/FRD: pitch is nose-up positive, so it is -pitch of ROS;
  the vehicle flies along the heading ``yaw``;
- the inverse RC mapping: PWM to sticks to (u1, u2) through ``pvtol_bridge.rc_mapping``,
  the same module the bridge encodes with;
- optional MAVLink 2 signing: with a key, unsigned frames are dropped by the parser.

Pure timing: ``poll(now)`` and ``step(now)`` take the time from the caller, so the
same object runs in real time (``main``) or in lockstep with the bridge, faster than
real time (``pvtol_sim.mavlink_runner``).  Run it alone with
``python -m pvtol_sim.mavlink_vehicle`` (no ROS needed).
"""

import argparse
from collections import deque
from dataclasses import dataclass
import math
import os
import sys
import time

from pvtol_bridge import rc_mapping
from pvtol_bridge.link import LinkError, load_signing_key, MavlinkLink
from pvtol_bridge.params import NODE_NAME as BRIDGE_NODE, RC_MAPPING_PARAMS
from pvtol_control import frames
from pvtol_control.configfiles import find_config
from pvtol_control.paramspec import build, defaults, load_params_file, ParamError, ParamSpec
from pvtol_control.paramspec import validate
from pvtol_sim.params import NODE_NAME as SIM_NODE, SIM_PARAMS
from pvtol_sim.plant import Plant, SimConfig

os.environ.setdefault('MAVLINK20', '1')

from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402, I100

NODE_NAME = 'pvtol_mavlink_vehicle'

STABILIZE, ACRO, LAND = 0, 1, 9
MODE_NAMES = {STABILIZE: 'STABILIZE', ACRO: 'ACRO', LAND: 'LAND'}
FORCE_MAGIC = 21196

VEHICLE_PARAMS = (
    ParamSpec('url', 'udpout:127.0.0.1:14550',
              'pymavlink connection (like SITL: udpout to where the GCS listens)',
              read_only=True),
    ParamSpec('system_id', 1, 'our MAVLink system id (SYSID_THISMAV)', 1, 254, read_only=True),
    ParamSpec('component_id', 1, 'our MAVLink component id', 1, 255, read_only=True),
    ParamSpec('gcs_system_id', 255, 'overrides are accepted only from this system '
              '(SYSID_MYGCS / MAV_GCS_SYSID)', 1, 255),
    ParamSpec('rc_override_time', 3.0, 'RC_OVERRIDE_TIME [s]: 0 disables overrides, '
              '-1 never expires', -1.0, 120.0),
    ParamSpec('rc_fs_timeout', 1.0, 'RC_FS_TIMEOUT: radio failsafe (LAND) this long after '
              'the RC input is gone [s]', 0.1, 10.0),
    ParamSpec('yaw', 0.0, 'heading of the flight plane (NED yaw) [rad]', -math.pi, math.pi),
    ParamSpec('land_speed', 0.5, 'LAND descent rate (LAND_SPEED) [m/s]', 0.05, 5.0),
    ParamSpec('heartbeat_rate_hz', 1.0, 'heartbeat rate [Hz]', 0.1, 50.0),
    ParamSpec('signing_key_file', '', 'MAVLink 2 signing key file; empty: off', read_only=True),
    ParamSpec('signing_key_env', '', 'environment variable with the signing key; empty: off',
              read_only=True),
) + RC_MAPPING_PARAMS


#: Field defaults come from the parameter table, their one place.
_DEFAULT = defaults(VEHICLE_PARAMS)


@dataclass(frozen=True)
class VehicleConfig:
    """The simulated autopilot's settings (see ``VEHICLE_PARAMS``)."""

    system_id: int = _DEFAULT['system_id']
    component_id: int = _DEFAULT['component_id']
    gcs_system_id: int = _DEFAULT['gcs_system_id']
    rc_override_time: float = _DEFAULT['rc_override_time']
    rc_fs_timeout: float = _DEFAULT['rc_fs_timeout']
    yaw: float = _DEFAULT['yaw']
    land_speed: float = _DEFAULT['land_speed']
    heartbeat_rate_hz: float = _DEFAULT['heartbeat_rate_hz']


class Vehicle:
    """The simulated autopilot and plant, stepped by the caller's clock."""

    def __init__(self, config, mapping, sim_config, link, now=0.0):
        self.config = config
        self.mapping = mapping
        self.sim = sim_config
        self.link = link
        self.plant = Plant(sim_config)
        self.h = 1.0 / sim_config.physics_rate_hz
        self.boot = now
        self.now = now
        self.paused = False          #: hold the physics (the runner does while arming)
        self.armed = False
        self.mode = STABILIZE if mapping.pitch_mapping == 'direct' else ACRO
        self.failsafe = ''
        self.statustexts = []
        self.accepted_overrides = 0
        self.rejected_overrides = 0
        self.commands = []           #: (time, command id, result) of each COMMAND_LONG
        self.override_log = deque(maxlen=5000)   #: (time, sender system id, 18 values)
        self._overrides = {}         #: channel -> (pwm, time set)
        self._rc_lost_since = None
        self._intervals = {}         #: message name -> interval [s]
        self._last_sent = {}
        self._last_heartbeat = None
        self._physics_time = now
        self.u = (0.0, 0.0)

    # ------------------------------------------------------------- RC input

    def rc(self, channel, now):
        """Return the override PWM of ``channel`` in force at ``now``, or None."""
        entry = self._overrides.get(channel)
        timeout = self.config.rc_override_time
        if entry is None or timeout == 0.0:
            return None
        pwm, t = entry
        if timeout > 0.0 and now - t >= timeout:
            return None
        return pwm

    def _override(self, msg, now):
        cfg = self.config
        if msg.get_srcSystem() != cfg.gcs_system_id \
                or msg.target_system not in (0, cfg.system_id):
            self.rejected_overrides += 1
            return
        self.accepted_overrides += 1
        values = tuple(getattr(msg, f'chan{i}_raw') for i in range(1, 19))
        self.override_log.append((now, msg.get_srcSystem(), values))
        for i, value in enumerate(values, start=1):
            if i <= 8:
                if value == 65535:
                    continue
                pwm = value
            else:
                if value in (0, 65535):
                    continue
                pwm = 0 if value == 65534 else value
            if pwm == 0:
                self._overrides.pop(i, None)
            else:
                self._overrides[i] = (pwm, now)

    # ------------------------------------------------------------- commands

    def _text(self, text, severity=mavlink.MAV_SEVERITY_INFO):
        self.statustexts.append(text)
        self.link.send(mavlink.MAVLink_statustext_message(severity, text.encode()[:50]))

    def _command(self, msg, now):
        if msg.target_system not in (0, self.config.system_id):
            return
        c = msg.command
        accepted = mavlink.MAV_RESULT_ACCEPTED
        denied = mavlink.MAV_RESULT_DENIED
        if c == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            result = self._arm(msg.param1 > 0.5, msg.param2 == FORCE_MAGIC, now)
        elif c == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            names = {mavlink.MAVLINK_MSG_ID_ATTITUDE: 'ATTITUDE',
                     mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 'LOCAL_POSITION_NED'}
            name = names.get(int(msg.param1)) if math.isfinite(msg.param1) else None
            if name is None or not math.isfinite(msg.param2):
                result = mavlink.MAV_RESULT_UNSUPPORTED
            else:
                interval = msg.param2 * 1e-6
                if interval > 0.0:
                    self._intervals[name] = interval
                else:
                    self._intervals.pop(name, None)
                result = accepted
        elif c == mavlink.MAV_CMD_DO_SET_MODE:
            mode = int(msg.param2) if math.isfinite(msg.param2) else -1
            result = accepted if self._set_mode(mode, 'GCS') else denied
        elif c == mavlink.MAV_CMD_NAV_LAND:
            result = accepted if self._set_mode(LAND, 'GCS') else denied
        else:
            result = mavlink.MAV_RESULT_UNSUPPORTED
        self.commands.append((now, c, result))
        self.link.send(mavlink.MAVLink_command_ack_message(c, result))

    def _set_mode(self, mode, why):
        if mode not in MODE_NAMES:
            return False
        if mode != self.mode:
            self.mode = mode
            self._text(f'Mode {MODE_NAMES[mode]} ({why})')
        return True

    def _on_ground(self):
        _, vx, z, vz, _, _ = self.plant.ros_state()
        return z <= 0.02 and abs(vz) < 0.1

    def _arm(self, arm, force, now):
        if not arm:
            if not self.armed:
                return mavlink.MAV_RESULT_ACCEPTED
            if not (force or self._on_ground()):
                self._text('Disarm: vehicle is flying', mavlink.MAV_SEVERITY_WARNING)
                return mavlink.MAV_RESULT_DENIED
            self.armed = False
            self._text('Disarming motors')
            return mavlink.MAV_RESULT_ACCEPTED
        if self.armed:
            return mavlink.MAV_RESULT_ACCEPTED
        if self.mode == LAND:
            self._text('Arm: Mode not armable', mavlink.MAV_SEVERITY_WARNING)
            return mavlink.MAV_RESULT_DENIED
        throttle = self.rc(self.mapping.throttle.number, now)
        if throttle is None:
            self._text('PreArm: no RC input (throttle)', mavlink.MAV_SEVERITY_WARNING)
            return mavlink.MAV_RESULT_DENIED
        if rc_mapping.throttle_stick(self.mapping.throttle, throttle) > 0.0:
            self._text('Arm: Throttle too high', mavlink.MAV_SEVERITY_WARNING)
            return mavlink.MAV_RESULT_DENIED
        self.armed = True
        self.failsafe = ''
        self._rc_lost_since = None
        self._text('Arming motors')
        return mavlink.MAV_RESULT_ACCEPTED

    # ------------------------------------------------------------------ loop

    def poll(self, now):
        """Handle every message that has arrived."""
        for msg, address in self.link.receive():
            kind = msg.get_type()
            if kind == 'RC_CHANNELS_OVERRIDE':
                self._override(msg, now)
                if msg.get_srcSystem() == self.config.gcs_system_id:
                    self.link.pin(address)
            elif kind == 'COMMAND_LONG':
                self._command(msg, now)

    def _control(self, now):
        if not self.armed:
            return 0.0, 0.0
        _, _, _, vz, pitch, rate = self.plant.ros_state()
        if self.mode != LAND:
            m = self.mapping
            throttle = self.rc(m.throttle.number, now)
            if throttle is None:
                if self._rc_lost_since is None:
                    self._rc_lost_since = now
                if now - self._rc_lost_since >= self.config.rc_fs_timeout:
                    self.failsafe = 'radio'
                    self._set_mode(LAND, 'Radio Failsafe')
                if self.mode == LAND:
                    return self._control(now)
                return 0.0, 0.0
            self._rc_lost_since = None
            pitch_pwm = self.rc(m.pitch.number, now)
            sticks = rc_mapping.from_pwm(m, throttle, m.pitch.trim if pitch_pwm is None
                                         else pitch_pwm)
            return rc_mapping.decode(m, sticks, rate)
        if self._on_ground():
            self.armed = False
            self._text('Land complete: disarmed')
            return 0.0, 0.0
        u2 = -4.0 * pitch - 4.0 * rate
        climb = -self.config.land_speed - vz
        u1 = (1.0 + 2.0 * climb / frames.GRAVITY) / max(math.cos(pitch), 0.5)
        return u1, u2

    def step(self, now):
        """Advance the physics to ``now`` and send the heartbeat and telemetry due."""
        self.now = now
        while self._physics_time + self.h <= now + 1e-9:
            self._physics_time += self.h
            if self.paused:
                continue
            u1, u2 = self._control(self._physics_time)
            if not (math.isfinite(u1) and math.isfinite(u2)):
                u1, u2 = 0.0, 0.0
            self.u = (u1, u2)
            self.plant.command(self.plant.t, u1, u2)
            self.plant.advance(self.h)
        self._send_due(now)

    def _due(self, name, interval, now):
        last = self._last_sent.get(name)
        if last is not None and now - last < interval - 1e-9:
            return False
        self._last_sent[name] = now if last is None or now - last > 2 * interval \
            else last + interval
        return True

    def _send_due(self, now):
        boot_ms = int((now - self.boot) * 1000.0) & 0xFFFFFFFF
        if self._due('HEARTBEAT', 1.0 / self.config.heartbeat_rate_hz, now):
            base = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                    | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
                    | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED)
            if self.armed:
                base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
            self.link.send(mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, base,
                self.mode, mavlink.MAV_STATE_ACTIVE if self.armed
                else mavlink.MAV_STATE_STANDBY, 3))
        x, vx, z, vz, pitch, rate = self.plant.ros_state()
        yaw = self.config.yaw
        interval = self._intervals.get('ATTITUDE')
        if interval is not None and self._due('ATTITUDE', interval, now):
            self.link.send(mavlink.MAVLink_attitude_message(
                boot_ms, 0.0, -pitch, yaw, 0.0, -rate, 0.0))
        interval = self._intervals.get('LOCAL_POSITION_NED')
        if interval is not None and self._due('LOCAL_POSITION_NED', interval, now):
            c, s = math.cos(yaw), math.sin(yaw)
            self.link.send(mavlink.MAVLink_local_position_ned_message(
                boot_ms, x * c, x * s, -z, vx * c, vx * s, -vz))


# ----------------------------------------------------------------- building


def vehicle_params(paths=(), overrides=None):
    """
    Return validated (vehicle values, SimConfig) from params files and explicit overrides.

    The RC mapping is read from the ``pvtol_bridge`` section (so the simulated
    autopilot matches the bridge), then the ``pvtol_mavlink_vehicle`` section, then
    ``overrides``; the plant from the ``pvtol_sim`` section.
    """
    mapping_names = {s.name for s in RC_MAPPING_PARAMS}
    values, sim_values = {}, {}
    for path in paths:
        bridge = load_params_file(path, BRIDGE_NODE)
        values.update({k: v for k, v in bridge.items() if k in mapping_names})
        values.update(load_params_file(path, NODE_NAME))
        sim_values.update(load_params_file(path, SIM_NODE))
    values.update(overrides or {})
    merged = validate(VEHICLE_PARAMS, values)
    sim_merged = validate(SIM_PARAMS, sim_values)
    sim = SimConfig.from_params(sim_merged)
    return merged, sim


def make_vehicle(values, sim, link=None, now=0.0):
    """Build a Vehicle (and its link from ``values['url']`` unless given)."""
    try:
        mapping = rc_mapping.RcMapping.from_params(values)
    except ValueError as error:
        raise ParamError(str(error)) from None
    config = build(VehicleConfig, VEHICLE_PARAMS, values)
    if link is None:
        key = load_signing_key(values['signing_key_file'], values['signing_key_env'])
        link = MavlinkLink(values['url'], config.system_id, config.component_id,
                           signing_key=key)
    return Vehicle(config, mapping, sim, link, now)


def build_parser():
    """Build the command line parser."""
    parser = argparse.ArgumentParser(
        prog='python -m pvtol_sim.mavlink_vehicle',
        description='A simulated ArduCopter-like vehicle (the PVTOL plant) behind MAVLink.')
    parser.add_argument('--params-file', action='append', default=[],
                        help='ROS 2 params file (repeatable): sections pvtol_sim, '
                             'pvtol_bridge (RC mapping) and pvtol_mavlink_vehicle')
    parser.add_argument('--url', default=None, help='pymavlink URL (default: the parameter)')
    parser.add_argument('--duration', type=float, default=0.0,
                        help='stop after this many seconds (default: run until Ctrl-C)')
    return parser


def main(args=None):
    """Run the vehicle in real time until interrupted; returns the exit status."""
    opts = build_parser().parse_args(args)
    try:
        paths = [find_config(p) for p in opts.params_file]
        values, sim = vehicle_params(paths, {'url': opts.url} if opts.url else None)
        start = time.monotonic()
        vehicle = make_vehicle(values, sim, now=0.0)
    except (ParamError, LinkError, FileNotFoundError) as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    print(f'mavlink_vehicle: system {vehicle.config.system_id} on {values["url"]}, '
          f'GCS {vehicle.config.gcs_system_id}', file=sys.stderr)
    try:
        while opts.duration <= 0.0 or time.monotonic() - start < opts.duration:
            now = time.monotonic() - start
            vehicle.poll(now)
            vehicle.step(now)
            time.sleep(max(0.0, vehicle.h - (time.monotonic() - start - now)))
    except KeyboardInterrupt:
        pass
    finally:
        vehicle.link.close()
    return 0


if __name__ == '__main__':
    sys.exit(main())
