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

"""The attitude-target interface: its encoder and the bridge's state machine around it."""

import math
import pathlib
import sys

from hypothesis import given, settings, strategies as st
from pvtol_bridge import attitude_target as target
from pvtol_control.nodes.paramspec import ParamError
import pytest


sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

from bridge_fakes import (  # noqa: E402, I100, I202
    ARDUCOPTER_READ, G, heartbeat, make, param_value, telemetry)


def connected(guid_options=8.0, mode=0, **kw):
    """Return a bridge for attitude targets, its parameters read, armed in ``mode``."""
    kw.setdefault('autopilot_params', 'read')
    bridge, link = make(command_interface='attitude_target', **kw)
    read = dict(ARDUCOPTER_READ, GUID_OPTIONS=guid_options)
    link.inbox = [(heartbeat(armed=True, mode=mode), ('127.0.0.1', 5760))] + telemetry(0.0) \
        + [(param_value(name, value), None) for name, value in read.items()]
    bridge.poll(0.0)
    for i in range(21):
        t = 0.05 * i
        link.inbox = telemetry(t)
        bridge.poll(t)
        bridge.set_command(t, G, 0.0)
        bridge.tick(t)
    assert bridge.params_ready
    return bridge, link


def enabled(**kw):
    """Return a bridge enabled at t = 1.0 (the vehicle still in STABILIZE)."""
    bridge, link = connected(**kw)
    ok, why = bridge.request_enable(True, 1.0)
    assert ok, why
    link.sent.clear()
    return bridge, link


def step(bridge, link, t, mode=None, command=True):
    """One tick at ``t`` with fresh telemetry (and a heartbeat in ``mode`` if given)."""
    link.inbox = telemetry(t, armed=None if mode is None else True, mode=mode or 0)
    bridge.poll(t)
    if command:
        bridge.set_command(t, G, 0.0)
    return bridge.tick(t)


def test_quaternions_are_ardupilots_and_invert():
    assert target.quaternion_from_euler(0.0, 0.0, 0.0) == pytest.approx((1.0, 0.0, 0.0, 0.0))
    w, x, y, z = target.quaternion_from_euler(0.0, math.radians(10.0), 0.0)
    assert (w, y) == pytest.approx((math.cos(math.radians(5.0)), math.sin(math.radians(5.0))))
    for angles in ((0.1, -0.2, 0.3), (-0.05, 0.02, -3.0), (0.3, 0.4, 1.5)):
        q = target.quaternion_from_euler(*angles)
        assert sum(v * v for v in q) == pytest.approx(1.0)
        assert target.euler_from_quaternion(q) == pytest.approx(angles)


def test_targets_refuse_non_finite_values_and_clamp_the_thrust():
    a = target.angle_target(0.0, 0.1, 0.0, 1.7)
    assert a.type_mask == 0b111 and a.thrust == 1.0
    r = target.rate_target(0.0, 0.1, 0.0, -0.2)
    assert r.type_mask == 0b10000000 and r.thrust == 0.0 and r.body_pitch_rate == 0.1
    for bad in (math.nan, math.inf):
        with pytest.raises(ValueError):
            target.angle_target(0.0, bad, 0.0, 0.4)
        with pytest.raises(ValueError):
            target.rate_target(0.0, 0.0, 0.0, bad)
    assert target.yaw_hold_rate(math.pi - 0.1, -math.pi + 0.1, 0.5) == pytest.approx(0.4)


def test_guid_options_without_bit_3_refuse_enable_with_the_reason():
    assert target.guid_options_refusal(8.0) == target.guid_options_refusal(9.0) == ''
    bridge, _ = connected(guid_options=0.0)
    ok, why = bridge.request_enable(True, 1.0)
    assert not ok and 'GUID_OPTIONS is 0' in why and 'climb rate' in why and 'to 8' in why
    assert not bridge.enabled


def test_the_interface_needs_the_autopilots_parameters_and_a_target_mapping():
    with pytest.raises(ParamError, match='autopilot_params: read'):
        make(command_interface='attitude_target', autopilot_params='configured')
    with pytest.raises(ParamError, match='direct'):
        make(command_interface='attitude_target', autopilot_params='read',
             pitch_mapping='direct')
    bridge, _ = connected(mode=9)                        # LAND: not a mode to switch from
    ok, why = bridge.request_enable(True, 1.0)
    assert not ok and 'LAND' in why and 'GUIDED_NOGPS only from' in why


