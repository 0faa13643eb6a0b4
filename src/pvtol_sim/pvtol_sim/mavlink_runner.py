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
talks to an external vehicle (ArduCopter SITL, a real autopilot) instead, in real
time, and arms and enables only when ``arm`` is given.

The vehicle starts on the ground: the bridge arms it with the throttle at minimum,
the controller's first command enables the bridge, and the bridge's take-off search
finds the hover throttle (``pvtol_bridge.hover``).

With the bridge's ``pose_source: tracker`` a motion-capture tracker (``mocap.Tracker``,
``tracker`` its options) samples the vehicle's truth and the bridge flies on its
poses: the vehicle simulator's airframe, or with ``url`` the simulator's truth on that
link (SIM_STATE of ArduCopter SITL, HIL_STATE_QUATERNION of PX4 SIH, asked for at
TRUTH_RATE) or on a second link, ``truth_url``.  Then the rows' x, y and z are that
truth in the tracker's flight plane, not the pose the controller saw.
"""

import math

from pvtol_bridge import room
from pvtol_bridge.core import Bridge, configs_from_params
from pvtol_bridge.crossaxis import cross_plane
from pvtol_bridge.flight import Clock, Flight, FlightStopped, HandshakeError
from pvtol_bridge.link import load_signing_key, MavlinkLink
from pvtol_bridge.modes import pilot_mode
from pvtol_bridge.sender import mavlink
from pvtol_control.core.controller import Controller
from pvtol_control.nodes.paramspec import ParamError, whole_ratio
from pvtol_sim.mavlink_vehicle import make_vehicle, vehicle_params
from pvtol_sim.mocap import Tracker, TRUTH_IDS, TRUTH_MESSAGES, TruthLocal, vehicle_truth
from pvtol_sim.runner import COLUMNS

#: Columns of a MAVLink run: the runner's, then the cross-plane position [m], the PWM
#: sent on throttle, pitch and roll [us] (nan when not an override) and the hover
#: estimate.
#: ``pitch`` is the vehicle's true pitch with the simulator, else the pitch the controller
#: sees (the tilt model (2) needs: drag and wind taken off); ``attitude_pitch`` is the
#: autopilot's own (ATTITUDE, ROS sign); ``wind_along``, ``wind_across`` the bridge's
#: wind estimate [m/s] (nan while it does not drive); ``autopilot_vx`` the velocity along
#: the plane the autopilot reports (LOCAL_POSITION_NED; nan before it has one);
#: ``truth_pitch`` the vehicle's true tilt in the plane [rad, ROS] (the simulator's, or
#: with a tracker SIM_STATE's / HIL_STATE_QUATERNION's; nan without a truth).
MAVLINK_COLUMNS = COLUMNS + ('y', 'throttle_pwm', 'pitch_pwm', 'roll_pwm', 'hover',
                             'attitude_pitch', 'wind_along', 'wind_across', 'driving', 'mode',
                             'autopilot_vx', 'truth_pitch')
IN_AIR = mavlink.MAV_LANDED_STATE_IN_AIR
#: How often the runner reads the link with an external vehicle [Hz].
EXTERNAL_POLL_HZ = 100.0
#: The same with a tracker: faster than its samples, so each is taken when it comes (at
#: 100 Hz a 100 Hz tracker lost 40 % of its samples to the phase between the two).
TRACKER_POLL_HZ = 400.0
TRUTH_RATE = 200.0      #: [Hz] the simulator's truth asked for (SET_MESSAGE_INTERVAL)


class TruthTap:
    """A link that hands the simulator's truth messages to ``truth`` as they arrive."""

    def __init__(self, link, truth, clock):
        self._link, self.truth, self.clock = link, truth, clock
        self.fresh = []                 #: (t, position, q) taken since the last read

    def __getattr__(self, name):
        return getattr(self._link, name)

    def receive(self):
        """Return what the link received, the truth taken out of it."""
        out = []
        for msg, address in self._link.receive():
            if msg.get_type() in TRUTH_MESSAGES:
                pose = self.truth.take(self.clock.now(), msg)
                if pose is not None:
                    self.fresh.append((self.truth.last[0], *pose))
            else:
                out.append((msg, address))
        return out

    def ask(self, profile, target):
        """Ask ``target`` (system, component) for its truth at TRUTH_RATE."""
        self._link.send(mavlink.MAVLink_command_long_message(
            target[0], target[1], mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
            TRUTH_IDS[profile], 1.0e6 / TRUTH_RATE, 0, 0, 0, 0, 0))


