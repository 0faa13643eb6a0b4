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
The telemetry side: ATTITUDE and LOCAL_POSITION_NED as the plane's pose and imu.

The vehicle moves in the plane of the heading it had at enable (``heading``): x along
it, z up (facts.md: x = N cos yaw0 + E sin yaw0, z = -D), y across it (the out-of-plane
hold's, not the paper's).  The pitch the controller sees is the tilt of the thrust in
the plane, ROS sign (nose down positive): the autopilot's pitch less ``trim``, the
calibrated pitch it reports while its thrust points straight up.  Model (2) has no
drag; the real vehicle needs more tilt to keep moving (x'' = g tan(tilt) -
horizontal_drag vx + f, f the steady force of the wind ``wind`` estimates), so with
drag compensation the controller sees the tilt that gives the same acceleration
without drag and wind, atan(tan(tilt) - (horizontal_drag vx - f) / g), and the
command paths add the difference back when they send the pitch (``tilt_offset``).
``force`` holds the part of f (along, across) the bridge cancels now (0 while it does
not drive): the setpoints add its tilt.  ``force_seen`` is the same passed through the
attitude loop's lag: the vehicle leans into a new estimate only that fast, and the
controller, shown the pitch less ``force_seen``'s tilt, sees no pitch step it did not
ask for (less ``force``'s, a gust would show it a pitch of -6 degrees for as long as
the vehicle takes to lean).

Each sample is stamped with the time the autopilot took it (its ``time_boot_ms`` on
the caller's clock, ``timesync.BootClock``).

With a tracker (``tracking``, ``pose_source: tracker``): the position and velocity
are the tracker's in its flight plane (``tracker``, ``on_tracker``), stamped when the
tracker took them, and LOCAL_POSITION_NED is not used for the pose; the autopilot's
pitch is corrected by the tracker's (``pitch_correction`` [rad, MAVLink sign], taken
off: ``tracker.TrackerInput.correction``), and so is every setpoint (``tilt_offset``:
the autopilot holds its own estimate at it, so the truth would be off by the error);
the pitch rate is the autopilot's gyro, as in the paper, less the correction's rate
(``pitch_correction_rate``): the AHRS's pitch is its gyro integrated, so the slow error
of the gyro is the drift the correction follows, and the pitch and the rate the
controller sees agree (PX4 SIH's gyro was 0.035 rad/s rms off the truth; law (65)
weighs the rate four times in its linear part, and 1 mrad/s held for long moves the
hold 39 mm).  The tracker's plane is stored as a
NED position about the held heading (north = x cos yaw0 - y sin yaw0, east = x sin
yaw0 + y cos yaw0), so every view below reads the tracker's x and y through the same
projection as the autopilot's position.

