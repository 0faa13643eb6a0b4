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

"""The RC mapping: PWM numbers, dead band, reversal, clamping, curves, round trips."""

import math

from hypothesis import given, settings, strategies as st
from pvtol_bridge import rc_mapping as rc
import pytest

AP = rc.RcMapping()


def test_hover_is_mid_stick_and_known_pwm():
    sticks = rc.encode(AP, 1.0, 0.0)
    assert sticks.throttle == pytest.approx(0.5, abs=1e-9)
    # min 1100 + dz 30 = 1130; 1130 + 0.5 * 770 = 1515
    assert rc.to_pwm(AP, sticks) == (1515, 1500)


def test_ardupilot_expo_matches_the_autopilot_formula():
    # MOT_THST_HOVER 0.35: expo = 0.15 / 0.375 = 0.4; stick 0.8 -> 0.8*0.6 + 0.4*0.512
    assert rc.curve(AP, 0.8) == pytest.approx(0.6848, abs=1e-12)
    assert rc.inverse_curve(AP, 0.6848) == pytest.approx(0.8, abs=1e-9)


def test_px4_curve_is_piecewise_linear_through_hover():
    m = rc.RcMapping(throttle_curve='px4', hover_throttle=0.4)
    assert rc.curve(m, 0.25) == pytest.approx(0.2)
    assert rc.curve(m, 0.75) == pytest.approx(0.7)
    assert rc.inverse_curve(m, 0.7) == pytest.approx(0.75)


def test_pitch_sign_nose_down_command_is_pwm_below_trim():
    # u2 > 0 is nose down in ROS; ArduPilot reads PWM below trim as nose down
    _, pitch = rc.to_pwm(AP, rc.encode(AP, 1.0, 0.5))
    # 1500 - 20 - 0.5 * 380 = 1290
    assert pitch == 1290


def test_dead_band_compensation_places_small_commands_outside_the_zone():
    _, pitch = rc.to_pwm(AP, rc.encode(AP, 1.0, -0.01))
    assert pitch == 1524    # 1520 + 0.01 * 380 = 1523.8
    assert rc.pitch_stick(AP.pitch, 1510) == 0.0
    assert rc.pitch_stick(AP.pitch, 1524) == pytest.approx(3.8 / 380, abs=1e-3)


def test_clamping_to_the_limits():
    sticks = rc.encode(AP, 50.0, -50.0)
    assert rc.to_pwm(AP, sticks) == (1900, 1900)
    assert rc.to_pwm(AP, rc.encode(AP, -5.0, 50.0)) == (1100, 1100)
    assert rc.quantize(AP.throttle, 2500.0, 0.9)[0] == 1900


def test_reversal_mirrors_both_channels():
    m = rc.RcMapping(throttle=rc.Channel(3, 1100, 1100, 1900, 30, True),
                     pitch=rc.Channel(2, 1100, 1500, 1900, 20, True))
    assert rc.to_pwm(m, rc.Sticks(0.0, 0.0)) == (1900, 1500)
    assert m.min_throttle_pwm == 1900
    assert rc.to_pwm(m, rc.encode(m, 1.0, 0.5)) == (1485, 1710)


def test_rate_mapping_adds_tau_u2_to_the_measured_rate():
    m = rc.RcMapping(pitch_mapping='rate', pitch_rate_max=1.0, pitch_rate_tau=0.1)
    s = rc.encode(m, 1.0, 2.0, pitch_rate=0.1)
    assert s.pitch == pytest.approx(-0.3)
    assert rc.decode(m, s, 0.1)[1] == pytest.approx(2.0)


def test_non_finite_commands_never_reach_the_sticks():
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(ValueError):
            rc.encode(AP, bad, 0.0)
        with pytest.raises(ValueError):
            rc.encode(AP, 1.0, bad)


def test_inconsistent_limits_are_refused_with_a_reason():
    with pytest.raises(ValueError, match='trim'):
        rc.RcMapping(pitch=rc.Channel(2, 1100, 2000, 1900, 20))
    with pytest.raises(ValueError, match='share'):
        rc.RcMapping(pitch=rc.Channel(3, 1100, 1500, 1900, 20))
    with pytest.raises(ValueError, match='dead zone'):
        rc.RcMapping(pitch=rc.Channel(2, 1100, 1500, 1900, 400))


def test_error_feedback_rounding_averages_to_the_exact_pwm():
    residual, total = 0.0, 0
    for _ in range(100):
        pwm, residual = rc.quantize(AP.throttle, 1515.37, residual)
        total += pwm
    assert total / 100 == pytest.approx(1515.37, abs=0.011)


def test_manual_control_signs():
    x, z = rc.to_manual_control(rc.encode(AP, 1.0, 0.5))
    assert (x, z) == (500, 500)        # x positive = nose down, z = throttle stick
    assert rc.from_manual_control(x, z) == pytest.approx((0.5, -0.5))


@settings(max_examples=60, deadline=None)
@given(st.floats(0.2, 2.0), st.floats(-0.9, 0.9))
def test_round_trip_through_pwm_within_one_microsecond(u1, u2):
    pwm = rc.to_pwm(AP, rc.encode(AP, u1, u2))
    assert all(1100 <= p <= 1900 for p in pwm)
    back_u1, back_u2 = rc.decode(AP, rc.from_pwm(AP, *pwm))
    # one microsecond: ~1.3 % of u1 near hover, 1/380 of pitch_accel_max
    assert back_u1 == pytest.approx(u1, abs=0.02)
    assert back_u2 == pytest.approx(u2, abs=1.0 / 380 + 1e-9)
