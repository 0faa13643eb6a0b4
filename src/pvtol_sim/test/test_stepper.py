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

"""The sim node's stepping schedule and run-time reconfiguration, without ROS."""

import math

from pvtol_control.nodes.paramspec import ParamError
from pvtol_sim.plant import SimConfig
from pvtol_sim.stepper import SimStepper
import pytest


def test_samples_come_at_their_rates_with_sim_time_stamps():
    sim = SimStepper(SimConfig(), realtime_factor=4.0, publish_clock=True)
    assert sim.steps_per_tick == 2 and sim.tick_period == pytest.approx(0.005)
    poses, imus = [], []
    for _ in range(50):                         # 50 ticks x 2 steps x 10 ms = 1 s
        out = sim.tick()
        poses += out.poses
        imus += out.imus
    assert sim.t == pytest.approx(1.0)
    assert [p[0] for p in poses] == pytest.approx([0.02 * k for k in range(50)])
    assert len(imus) == 100


def test_realtime_factor_needs_the_clock():
    with pytest.raises(ParamError, match='publish_clock'):
        SimStepper(SimConfig(), realtime_factor=2.0, publish_clock=False)


def test_no_commands_means_the_vehicle_falls_and_lands():
    sim = SimStepper(SimConfig(z0=2.0, pitch0=0.0, command_timeout=0.5))
    sim.command(1.0, 0.0)
    while sim.t < 0.5 - 1e-9:
        sim.tick()
    assert sim.plant.ros_state()[2] == pytest.approx(2.0, abs=1e-9) and sim.motors_on()
    while sim.t < 2.0:
        sim.tick()
    assert not sim.motors_on() and sim.plant.ros_state()[2] == 0.0
    with pytest.raises(ValueError):
        sim.command(math.nan, 0.0)


def test_reconfigure_at_run_time():
    sim = SimStepper(SimConfig())
    assert sim.reconfigure({'epsilon': 0.2, 'pose_noise_m': 0.01}) == (True, '')
    assert sim.plant.config.epsilon == 0.2 and sim.sensors.config.pose_noise_m == 0.01
    ok, reason = sim.reconfigure({'epsilon': 0.3, 'pitch0': 0.1})
    assert not ok and 'start-up only' in reason and sim.plant.config.epsilon == 0.2
    ok, reason = sim.reconfigure({'epsilon': math.nan})
    assert not ok and 'not finite' in reason


@pytest.mark.parametrize('u1, u2', [(1e308, 0.0), (1.0, -1e300), (1.0e4, 0.0)])
def test_a_huge_finite_command_is_refused_and_the_samples_stay_finite(u1, u2):
    sim = SimStepper(SimConfig(command_timeout=10.0))
    sim.command(1.0, 0.0)
    with pytest.raises(ValueError, match='beyond'):
        sim.command(u1, u2)
    for _ in range(500):
        out = sim.tick()
        assert all(math.isfinite(v) for sample in out.poses + out.imus for v in sample)
    assert all(math.isfinite(v) for v in sim.plant.state)
    sim.command(1.0e3, -1.0e3)              # at the limit: taken


def test_a_boolean_command_is_refused_not_flown_as_0_or_1():
    sim = SimStepper(SimConfig(command_timeout=10.0))
    sim.command(1.0, 0.0)
    for u1, u2 in ((True, 0.0), (1.0, False)):
        with pytest.raises(ValueError, match='not numbers'):
            sim.command(u1, u2)
    assert sim.plant._command == (1.0, 0.0)