def test_enable_asks_for_guided_nogps_and_streams_targets_not_sticks():
    bridge, link = enabled()
    sent = step(bridge, link, 1.05)
    assert sent.kind == 'target' and 'GUIDED_NOGPS requested' in sent.reason
    modes = [c for c in link.of('COMMAND_LONG') if c.command == 176]
    assert [(c.param1, c.param2) for c in modes] == [(1.0, 20.0)]
    msg = link.of('SET_ATTITUDE_TARGET')[-1]
    assert msg.type_mask == 0b111 and (msg.target_system, msg.target_component) == (1, 1)
    # enabled in the air (not armed by the bridge): level, u1 = 1 at the hover seed 0.35
    assert tuple(msg.q) == pytest.approx((1.0, 0.0, 0.0, 0.0))
    assert msg.thrust == pytest.approx(0.35, rel=1e-6)
    assert link.of('RC_CHANNELS_OVERRIDE') == []
    step(bridge, link, 1.1, mode=20)                     # the heartbeat shows the mode
    assert step(bridge, link, 1.15).reason == 'driving'
    assert bridge.status(1.15)['drive_mode'] == 'GUIDED_NOGPS'


def test_in_the_air_the_pitch_and_thrust_are_the_adapters_without_sticks():
    bridge, link = enabled(hover_estimation=False)
    step(bridge, link, 1.05, mode=20)
    bridge.hover.airborne = True
    bridge.set_command(1.1, G, 0.5)
    link.inbox = telemetry(1.1)
    bridge.poll(1.1)
    bridge.tick(1.1)
    msg = link.of('SET_ATTITUDE_TARGET')[-1]
    roll, pitch, yaw = target.euler_from_quaternion(msg.q)
    # the angle model's setpoint of the RC test worked by hand (0.0076563 rad nose down),
    # here an angle, not 5 PWM steps: FRD pitch -0.0076563
    assert pitch == pytest.approx(-0.0076563, abs=2e-6)
    assert abs(roll) < 1e-9 and yaw == pytest.approx(0.0)
    assert msg.thrust == pytest.approx(0.35, rel=1e-6)  # u1 = 1 at the hover seed, level


def test_the_rate_model_sends_body_rates_without_the_trainer():
    bridge, link = enabled(hover_estimation=False, pitch_mapping='rate')
    step(bridge, link, 1.05, mode=20)
    assert bridge.pitch.model.k_level == 0.0
    bridge.hover.airborne = True
    bridge.set_command(1.1, G, 0.5)
    link.inbox = telemetry(1.1, yaw=0.1)
    bridge.poll(1.1)
    bridge.tick(1.1)
    msg = link.of('SET_ATTITUDE_TARGET')[-1]
    assert msg.type_mask == 0b10000000
    # rate_mid + lead u2 = 0.5 * 0.025 + 0.05 * 0.5 = 0.0375 rad/s nose down
    assert msg.body_pitch_rate == pytest.approx(-0.0375, abs=1e-6)
    assert msg.body_yaw_rate == pytest.approx(-0.2, abs=1e-6)   # back to the enable yaw 0


def test_a_parameter_change_in_flight_keeps_the_rate_model_without_the_trainer():
    bridge, link = enabled(hover_estimation=False, pitch_mapping='rate')
    step(bridge, link, 1.05, mode=20)
    bridge.reconfigure(dict(bridge.values, rate_lead=0.08))
    assert bridge.pitch.model.lead1 == 0.08
    assert bridge.pitch.model.k_level == 0.0        # GUIDED has no ACRO trainer


def test_stale_commands_ask_for_land_within_one_tick_and_hold_level():
    bridge, link = enabled()
    step(bridge, link, 1.05, mode=20)
    t = 1.05
    while bridge.state == 'driving':
        t += 0.05
        step(bridge, link, t, mode=20, command=False)
    assert 'stale' in bridge.failsafe and t - 1.05 <= 0.15 + 0.05 + 1e-9
    land = [c for c in link.of('COMMAND_LONG') if c.command == 176 and c.param2 == 9.0]
    assert land
    msg = link.of('SET_ATTITUDE_TARGET')[-1]
    assert tuple(msg.q) == pytest.approx((1.0, 0.0, 0.0, 0.0))
    assert msg.thrust == pytest.approx(0.35, rel=0.01)   # the hover, held level
    step(bridge, link, t + 0.05, mode=9, command=False)
    link.sent.clear()
    sent = step(bridge, link, t + 0.1, mode=9, command=False)
    assert sent.kind == 'none' and link.of('SET_ATTITUDE_TARGET') == []


