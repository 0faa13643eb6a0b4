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
A motion-capture tracker's pose as the bridge's position, velocity and pitch.

With ``pose_source: tracker`` the controller flies on an external tracker's pose, as
the paper's did (a Polhemus measured x, z and the attitude): a motion-capture driver's
``geometry_msgs/PoseStamped`` in the room's ENU frame (``room``).  ``TrackerInput``
takes each sample with the time it was taken (the message's stamp, on the caller's
clock) and:

- refuses what cannot be a pose: a non-finite value, a quaternion not of unit length,
  a stamp later than its arrival or older than the last one taken (each counted in
  ``refused``, the last reason in ``refusal``);
- refuses a pose that jumps (a marker swap, a second body taken for ours): one further
  than ``jump_limit`` [m] from where the last accepted sample and its velocity put it,
  the limit of the autopilot's own runaway check (``consistency``,
  ``estimate_jump_limit``); the next sample is judged against the last accepted one,
  so a pose that stays away is refused until ``timeout`` makes the tracker stale;
- estimates the velocity as the least-squares slope of the position over
  ``velocity_window`` seconds (a tracker measures no velocity; differencing 2 mm noise
  at 100 Hz gives 0.3 m/s), across the plane over the shorter ``cross_window``: the
  slope lags by half its window, which the slow hover and wind estimates take (the
  vehicle simulator with 2 mm noise: x held within 5 mm with 0.5 s, 20 mm with 0.2 s)
  and the out-of-plane hold's damping does not (0.5 s: it swung 0.3 m; 0.2 s: 7 mm);
- holds the flight plane (``room.Plane``): from parameters, or (``plane: enable``)
  through the pose at the first enable, along its heading, z from the room's floor
  plus ``origin_up``;
- corrects the autopilot's pitch by the tracker's (``correction``): a complementary
  filter.  The difference of the two pitches at the moment the tracker took its pose
  (the autopilot's interpolated there: at 12 deg/s the 20-30 ms between them would be
  0.3 deg), low-passed with ``pitch_time`` (``difference``, 2 s), is the autopilot's
  error at low frequency (PX4 SIH's EKF2 pitch swung 0.5-1.4 degrees over 10-20 s; a
  2 s low-pass leaves much of such a swing, yet 0.5 s flew worse on SIH, x std 0.26 m
  against 0.07-0.09 at 2 s); at high frequency the
  autopilot's pitch (its gyro's) is kept, since a tracker's attitude is noisy (a mocap
  body's angle noise is its marker noise over their spacing).  The tracker's markers
  and the autopilot's IMU need not agree about level: what the difference is while
  the bridge does not drive (``bias``, frozen at enable) is their disagreement, not an
  error, and the calibrated trim stays the autopilot's.  So in flight the pitch the
  controller sees is the autopilot's less the drift of its error since enable: the
  tracker's at low frequency (PX4 SIH's EKF2 pitch wandered 0.5-0.8 degrees over 8-11
  s, and its hold by 0.3-0.4 m, docs/px4.md).

``correction_rate`` is the correction's rate [rad/s] at the last comparison (0 while the
bridge does not drive, and 0.1 s after the last comparison): the telemetry takes it off
the gyro's rate, so the controller's pitch and pitch rate agree.

