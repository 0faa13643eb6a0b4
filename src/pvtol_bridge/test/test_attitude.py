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

"""The attitude-loop inversion: the vehicle's pitch acceleration follows u2."""

import math

from pvtol_bridge.attitude import (ANGLE, AxisModel, DIRECT, hold_stick, input_expo,
                                   inverse_expo, PitchAdapter, probe_stick, RATE)
import pytest

DT = 0.05


class AngleLoop:
    """An autopilot in STABILIZE: theta follows 1 / ((tau1 s + 1)(tau2 s + 1)) of the stick."""

    def __init__(self, tau1=0.12, tau2=0.06, angle_max=math.radians(30.0)):
        self.tau1, self.tau2, self.angle_max = tau1, tau2, angle_max
        self.x1 = self.theta = self.rate = 0.0   # autopilot sign (nose up +)

    def run(self, stick, dt, h=0.001):
        sp = stick * self.angle_max
        for _ in range(int(round(dt / h))):
            self.x1 += (sp - self.x1) * h / self.tau1
            new = self.theta + (self.x1 - self.theta) * h / self.tau2
            self.rate = (new - self.theta) / h
            self.theta = new


class AcroLoop:
    """An autopilot in ACRO with the trainer: target' = rate - k target; lag tau."""

    def __init__(self, rate_max=math.radians(360.0), expo=0.3, k=1.0, tau=0.05):
        self.rate_max, self.expo, self.k, self.tau = rate_max, expo, k, tau
        self.target = self.theta = 0.0

    def run(self, stick, dt, h=0.001):
        w = self.rate_max * input_expo(stick, self.expo)
        for _ in range(int(round(dt / h))):
            self.target += (w - self.k * self.target) * h
            self.theta += (self.target - self.theta) * h / self.tau


def fly(adapter, loop, u2s):
    """Return the ROS pitch (= -autopilot pitch) after each tick of held u2."""
    out = []
    for u2 in u2s:
        stick = adapter.step(DT, u2, -loop.theta)
        loop.run(stick, DT)
        out.append(-loop.theta)
    return out


def test_the_reference_integrates_u2_exactly():
    a = PitchAdapter(AxisModel(ANGLE, sync_time=0.0, max_lead=1.0))
    a.reset(0.0, 0.0)
    for _ in range(20):
        a.step(DT, 0.1, a.theta)             # the vehicle follows perfectly
    assert a.theta == pytest.approx(0.5 * 0.1 * 1.0 ** 2, rel=1e-12)
    assert a.rate == pytest.approx(0.1, rel=1e-12)


@pytest.mark.parametrize('lead', [True, False])
def test_in_stabilize_the_pitch_follows_the_double_integrator_of_u2(lead):
    loop = AngleLoop()
    # the calibrated inversion: lead1 = tau1 + tau2, lead2 = tau1 tau2
    model = AxisModel(ANGLE, lead1=0.18 if lead else 0.0, lead2=0.0072 if lead else 0.0)
    a = PitchAdapter(model)
    a.reset(0.0)
    u2 = [0.2] * 10 + [-0.2] * 10 + [0.0] * 20     # a bang-bang pitch manoeuvre
    theta = fly(a, loop, u2)
    ideal, rate, ideal_theta = [], 0.0, 0.0
    for u in u2:
        ideal_theta += rate * DT + 0.5 * u * DT * DT
        rate += u * DT
        ideal.append(ideal_theta)
    error = max(abs(x - y) for x, y in zip(theta, ideal)) / max(abs(y) for y in ideal)
    if lead:
        assert error < 0.03            # follows the double integrator of u2
    else:
        assert error > 0.15            # lags behind without the inversion


def test_in_acro_with_the_trainer_the_pitch_follows_too():
    loop = AcroLoop()
    model = AxisModel(RATE, lead1=0.05, k_level=1.0)
    a = PitchAdapter(model)
    a.reset(0.0)
    u2 = [0.2] * 10 + [-0.2] * 10 + [0.0] * 40
    theta = fly(a, loop, u2)
    # after the manoeuvre the double integrator holds 0.05 rad: the trainer is compensated
    assert theta[-1] == pytest.approx(0.05, abs=0.002)
    untrained = PitchAdapter(AxisModel(RATE, lead1=0.05, k_level=0.0))
    untrained.reset(0.0)
    drifting = fly(untrained, AcroLoop(), u2)
    assert abs(drifting[-1]) < 0.05                      # the trainer levels it instead


