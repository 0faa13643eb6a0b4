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
The paper's control law: saturation (17), altitude law (4)-(5), nested saturations (65).

Everything here works in the paper's normalized variables (see ``frames``); nothing
reads a clock or touches ROS.  The functions are written for speed with plain floats:
they run once per controller tick and inside the closed-loop benchmarks.
"""

import math


def sat(eta, s):
    """Saturation sigma_eta(s) of (17): s clipped to [-eta, eta], eta > 0."""
    if s > eta:
        return eta
    if s < -eta:
        return -eta
    return s


def altitude_law(y, vy, theta, y_d, a1, a2, cos_min, u1_min, u1_max):
    """
    Thrust u1 of the linearizing altitude law (4)-(5).

    r = -a1 y' - a2 (y - y_d)  (5) and u1 = (r + 1) / cos(theta)  (4).

    Guards that the paper leaves out: cos(theta) is not allowed below ``cos_min`` (the
    law's division blows up as |theta| -> pi/2), and u1 is clamped to
    [u1_min, u1_max] so the command stays finite and positive.

    Returns (u1, r, guarded), ``guarded`` true when either guard changed u1.
    """
    r = -a1 * vy - a2 * (y - y_d)
    c = math.cos(theta)
    guarded = False
    if c < cos_min:
        c = cos_min
        guarded = True
    u1 = (r + 1.0) / c
    if u1 > u1_max:
        return u1_max, r, True
    if u1 < u1_min:
        return u1_min, r, True
    return u1, r, guarded


def nested_saturations(x, vx, theta, theta_rate, a, b, c, d):
    """
    Pitch input u2 of the nested saturations (65).

    u2 = -sigma_a(theta' + sigma_b(theta + theta' + sigma_c(2 theta + theta' - x'
         + sigma_d(3 theta + theta' - 3 x' - x))))

    ``x`` is the lateral error in the paper's variables (x - x_d); the terms are
    z5 of (49), z3 of (34), z1 of (23) and the argument of (16).  Returns
    (u2, active) where ``active`` is a 4-tuple of booleans telling which of the
    saturations sigma_a, sigma_b, sigma_c, sigma_d clipped its argument.
    """
    s5 = 3.0 * theta + theta_rate - 3.0 * vx - x
    d5 = sat(d, s5)
    s3 = 2.0 * theta + theta_rate - vx + d5
    c3 = sat(c, s3)
    s1 = theta + theta_rate + c3
    b1 = sat(b, s1)
    s0 = theta_rate + b1
    u2 = -sat(a, s0)
    return u2, (abs(s0) > a, abs(s1) > b, abs(s3) > c, abs(s5) > d)
