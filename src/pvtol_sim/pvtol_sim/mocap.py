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
A motion-capture tracker for rehearsal: the pose a mocap driver publishes, from a truth.

``Tracker`` samples a truth (room ENU position, ENU/FLU quaternion) as a motion-capture
system does: at ``rate_hz`` (100-240 Hz), each pose stamped with the time it was taken
and delivered ``latency`` seconds later, with Gaussian ``noise`` [m] on the position
and ``angle_noise`` [rad] on the attitude, and dropouts: the windows ``dropouts`` ((start,
duration) [s] each: an occlusion, the driver stalling) and a ``drop_probability`` per
sample.  Seeded: the same truth gives the same poses.

The truths (``room``'s frames: ENU/FLU):

- ``vehicle_truth``: the vehicle simulator's airframe (``mavlink_vehicle``: its plane
  state and cross axis along the heading ``yaw``) and the sim node's plant;
- ``TruthLocal``: a simulator's truth over MAVLink: SIM_STATE of ArduCopter SITL (its
  quaternion, ``lat_int``/``lon_int`` [degE7; the float fields hold degE7 as float32,
  useless at 1e-7] and ``alt``) or HIL_STATE_QUATERNION of PX4 SIH (``lat``/``lon``
  [degE7], ``alt`` [mm]), as metres east, north, up of the first sample (flat earth:
  at 1e-7 degrees the position resolves to 1.1 cm).

Pure: time is an argument.
"""

from collections import deque
import math
import random

from pvtol_bridge import room

EARTH_RADIUS = 6378137.0        #: [m] WGS-84's equatorial radius (flat earth about the origin)
TRUTH_MESSAGES = ('SIM_STATE', 'HIL_STATE_QUATERNION')
#: The MAVLink message id of each autopilot's truth (SET_MESSAGE_INTERVAL asks for it).
TRUTH_IDS = {'ardupilot': 108, 'px4': 115}


def vehicle_truth(x, z, pitch, y, roll, yaw):
    """
    Return (ENU position, ENU/FLU quaternion) of a plane state: the simulators' truth.

    ``x`` along the heading ``yaw`` (NED), ``y`` across (right), ``z`` up [m];
    ``pitch`` the ROS pitch (nose down +), ``roll`` FRD [rad].
    """
    c, s = math.cos(yaw), math.sin(yaw)
    ned = (x * c - y * s, x * s + y * c, -z)
    q = room.ned_frd_to_enu_flu(room.quaternion_from_euler(roll, -pitch, yaw))
    return room.ned_to_enu(ned), q


def north_east(lat, lon, origin):
    """
    Return (north, east) [m] of (``lat``, ``lon``) [deg] from ``origin`` (lat, lon, ...) [deg].

    A flat earth about the origin (WGS-84's equatorial radius): within a room or a SITL
    field its error is far below a millimetre.  The one projection of the simulators'
    truths (SIM_STATE, HIL_STATE_QUATERNION), here and in the test recorders.
    """
    lat0, lon0 = origin[0], origin[1]
    return (math.radians(lat - lat0) * EARTH_RADIUS,
            math.radians(lon - lon0) * EARTH_RADIUS * math.cos(math.radians(lat0)))


class TruthLocal:
    """SIM_STATE or HIL_STATE_QUATERNION as a room pose (see the module docstring)."""

    def __init__(self):
        self.origin = None          #: (lat, lon [deg], alt [m]) of the first sample
        self.last = None            #: (t, ENU position, ENU/FLU quaternion, ENU velocity)
        self.count = 0

    def take(self, t, msg):
        """Take a truth message received at ``t``; return (position, q) or None."""
        kind = msg.get_type()
        if kind == 'SIM_STATE':
            lat, lon = msg.lat_int * 1e-7, msg.lon_int * 1e-7
            alt, q = msg.alt, (msg.q1, msg.q2, msg.q3, msg.q4)
            v_ned = (msg.vn, msg.ve, msg.vd)
        elif kind == 'HIL_STATE_QUATERNION':
            lat, lon, alt = msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3
            q = tuple(msg.attitude_quaternion)
            v_ned = (msg.vx * 0.01, msg.vy * 0.01, msg.vz * 0.01)
        else:
            return None
        if not all(map(math.isfinite, (lat, lon, alt, *q))) or (lat == 0.0 and lon == 0.0):
            return None
        try:
            q = room.ned_frd_to_enu_flu(q)
        except ValueError:
            return None
        if self.origin is None:
            self.origin = (lat, lon, alt)
        north, east = north_east(lat, lon, self.origin)
        position = (east, north, alt - self.origin[2])
        self.last = (t, position, q, room.ned_to_enu(v_ned))
        self.count += 1
        return position, q


class Tracker:
    """A motion-capture system's samples of a truth; see the module docstring."""

    def __init__(self, rate_hz=100.0, latency=0.015, noise=0.002, angle_noise=0.002,
                 dropouts=(), drop_probability=0.0, seed=7):
        if not (math.isfinite(rate_hz) and rate_hz > 0.0):
            raise ValueError(f'tracker rate must be positive, got {rate_hz!r}')
        if not (math.isfinite(latency) and latency >= 0.0):
            raise ValueError(f'tracker latency must be >= 0, got {latency!r}')
        if not (math.isfinite(noise) and noise >= 0.0):
            raise ValueError(f'tracker noise must be >= 0, got {noise!r}')
        if not 0.0 <= drop_probability < 1.0:
            raise ValueError(f'drop probability must be in [0, 1), got {drop_probability!r}')
        self.period = 1.0 / rate_hz
        self.latency = latency
        self.noise = noise
        self.angle_noise = angle_noise
        self.dropouts = tuple(sorted((float(a), float(d)) for a, d in dropouts))
        self.drop_probability = drop_probability
        self._rng = random.Random(seed)
        self._next = None           #: when the next sample is taken
        self._queue = deque()       #: (deliver at, taken, position, q)
        self.taken = 0
        self.dropped = 0

    def silent(self, t):
        """Whether ``t`` falls in a dropout window."""
        return any(a <= t < a + d for a, d in self.dropouts)

    def observe(self, t, position, q):
        """Take the truth at ``t``: a sample if one is due (on the tracker's own grid)."""
        if self._next is None:
            self._next = t
        if t < self._next - 1e-9:
            return
        self._next += self.period * max(1, math.floor((t - self._next) / self.period + 1e-9) + 1)
        if self.silent(t) or (self.drop_probability
                              and self._rng.random() < self.drop_probability):
            self.dropped += 1
            return
        n, a = self.noise, self.angle_noise
        noisy = tuple(p + self._rng.gauss(0.0, n) for p in position) if n else tuple(position)
        if a:
            half = [0.5 * self._rng.gauss(0.0, a) for _ in range(3)]
            q = room.normalized(room.multiply(q, (1.0, *half)))
        self._queue.append((t + self.latency, t, noisy, tuple(q)))
        self.taken += 1

    def due(self, now):
        """Return the samples delivered by ``now``: [(taken, position, q)], oldest first."""
        out = []
        while self._queue and self._queue[0][0] <= now + 1e-9:
            _, taken, position, q = self._queue.popleft()
            out.append((taken, position, q))
        return out
