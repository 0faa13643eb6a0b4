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
The sim node's behaviour without ROS: physics steps per timer tick, sensor samples.

``SimStepper.tick`` advances the plant by a whole number of physics steps (as many as
one timer period holds at the real-time factor) and returns the sensor samples that
have come due, with their sample times.  Time is the plant's own simulated time.
"""

import dataclasses
from dataclasses import dataclass
import math

from pvtol_control.nodes.paramspec import check_value, ParamError, whole_ratio
from pvtol_sim.params import SIM_PARAMS
from pvtol_sim.plant import Plant, Sensors

#: Parameters that only mean something at start-up (the initial state, the seed).
START_UP_ONLY = ('x0', 'z0', 'vx0', 'vz0', 'pitch0', 'pitch_rate0', 'seed', 'publish_clock')

#: The sim node's timer aims at this wall period [s] when the physics step is shorter.
TARGET_TICK_S = 0.005


@dataclass
class TickOutput:
    """What one tick produced: samples (sim time first) and the true state at its end."""

    t: float
    poses: list
    imus: list
    truth: tuple


class SimStepper:
    """Plant, sensors and the stepping schedule of the sim node."""

    def __init__(self, config, realtime_factor=1.0, publish_clock=False):
        if realtime_factor != 1.0 and not publish_clock:
            raise ParamError(f'realtime_factor {realtime_factor:g} needs publish_clock: true '
                             '(without /clock the other nodes run on wall time)')
        rate = config.physics_rate_hz
        self.h = 1.0 / rate
        self.n_pose = whole_ratio(rate, config.pose_rate_hz, 'pose_rate_hz')
        self.n_imu = whole_ratio(rate, config.imu_rate_hz, 'imu_rate_hz')
        self.steps_per_tick = max(1, round(TARGET_TICK_S * realtime_factor / self.h))
        #: Wall period of the node's timer [s].
        self.tick_period = self.steps_per_tick * self.h / realtime_factor
        self.plant = Plant(config)
        self.sensors = Sensors(config)
        self.step_index = 0

    def reconfigure(self, changes):
        """
        Apply run-time parameter changes (coupling, noise, disturbance, timeout...).

        Returns (ok, reason); nothing changes unless every value is accepted.
        """
        specs = {s.name: s for s in SIM_PARAMS}
        try:
            for name, value in changes.items():
                if name not in specs:
                    raise ParamError(f'unknown parameter {name!r}')
                spec = specs[name]
                if spec.read_only or name in START_UP_ONLY:
                    raise ParamError(f'{name} applies at start-up only: restart the node')
                check_value(spec, value)
        except ParamError as error:
            return False, str(error)
        fields = {k: v for k, v in changes.items()
                  if k in self.plant.config.__dataclass_fields__}
        config = dataclasses.replace(self.plant.config, **fields)
        self.plant.config = config
        self.sensors.config = config
        return True, ''

    @property
    def t(self):
        """Return the simulated time [s]."""
        return self.step_index * self.h

    def command(self, u1, u2):
        """Take a command now (sim time); non-finite or huge commands raise ValueError."""
        if not (math.isfinite(u1) and math.isfinite(u2)):
            raise ValueError(f'non-finite command refused: u1={u1!r} u2={u2!r}')
        self.plant.command(self.t, u1, u2)

    def motors_on(self):
        """Whether the held command is fresh enough to fly on."""
        return self.plant.motors_on(self.t)

    def tick(self):
        """Advance one timer period; return the samples that are due."""
        for _ in range(self.steps_per_tick):
            i = self.step_index
            t = i * self.h
            if i % self.n_pose == 0 or i % self.n_imu == 0:
                truth = self.plant.ros_state()
                if i % self.n_pose == 0:
                    self.sensors.measure_pose(t, truth)
                if i % self.n_imu == 0:
                    self.sensors.measure_imu(t, truth)
            self.plant.advance(self.h)
            self.plant.t = (i + 1) * self.h
            self.step_index = i + 1
        now = self.t
        return TickOutput(now, self.sensors.ready_pose(now), self.sensors.ready_imu(now),
                          self.plant.ros_state())
