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
The embedded runner's MAVLink backend: controller -> bridge core -> UDP -> vehicle.

The same closed loop as ``runner.simulate``, but the commands go through the bridge
core (``pvtol_bridge.core``), RC PWM over real MAVLink on loopback UDP, the simulated
autopilot (``mavlink_vehicle``) and its telemetry back.  In real time by default; with
``realtime=False`` both ends are stepped in lockstep by one virtual clock (loopback UDP
delivers within ``sendto``), so a 60 s flight takes a few seconds.  With ``url`` it
talks to an external vehicle instead, in real time, and arms and enables only when
``arm`` is given.
"""

import math
import time

from pvtol_bridge.core import Bridge, configs_from_params
from pvtol_bridge.link import load_signing_key, MavlinkLink
from pvtol_control.controller import Controller
from pvtol_control.paramspec import ParamError, whole_ratio
from pvtol_sim.mavlink_vehicle import make_vehicle, vehicle_params
from pvtol_sim.runner import COLUMNS


class HandshakeError(RuntimeError):
    """The vehicle did not answer, arm or stream in time; says which."""


def make_bridge(values):
    """Build a bridge core and its link from bridge parameter ``values``."""
    config, mapping, merged = configs_from_params(values)
    key = load_signing_key(merged['signing_key_file'], merged['signing_key_env'])
    link = MavlinkLink(merged['url'], config.source_system, config.source_component,
                       merged['baud'], signing_key=key)
    return Bridge(config, mapping, link)


class _Clock:
    """Real time (sleeping) or virtual time (never sleeping)."""

    def __init__(self, realtime):
        self.realtime = realtime
        self.start = time.monotonic()
        self.virtual = 0.0

    def now(self):
        return time.monotonic() - self.start if self.realtime else self.virtual

    def wait_until(self, t):
        if self.realtime:
            delay = t - self.now()
            if delay > 0.0:
                time.sleep(delay)
        else:
            self.virtual = max(self.virtual, t)


def simulate_mavlink(scenario, duration, bridge_values=None, vehicle_values=None, url=None,
                     arm=False, realtime=True, handshake_timeout=15.0, paths=()):
    """
    Fly ``scenario`` through MAVLink for ``duration`` s; return rows like ``simulate``.

    ``bridge_values``/``vehicle_values`` override parameters (e.g. the URLs, so a relay
    can sit between the two).  Returns (rows, bridge, vehicle); vehicle is None with
    ``url``.  Raises HandshakeError if the vehicle never locks, arms or streams.
    """
    if not (math.isfinite(duration) and duration > 0.0):
        raise ValueError(f'duration must be positive and finite, got {duration!r}')
    external = url is not None
    clock = _Clock(realtime or external)
    b_values = dict(bridge_values or {})
    vehicle = None
    if external:
        b_values['url'] = url
        bridge = make_bridge(b_values)
    else:
        b_values.setdefault('url', 'udpin:127.0.0.1:0')
        bridge = make_bridge(b_values)
        v_over = dict(vehicle_values or {})
        v_over.setdefault('url', f'udpout:127.0.0.1:{bridge.link.local_port}')
        for name in ('signing_key_file', 'signing_key_env'):
            if b_values.get(name) and name not in v_over:
                v_over[name] = b_values[name]
        mapping_names = ('throttle_channel', 'pitch_channel', 'throttle_min', 'throttle_max',
                         'throttle_dead_zone', 'throttle_reversed', 'pitch_min', 'pitch_trim',
                         'pitch_max', 'pitch_dead_zone', 'pitch_reversed', 'hover_throttle',
                         'throttle_curve', 'pitch_mapping', 'pitch_accel_max',
                         'pitch_rate_max', 'pitch_rate_tau')
        for name in mapping_names:
            if name in b_values and name not in v_over:
                v_over[name] = b_values[name]
        values, _ = vehicle_params(paths, v_over)
        vehicle = make_vehicle(values, scenario.sim, now=clock.now())
        vehicle.paused = True
    ccfg = scenario.controller
    physics = scenario.sim.physics_rate_hz if not external else ccfg.rate_hz
    h = 1.0 / physics
    n_ctrl = whole_ratio(physics, ccfg.rate_hz, 'the controller rate_hz')
    controller = Controller(ccfg, scenario.setpoint)
    latest = {'pose': None, 'imu': None}
    enabled = [False]

    def exchange(now):
        if vehicle is not None:
            vehicle.poll(now)
            if vehicle.paused and enabled[0]:
                # the plant starts when the first driving override has arrived, so a
                # vehicle started in the air does not drop on the throttle-min frames
                thr = vehicle.rc(vehicle.mapping.throttle.number, now)
                if thr is not None and thr != vehicle.mapping.min_throttle_pwm:
                    vehicle.paused = False
            vehicle.step(now)
        for sample in bridge.poll(now):
            latest['pose' if hasattr(sample, 'x') else 'imu'] = sample

    def handshake(what, done):
        deadline = clock.now() + handshake_timeout
        t = clock.now()
        while not done(t):
            if t > deadline:
                raise HandshakeError(f'{what} not within {handshake_timeout:g} s '
                                     f'({bridge.status(t)["statustext"] or "no status text"})')
            t += 1.0 / bridge.config.rate_hz
            clock.wait_until(t)
            t = clock.now()
            exchange(t)
            bridge.tick(t)
            if what == 'armed' and bridge.state == 'releasing':
                raise HandshakeError(f'arming failed: {bridge.failsafe}')

    try:
        handshake('vehicle heartbeat', lambda t: bridge.link_up(t))
        handshake('telemetry', lambda t: latest['pose'] is not None and latest['imu'] is not None)
        enable = not external or arm
        if enable:
            ok, why = bridge.request_arm(True, clock.now())
            if not ok:
                raise HandshakeError(why)
            handshake('armed', lambda t: bridge.armed and bridge.state == 'holding')
        rows = {name: [] for name in COLUMNS}
        t0 = clock.now()
        steps = int(round(duration * physics))
        out = None
        for i in range(steps + 1):
            t = i * h
            clock.wait_until(t0 + t)
            now = t0 + t if not clock.realtime else clock.now()
            exchange(now)
            if i % n_ctrl != 0:
                continue
            pose, imu = latest['pose'], latest['imu']
            fresh = (pose is not None and imu is not None
                     and now - max(pose.t, imu.t) <= ccfg_timeout(scenario))
            if fresh:
                out = controller.step(t, pose.x, pose.z, pose.pitch, imu.pitch_rate)
                bridge.set_command(now, out.accel_z, out.pitch_accel)
            if i == 0 and enable:
                ok, why = bridge.request_enable(True, now)
                if not ok:
                    raise HandshakeError(why)
                enabled[0] = True
            bridge.tick(now)
            if vehicle is not None:
                x, vx, z, vz, pitch, rate = vehicle.plant.ros_state()
            else:
                x, z, pitch, vx, vz = pose.x, pose.z, pose.pitch, pose.vx, pose.vz
                rate = imu.pitch_rate
            u = out if out is not None else None
            row = (t, x, z, pitch, rate, u.u1 if u else math.nan, u.u2 if u else math.nan,
                   u.vx_est if u else math.nan, u.vz_est if u else math.nan, vx, vz)
            for name, value in zip(COLUMNS, row):
                rows[name].append(value)
        bridge.request_enable(False, clock.now())
        for _ in range(3):
            t = clock.now() + 1.0 / bridge.config.rate_hz
            clock.wait_until(t)
            exchange(clock.now())
            bridge.tick(clock.now())
    finally:
        bridge.shutdown(clock.now())
        bridge.link.close()
        if vehicle is not None:
            vehicle.link.close()
    return rows, bridge, vehicle


def run_from_args(scenario, duration, path, url=None, arm=False):
    """
    Run for ``python -m pvtol_sim --backend mavlink``: params from ``path``; rows only.

    The bridge and vehicle sections of the params file apply (pvtol_bridge,
    pvtol_mavlink_vehicle); errors become ParamError so the command line reports them.
    """
    from pvtol_bridge.link import LinkError
    from pvtol_bridge.params import BRIDGE_PARAMS, NODE_NAME as BRIDGE_NODE
    from pvtol_control.paramspec import load_params_file
    bridge_values = load_params_file(path, BRIDGE_NODE, BRIDGE_PARAMS)
    if url is None:
        bridge_values.pop('url')
    try:
        rows, _, _ = simulate_mavlink(scenario, duration, bridge_values, url=url, arm=arm,
                                      realtime=True, paths=(path,))
    except (HandshakeError, LinkError) as error:
        raise ParamError(f'mavlink backend: {error}') from None
    return rows


def ccfg_timeout(scenario):
    """Return the age beyond which the runner's controller ignores telemetry [s]."""
    return 0.25


__all__ = ['simulate_mavlink', 'make_bridge', 'HandshakeError', 'ParamError']