``velocity_window`` > 0: the horizontal velocity the bridge uses (the wind estimate,
the out-of-plane hold, the drag compensation, the arrest) is the least-squares slope
of the autopilot's own position over that many seconds, not the velocity it reports.
PX4 SITL with SIH (2026-12-18, against SIH's ground truth): LOCAL_POSITION_NED's
velocity was off by 0.12 m/s rms north and 0.30 m/s east, correlated over 3-5 s,
while the slope of its position over 0.5 s was within 0.05-0.07 m/s; fed to the
out-of-plane hold and the wind estimate, that velocity error pushed the vehicle 2 m
across the plane.  The vertical velocity stays the autopilot's.  Pure: time is an
argument.
"""

from collections import deque
import math
from typing import NamedTuple

from pvtol_bridge.crossaxis import cross_plane
from pvtol_bridge.hover import GRAVITY
from pvtol_bridge.timesync import BootClock


#: [s] the autopilot's velocity older than this is not used with a tracker (the slope is)
EKF_VELOCITY_AGE = 0.1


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


def plane_position(north, east, down, yaw0):
    """Planar (x, z) [m] of a NED position, x along the held heading ``yaw0``."""
    return north * math.cos(yaw0) + east * math.sin(yaw0), -down


class PlaneTelemetry:
    """The newest ATTITUDE and LOCAL_POSITION_NED, seen in the flight plane."""

    def __init__(self, trim=0.0, horizontal_drag=0.0, velocity_window=0.0, tracking=False,
                 rate_cutoff=0.0):
        self.tracking = tracking                 #: the pose is the tracker's (module doc)
        self.rate_cutoff = rate_cutoff           #: [Hz] the pitch rate's low-pass; 0: none
        self._rate = None                        #: (taken, low-passed pitch rate [rad/s])
        self.pitch_correction = 0.0              #: taken off the pitch (tracker) [rad]
        self.pitch_correction_rate = 0.0         #: and its rate off the gyro's [rad/s]
        #: with a tracker: the autopilot's velocity is used (``tracker_velocity``) while
        #: it agrees with the tracker's slope within ``velocity_tolerance`` [m/s]
        self.autopilot_velocity = True
        self.velocity_tolerance = 0.5
        self.velocity_rejected = 0               #: tracker samples it disagreed at
        self._ekf_velocity = None                #: (t, v_north, v_east, v_down) received
        self.trim = trim                         #: hover_pitch [rad, MAVLink sign]
        self.horizontal_drag = horizontal_drag   #: [1/s]; 0: no drag compensation
        self.velocity_window = velocity_window   #: [s]; 0: the autopilot's velocity
        self._track = deque()                    #: (taken, north, east) for the slope
        self.attitude = None                     #: the last Attitude
        self.position = None                     #: the last Position
        self.yaw0 = None                         #: the heading held since the first enable
        self.boot_clock = BootClock()            #: the autopilot's time_boot_ms on our clock
        self.force = (0.0, 0.0)                  #: the wind's force cancelled [m/s^2]
        self.force_seen = (0.0, 0.0)             #: the same as the vehicle follows it
        self.force_seen_rate = (0.0, 0.0)        #: and its rate [m/s^3]

    def configure(self, trim, horizontal_drag, velocity_window=0.0, rate_cutoff=0.0):
        """Take a new trim [rad], drag [1/s], velocity window [s] and rate cutoff [Hz]."""
        self.trim, self.horizontal_drag = trim, horizontal_drag
        if rate_cutoff != self.rate_cutoff:
            self._rate = None
        self.rate_cutoff = rate_cutoff
        if velocity_window != self.velocity_window:
            self._track.clear()
        self.velocity_window = velocity_window

    # ---------------------------------------------------------------- input

    def on_attitude(self, now, msg):
        """Take an ATTITUDE received at ``now``; return its ImuSample (None if not finite)."""
        values = (msg.roll, msg.pitch, msg.yaw, msg.rollspeed, msg.pitchspeed)
        if not all(map(math.isfinite, values)):
            return None
        self.attitude = Attitude(now, *values)
        taken = self.boot_clock.stamp(now, msg.time_boot_ms)
        self._filter_rate(taken, msg.pitchspeed - self.pitch_correction_rate)
        return ImuSample(taken, self.plane_pitch(), self.plane_pitch_rate())

    def _filter_rate(self, taken, rate):
        """
        Low-pass the pitch rate (``rate_cutoff``): exact first order over each sample's dt.

        PX4 SIH (2026-12-22, against its truth): the gyro's pitch rate was 0.035 rad/s rms
        off the vehicle's, mostly above 2 Hz.  Law (65)'s outermost argument adds it
        unscaled, and with the paper's d = 0.03 the saturation clipped 56-59 % of the time,
        so the position error was not fed back and x wandered 0.1-0.3 m.  A gap of more
        than half a second, or a sample not newer, restarts or keeps the filter.  ``rate``
        comes in with the tracker's correction rate already taken off (see the module
        docstring).
        """
        last = self._rate
        if self.rate_cutoff <= 0.0 or last is None or taken - last[0] > 0.5:
            self._rate = (taken, rate)
            return
        dt = taken - last[0]
        if dt <= 0.0:
            return
        k = 1.0 - math.exp(-2.0 * math.pi * self.rate_cutoff * dt)
        self._rate = (taken, last[1] + k * (rate - last[1]))

    def on_position(self, now, msg):
        """Take a LOCAL_POSITION_NED received at ``now``; return its PoseSample or None."""
        values = (msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz)
        if self.tracking and all(map(math.isfinite, values)):
            self._ekf_velocity = (now, msg.vx, msg.vy, msg.vz)
        if self.tracking or self.attitude is None or not all(map(math.isfinite, values)):
            return None
        taken = self.boot_clock.stamp(now, msg.time_boot_ms)
        v_north, v_east = self._horizontal_velocity(taken, msg)
        self.position = Position(now, msg.x, msg.y, msg.z, v_north, v_east, msg.vz)
        yaw0 = self.heading
        x, z = plane_position(msg.x, msg.y, msg.z, yaw0)
        vx, vz = plane_position(v_north, v_east, msg.vz, yaw0)
        return PoseSample(taken, x, z, self.plane_pitch(), vx, vz,
                          cross_plane(msg.x, msg.y, yaw0))

    def on_tracker(self, now, pose):
        """
        Take an accepted ``tracker.TrackerPose`` received at ``now``; return its PoseSample.

        None before the first ATTITUDE (the pitch and its rate are the autopilot's).
        """
        if self.attitude is None:
            return None
        yaw0 = self.heading
        c, s = math.cos(yaw0), math.sin(yaw0)
        ekf = self._ekf_velocity
        v_north, v_east = pose.vx * c - pose.vy * s, pose.vx * s + pose.vy * c
        v_down = -pose.vz
        if self.autopilot_velocity and ekf is not None and now - ekf[0] <= EKF_VELOCITY_AGE:
            # PX4 streams LOCAL_POSITION_NED without a position too (its dead reckoning:
            # on SIH 6 m/s off): only a velocity that agrees with the tracker's is taken
            if max(math.hypot(ekf[1] - v_north, ekf[2] - v_east),
                   abs(ekf[3] - v_down)) <= self.velocity_tolerance:
                v_north, v_east, v_down = ekf[1:]
            else:
                self.velocity_rejected += 1
        self.position = Position(now, pose.x * c - pose.y * s, pose.x * s + pose.y * c,
                                 -pose.z, v_north, v_east, v_down)
        vx = v_north * c + v_east * s
        return PoseSample(pose.t, pose.x, pose.z, self.plane_pitch(), vx, -v_down, pose.y)

    def _horizontal_velocity(self, taken, msg):
        """Return (v_north, v_east): the autopilot's, or its position's slope (module doc)."""
        window = self.velocity_window
        if window <= 0.0:
            return msg.vx, msg.vy
        track = self._track
        if track and taken <= track[-1][0]:
            if taken < track[-1][0] - 1.0:
                track.clear()            # the clock went back: a reboot
            else:
                return self.position.v_north, self.position.v_east
        track.append((taken, msg.x, msg.y))
        while track[0][0] < taken - window:
            track.popleft()
        n = len(track)
        if n < 3 or taken - track[0][0] < 0.5 * window:
            return msg.vx, msg.vy        # too few yet: the autopilot's
        mean_t = sum(t for t, _, _ in track) / n
        var = sum((t - mean_t) ** 2 for t, _, _ in track)
        if var <= 0.0:
            return msg.vx, msg.vy
        mean_n = sum(v for _, v, _ in track) / n
        mean_e = sum(v for _, _, v in track) / n
        slope_n = sum((t - mean_t) * (v - mean_n) for t, v, _ in track) / var
        slope_e = sum((t - mean_t) * (v - mean_e) for t, _, v in track) / var
        return slope_n, slope_e

    def hold_heading(self):
        """Fly the plane of the heading the vehicle has now (at enable)."""
        self.yaw0 = self.attitude.yaw

    def fresh(self, now, limit):
        """
        Whether ATTITUDE and LOCAL_POSITION_NED are both younger than ``limit`` [s].

        With a tracker, ATTITUDE alone (the tracker's own age is ``tracker``'s to judge)
        and a first tracker pose.
        """
        if self.attitude is None or self.position is None:
            return False
        return now - self.attitude.t <= limit and (self.tracking
                                                   or now - self.position.t <= limit)

    def age(self, now):
        """Return the age [s] of the older of the two (ATTITUDE with a tracker), inf before."""
        if self.attitude is None or self.position is None:
            return math.inf
        if self.tracking:
            return now - self.attitude.t
        return now - min(self.attitude.t, self.position.t)

    # ---------------------------------------------------------------- views

    @property
    def heading(self):
        """Return the heading [rad] the flight plane is held along (the yaw at enable)."""
        if self.yaw0 is not None:
            return self.yaw0
        return self.attitude.yaw if self.attitude is not None else 0.0

    def plane_pitch(self):
        """
        Return the pitch [rad, ROS] the controller sees: the tilt model (2) would need.

        The autopilot's pitch less the trim is the tilt of the thrust in the plane;
        with drag compensation the tilt that only holds the drag of the motion along
        the plane and the wind's force is taken off (see the module docstring).
        """
        if self.attitude is None:
            return 0.0
        tilt = self.tilt_along()
        return tilt - self._offset_tilt(tilt, self.force_seen[0])

    def plane_pitch_rate(self):
        """Return the rate of ``plane_pitch`` [rad/s, ROS]: the gyro's, less the offset's."""
        if self.attitude is None:
            return 0.0
        gyro = self._rate[1] if self._rate else self.attitude.pitch_rate
        rate = -gyro + self.force_seen_rate[0] / GRAVITY
        c = self.horizontal_drag
        if not c:
            return rate
        # d/dt atan(c vx / g) ~ c x'' / g, and model (2) gives x'' = g tan(plane_pitch)
        return rate - c * math.tan(max(-1.0, min(1.0, self.plane_pitch())))

    def _offset_tilt(self, tilt, force):
        """Return the part of ``tilt`` that only holds the drag and the wind's ``force``."""
        c = self.horizontal_drag
        if (not c and not force) or self.position is None:
            return 0.0
        vx = max(-5.0, min(5.0, self.velocity()[0]))
        return tilt - math.atan(math.tan(tilt) - (c * vx - force) / GRAVITY)

    def tilt_offset(self, reference):
        """
        Return (offset, offset rate) of the tilt that holds drag and wind, for the setpoint.

        ``reference`` is the reference pitch [rad, ROS] the vehicle is steered to: the
        offset's rate follows from model (2)'s x'' = g tan(reference) (the wind's part
        changes slowly).
        """
        # with a tracker, less the drift of the autopilot's pitch error: it holds its own
        # estimate at the setpoint, so the truth is off by that error (PX4 SIH: 0.77 deg std)
        return (self._offset_tilt(self.tilt_along(), self.force[0]) - self.pitch_correction,
                self.horizontal_drag * math.tan(reference))

    def tilt_along(self):
        """Return the thrust's tilt in the plane [rad, ROS]: pitch less trim, nose down +."""
        return -(self.attitude.pitch - self.pitch_correction - self.trim)

    def tilt_across(self, roll_trim):
        """Return the thrust's tilt across the plane [rad]: toward +y (right) positive."""
        att = self.attitude
        return math.atan(math.tan(att.roll - roll_trim) / math.cos(att.pitch))

    def velocity(self):
        """Return the ground velocity along and across the plane [m/s]."""
        p = self.position
        yaw = self.heading
        return (p.v_north * math.cos(yaw) + p.v_east * math.sin(yaw),
                cross_plane(p.v_north, p.v_east, yaw))

    def cos_tilt(self):
        """Return cos(pitch) cos(roll) of the last attitude (1 before any)."""
        att = self.attitude
        return math.cos(att.pitch) * math.cos(att.roll) if att is not None else 1.0

    def cross(self):
        """Return (y, vy): the position [m] and velocity [m/s] across the plane."""
        p = self.position
        yaw0 = self.heading
        return cross_plane(p.north, p.east, yaw0), cross_plane(p.v_north, p.v_east, yaw0)