``fresh(now)``: a sample taken within ``timeout``.  Pure: time is an argument.
"""

from collections import deque
import math
from typing import NamedTuple

from pvtol_bridge import room

HISTORY = 0.5           #: [s] of the autopilot's pitch kept to pair with the tracker's
RATE_HOLD = 0.1         #: [s] without a new comparison the correction's rate is 0
MAX_LATENCY = 1.0       #: [s] a sample older than this on arrival is refused


class TrackerPose(NamedTuple):
    """An accepted sample in the flight plane: when taken, position, velocity, tilt."""

    t: float            #: when the tracker took it, on the caller's clock [s]
    x: float            #: along the plane [m]
    y: float            #: across it (right of +x) [m]
    z: float            #: up from the plane's origin [m]
    vx: float
    vy: float
    vz: float           #: [m/s]
    tilt: float         #: the thrust's tilt toward +x [rad, ROS: nose down +]
    position: tuple     #: room ENU [m]
    q: tuple            #: ENU/FLU quaternion (w, x, y, z)
    velocity: tuple     #: room ENU [m/s]


class TrackerInput:
    """The tracker's samples, checked, in the flight plane; see the module docstring."""

    def __init__(self, timeout=0.3, jump_limit=1.0, velocity_window=0.5, plane=None,
                 origin_up=0.0, cross_window=0.2, pitch_time=2.0):
        self.timeout = timeout
        self.jump_limit = jump_limit
        self.velocity_window = velocity_window
        self.cross_window = cross_window
        self.pitch_time = pitch_time         #: [s] the correction's low-pass
        self._pitches = deque()              #: (taken, autopilot pitch) of HISTORY s
        self._compared = None                #: the tracker sample compared last
        self.origin_up = origin_up
        self.plane = plane                   #: from parameters, or held at enable (None till)
        self.last = None                     #: the last accepted TrackerPose
        self.received = 0
        self.refused = 0
        self.refusal = ''                    #: why the last refused sample was refused
        self.difference = None               #: autopilot pitch less tracker's, low-passed
        self.bias = None                     #: ``difference`` at enable [rad]
        self.correction_rate = 0.0           #: d/dt of ``correction`` [rad/s]
        self._track = deque()                #: (t, east, north, up) for the slope
        self._held = False

    def configure(self, timeout, jump_limit, velocity_window, cross_window):
        """Take new limits (a parameter change)."""
        self.timeout, self.jump_limit = timeout, jump_limit
        self.velocity_window, self.cross_window = velocity_window, cross_window

    # ----------------------------------------------------------------- input

    def on_pose(self, now, taken, position, q):
        """
        Take a pose taken at ``taken`` and received at ``now``; return a TrackerPose or None.

        ``position`` (east, north, up) [m] and ``q`` (w, x, y, z) in the room's ENU/FLU.
        """
        self.received += 1
        try:
            values = tuple(float(v) for v in (taken, *position))
            if len(position) != 3 or len(q) != 4:
                raise ValueError('a position of 3 and a quaternion of 4 numbers')
            q = room.normalized(tuple(float(c) for c in q))
        except (TypeError, ValueError, OverflowError) as error:
            return self._refuse(f'not a pose: {error}')
        if not all(map(math.isfinite, values)):
            return self._refuse(f'not finite: {values!r}')
        taken, position = values[0], values[1:]
        if taken > now + 1e-3:
            return self._refuse(f'taken {taken - now:.3f} s after it arrived')
        if now - taken > MAX_LATENCY:
            return self._refuse(f'{now - taken:.2f} s old on arrival')
        last = self.last
        if last is not None and taken <= last.t:
            return self._refuse('not newer than the last sample')
        if last is not None and self.jump_limit > 0.0:
            dt = taken - last.t
            predicted = [p + v * dt for p, v in zip(last.position, last.velocity)]
            miss = math.dist(predicted, position)
            if miss > self.jump_limit:
                return self._refuse(f'jumped {miss:.2f} m from where the last pose and its '
                                    f'velocity put it ({dt:.2f} s before)')
        velocity, quick = self._velocity(taken, position)
        plane = self.plane or room.plane_at(position, q, self.origin_up)
        x, y, z = plane.coordinates(position)
        vx, _, vz = plane.velocity(velocity)
        vy = plane.velocity(quick)[1]
        self.last = TrackerPose(taken, x, y, z, vx, vy, vz, plane.tilt(q), position, q, velocity)
        return self.last

    def _refuse(self, why):
        self.refused += 1
        self.refusal = why
        return None

    def _velocity(self, taken, position):
        """Return the ENU velocities over ``velocity_window`` and ``cross_window``."""
        track = self._track
        longest = max(self.velocity_window, self.cross_window)
        if track and taken - track[-1][0] > max(0.5, 2.0 * longest):
            track.clear()                       # a long gap: start afresh
        track.append((taken, *position))
        while track[0][0] < taken - longest:
            track.popleft()
        return (self._slope([s for s in track if s[0] >= taken - self.velocity_window]),
                self._slope([s for s in track if s[0] >= taken - self.cross_window]))

    def _slope(self, track):
        """Return the least-squares slope (east, north, up) of ``track``, 0 if too short."""
        n = len(track)
        if n < 2:
            return (0.0, 0.0, 0.0)
        mean_t = sum(s[0] for s in track) / n
        var = sum((s[0] - mean_t) ** 2 for s in track)
        if var <= 0.0:
            return (0.0, 0.0, 0.0)
        return tuple(sum((s[0] - mean_t) * (s[k] - sum(r[k] for r in track) / n)
                         for s in track) / var for k in (1, 2, 3))

    def compare(self, taken, autopilot_pitch, driving):
        """
        Take an ATTITUDE's pitch [rad, MAVLink sign] taken at ``taken``; see above.

        Return the correction to take off the autopilot's pitch [rad].  ``driving``:
        the bias is frozen.  Each tracker sample is compared once, with the autopilot's
        pitch interpolated at its time.
        """
        if not (math.isfinite(autopilot_pitch) and math.isfinite(taken)):
            return self.correction
        pitches = self._pitches
        if pitches and taken <= pitches[-1][0]:
            return self.correction          # not newer: out of order
        pitches.append((taken, autopilot_pitch))
        while pitches[0][0] < taken - HISTORY:
            pitches.popleft()
        last = self.last
        if last is None or last is self._compared or not pitches[0][0] <= last.t <= taken:
            if self._compared is None or taken - self._compared.t > RATE_HOLD:
                self.correction_rate = 0.0      # no new comparison: the correction stands
            return self.correction
        before = max((p for p in pitches if p[0] <= last.t), key=lambda p: p[0])
        after = min((p for p in pitches if p[0] >= last.t), key=lambda p: p[0])
        span = after[0] - before[0]
        ap = before[1] if span <= 0.0 else \
            before[1] + (after[1] - before[1]) * (last.t - before[0]) / span
        dt = 0.0 if self._compared is None else last.t - self._compared.t
        self._compared = last
        difference = ap - self.pitch_nose()
        before = self.difference
        if self.difference is None:
            self.difference = difference
        else:
            k = min(1.0, max(0.0, dt) / self.pitch_time)
            self.difference += k * (difference - self.difference)
        if not driving or self.bias is None:
            self.bias = self.difference
            self.correction_rate = 0.0
        elif before is not None and dt > 0.0:
            self.correction_rate = (self.difference - before) / dt
        return self.correction

    @property
    def correction(self):
        """Return the drift of the autopilot's pitch error since enable [rad]."""
        if self.difference is None:
            return 0.0
        return self.difference - self.bias

    def pitch_nose(self):
        """Return the tracker's pitch along the vehicle's nose [rad, MAVLink: nose up +]."""
        q = room.enu_flu_to_ned_frd(self.last.q)
        return room.euler_from_quaternion(q)[1]

    def hold_plane(self):
        """Fix the plane through the present pose (``plane: enable``), once; return it."""
        if self.plane is None and self.last is not None:
            self.plane = room.plane_at(self.last.position, self.last.q, self.origin_up)
        return self.plane

    # ----------------------------------------------------------------- views

    def fresh(self, now):
        """Whether the last accepted sample was taken within ``timeout``."""
        return self.last is not None and now - self.last.t <= self.timeout

    def age(self, now):
        """Return the age [s] of the last accepted sample (inf before any)."""
        return math.inf if self.last is None else now - self.last.t

    def status(self, now):
        """Return the tracker's part of /diagnostics."""
        plane = self.plane
        return {
            'tracker_age': self.age(now),
            'tracker_received': self.received,
            'tracker_refused': self.refused,
            'tracker_refusal': self.refusal,
            'tracker_pitch_bias': self.bias if self.bias is not None else math.nan,
            'tracker_pitch_correction': self.correction,
            'tracker_plane': (f'origin ({plane.east:.3f}, {plane.north:.3f}, {plane.up:.3f}) m, '
                              f'yaw {math.degrees(plane.yaw):.1f} deg') if plane else 'at enable',
        }