def make_bridge(values):
    """Build a bridge core and its link from bridge parameter ``values``."""
    config, adapter, merged = configs_from_params(values)
    key = load_signing_key(merged['signing_key_file'], merged['signing_key_env'])
    link = MavlinkLink(merged['url'], config.source_system, config.source_component,
                       merged['baud'], signing_key=key)
    return Bridge(config, adapter, link, merged)


def _pwm(sent, channel):
    if sent.kind != 'override':
        return math.nan
    value = sent.values[channel - 1]
    return math.nan if value in (0, 65535) else float(value)


def simulate_mavlink(scenario, duration, bridge_values=None, vehicle_values=None, url=None,
                     arm=False, realtime=True, handshake_timeout=15.0, paths=(),
                     setpoint_steps=(), progress=None, flight_mode=None, log=None,
                     sim_param_steps=(), engage=False, pilot=None, from_rest=False,
                     tracker=None, truth_url=None, watch=0.0, report=None):
    """
    Fly ``scenario`` through MAVLink for ``duration`` s; return rows of MAVLINK_COLUMNS.

    ``bridge_values``/``vehicle_values`` override parameters (e.g. the URLs, so a relay
    can sit between the two).  ``setpoint_steps``: (time [s], x, z) setpoint changes;
    ``sim_param_steps``: (time [s], name, value) of SITL's SIM_WIND_* set on the vehicle
    simulator then, as a PARAM_SET to SITL would (a gust).

    ``engage``: a safety pilot flies the vehicle up (the bridge neither arms nor asks
    for a mode): the bridge is enabled once the vehicle is armed, in the air and in
    ``flight_mode`` (STABILIZE unless given); the pilot's mode switch ending the
    bridge's control ends nothing else (the rows go on, ``driving`` 0).  ``pilot(t,
    vehicle, now)``, with the vehicle simulator: the pilot's hands, called each
    control tick (the sticks: ``vehicle.firmware.rc.pilot``).
    ``progress(t, bridge, now)`` is called once a second, ``log(line)`` at each step of the
    handshake.  ``flight_mode`` ('STABILIZE',
    'ACRO'; PX4: STABILIZED) is requested before arming, and waited for.  ``from_rest``:
    the setpoints, and the rows' x and z, are relative to where the vehicle stood when
    the bridge armed it (with ``engage``: at connect; PX4's local origin is not its
    take-off point: SIH's z at rest was -0.8 to +0.6 m from boot to boot).
    ``tracker``: the ``mocap.Tracker`` options (rate_hz, latency, noise, dropouts, ...)
    with ``pose_source: tracker``; ``truth_url``: the link of the simulator's truth
    (default: ``url``'s own).  ``watch`` > 0: when the bridge stops driving, the rows go
    on for that long (its failsafe, the landing) instead of FlightStopped.  ``report``
    (a dict) is filled with what the flight showed: ``stopped`` (t, reason) if the
    bridge stopped, ``landed`` (disarmed, or on the ground, at the end) and ``tracker``
    (its counts, and how many positions the autopilot streamed).  Returns
    (rows, bridge, vehicle); the rows' x and y are the position the vehicle reports
    (the simulator's truth plus its estimator's slow error, as SITL's figures are PX4's
    estimate);
    vehicle is None with ``url``.  Raises HandshakeError if the vehicle never locks,
    sends its parameters and telemetry, arms or accepts the enable; FlightStopped (a
    HandshakeError holding the rows flown) if the bridge stops driving during the flight.
    """
    if not (math.isfinite(duration) and duration > 0.0):
        raise ValueError(f'duration must be positive and finite, got {duration!r}')
    external = url is not None
    clock = Clock(realtime or external)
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
        values, _ = vehicle_params(paths, v_over)
        vehicle = make_vehicle(values, scenario.sim, now=clock.now())
    flight_truth = _tracking(bridge, vehicle, clock, tracker, truth_url, b_values)
    ccfg = scenario.controller
    physics = vehicle.config.loop_rate_hz if not external else \
        TRACKER_POLL_HZ if flight_truth is not None else EXTERNAL_POLL_HZ
    h = 1.0 / physics
    n_ctrl = whole_ratio(physics, ccfg.rate_hz, 'the controller rate_hz')

    def step_vehicle(now):
        vehicle.poll(now)
        vehicle.step(now)

    flight = Flight(bridge, Controller(ccfg, scenario.setpoint), clock,
                    step_vehicle if vehicle is not None else None, log)
    if flight_truth is not None:
        flight.tracker = flight_truth.deliveries
    try:
        flight.connect(handshake_timeout, None if engage else flight_mode)
        enable = not external or arm or engage
        if enable and not engage:
            flight.arm(handshake_timeout)
        rest = (0.0, 0.0)
        if from_rest and flight.pose is not None:
            rest = (flight.pose.x, flight.pose.z)
            flight.controller.set_setpoint(scenario.setpoint[0] + rest[0],
                                           scenario.setpoint[1] + rest[1])
        engage_mode = (flight_mode or 'STABILIZE').upper()
        rows = {name: [] for name in MAVLINK_COLUMNS}
        t0 = clock.now()
        if flight_truth is not None:        # the dropouts count from here, as the steps
            flight_truth.mocap.dropouts = tuple((a + t0, d) for a, d in flight_truth.dropouts)
        steps = int(round(duration * physics))
        schedule = sorted(setpoint_steps)
        sim_schedule = sorted(sim_param_steps)
        last_progress = -math.inf
        taken_over = None
        stopped = None
        m = bridge.mapping
        for i in range(steps + 1):
            t = i * h
            clock.wait_until(t0 + t)
            now = t0 + t if not clock.realtime else clock.now()
            flight.exchange(now)
            if i % n_ctrl != 0:
                continue
            while schedule and schedule[0][0] <= t:
                flight.controller.set_setpoint(schedule[0][1] + rest[0],
                                               schedule[0][2] + rest[1])
                schedule.pop(0)
            while vehicle is not None and sim_schedule and sim_schedule[0][0] <= t:
                _, name, value = sim_schedule.pop(0)
                if not vehicle.set_sim_param(name, value):
                    raise ValueError(f'{name} is not a SIM_WIND_* parameter of the simulator')
            if pilot is not None and vehicle is not None:
                pilot(t, vehicle, now)
            u = flight.control(now, t)
            if enable and not flight.enabled and (not engage or _flying(bridge, engage_mode)):
                flight.enable(now)
                m = bridge.mapping
            sent = bridge.tick(now)
            if vehicle is not None:     # x and y as the autopilot reports them, as on SITL
                x, vx, z, vz, pitch, rate = vehicle.plant.ros_state()
                ex, ey = vehicle.estimate_error() if flight_truth is None else (0.0, 0.0)
                x, y = x + ex, vehicle.cross_state()[0] + ey
                tilt = pitch
            elif flight_truth is not None and flight_truth.plane_truth() is not None:
                x, y, z, vx, vz, tilt = flight_truth.plane_truth()
                pitch, rate = flight.pose.pitch, flight.imu.pitch_rate
            else:
                tilt = math.nan
                pose, imu, p = flight.pose, flight.imu, bridge.position
                x, z, pitch, vx, vz = pose.x, pose.z, pose.pitch, pose.vx, pose.vz
                rate = imu.pitch_rate
                y = cross_plane(p.north, p.east, bridge.plane_heading)
            row = (t, x - rest[0], z - rest[1], pitch, rate,
                   u.u1 if u else math.nan, u.u2 if u else math.nan,
                   u.vx_est if u else math.nan, u.vz_est if u else math.nan, vx, vz, y,
                   _pwm(sent, m.throttle.number), _pwm(sent, m.pitch.number),
                   _pwm(sent, m.roll.number), bridge.hover.hover(now),
                   -bridge.attitude.pitch if bridge.attitude else math.nan,
                   *_wind(bridge), float(bridge.state == 'driving'),
                   float(bridge.custom_mode) if bridge.custom_mode is not None else math.nan,
                   _autopilot_vx(bridge), tilt)
            for name, value in zip(MAVLINK_COLUMNS, row):
                rows[name].append(value)
            if progress is not None and t - last_progress >= 1.0:
                last_progress = t
                progress(t, bridge, now)
            if stopped is not None:
                if t - stopped[0] >= watch:
                    break
                continue
            if flight.enabled and not bridge.enabled:
                if watch > 0.0 and not engage:
                    stopped = (t, bridge.failsafe)
                    if log is not None:
                        log(f'the bridge stopped driving at t = {t:.2f} s: {bridge.failsafe}; '
                            f'watching {watch:g} s')
                    continue
                if engage and (bridge.failsafe or '').startswith('mode changed'):
                    if log is not None and taken_over is None:
                        log(f'the pilot took over at t = {t:.2f} s: {bridge.failsafe}')
                    taken_over = t
                    continue
                raise FlightStopped(f'the bridge stopped driving at t = {t:.2f} s: '
                                    f'{bridge.failsafe}', rows)
        if stopped is None:
            flight.land()
        if report is not None:
            report['stopped'] = {'t': stopped[0], 'reason': stopped[1]} if stopped else None
            report['landed'] = not bridge.armed or bridge.landed_state == \
                mavlink.MAV_LANDED_STATE_ON_GROUND
            report['positions'] = bridge.position_count
            if bridge.tracker is not None:
                tr = bridge.tracker
                report['tracker'] = {
                    'received': tr.received, 'refused': tr.refused, 'refusal': tr.refusal,
                    'forwarded': bridge.external_nav.sent,
                    'origin_sends': bridge.external_nav.origin_sends,
                    'autopilot_positions': bridge.position_count,
                    'truth_samples': flight_truth.tap.truth.count if flight_truth.tap else 0,
                    'taken': flight_truth.mocap.taken, 'dropped': flight_truth.mocap.dropped}
    finally:
        bridge.shutdown(clock.now())
        bridge.link.close()
        if vehicle is not None:
            vehicle.link.close()
        if flight_truth is not None:
            flight_truth.close()
    return rows, bridge, vehicle


