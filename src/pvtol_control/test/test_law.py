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

"""The law's equations against values worked out by hand: (17), (4)-(5), (65)."""

import math

from pvtol_control.core.law import altitude_law, nested_saturations, sat
import pytest

PAPER = {'a': 0.25, 'b': 0.12, 'c': 0.6, 'd': 0.03}


def test_saturation_17():
    assert sat(0.5, 0.2) == 0.2
    assert sat(0.5, 0.7) == 0.5
    assert sat(0.5, -0.7) == -0.5
    assert sat(0.5, -0.5) == -0.5


def test_altitude_law_by_hand():
    # r = -0.4 * 0.01 - 0.04 * (0.002 - 0.015) = -0.004 + 0.00052 = -0.00348
    # u1 = (1 - 0.00348) / cos(0.1) = 0.99652 / 0.995004165 = 1.0015234...
    u1, r, guarded = altitude_law(0.002, 0.01, 0.1, 0.015, 0.4, 0.04, 0.5, 0.1, 2.0)
    assert r == pytest.approx(-0.00348, abs=1e-15)
    assert u1 == pytest.approx(0.99652 / math.cos(0.1), rel=1e-14)
    assert u1 == pytest.approx(1.0015234, abs=1e-7)
    assert not guarded


def test_altitude_law_guards_cos_and_clamps():
    # |theta| beyond the guard: cos is held at cos_min = 0.5, so u1 = 1 / 0.5 = 2.0 exactly.
    u1, _, guarded = altitude_law(0.0, 0.0, 1.5, 0.0, 0.4, 0.04, 0.5, 0.1, 3.0)
    assert u1 == pytest.approx(2.0)
    assert guarded
    # far above the target: r + 1 < 0 would ask for negative thrust; clamped to u1_min.
    u1, r, guarded = altitude_law(100.0, 0.0, 0.0, 0.0, 0.4, 0.04, 0.5, 0.1, 2.0)
    assert r == pytest.approx(-4.0)
    assert (u1, guarded) == (0.1, True)
    u1, _, guarded = altitude_law(-100.0, 0.0, 0.0, 0.0, 0.4, 0.04, 0.5, 0.1, 2.0)
    assert (u1, guarded) == (2.0, True)


def test_nested_saturations_linear_region_by_hand():
    # Small state: no level saturates and (65) is the linear law
    # u2 = -(4 theta' + 6 theta - 4 x' - x)   (sum of the nested arguments).
    x, vx, th, w = 0.001, -0.0005, 0.002, 0.001
    u2, active = nested_saturations(x, vx, th, w, 10.0, 10.0, 10.0, 10.0)
    assert u2 == pytest.approx(-(4 * w + 6 * th - 4 * vx - x), abs=1e-15)
    assert active == (False, False, False, False)


def test_nested_saturations_paper_gains_by_hand():
    # theta = -6 deg at rest at the origin, the paper's initial condition.
    th = math.radians(-6.0)
    s5 = 3 * th                  # -0.31416 -> sigma_d = -0.03
    s3 = 2 * th + (-0.03)        # -0.23944 -> inside c = 0.6
    s1 = th + s3                 # -0.34416 -> sigma_b = -0.12
    s0 = 0.0 + (-0.12)           # -0.12    -> inside a = 0.25
    u2, active = nested_saturations(0.0, 0.0, th, 0.0, **PAPER)
    assert s5 < -0.03 and s1 < -0.12
    assert s3 == pytest.approx(-0.2394395, abs=1e-6)
    assert u2 == pytest.approx(-s0) == pytest.approx(0.12)
    assert active == (False, True, False, True)


def test_nested_saturations_outer_bound_is_a():
    u2, active = nested_saturations(0.0, 0.0, 0.0, 5.0, **PAPER)
    assert u2 == -0.25
    assert active[0]
