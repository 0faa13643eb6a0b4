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

"""Model (1)-(2), the hand-written RK4 and the plant's timeout, noise, delay and gust."""

import math

from pvtol_sim.model import (ground_contact, paper_rhs, physical_rhs, PhysicalParams,
                             rk4_generic, rk4_step)
from pvtol_sim.plant import Plant, Sensors, SimConfig
import pytest


def test_model_2_by_hand():
    # theta = 30 deg, u1 = 2, u2 = 0.5, eps = 0.1:
    # x'' = -0.5 * 2 + 0.1 * cos(30) * 0.5 = -1 + 0.0433013 = -0.9566987
    # y'' = cos(30) * 2 + 0.1 * 0.5 * 0.5 - 1 = 1.7320508 + 0.025 - 1 = 0.7570508
    d = paper_rhs((0.0, 0.1, 0.0, 0.2, math.radians(30.0), 0.3), 2.0, 0.5, 0.1)
    assert d == pytest.approx((0.1, -0.9566987, 0.2, 0.7570508, 0.3, 0.5), abs=1e-7)


def test_hand_written_rk4_equals_the_generic_one():
    state = (0.01, -0.02, 0.003, 0.004, -0.2, 0.3)
    for h in (0.001, 0.01, 0.05):
        fast = rk4_step(state, 1.1, -0.2, 0.05, h, 0.01, -0.02)
        slow = rk4_generic(paper_rhs, state, h, 1.1, -0.2, 0.05, 0.01, -0.02)
        assert fast == pytest.approx(slow, abs=1e-15)


def test_rk4_is_fourth_order():
    state = (0.0, 0.0, 0.0, 0.0, 0.3, -0.5)

    def run(n):
        s = state
        for _ in range(n):
            s = rk4_step(s, 1.2, 0.4, 0.1, 1.0 / n)
        return s[0]
    ref = run(4096)
    e1, e2 = abs(run(16) - ref), abs(run(32) - ref)
    assert 12.0 < e1 / e2 < 20.0   # 2^4 = 16


def test_physical_model_1_normalizes_to_model_2():
    params = PhysicalParams(mass=1.3, inertia=0.02, eps0=0.4)
    assert params.epsilon == pytest.approx(0.4 * 0.02 / (1.3 * 9.80665))
    state_bar = (0.5, -0.3, 1.0, 0.2, 0.15, -0.1)
    u1_bar, u2_bar = 15.0, 0.004
    u1, u2 = params.normalize_inputs(u1_bar, u2_bar)
    d_bar = physical_rhs(state_bar, u1_bar, u2_bar, params)
    d = paper_rhs(params.normalize_state(state_bar), u1, u2, params.epsilon)
    assert params.normalize_state(d_bar) == pytest.approx(d, rel=1e-12, abs=1e-15)
    # hover: thrust = m g at theta = 0 holds the aircraft still
    assert physical_rhs((0, 0, 0, 0, 0, 0), 1.3 * 9.80665, 0.0, params)[3] == pytest.approx(0.0)


def test_ground_contact_stops_a_fall_but_not_a_climb():
    assert ground_contact((1.0, 0.5, -0.01, -0.3, 0.1, 0.2)) == (1.0, 0.0, 0.0, 0.0, 0.1, 0.2)
    climbing = (1.0, 0.5, -0.01, 0.3, 0.1, 0.2)
    assert ground_contact(climbing) == climbing


def test_lost_commands_stop_the_motors_and_the_vehicle_falls_to_the_ground():
    plant = Plant(SimConfig(z0=1.0, pitch0=0.0, command_timeout=0.5, physics_rate_hz=100.0))
    plant.command(0.0, 1.0, 0.0)          # hover thrust
    for _ in range(50):                   # 0.5 s: still within the timeout
        plant.advance(0.01)
    assert plant.ros_state()[2] == pytest.approx(1.0, abs=1e-9)
    for _ in range(100):                  # motors off after 0.5 s: free fall, then ground
        plant.advance(0.01)
    x, vx, z, vz, _, _ = plant.ros_state()
    assert z == 0.0 and vz == 0.0
    with pytest.raises(ValueError, match='non-finite'):
        plant.command(1.0, math.nan, 0.0)


def test_sensor_noise_is_seeded_and_delay_holds_samples_back():
    cfg = SimConfig(pose_noise_m=0.01, seed=7, sensor_delay_s=0.1)
    a, b = Sensors(cfg), Sensors(cfg)
    truth = (1.0, 0.0, 2.0, 0.0, 0.1, 0.0)
    a.measure_pose(0.0, truth)
    b.measure_pose(0.0, truth)
    assert a.ready_pose(0.05) == []
    sample = a.ready_pose(0.1)
    assert sample == b.ready_pose(0.1)
    assert sample[0][1] != 1.0 and abs(sample[0][1] - 1.0) < 0.05


def test_gust_is_a_one_minus_cosine():
    cfg = SimConfig(gust_ax=2.0, gust_start=1.0, gust_duration=2.0, disturbance_az=0.5)
    assert cfg.disturbance(0.5) == (0.0, 0.5)
    assert cfg.disturbance(2.0)[0] == pytest.approx(2.0)      # peak at the middle
    assert cfg.disturbance(1.5)[0] == pytest.approx(1.0)      # half way up
    assert cfg.disturbance(3.5)[0] == 0.0