class _FlightTruth:
    """The truth a tracker samples during a flight, and the tracker's deliveries."""

    def __init__(self, bridge, vehicle, mocap, tap, second):
        self.bridge, self.vehicle = bridge, vehicle
        self.mocap, self.tap, self.second = mocap, tap, second
        self.dropouts = ()              #: (start, duration) from the flight's start
        self._asked = -math.inf

    def deliveries(self, now):
        """Sample the truth up to ``now``; return the poses the tracker delivers by then."""
        if self.vehicle is not None:
            x, _, z, _, pitch, _ = self.vehicle.plant.ros_state()
            y, _, roll = self.vehicle.cross_state()
            self.mocap.observe(now, *vehicle_truth(x, z, pitch, y, roll,
                                                   self.vehicle.config.yaw))
            return self.mocap.due(now)
        if self.second is not None:
            self.second.receive()
        target = self.bridge.target
        if target is not None and self.tap.truth.count == 0 and now - self._asked > 2.0:
            self._asked = now
            self.tap.ask(self.bridge.config.profile, target)
        for t, position, q in self.tap.fresh:
            self.mocap.observe(t, position, q)
        self.tap.fresh.clear()
        return self.mocap.due(now)

    def plane_truth(self):
        """Return the truth (x, y, z, vx, vz, tilt) in the tracker's plane, or None before any."""
        last = self.tap.truth.last if self.tap is not None else None
        tracker = self.bridge.tracker
        if last is None or tracker.last is None:
            return None
        _, position, q, velocity = last
        plane = tracker.plane or room.plane_at(tracker.last.position, tracker.last.q,
                                               tracker.origin_up)
        x, y, z = plane.coordinates(position)
        vx, _, vz = plane.velocity(velocity)
        return x, y, z, vx, vz, plane.tilt(q)

    def close(self):
        """Close the second link, if any."""
        if self.second is not None:
            self.second.close()


