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

"""The one RK4 of model (2): a float state and a one-row array state, step for step."""

import math

import numpy as np
from pvtol_control.core.rk4 import rk4_step

#: (state, u1, u2, eps, h, dx, dy): hover, a tilted climb with a disturbance, a spin.
CASES = [((0.0, 0.0, 0.1, 0.0, 0.0, 0.0), 1.0, 0.0, 0.0, 0.01, 0.0, 0.0),
         ((0.01, -0.02, 0.003, 0.004, -0.2, 0.3), 1.1, -0.2, 0.05, 0.01, 0.01, -0.02),
         ((-1.5, 0.7, 2.0, -0.4, 2.9, -3.0), 0.3, 4.0, 0.8, 0.05, -0.1, 0.2)]


def one_row(case):
    state, u1, u2, eps, h, dx, dy = case
    return (np.array(state, dtype=float).reshape(6, 1), np.array([u1]), np.array([u2]),
            np.array([eps]), h, dx, dy)


def test_a_float_state_and_a_one_row_array_state_step_identically():
    for case in CASES:
        state, u1, u2, eps, h, dx, dy = case
        s_float, s_array = state, one_row(case)[0]
        _, a1, a2, a_eps, _, _, _ = one_row(case)
        for _ in range(50):
            s_float = rk4_step(s_float, u1, u2, eps, h, dx, dy, np.sin, np.cos)
            s_array = np.array(rk4_step(s_array, a1, a2, a_eps, h, dx, dy, np.sin, np.cos))
            assert s_array.shape == (6, 1)
            assert tuple(float(v) for v in s_float) == tuple(s_array[:, 0])


def test_the_float_path_with_math_agrees_with_the_array_path_with_numpy():
    # math.sin and np.sin are both correctly rounded almost everywhere; allow for an ulp.
    for case in CASES:
        state, u1, u2, eps, h, dx, dy = case
        s_float, s_array = state, one_row(case)[0]
        _, a1, a2, a_eps, _, _, _ = one_row(case)
        for _ in range(50):
            s_float = rk4_step(s_float, u1, u2, eps, h, dx, dy)
            s_array = np.array(rk4_step(s_array, a1, a2, a_eps, h, dx, dy, np.sin, np.cos))
            assert all(type(v) is float for v in s_float)
            for a, b in zip(s_float, s_array[:, 0]):
                assert math.isclose(a, b, rel_tol=1e-14, abs_tol=1e-15)
