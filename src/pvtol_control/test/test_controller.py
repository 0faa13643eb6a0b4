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

"""The controller tick: finite, bounded commands for any finite input; refusals otherwise."""

import math

from hypothesis import given, settings, strategies as st
from pvtol_control.core.controller import Controller, ControllerConfig, NonFiniteInput
from pvtol_control.core.frames import GRAVITY
from pvtol_control.nodes.paramspec import ParamError
import pytest

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
bad = st.sampled_from([math.nan, math.inf, -math.inf])


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(finite, finite, finite, finite), min_size=1, max_size=5))
def test_any_finite_input_gives_a_bounded_positive_command(samples):
    ctrl = Controller()
    cfg = ctrl.config
    for k, (x, z, pitch, rate) in enumerate(samples):
        out = ctrl.step(0.05 * k, x, z, pitch, rate)
        assert abs(out.u2) <= cfg.a
        assert math.isfinite(out.u1) and cfg.u1_min <= out.u1 <= cfg.u1_max
        assert out.accel_z == pytest.approx(out.u1 * GRAVITY)


@settings(max_examples=100, deadline=None)
@given(st.integers(min_value=0, max_value=4), bad, finite)
def test_non_finite_input_is_refused(position, value, other):
    ctrl = Controller()
    args = [0.0, other, other, 0.0, 0.0]
    args[position] = value
    with pytest.raises(NonFiniteInput, match='non-finite input refused'):
        ctrl.step(*args)
    # nothing was held: the next good sample starts cleanly
    assert math.isfinite(ctrl.step(0.1, 0.0, 0.0, 0.0, 0.0).u1)


def test_time_must_increase_and_setpoint_must_be_finite():
    ctrl = Controller()
    ctrl.step(1.0, 0.0, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match='time must increase'):
        ctrl.step(1.0, 0.0, 0.0, 0.0, 0.0)
    with pytest.raises(NonFiniteInput):
        ctrl.set_setpoint(math.nan, 0.0)


def test_hover_at_the_setpoint_asks_for_exactly_the_weight():
    ctrl = Controller(setpoint=(1.0, 2.0))
    for k in range(10):
        out = ctrl.step(0.05 * k, 1.0, 2.0, 0.0, 0.0)
    assert out.u1 == pytest.approx(1.0, abs=1e-12)
    assert out.u2 == pytest.approx(0.0, abs=1e-12)
    assert out.accel_z == pytest.approx(GRAVITY)


def test_config_refuses_inconsistent_clamps():
    with pytest.raises(ParamError, match='u1_min'):
        ControllerConfig.from_params({'u1_min': 1.0, 'u1_max': 1.0})
    assert ControllerConfig.from_params({}) == ControllerConfig()