def _tracking(bridge, vehicle, clock, options, truth_url, values):
    """Return the flight's _FlightTruth with ``pose_source: tracker``, else None."""
    if bridge.tracker is None:
        if options or truth_url:
            raise ValueError('a tracker (its rate, latency, noise, truth_url) needs the '
                             "bridge's pose_source: tracker")
        return None
    options = dict(options or {})
    dropouts = tuple(options.pop('dropouts', ()))
    mocap = Tracker(**options)          # silent only from the flight's start on
    if vehicle is not None:
        flown = _FlightTruth(bridge, vehicle, mocap, None, None)
    elif truth_url:
        second = TruthTap(MavlinkLink(truth_url, values.get('source_system', 255), 191),
                          TruthLocal(), clock)
        flown = _FlightTruth(bridge, None, mocap, second, second)
    else:
        tap = TruthTap(bridge.link, TruthLocal(), clock)
        bridge.link = tap
        bridge.sender.link = tap
        flown = _FlightTruth(bridge, None, mocap, tap, None)
    flown.dropouts = dropouts
    return flown


def _flying(bridge, mode):
    """
    Whether the pilot has the vehicle armed, in the air and in ``mode`` (engagement).

    ``mode`` is the pilot's name for it (STABILIZE or ACRO), compared as the autopilot's
    custom mode: PX4 calls STABILIZE STABILIZED.
    """
    wanted = pilot_mode(bridge.config.profile, mode)
    return (bridge.armed and bridge.landed_state == IN_AIR and wanted is not None
            and bridge.custom_mode == wanted)


