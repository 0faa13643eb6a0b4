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

"""The observer (66) and its exact zero-order-hold discretization."""

import math

from pvtol_control.core.observer import axis_transition, expm, Observer
import pytest


def test_expm_of_a_rotation():
    e = expm([[0.0, -2.0], [2.0, 0.0]])
    assert e[0][0] == pytest.approx(math.cos(2.0), abs=1e-13)
    assert e[1][0] == pytest.approx(math.sin(2.0), abs=1e-13)


def test_transition_matches_a_fine_integration():
    # Inputs ramping linearly over dt = 0.05: x1 from 0.3 to 0.35, w from 0.7 to 0.6;
    # integrate (66) with tiny Euler steps and compare with the exact transition.
    k1, k2, dt = 4.0, 2.0, 0.05
    phi, g0, g1 = axis_transition(k1, k2, dt)
    xh, vh = 0.1, -0.2
    xa, xb, wa, wb = 0.3, 0.35, 0.7, 0.6
    exact = (phi[0] * xh + phi[1] * vh + g0[0] * xa + g0[1] * wa
             + g1[0] * (xb - xa) + g1[1] * (wb - wa),
             phi[2] * xh + phi[3] * vh + g0[2] * xa + g0[3] * wa
             + g1[2] * (xb - xa) + g1[3] * (wb - wa))

    def rhs(s, xh, vh):
        x1, w = xa + (xb - xa) * s, wa + (wb - wa) * s
        return vh + k1 * (x1 - xh), w + k2 * (x1 - xh)
    n = 1000      # RK4 reference: its error is far below the tolerance
    h = dt / n
    for i in range(n):
        s0 = i / n
        a = rhs(s0, xh, vh)
        b = rhs(s0 + 0.5 / n, xh + 0.5 * h * a[0], vh + 0.5 * h * a[1])
        c = rhs(s0 + 0.5 / n, xh + 0.5 * h * b[0], vh + 0.5 * h * b[1])
        d = rhs(s0 + 1.0 / n, xh + h * c[0], vh + h * c[1])
        xh += h / 6 * (a[0] + 2 * b[0] + 2 * c[0] + d[0])
        vh += h / 6 * (a[1] + 2 * b[1] + 2 * c[1] + d[1])
    assert exact[0] == pytest.approx(xh, abs=1e-13)
    assert exact[1] == pytest.approx(vh, abs=1e-13)


def test_transition_eigenvalues_are_exp_of_the_continuous_ones():
    # s^2 + k1 s + k2 = 0 with k1 = 4, k2 = 2: s = -2 +- sqrt(2).
    (p11, p12, p21, p22), _, _ = axis_transition(4.0, 2.0, 0.05)
    tr, det = p11 + p22, p11 * p22 - p12 * p21
    root = math.sqrt(tr * tr - 4 * det)
    lam = sorted([(tr - root) / 2, (tr + root) / 2])
    expected = sorted(math.exp((-2.0 + s * math.sqrt(2.0)) * 0.05) for s in (-1, 1))
    assert lam == pytest.approx(expected, abs=1e-12)


def test_observer_tracks_a_constant_velocity_without_bias():
    # Truth: x = 0.2 + 0.05 t, y = -0.1 t, no acceleration (u1 cos(theta) = 1, theta = 0).
    # The measurements are linear in time, which the first-order hold takes exactly:
    # after the initial error (0 vs the true velocity) has decayed the estimate is exact.
    obs = Observer(4.0, 2.0, 4.0, 2.0)
    obs.reset(0.2, 0.0)
    dt = 0.05
    for k in range(1200):
        t0, t1 = k * dt, (k + 1) * dt
        obs.propagate(dt, 0.2 + 0.05 * t0, -0.1 * t0, 0.0, 0.2 + 0.05 * t1, -0.1 * t1, 0.0, 1.0)
    x, vx, y, vy = obs.state
    assert vx == pytest.approx(0.05, abs=1e-9)
    assert vy == pytest.approx(-0.1, abs=1e-9)
    assert x == pytest.approx(0.2 + 0.05 * 60.0, abs=1e-9)


def test_observer_follows_the_modelled_acceleration():
    # Constant tilt theta with u1 = 1 / cos(theta): x'' = -tan(theta), y'' = 0 in (2).
    theta = 0.1
    u1 = 1.0 / math.cos(theta)
    obs = Observer(4.0, 2.0, 4.0, 2.0)
    obs.reset(0.0, 0.0)
    dt = 0.05
    acc = -math.tan(theta)
    for k in range(300):
        t0, t1 = k * dt, (k + 1) * dt
        obs.propagate(dt, 0.5 * acc * t0 ** 2, 0.0, theta, 0.5 * acc * t1 ** 2, 0.0, theta, u1)
    # The position is quadratic, not linear, between ticks: a small residual remains.
    assert obs.state[1] == pytest.approx(acc * 15.0, abs=1e-4)
    assert obs.state[3] == pytest.approx(0.0, abs=1e-12)


def test_observer_refuses_bad_gains():
    with pytest.raises(ValueError, match='k12'):
        Observer(4.0, 0.0, 4.0, 2.0)
    with pytest.raises(ValueError, match='k21'):
        Observer(4.0, 2.0, math.nan, 2.0)


def test_the_closed_form_transition_is_the_exponential_to_1e_12():
    import random

    from pvtol_control.core.observer import axis_transition, transition
    rng = random.Random(7)
    cases = [(4.0, 2.0), (2.0, 1.0), (1.0, 3.0)]          # real, repeated, complex roots
    cases += [(rng.uniform(0.2, 10.0), rng.uniform(0.2, 20.0)) for _ in range(30)]
    for k1, k2 in cases:
        for _ in range(20):
            dt = rng.uniform(0.002, 0.3)
            for a, b in zip(axis_transition(k1, k2, dt), transition(k1, k2, dt)):
                for x, y in zip(a, b):
                    assert abs(x - y) <= 1e-12 * max(1.0, abs(x)), (k1, k2, dt)
