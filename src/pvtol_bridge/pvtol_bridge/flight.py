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
Flying a vehicle through the bridge core with the paper's controller, without ROS.

The loop that the embedded runner's MAVLink backend (``pvtol_sim.mavlink_runner``) and
the calibration command (``pvtol_bridge.calibrate``) share: read the link, run the
controller at its rate on the newest telemetry, tick the bridge.  Time comes from a
``Clock``: real time, or a virtual one for lockstep runs against the vehicle
simulator.  The handshake before a flight waits, each step with its own reason on
failure, for the vehicle's heartbeat, its telemetry (ArduCopter streams
LOCAL_POSITION_NED only once its EKF has a position, about 40 s after a SITL boot),
its parameters, the flight mode, and the arming.
"""

import math
import time

from pvtol_bridge import modes
from pvtol_bridge.telemetry import ImuSample
from pvtol_control.nodes.params import CONTROLLER_PARAMS
from pvtol_control.nodes.paramspec import defaults

#: The age beyond which the controller ignores telemetry [s]: the controller node's
#: ``input_timeout`` default, from its one place.
INPUT_TIMEOUT = defaults(CONTROLLER_PARAMS)['input_timeout']


class HandshakeError(RuntimeError):
    """The vehicle did not answer, stream, arm or accept the enable in time; says which."""


class FlightStopped(HandshakeError):
    """The bridge stopped driving during the flight; ``rows`` is the flight until then."""

    def __init__(self, message, rows):
        super().__init__(message)
        self.rows = rows


class Clock:
    """Real time (sleeping) or virtual time (never sleeping)."""

    def __init__(self, realtime):
        self.realtime = realtime
        self.start = time.monotonic()
        self.virtual = 0.0

    def now(self):
        """Return the time [s] since the clock started."""
        return time.monotonic() - self.start if self.realtime else self.virtual

    def wait_until(self, t):
        """Sleep until ``t`` (real time), or jump to it (virtual time)."""
        if self.realtime:
            delay = t - self.now()
            if delay > 0.0:
                time.sleep(delay)
        else:
            self.virtual = max(self.virtual, t)


class Flight:
    """The bridge core, the controller and a clock, stepped together."""

    def __init__(self, bridge, controller, clock, exchange=None, log=None):
        self.bridge = bridge
        self.log = log                      #: called with a line at each handshake step
        self.controller = controller
        self.clock = clock
        self.exchange_extra = exchange      #: called with ``now`` before each read
        #: with a tracker: called with ``now``, returns the poses delivered by then,
        #: [(taken, ENU position, ENU/FLU quaternion)] (``Bridge.set_tracker_pose``)
        self.tracker = None
        self.pose = None
        self.imu = None
        self.out = None                     #: the controller's last ControlOutput
        self.enabled = False

    def exchange(self, now):
        """Let the other end run (a simulator), then read the link."""
        if self.exchange_extra is not None:
            self.exchange_extra(now)
        for sample in self.bridge.poll(now):
            if isinstance(sample, ImuSample):
                self.imu = sample
            else:
                self.pose = sample
        if self.tracker is not None:
            for taken, position, q in self.tracker(now):
                sample = self.bridge.set_tracker_pose(now, taken, position, q)
                if sample is not None:
                    self.pose = sample

    def handshake(self, what, done, timeout):
        """Tick the bridge until ``done(t)``; HandshakeError after ``timeout`` s."""
        bridge, clock = self.bridge, self.clock
        deadline = clock.now() + timeout
        t = clock.now()
        if self.log is not None and not done(t):
            self.log(f'waiting for {what} (at most {timeout:g} s)')
        while not done(t):
            if t > deadline:
                raise HandshakeError(
                    f'{what} not within {timeout:g} s '
                    f'({bridge.param_error or bridge.statustext or "no status text"})')
            t += 1.0 / bridge.config.rate_hz
            clock.wait_until(t)
            t = clock.now()
            self.exchange(t)
            bridge.tick(t)
            if what == 'armed' and bridge.state == 'releasing':
                raise HandshakeError(f'arming failed: {bridge.arm_error}')

    def connect(self, timeout, flight_mode=None):
        """Wait for heartbeat, telemetry, parameters and (if given) the flight mode."""
        bridge = self.bridge
        self.handshake('vehicle heartbeat', bridge.link_up, timeout)
        position = ('the tracker pose' if bridge.tracker is not None
                    else 'LOCAL_POSITION_NED')
        self.handshake(f'telemetry (ATTITUDE and {position})',
                       lambda t: self.pose is not None and self.imu is not None
                       and bridge.telemetry_fresh(t), timeout)
        self.handshake('autopilot parameters (and the preflight check)',
                       lambda t: bridge.checked or bool(bridge.param_error), timeout)
        if bridge.param_error:
            raise HandshakeError(bridge.param_error)
        if flight_mode is not None:
            wanted = modes.pilot_mode(bridge.config.profile, flight_mode)
            asked = [-math.inf]

            def in_mode(t):
                if bridge.custom_mode == wanted:
                    return True
                if t - asked[0] > 1.0:
                    bridge.request_mode(flight_mode, t)
                    asked[0] = t
                return False
            name = modes.mode_name(bridge.config.profile, wanted)
            self.handshake(f'flight mode {name}', in_mode, timeout)

    def arm(self, timeout, retry=True):
        """
        Arm with the throttle at minimum; retry while the autopilot is not ready yet.

        ArduCopter refuses arming for its first seconds (pre-arm checks): with ``retry``
        a refused request is made again until ``timeout``.
        """
        bridge, clock = self.bridge, self.clock
        deadline = clock.now() + timeout
        while True:
            ok, why = bridge.request_arm(True, clock.now())
            if not ok:
                raise HandshakeError(why)
            try:
                self.handshake('armed', lambda t: bridge.armed and bridge.state == 'holding',
                               max(1.0, min(bridge.config.arm_timeout + 1.0,
                                            deadline - clock.now())))
                return
            except HandshakeError:
                if not retry or clock.now() > deadline:
                    raise

    def fresh(self, now):
        """Whether the newest pose and imu are young enough to control on."""
        return (self.pose is not None and self.imu is not None
                and now - max(self.pose.t, self.imu.t) <= INPUT_TIMEOUT)

    def control(self, now, t):
        """Run the controller at time ``t`` on fresh telemetry and hand its command over."""
        if self.fresh(now):
            pose, imu = self.pose, self.imu
            self.out = self.controller.step(t, pose.x, pose.z, pose.pitch, imu.pitch_rate)
            self.bridge.set_command(now, self.out.accel_z, self.out.pitch_accel)
        return self.out

    def enable(self, now):
        """Enable the bridge (raises HandshakeError with the refusal)."""
        ok, why = self.bridge.request_enable(True, now)
        if not ok:
            raise HandshakeError(f'enable {why}')
        self.enabled = True

    def land(self, ticks=3):
        """Disable (the bridge runs its failsafe) and tick a few times so it is sent."""
        bridge, clock = self.bridge, self.clock
        bridge.request_enable(False, clock.now())
        for _ in range(ticks):
            t = clock.now() + 1.0 / bridge.config.rate_hz
            clock.wait_until(t)
            self.exchange(clock.now())
            bridge.tick(clock.now())