def _autopilot_vx(bridge):
    """Return the autopilot's own velocity along the plane [m/s], nan before it has one."""
    ekf = bridge.last_position
    if ekf is None:
        return math.nan
    yaw = bridge.plane_heading
    return ekf[0] * math.cos(yaw) + ekf[1] * math.sin(yaw)


def _wind(bridge):
    """Return the bridge's wind estimate (along, across) [m/s], nan while it does not drive."""
    wind = bridge.adapter.wind
    if not wind.running:
        return math.nan, math.nan
    return wind.wind(0)[0], wind.wind(1)[0]


def run_from_args(scenario, duration, path, url=None, arm=False, bridge_path=None,
                  setpoint_steps=(), progress=None, flight_mode=None, log=None,
                  engage=False, from_rest=False, pose_source=None, tracker=None,
                  truth_url=None, watch=0.0, report=None):
    """
    Run for ``python -m pvtol_sim --backend mavlink``: params from ``path``; rows only.

    The bridge section comes from ``bridge_path`` (default ``path``), the vehicle
    simulator's from ``path``; errors become ParamError so the command line reports
    them, with the rows flown until the bridge stopped driving (``rows``, else None).
    ``pose_source`` overrides the file's; ``tracker``, ``truth_url``, ``watch``, ``report``:
    ``simulate_mavlink``.
    """
    from pvtol_bridge.link import LinkError
    from pvtol_bridge.params import NODE_NAME as BRIDGE_NODE
    from pvtol_control.nodes.paramspec import load_params_file
    bridge_values = load_params_file(bridge_path or path, BRIDGE_NODE)
    if pose_source is not None:
        bridge_values['pose_source'] = pose_source
    try:
        configs_from_params(bridge_values)
    except ParamError as error:
        raise ParamError(f'{bridge_path or path} [{BRIDGE_NODE}]: {error}') from None
    bridge_values.pop('url', None)
    try:
        rows, _, _ = simulate_mavlink(scenario, duration, bridge_values, url=url, arm=arm,
                                      realtime=True, paths=(path,),
                                      handshake_timeout=120.0 if url else 15.0,
                                      setpoint_steps=setpoint_steps, progress=progress,
                                      flight_mode=flight_mode, log=log, engage=engage,
                                      from_rest=from_rest, tracker=tracker,
                                      truth_url=truth_url, watch=watch, report=report)
    except (HandshakeError, LinkError, ValueError) as error:
        failure = ParamError(f'mavlink backend: {error}')
        failure.rows = getattr(error, 'rows', None)
        raise failure from None
    return rows


__all__ = ['simulate_mavlink', 'make_bridge', 'HandshakeError', 'ParamError', 'MAVLINK_COLUMNS']
