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

"""The controller node's rules, without ROS: staleness, refusals, parameters, diagnostics."""

import math

from pvtol_control.core import frames
from pvtol_control.nodes.paramspec import ParamError
from pvtol_control.nodes.supervisor import ControllerSupervisor
import pytest


def feed(sup, t, x=0.0, z=0.15, pitch=0.0, rate=0.0):
    sup.on_pose(t, x, z, pitch)
    sup.on_imu(t, rate)
    return sup.tick(t)


def test_waits_for_both_inputs():
    sup = ControllerSupervisor()
    assert sup.tick(0.0) is None and sup.state == 'waiting'
    sup.on_pose(0.0, 0.0, 0.0, 0.0)
    assert sup.tick(0.05) is None and 'no imu' in sup.reason
    assert feed(sup, 0.1) is not None and sup.state == 'active'


def test_stale_inputs_stop_commands_and_it_resumes_by_itself():
    sup = ControllerSupervisor({'input_timeout': 0.25})
    t = 0.0
    for _ in range(10):
        assert feed(sup, t) is not None
        t += 0.05
    last = t - 0.05
    # inputs stop: commands continue while they are younger than the timeout, then stop
    outputs = []
    while t < last + 0.5:
        outputs.append((t, sup.tick(t)))
        t += 0.05
    sent = [tt for tt, out in outputs if out is not None]
    assert sent and max(sent) - last <= 0.25 + 1e-9
    assert all(out is None for tt, out in outputs if tt - last > 0.25 + 1e-9)
    assert sup.state == 'stale' and 'input_timeout' in sup.reason
    assert feed(sup, t) is not None and sup.state == 'active'


def test_non_finite_inputs_never_become_a_command():
    sup = ControllerSupervisor()
    feed(sup, 0.0)
    assert not sup.on_pose(0.05, math.nan, 0.0, 0.0)
    assert sup.tick(0.05) is None and 'non-finite pose' in sup.reason
    assert not sup.on_imu(0.1, math.inf)
    assert sup.tick(0.1) is None
    level, values = sup.diagnostics(0.1)
    assert level == 2 and values['state'] == 'refused'
    out = feed(sup, 0.15)
    assert out is not None and math.isfinite(out.accel_z)


def test_parameter_changes_are_validated():
    sup = ControllerSupervisor()
    ok, reason = sup.propose({'a': -1.0})
    assert not ok and 'below the minimum' in reason
    ok, reason = sup.propose({'k11': math.nan})
    assert not ok and 'not finite' in reason
    ok, reason = sup.propose({'rate_hz': 50.0})
    assert not ok and 'read-only' in reason
    ok, reason = sup.propose({'u1_min': 1.0, 'u1_max': 1.0})
    assert not ok and 'u1_min' in reason
    assert sup.config.a == 0.25                      # nothing changed
    ok, reason = sup.propose({'a': 0.3})
    assert ok and 'accepted, but the gain set breaks' in reason and sup.config.a == 0.3


def test_strict_gains_refuses_the_papers_gains():
    with pytest.raises(ParamError, match='strict_gains'):
        ControllerSupervisor({'strict_gains': True})
    sup = ControllerSupervisor()
    ok, reason = sup.propose({'strict_gains': True})
    assert not ok and 'b >= 2c + delta' in reason
    good = {'a': 1.4, 'b': 0.65, 'c': 0.3, 'd': 0.04}
    assert sup.propose(good) == (True, '')
    assert sup.propose({'strict_gains': True}) == (True, '')
    ok, reason = sup.propose({'b': 0.12})
    assert not ok and sup.config.b == 0.65


def test_setpoint_changes_the_target_and_refuses_nan():
    sup = ControllerSupervisor()
    assert sup.set_setpoint(1.0, 2.0) == (True, '')
    out = None
    for k in range(5):
        out = feed(sup, 0.05 * k, x=1.0, z=2.0)
    assert out.accel_z == pytest.approx(frames.GRAVITY)
    ok, _ = sup.set_setpoint(math.nan, 1.0)
    assert not ok and sup.controller.setpoint == (1.0, 2.0)


def test_diagnostics_report_ages_and_saturation():
    sup = ControllerSupervisor()
    for k in range(4):
        feed(sup, 0.05 * k, pitch=math.radians(-6.0))
    level, values = sup.diagnostics(0.2)
    assert level == 1                              # active, but the paper's gains break (56)
    assert values['pose_age_s'] == '0.050'
    assert float(values['sigma_b_active_fraction']) == 1.0
    assert 'breaks' in values['gains']


def test_stamps_time_the_observer_and_untrustworthy_ones_are_refused():
    sup = ControllerSupervisor({'input_timeout': 0.25, 'stamp_tolerance': 0.05})
    # a sample taken at 1.00 that arrives at 1.04 is 0.04 s old at the 1.05 tick
    sup.on_pose(1.04, 0.0, 0.15, 0.0, stamp=1.0)
    sup.on_imu(1.04, 0.0, stamp=1.0)
    assert sup.tick(1.05) is not None
    assert sup.ages(1.05) == pytest.approx((0.05, 0.05))
    assert sup.controller._t == 1.0                     # stepped at the sample time
    held = sup.tick(1.10)                               # no new pose: the command is held
    assert held is sup.last_output and sup.controller._t == 1.0
    # a stamp in the future is refused, saying why, and resets the observer
    assert not sup.on_pose(1.15, 0.0, 0.15, 0.0, stamp=1.30)
    assert 'future' in sup.reason and 'synchronized' in sup.reason
    assert sup.tick(1.15) is None
    # a stamp already older than input_timeout when it arrives is refused too
    assert not sup.on_imu(1.20, 0.0, stamp=0.80)
    assert 'older than input_timeout' in sup.reason
    assert not sup.on_pose(1.20, 0.0, 0.15, 0.0, stamp=math.nan)
    # good samples resume by themselves
    assert feed(sup, 1.25) is not None and sup.state == 'active'


@pytest.mark.parametrize('x, z', [(2.0e4, 1.0), (0.0, -1.0e308), (True, 1.0), (None, 1.0)])
def test_a_setpoint_outside_its_range_is_refused_and_parameters_stay_changeable(x, z):
    sup = ControllerSupervisor()
    ok, reason = sup.set_setpoint(x, z)
    assert not ok and reason
    assert sup.controller.setpoint == (0.0, 0.15)
    assert (sup.values['setpoint_x'], sup.values['setpoint_z']) == (0.0, 0.15)
    ok, _ = sup.propose({'a1': 0.5})
    assert ok and sup.config.a1 == 0.5


def test_an_integer_setpoint_is_taken_as_a_float():
    sup = ControllerSupervisor()
    assert sup.set_setpoint(1, 2) == (True, '')
    assert sup.values['setpoint_x'] == 1.0 and isinstance(sup.values['setpoint_x'], float)
    ok, _ = sup.propose({'a1': 0.5})
    assert ok


@pytest.mark.parametrize('change, bound', [({'u1_max': 1.5}, ('u1', 1.5)),
                                           ({'a': 0.1}, ('u2', 0.1))])
def test_a_held_command_never_exceeds_limits_changed_since(change, bound):
    sup = ControllerSupervisor()
    out = feed(sup, 0.0, x=-50.0, z=-1000.0, pitch=0.3, rate=1.0)  # far off: saturated
    assert out.u1 == 2.0 and abs(out.u2) == 0.25
    ok, _ = sup.propose(change)
    assert ok
    out = sup.tick(0.02)                       # no new pose yet: the command is held
    name, limit = bound
    assert out is not None and abs(getattr(out, name)) <= limit
