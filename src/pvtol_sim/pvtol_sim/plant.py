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
The simulated vehicle: model (2) stepped in time, with disturbance, ground and sensors.

Pure: the caller owns the clock and passes time in.  Used by the embedded runner, the
sim node and the MAVLink vehicle simulator alike.
"""

from collections import deque
from dataclasses import dataclass
import math
import random

from pvtol_control.core import frames
from pvtol_control.nodes.paramspec import build, defaults
from pvtol_sim.model import ground_contact, rk4_step
from pvtol_sim.params import SIM_PARAMS


#: Field defaults come from the parameter table, their one place.
_DEFAULT = defaults(SIM_PARAMS)

#: Commands beyond this (|u1| thrust/weight, |u2| [rad/s^2]) are no vehicle's: refused,
#: since held for a few seconds they overflow the state to inf and the samples to NaN.
COMMAND_LIMIT = 1.0e3


@dataclass(frozen=True)
class SimConfig:
    """Plant, sensor and disturbance settings (see ``params.SIM_PARAMS``)."""

    epsilon: float = _DEFAULT['epsilon']
    x0: float = _DEFAULT['x0']
    z0: float = _DEFAULT['z0']
    vx0: float = _DEFAULT['vx0']
    vz0: float = _DEFAULT['vz0']
    pitch0: float = _DEFAULT['pitch0']
    pitch_rate0: float = _DEFAULT['pitch_rate0']
    physics_rate_hz: float = _DEFAULT['physics_rate_hz']
    pose_rate_hz: float = _DEFAULT['pose_rate_hz']
    imu_rate_hz: float = _DEFAULT['imu_rate_hz']
    ground_contact: bool = _DEFAULT['ground_contact']
    pose_noise_m: float = _DEFAULT['pose_noise_m']
    pitch_noise_rad: float = _DEFAULT['pitch_noise_rad']
    gyro_noise_rad_s: float = _DEFAULT['gyro_noise_rad_s']
    sensor_delay_s: float = _DEFAULT['sensor_delay_s']
    seed: int = _DEFAULT['seed']
    disturbance_ax: float = _DEFAULT['disturbance_ax']
    disturbance_az: float = _DEFAULT['disturbance_az']
    gust_ax: float = _DEFAULT['gust_ax']
    gust_start: float = _DEFAULT['gust_start']
    gust_duration: float = _DEFAULT['gust_duration']
    command_timeout: float = _DEFAULT['command_timeout']

    @classmethod
    def from_params(cls, params):
        """Build from a (possibly partial) sim parameter dict, validated."""
        return build(cls, SIM_PARAMS, params)

    def disturbance(self, t):
        """Disturbance acceleration (ax, az) [m/s^2] in world at time t: constant + gust."""
        ax = self.disturbance_ax
        t0 = self.gust_start
        if self.gust_duration > 0.0 and t0 <= t <= t0 + self.gust_duration:
            phase = (t - self.gust_start) / self.gust_duration
            ax += self.gust_ax * 0.5 * (1.0 - math.cos(2.0 * math.pi * phase))
        return ax, self.disturbance_az


class Plant:
    """
    Model (2) with held commands, integrated by RK4 in fixed steps.

    Commands are (u1, u2) of (2).  A command older than ``command_timeout`` counts as
    lost: like a vehicle whose autopilot stops the motors when its input is gone,
    thrust and moment drop to zero and the vehicle falls (onto the ground when
    ``ground_contact`` is on).  Before the first command the motors are off too.
    """

    def __init__(self, config=None):
        self.config = config or SimConfig()
        cfg = self.config
        self.state = frames.ros_state_to_paper(cfg.x0, cfg.vx0, cfg.z0, cfg.vz0,
                                               cfg.pitch0, cfg.pitch_rate0)
        self.t = 0.0
        self._command = (0.0, 0.0)
        self._command_time = None

    def command(self, t, u1, u2):
        """Take a command at time t; non-numbers, non-finite or huge ones: ValueError."""
        if isinstance(u1, bool) or isinstance(u2, bool):
            raise ValueError(f'command refused, not numbers: u1={u1!r} u2={u2!r}')
        if not (math.isfinite(u1) and math.isfinite(u2)):
            raise ValueError(f'non-finite command refused: u1={u1!r} u2={u2!r}')
        if not (abs(u1) <= COMMAND_LIMIT and abs(u2) <= COMMAND_LIMIT):
            raise ValueError(f'command beyond +-{COMMAND_LIMIT:g} refused: u1={u1!r} u2={u2!r}')
        self._command = (u1, u2)
        self._command_time = t

    def motors_on(self, t):
        """Whether a command fresh enough to fly on is held at time t."""
        return (self._command_time is not None
                and t - self._command_time <= self.config.command_timeout)

    def advance(self, h):
        """Advance the plant by one step h [s]."""
        cfg = self.config
        t = self.t
        u1, u2 = self._command if self.motors_on(t) else (0.0, 0.0)
        ax, az = cfg.disturbance(t + 0.5 * h)
        state = rk4_step(self.state, u1, u2, cfg.epsilon, h,
                         -ax / frames.GRAVITY, az / frames.GRAVITY)
        if cfg.ground_contact:
            state = ground_contact(state)
        self.state = state
        self.t = t + h

    def ros_state(self):
        """Return the true state in ROS units: (x, vx, z, vz, pitch, pitch_rate)."""
        return frames.paper_state_to_ros(*self.state)


class Sensors:
    """
    Pose and gyro measurements with seeded Gaussian noise and a fixed delay.

    ``measure_*`` take a sample of the true state at time t and queue it; ``ready``
    returns the samples whose delay has passed by time ``now``, oldest first.
    """

    def __init__(self, config=None):
        self.config = config or SimConfig()
        self._rng = random.Random(self.config.seed)
        self._pose = deque()
        self._imu = deque()

    def _noise(self, std):
        return self._rng.gauss(0.0, std) if std > 0.0 else 0.0

    def measure_pose(self, t, ros_state):
        """Queue a pose sample (t, x, z, pitch) of the true state."""
        cfg = self.config
        x, _, z, _, pitch, _ = ros_state
        self._pose.append((t, x + self._noise(cfg.pose_noise_m),
                           z + self._noise(cfg.pose_noise_m),
                           pitch + self._noise(cfg.pitch_noise_rad)))

    def measure_imu(self, t, ros_state):
        """Queue an imu sample (t, pitch_rate, pitch) of the true state."""
        cfg = self.config
        pitch, rate = ros_state[4], ros_state[5]
        self._imu.append((t, rate + self._noise(cfg.gyro_noise_rad_s),
                          pitch + self._noise(cfg.pitch_noise_rad)))

    @staticmethod
    def _ready(queue, now, delay):
        out = []
        while queue and queue[0][0] + delay <= now + 1e-12:
            out.append(queue.popleft())
        return out

    def ready_pose(self, now):
        """Pose samples whose delay has passed by ``now``."""
        return self._ready(self._pose, now, self.config.sensor_delay_s)

    def ready_imu(self, now):
        """Imu samples whose delay has passed by ``now``."""
        return self._ready(self._imu, now, self.config.sensor_delay_s)
