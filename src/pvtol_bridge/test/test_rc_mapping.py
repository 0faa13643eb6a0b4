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

"""The RC mapping: PWM numbers, dead zones, the firmware's throttle curve, quantization."""

import math

from hypothesis import given, settings, strategies as st
from pvtol_bridge import rc_mapping as rc
import pytest

AP = rc.RcMapping()                 # ArduCopter's firmware defaults: 1100-1900
SITL = rc.RcMapping(rc.Channel(3, 1000, 1000, 2000, 30), rc.Channel(2, 1000, 1500, 2000, 20),
                    rc.Channel(1, 1000, 1500, 2000, 20), 0.39)   # copter.parm


def test_mid_stick_is_the_channels_control_mid():
    # RC_Channel::get_control_mid: 1000 * (1500 - 1030) // 970 = 484
    assert rc.throttle_mid(SITL.throttle) == pytest.approx(0.484)
    # 1100-1900, dz 30: 1000 * (1500 - 1130) // 770 = 480
    assert rc.throttle_mid(AP.throttle) == pytest.approx(0.480)
    # at mid stick the curve gives MOT_THST_HOVER, as the firmware's
    assert rc.curve(SITL, 0.484) == pytest.approx(0.39, abs=1e-12)


def test_sitl_hover_pwm_through_the_firmware_curve():
    # SITL hovered at 1470 us: control_in int(1000 * 440 / 970) = 453, t = 453 * 0.5 / 484,
    # out = t (1 - e) + e t^3 with e = 0.11 / 0.375
    t = 453 * 0.5 / 484
    e = (0.5 - 0.39) / 0.375
    out = t * (1 - e) + e * t ** 3
    assert out == pytest.approx(0.3608, abs=5e-5)
    stick = rc.inverse_curve(SITL, out)
    pwm = rc.throttle_pwm(SITL.throttle, stick, exact=True)
    # aimed at the middle of count 453: 1030 + 453.5 * 0.97
    assert pwm == pytest.approx(1469.9, abs=0.05)


def test_curve_and_inverse_round_trip():
    for out in (0.05, 0.2, 0.3608, 0.39, 0.6, 0.95):
        assert rc.curve(SITL, rc.inverse_curve(SITL, out)) == pytest.approx(out, abs=1e-9)


def test_px4_curve_is_pxs_stabilized_curve_in_the_air():
    # throttle_curve with MPC_THR_CURVE 0: (0, MPC_MANTHR_MIN 0.08), (0.5, hover), (1, 1)
    m = rc.RcMapping(throttle_curve='px4', hover_throttle=0.4)
    assert rc.curve(m, 0.0) == pytest.approx(0.08)
    assert rc.curve(m, 0.25) == pytest.approx(0.24)
    assert rc.curve(m, 0.75) == pytest.approx(0.7)
    assert rc.inverse_curve(m, 0.7) == pytest.approx(0.75)
    assert rc.inverse_curve(m, 0.05) == 0.0


def test_throttle_pwm_at_minimum_and_clamped():
    assert rc.throttle_pwm(SITL.throttle, 0.0) == 1000
    assert rc.throttle_pwm(SITL.throttle, 5.0) == 2000
    assert rc.throttle_pwm(SITL.throttle, -1.0) == 1000
    assert rc.quantize(AP.throttle, 2500.0, 0.9)[0] == 1900


def test_centred_pwm_signs_and_dead_band_compensation():
    # positive stick = above trim = ArduPilot nose up; the dead band is skipped
    assert rc.centred_pwm(SITL.pitch, 0.25) == 1640      # 1520 + 0.25 * 480
    assert rc.centred_pwm(SITL.pitch, -0.25) == 1360
    assert rc.centred_pwm(SITL.pitch, 0.0) == 1500
    assert rc.centred_stick(SITL.pitch, 1510) == 0.0
    assert rc.centred_stick(SITL.pitch, 1640) == pytest.approx(0.25)


def test_small_sticks_stay_at_trim_and_average_to_the_stick():
    # one step beyond the dead zone is 1/480 of the stick: 0.3 steps on average
    stick, residual, pwms = 0.3 / 480, 0.0, []
    for _ in range(1000):
        pwm, residual = rc.quantize_centred(SITL.pitch, stick, residual)
        pwms.append(pwm)
    assert set(pwms) == {1500, 1521}
    reading = sum(rc.centred_stick(SITL.pitch, p) for p in pwms) / len(pwms)
    assert reading == pytest.approx(stick, rel=0.01)
    # noise around zero mostly stays at trim (rounding would chatter 1479 / 1521)
    residual, out, sign = 0.0, [], 1
    for _ in range(1000):
        sign = -sign
        pwm, residual = rc.quantize_centred(SITL.pitch, sign * 0.4 / 480, residual)
        out.append(pwm)
    assert out.count(1500) == len(out)


def test_reversal_mirrors_the_channels():
    m = rc.RcMapping(throttle=rc.Channel(3, 1100, 1100, 1900, 30, True),
                     pitch=rc.Channel(2, 1100, 1500, 1900, 20, True))
    assert m.min_throttle_pwm == 1900
    assert rc.throttle_pwm(m.throttle, 0.0) == 1900
    assert rc.centred_pwm(m.pitch, 0.5) == 1290           # 1480 - 0.5 * 380
    assert rc.centred_stick(m.pitch, 1290) == pytest.approx(0.5)
    pwm, _ = rc.quantize_centred(m.pitch, 0.5, 0.0)
    assert pwm == 1290


def test_non_finite_throttle_output_never_reaches_a_stick():
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(ValueError):
            rc.throttle_for_output(SITL, bad)


def test_inconsistent_limits_are_refused_with_a_reason():
    with pytest.raises(ValueError, match='trim'):
        rc.RcMapping(pitch=rc.Channel(2, 1100, 2000, 1900, 20))
    with pytest.raises(ValueError, match='three channels'):
        rc.RcMapping(pitch=rc.Channel(3, 1100, 1500, 1900, 20))
    with pytest.raises(ValueError, match='dead zone'):
        rc.RcMapping(pitch=rc.Channel(2, 1100, 1500, 1900, 400))
    with pytest.raises(ValueError, match='hover_throttle'):
        rc.RcMapping(hover_throttle=1.0)


def test_error_feedback_rounding_averages_to_the_exact_pwm():
    residual, total = 0.0, 0
    for _ in range(100):
        pwm, residual = rc.quantize(AP.throttle, 1515.37, residual)
        total += pwm
    assert total / 100 == pytest.approx(1515.37, abs=0.011)


@settings(max_examples=80, deadline=None)
@given(st.floats(0.02, 0.98), st.floats(-0.99, 0.99))
def test_round_trip_through_integer_pwm(output, stick):
    throttle = rc.throttle_pwm(SITL.throttle, rc.inverse_curve(SITL, output))
    assert 1000 <= throttle <= 2000
    back = rc.curve(SITL, rc.throttle_stick(SITL.throttle, throttle))
    assert back == pytest.approx(output, abs=0.004)      # a microsecond of the curve
    pwm = rc.centred_pwm(SITL.pitch, stick)
    assert rc.centred_stick(SITL.pitch, pwm) == pytest.approx(stick, abs=1.0 / 480 + 1e-9)
