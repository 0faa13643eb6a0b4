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

"""The paper<->ROS mapping of pvtol_control.core.frames held against model (2)."""

import math
import random

from pvtol_control.core import frames
from pvtol_sim.model import paper_rhs
import pytest


def test_mapping_turns_rep103_dynamics_into_model_2():
    rng = random.Random(3)
    for _ in range(200):
        x, vx, z, vz = (rng.uniform(-5, 5) for _ in range(4))
        pitch, rate = rng.uniform(-1.2, 1.2), rng.uniform(-2, 2)
        accel_z, pitch_accel, eps = rng.uniform(0, 20), rng.uniform(-3, 3), rng.uniform(-.5, .5)
        ax, az = frames.ros_accelerations(pitch, accel_z, pitch_accel, eps)
        state_p = frames.ros_state_to_paper(x, vx, z, vz, pitch, rate)
        u1 = frames.u1_from_thrust_accel(accel_z)
        d = paper_rhs(state_p, u1, pitch_accel, eps)
        # x_p'' = -x''/g and y_p'' = z''/g; theta_p'' = pitch''.
        assert d[1] == pytest.approx(-ax / frames.GRAVITY, abs=1e-12)
        assert d[3] == pytest.approx(az / frames.GRAVITY, abs=1e-12)
        assert d[5] == pitch_accel
        assert frames.paper_state_to_ros(*state_p) == pytest.approx((x, vx, z, vz, pitch, rate))


def test_nose_down_pitch_accelerates_toward_plus_x():
    ax, az = frames.ros_accelerations(math.radians(10.0), frames.GRAVITY, 0.0, 0.0)
    assert ax > 0.0 and az < 0.0
    assert frames.thrust_accel_from_u1(1.0) == frames.GRAVITY