def test_release_hands_back_to_the_mode_of_before_and_the_pilots_switch_wins():
    bridge, link = enabled(failsafe_action='release')
    step(bridge, link, 1.05, mode=20)
    bridge.request_enable(False, 1.1)
    sent = step(bridge, link, 1.1, mode=20)
    assert sent.kind == 'mode' and 'STABILIZE requested' in sent.reason
    assert link.of('COMMAND_LONG')[-1].param2 == 0.0
    # the pilot's switch while driving: nothing more is sent, no LAND, no mode request
    bridge, link = enabled()
    step(bridge, link, 1.05, mode=20)
    link.sent.clear()
    step(bridge, link, 1.1, mode=2)
    assert not bridge.enabled and 'ALT_HOLD' in bridge.failsafe
    assert link.of('COMMAND_LONG') == [] and link.of('SET_ATTITUDE_TARGET') == []


def test_the_mode_must_come_within_mode_timeout_and_is_not_fought_for():
    bridge, link = enabled(mode_timeout=1.0)
    t = 1.0
    while bridge.enabled:
        t += 0.05
        step(bridge, link, t, mode=0)                    # the vehicle stays in STABILIZE
    assert 'GUIDED_NOGPS not entered within 1 s' in bridge.failsafe
    assert t - 1.0 == pytest.approx(1.05, abs=0.051)
    asks = [c for c in link.of('COMMAND_LONG') if c.command == 176 and c.param2 == 20.0]
    assert len(asks) == 2                                # every 0.5 s
    # a switch by the pilot to a third mode while the bridge waits ends it at once
    bridge, link = enabled()
    step(bridge, link, 1.05, mode=1)
    assert not bridge.enabled and 'ACRO' in bridge.failsafe


def test_px4_streams_first_then_asks_for_offboard():
    bridge, link = enabled(profile='px4', autopilot_params='configured', mode=7 << 16)
    t = 1.0
    while not [c for c in link.of('COMMAND_LONG') if c.command == 176]:
        t += 0.05
        step(bridge, link, t, mode=7 << 16)
    assert t - 1.0 == pytest.approx(0.5, abs=0.051)
    assert len(link.of('SET_ATTITUDE_TARGET')) >= 10     # the stream ran first
    ask = link.of('COMMAND_LONG')[-1]
    assert (ask.param1, ask.param2, ask.param3) == (1.0, 6.0, 0.0)
    msg = link.of('SET_ATTITUDE_TARGET')[-1]
    assert msg.thrust == pytest.approx(0.35, rel=1e-6)   # no angle boost on PX4, level
    step(bridge, link, t + 0.05, mode=6 << 16)
    bridge.request_enable(False, t + 0.1)
    step(bridge, link, t + 0.1, mode=6 << 16)
    assert link.of('COMMAND_LONG')[-1].command == 21     # MAV_CMD_NAV_LAND


hostile = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                    st.floats(-1e6, 1e6), st.sampled_from([1e300, -1e300, 5e-324, 0.0]))


@settings(max_examples=60, deadline=None)
@given(mapping=st.sampled_from(['angle', 'rate']),
       inputs=st.lists(st.tuples(hostile, hostile, st.floats(-3.0, 3.0), st.floats(-1e3, 1e3),
                                 st.floats(-3.0, 3.0)), min_size=1, max_size=30))
def test_whatever_comes_in_the_targets_stay_within_what_full_stick_would_ask(mapping, inputs):
    bridge, link = enabled(hover_estimation=False, pitch_mapping=mapping)
    step(bridge, link, 1.05, mode=20)
    bridge.hover.airborne = True
    model = bridge.pitch.model
    t = 1.05
    for accel, u2, pitch, down, yaw in inputs:
        t += 0.05
        link.inbox = telemetry(t, pitch=pitch, yaw=yaw, down=down)
        bridge.poll(t)
        bridge.set_command(t, accel, u2)
        bridge.tick(t)
        if bridge.state != 'driving':
            break
    for msg in link.of('SET_ATTITUDE_TARGET'):
        values = (*msg.q, msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate)
        assert all(math.isfinite(v) for v in values) and 0.0 <= msg.thrust <= 1.0
        assert sum(v * v for v in msg.q) == pytest.approx(1.0, abs=1e-6)
        if msg.type_mask == 0b111:
            roll, pitch, _ = target.euler_from_quaternion(msg.q)
            assert abs(pitch) <= model.angle_max + 1e-6 and abs(roll) <= model.angle_max + 1e-6
        else:
            assert abs(msg.body_pitch_rate) <= model.rate_max + 1e-9
            assert abs(msg.body_roll_rate) <= model.rate_max + 1e-9
            assert abs(msg.body_yaw_rate) <= math.pi / 0.5 + 1e-9