def test_a_vehicle_that_does_not_follow_cannot_wind_the_reference_up():
    a = PitchAdapter(AxisModel(ANGLE, max_lead=math.radians(3.0)))
    a.reset(0.0)
    for _ in range(200):                    # 10 s of u2 against a vehicle held level
        stick = a.step(DT, 0.25, 0.0)
    assert math.radians(2.5) < a.theta <= math.radians(3.0)
    assert abs(stick) < math.radians(3.5) / math.radians(30.0)


def test_on_the_ground_the_stick_is_centred_and_the_reference_follows():
    a = PitchAdapter(AxisModel(ANGLE))
    a.reset(0.1, 0.2)
    assert a.hold(0.01, 0.0) == 0.0
    assert (a.theta, a.rate) == (0.01, 0.0)


def test_the_reference_stops_at_its_limit():
    a = PitchAdapter(AxisModel(ANGLE, limit=math.radians(10.0), max_lead=1.0, sync_time=0.0))
    a.reset(0.0)
    for _ in range(400):
        a.step(DT, 0.5, a.theta)
    assert a.theta == pytest.approx(math.radians(10.0)) and a.rate == 0.0 and a.limited


def test_signs_and_trim():
    # ROS nose down (+) is the autopilot's nose down (-): a negative stick
    a = PitchAdapter(AxisModel(ANGLE, lead1=0.0, lead2=0.0, trim=math.radians(0.5)))
    a.reset(math.radians(3.0))
    stick = a.step(DT, 0.0, math.radians(3.0))
    assert stick == pytest.approx((math.radians(0.5) - math.radians(3.0)) / math.radians(30.0))
    roll = AxisModel(ANGLE, trim=math.radians(0.2))
    assert hold_stick(roll, math.radians(1.0), 0.0) == pytest.approx(1.2 / 30.0)


def test_direct_is_the_papers_mapping():
    a = PitchAdapter(AxisModel(DIRECT, accel_max=2.0))
    assert a.step(DT, 0.5, 0.0) == pytest.approx(-0.25)
    assert hold_stick(AxisModel(DIRECT), 0.1, 0.0) == 0.0


def test_expo_inverse_and_probe_sticks():
    for expo in (-0.5, 0.0, 0.3, 0.9):
        for y in (-1.0, -0.3, 0.0, 0.05, 0.7, 1.0):
            assert input_expo(inverse_expo(y, expo), expo) == pytest.approx(y, abs=1e-12)
    rate = AxisModel(RATE, rate_max=math.radians(360.0), expo=0.3)
    assert input_expo(probe_stick(rate, math.radians(20.0)), 0.3) * 360.0 == pytest.approx(20.0)
    assert probe_stick(AxisModel(ANGLE), math.radians(3.0)) == pytest.approx(0.1)
    with pytest.raises(ValueError):
        probe_stick(AxisModel(DIRECT), 0.1)


def test_non_finite_input_never_reaches_a_stick():
    a = PitchAdapter(AxisModel(ANGLE))
    for bad in (math.nan, math.inf):
        with pytest.raises(ValueError):
            a.step(DT, bad, 0.0)
        with pytest.raises(ValueError):
            a.step(DT, 0.0, bad)
    a.reset(math.nan, math.inf)
    assert (a.theta, a.rate) == (0.0, 0.0)


def test_bad_models_are_refused_with_the_reason():
    with pytest.raises(ValueError, match='ANGLE_MAX'):
        AxisModel(ANGLE, limit=math.radians(40.0))
    with pytest.raises(ValueError, match='expo'):
        AxisModel(RATE, expo=0.99)
    with pytest.raises(ValueError, match='lead1'):
        AxisModel(ANGLE, lead1=-0.1)
    with pytest.raises(ValueError, match='mapping'):
        AxisModel('moment')
