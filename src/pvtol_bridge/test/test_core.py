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
The bridge core against a fake link: watchdogs, arming, failsafes, frames, the adapter.

Time is an argument, so none of these tests sleeps.
"""

import math
from pathlib import Path
import sys

from pvtol_bridge.core import configs_from_params, ProbeInput
from pvtol_bridge.link import LinkError, load_signing_key
from pvtol_bridge.rc_override import release_frame
from pvtol_control.nodes.paramspec import ParamError
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bridge_fakes import (  # noqa: E402, I100
    ARDUCOPTER_READ, attitude, COPTER_PARM, FIXES, flying, G, heartbeat, make, mavlink,
    param_value, position, run, telemetry, values_of, wire)


def test_locks_on_the_first_vehicle_heartbeat_and_ignores_other_systems():
    bridge, link = make()
    link.inbox = [(attitude(0.1, system=1), None)]
    assert bridge.poll(0.0) == []                       # nothing before the lock
    gcs = wire(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3), system=200)
    link.inbox = [(gcs, None), (heartbeat(system=1), ('127.0.0.1', 1234)),
                  (attitude(0.5, system=7), None), (heartbeat(armed=True, system=7), None)]
    bridge.poll(0.0)
    assert bridge.target == (1, 1)
    assert link.pinned == ('127.0.0.1', 1234)
    assert bridge.foreign_messages == 2
    assert bridge.armed is False
    assert bridge.poll(0.1) == []


def test_a_second_address_with_the_vehicles_id_moves_nothing_while_the_first_speaks():
    bridge, link = make(link_timeout=1.0)
    vehicle, spoofer = ('127.0.0.1', 1234), ('127.0.0.1', 9999)
    link.inbox = [(heartbeat(system=1), vehicle)]
    bridge.poll(0.0)
    link.inbox = [(heartbeat(armed=True, mode=9, system=1), spoofer),
                  (attitude(0.5, system=1), spoofer)]
    assert bridge.poll(0.5) == []                       # no sample, no state, no re-pin
    assert link.pinned == vehicle and bridge.armed is False and bridge.custom_mode == 0
    assert bridge.address_conflicts == 2 and bridge.status(0.5)['address_conflicts'] == 2
    link.inbox = [(heartbeat(system=1), vehicle)]       # the vehicle keeps speaking
    bridge.poll(1.2)
    link.inbox = [(heartbeat(system=1), spoofer)]
    bridge.poll(2.1)
    assert link.pinned == vehicle and bridge.address_conflicts == 3
    # silent for longer than link_timeout at its address (a new route): the stream moves
    link.inbox = [(heartbeat(armed=True, system=1), spoofer)]
    bridge.poll(2.3)
    assert link.pinned == spoofer and bridge.armed is True


def test_telemetry_in_the_ros_plane_frame():
    bridge, link = make(drag_compensation=False)
    link.inbox = [(heartbeat(), None), (attitude(pitch=0.1, rate=0.2, yaw=0.5), None),
                  (position(2.0 * math.cos(0.5), 2.0 * math.sin(0.5), -1.0), None)]
    imu, pose = bridge.poll(3.0)
    assert imu.pitch == pytest.approx(-0.1) and imu.pitch_rate == pytest.approx(-0.2)
    assert pose.x == pytest.approx(2.0) and pose.z == pytest.approx(1.0)
    assert pose.pitch == pytest.approx(-0.1) and pose.t == 3.0


def test_the_pitch_the_controller_sees_is_the_thrusts_tilt():
    bridge, link = make(hover_pitch=0.002)
    link.inbox = [(heartbeat(), None), (attitude(pitch=0.002), None)]
    imu, = bridge.poll(0.0)
    assert imu.pitch == pytest.approx(0.0, abs=1e-9)    # hovering still reads 0


def test_with_drag_the_controller_sees_the_tilt_model_2_needs():
    bridge, link = make(horizontal_drag=0.4, hover_pitch=0.0)
    # moving at +1 m/s along the plane, nose down (ROS +) 2.34 deg: the drag takes
    # 0.4 m/s^2, so model (2) sees atan(tan(2.34 deg) - 0.4 / g) = 0 tilt
    tilt = math.atan(0.4 / G)
    link.inbox = [(heartbeat(), None), (attitude(pitch=-tilt, rate=0.0), None),
                  (position(0.0, 0.0, -1.0, vn=1.0), None)]
    _, pose = bridge.poll(0.0)
    assert pose.pitch == pytest.approx(0.0, abs=1e-6)
    link.inbox = [(attitude(pitch=-2 * tilt, rate=-0.1), None)]
    imu, = bridge.poll(0.05)
    eff = math.atan(math.tan(2 * tilt) - 0.4 / G)
    assert imu.pitch == pytest.approx(eff, abs=1e-6)
    assert imu.pitch_rate == pytest.approx(0.1 - 0.4 * math.tan(eff), abs=1e-6)


def test_yaw_is_held_at_its_value_when_enabled():
    bridge, link = flying()
    link.inbox = [(attitude(yaw=1.0), None), (position(1.0, 0.0, 0.0), None)]
    _, pose = bridge.poll(1.01)
    assert pose.x == pytest.approx(1.0)    # yaw0 = 0 from before enable, not 1.0


def test_driving_three_channels_with_the_numbers_worked_by_hand():
    # estimate off (the seed 0.35 is hover), airborne: u1 = 1 is the curve's mid stick,
    # control_in 480 -> 1130 + 480.5 * 0.77 = 1500.0
    bridge, link = flying(hover_estimation=False)
    bridge.hover.airborne = True
    bridge.set_command(1.0, G, 0.5)
    sent = bridge.tick(1.0)
    assert sent.kind == 'override'
    frame = link.of('RC_CHANNELS_OVERRIDE')[-1]
    values = values_of(frame)
    assert values[2] == 1500
    # pitch: theta_mid = u2 h^2 / 2, rate_mid = u2 h (h = 0.025 s); setpoint
    # theta_mid + 0.2 rate_mid + 0.01 u2 = 0.0076563 rad nose down -> stick -0.014622
    # -> 5.56 steps below 1480: five are sent (a whole step must build up)
    assert values[1] == 1475
    assert values[0] == 1500                             # roll: the hold, nothing to do
    assert values[3] == 65535 and values[4:8] == [65535] * 4 and values[8:] == [0] * 10
    assert (frame.target_system, frame.target_component) == (1, 1)


def test_on_the_ground_the_search_starts_low_and_the_pitch_stays_centred():
    bridge, link = flying()
    assert bridge.hover.phase == 'search' and not bridge.hover.airborne
    outputs = []
    for i in range(20):                                 # the controller asks to climb, pitch
        t = 1.0 + 0.05 * i
        link.inbox = telemetry(t)
        bridge.poll(t)
        bridge.set_command(t, G * 1.01, 0.2)
        bridge.tick(t)
        outputs.append(bridge.hover.hover(t))
    frames = link.of('RC_CHANNELS_OVERRIDE')
    assert {f.chan2_raw for f in frames} == {1500} and {f.chan1_raw for f in frames} == {1500}
    assert outputs[0] == pytest.approx(0.75 * 0.35)
    assert outputs[-1] == pytest.approx(0.75 * 0.35 + 0.04 * 0.35 * 0.95)
    assert frames[-1].chan3_raw > frames[0].chan3_raw


def test_stale_commands_release_within_one_tick_of_the_timeout():
    bridge, link = flying(failsafe_action='release')
    t = 1.0
    while bridge.state == 'driving':
        t += 0.05
        link.inbox = telemetry(t, armed=True)
        bridge.poll(t)
        bridge.tick(t)
    assert 0.15 < t - 1.0 <= 0.15 + 0.05 + 1e-9
    assert 'stale' in bridge.failsafe and not bridge.enabled
    frame = link.of('RC_CHANNELS_OVERRIDE')[-1]
    assert (frame.chan2_raw, frame.chan3_raw, frame.chan1_raw) == (0, 0, 0)
    assert frame.chan4_raw == 65535


def test_a_stall_of_the_bridge_itself_is_judged_after_its_queue_is_read():
    bridge, link = flying(failsafe_action='release')
    run(bridge, link, 1.0, 1.5, command=(G, 0.0))
    assert bridge.command_gap_max == pytest.approx(0.05)
    # the bridge's process stops for 0.3 s; a command waits in its queue, read after a tick
    link.sent.clear()
    stalled = bridge.tick(1.8)
    assert stalled.kind == 'none' and 'stalled 0.30 s' in stalled.reason
    assert link.of('RC_CHANNELS_OVERRIDE') == []        # nothing stale is sent
    link.inbox = telemetry(1.8)
    bridge.poll(1.8)
    bridge.set_command(1.8, G, 0.0)
    assert bridge.tick(1.85).kind == 'override' and bridge.enabled
    status = bridge.status(1.85)
    assert status['stalls'] == 1 and status['tick_gap_max'] == pytest.approx(0.3)
    assert status['command_gap_max'] == pytest.approx(0.3)
    # a stalled bridge whose queue holds no command fails safe on the next tick
    bridge.tick(2.2)
    assert bridge.enabled
    assert bridge.tick(2.25).kind == 'release' and 'cmd_accel stale' in bridge.failsafe


def test_stale_telemetry_is_a_failsafe():
    bridge, link = flying(failsafe_action='release', telemetry_timeout=0.3)
    t = 1.0
    while bridge.enabled:
        t += 0.05
        link.inbox = [(heartbeat(armed=True), None)]
        bridge.poll(t)
        bridge.set_command(t, G, 0.0)
        bridge.tick(t)
    assert 'telemetry stale' in bridge.failsafe
    assert t - 1.0 == pytest.approx(0.35, abs=0.051)


def test_a_failsafe_latches_until_a_new_enable():
    bridge, link = flying(failsafe_action='release')
    run(bridge, link, 1.05, 1.3)
    assert bridge.state == 'releasing'
    bridge.set_command(1.35, G, 0.0)
    assert bridge.tick(1.35).kind == 'release'


def test_default_land_requests_land_holds_the_estimated_hover_then_releases():
    bridge, link = flying()
    assert bridge.config.failsafe_action == 'land'
    run(bridge, link, 1.05, 1.3)
    cmd = link.of('COMMAND_LONG')[-1]
    assert (cmd.command, cmd.param1, cmd.param2) == (176, 1.0, 9.0)
    frame = link.of('RC_CHANNELS_OVERRIDE')[-1]
    assert frame.chan2_raw == 1500 and frame.chan1_raw == 1500
    # the hover held is the seed (0.35: mid stick, 1500 us), not the search value
    assert frame.chan3_raw == 1500
    link.inbox = [(heartbeat(armed=True, mode=9), None)]
    bridge.poll(1.32)
    assert bridge.tick(1.35).kind == 'release'


def test_a_mode_change_by_the_pilot_releases_at_once():
    bridge, link = flying()
    link.inbox = [(heartbeat(armed=True, mode=2), None)] + telemetry(1.05)
    bridge.poll(1.05)
    assert not bridge.enabled and 'ALT_HOLD' in bridge.failsafe
    assert bridge.tick(1.05).kind == 'release'           # not LAND: the pilot has it
    assert all(c.command != 176 for c in link.of('COMMAND_LONG'))


def test_enable_needs_a_known_stick_meaning_and_the_right_mapping():
    bridge, link = make()
    link.inbox = [(heartbeat(armed=True, mode=2), None)] + telemetry(0.0)
    bridge.poll(0.0)
    bridge.set_command(0.0, G, 0.0)
    ok, why = bridge.request_enable(True, 0.0)
    assert not ok and 'ALT_HOLD' in why and 'STABILIZE' in why
    angle, link = make(pitch_mapping='angle')
    link.inbox = [(heartbeat(armed=True, mode=1), None)] + telemetry(0.0)
    angle.poll(0.0)
    angle.set_command(0.0, G, 0.0)
    ok, why = angle.request_enable(True, 0.0)
    assert not ok and 'body rate' in why
    rate, _ = flying(mode=1)
    assert rate.mapping_in_force == 'rate'


def test_enable_waits_for_the_autopilots_parameters_and_then_uses_them():
    bridge, link = make(autopilot_params='read', param_timeout=5.0)
    link.inbox = [(heartbeat(armed=True), None)] + telemetry(0.0)
    bridge.poll(0.0)
    bridge.tick(0.0)
    asked = {m.param_id for m in link.of('PARAM_REQUEST_READ')}
    assert {'MOT_THST_HOVER', 'RC3_MIN', 'RC2_TRIM', 'RC1_DZ', 'ANGLE_MAX'} <= asked
    bridge.set_command(0.0, G, 0.0)
    ok, why = bridge.request_enable(True, 0.0)
    assert not ok and 'parameters not read' in why
    link.inbox = [(param_value(k, v), None) for k, v in ardupilot_answers().items()] \
        + telemetry(0.1)
    bridge.poll(0.1)
    bridge.tick(0.1)
    assert bridge.params_ready
    assert bridge.mapping.throttle.low == 1000 and bridge.mapping.hover_throttle == 0.39
    assert ('throttle_min', 1100, 1000) in bridge.param_changes


def test_an_acro_thr_mid_the_curve_cannot_take_refuses_enable_and_changes_nothing():
    bridge, link = make()
    link.inbox = [(heartbeat(armed=True, mode=1), None),
                  (param_value('ACRO_THR_MID', 1.0), None)] + telemetry(0.0)
    bridge.poll(0.0)
    bridge.set_command(0.0, G, 0.0)
    ok, why = bridge.request_enable(True, 0.0)
    assert not ok and 'ACRO_THR_MID is 1' in why
    assert not bridge.enabled and bridge.state == 'idle'
    assert bridge.tick(0.05).kind == 'none'


def test_missing_autopilot_parameters_refuse_enable_with_their_names():
    bridge, link = make(autopilot_params='read', param_timeout=1.0)
    for i in range(30):
        t = 0.05 * i
        link.inbox = [(heartbeat(armed=True), None)] + telemetry(t)
        bridge.poll(t)
        bridge.tick(t)
    bridge.set_command(1.5, G, 0.0)
    ok, why = bridge.request_enable(True, 1.5)
    assert not ok and 'MOT_THST_HOVER' in why and 'configured' in why


def test_a_probe_input_replaces_the_pitch_stick_and_ends_with_a_failsafe():
    bridge, link = flying(failsafe_action='release')
    bridge.hover.airborne = True
    assert bridge.set_probe_input(ProbeInput(pitch_stick=0.1, thrust_scale=1.06))
    bridge.set_command(1.0, G, 0.3)
    bridge.tick(1.0)
    frame = link.of('RC_CHANNELS_OVERRIDE')[-1]
    assert frame.chan2_raw == 1500 + 20 + 38           # 0.1 of 380 us beyond the dead zone
    for bad in (math.nan, math.inf, 1e300 * 1e10, '0.1', True):
        assert not bridge.set_probe_input(ProbeInput(pitch_stick=bad))
        assert not bridge.set_probe_input(ProbeInput(thrust_scale=bad))
    assert bridge.probe_input.pitch_stick == 0.1         # the good one stays
    run(bridge, link, 1.05, 1.3)                        # stale: failsafe
    assert bridge.probe_input is None
    assert not bridge.set_probe_input(ProbeInput(pitch_stick=0.1))


def test_extension_channels_use_their_own_ignore_and_release_values():
    bridge, link = flying(throttle_channel=10, failsafe_action='release')
    bridge.tick(1.0)
    frame = link.of('RC_CHANNELS_OVERRIDE')[-1]
    assert 1100 < frame.chan10_raw < 1900 and frame.chan3_raw == 65535
    assert frame.chan11_raw == 0
    bridge.request_enable(False, 1.01)
    bridge.tick(1.05)
    frame = link.of('RC_CHANNELS_OVERRIDE')[-1]
    assert (frame.chan10_raw, frame.chan2_raw, frame.chan11_raw) == (65534, 0, 0)


def test_without_the_out_of_plane_hold_the_roll_channel_stays_with_the_radio():
    bridge, link = flying(out_of_plane_hold=False, failsafe_action='release')
    bridge.tick(1.0)
    assert link.of('RC_CHANNELS_OVERRIDE')[-1].chan1_raw == 65535
    bridge.tick(1.3)
    assert link.of('RC_CHANNELS_OVERRIDE')[-1].chan1_raw == 65535   # nor released


def test_link_loss_is_a_failsafe():
    bridge, link = flying(failsafe_action='release')
    t = 1.0
    while bridge.enabled:
        t += 0.05
        link.inbox = telemetry(t)
        bridge.poll(t)
        bridge.set_command(t, G, 0.0)
        bridge.tick(t)
    assert 'link lost' in bridge.failsafe
    assert t - 0.3 == pytest.approx(2.5, abs=0.051)     # last heartbeat at 0.3


def test_arming_only_on_request_only_with_throttle_at_minimum():
    bridge, link = make()
    link.inbox = [(heartbeat(), None)]
    bridge.poll(0.0)
    for i in range(10):
        bridge.tick(0.05 * i)
    assert all(c.command != 400 for c in link.of('COMMAND_LONG'))
    assert link.of('RC_CHANNELS_OVERRIDE') == []        # nothing driven before a request
    bridge.request_arm(True, 0.5)
    for i in range(10):
        bridge.tick(0.5 + 0.05 * i)
    arms = [m for m in link.of('COMMAND_LONG') if m.command == 400]
    assert arms and arms[0].param1 == 1.0 and arms[0].param2 == 0.0     # never forced
    overrides = link.of('RC_CHANNELS_OVERRIDE')
    assert {o.chan3_raw for o in overrides} == {1100}
    first_arm = link.sent.index(arms[0])
    assert sum(1 for m in link.sent[:first_arm] if m.get_type() == 'RC_CHANNELS_OVERRIDE') >= 4


def test_arm_goes_out_only_after_throttle_min_frames_however_late_the_first_tick():
    bridge, link = make()
    link.inbox = [(heartbeat(), None)]
    bridge.poll(0.0)
    bridge.request_arm(True, 0.0)
    bridge.tick(0.3)                                     # later than ARM_SETTLE
    assert [m.get_type() for m in link.sent if m.get_type() != 'HEARTBEAT'
            and getattr(m, 'command', 0) != 511][:1] == ['RC_CHANNELS_OVERRIDE']
    assert all(m.command != 400 for m in link.of('COMMAND_LONG'))
    for i in range(1, 6):
        bridge.tick(0.3 + 0.05 * i)
    arms = [m for m in link.of('COMMAND_LONG') if m.command == 400]
    first_arm = link.sent.index(arms[0])
    frames = [m for m in link.sent[:first_arm] if m.get_type() == 'RC_CHANNELS_OVERRIDE']
    assert len(frames) == 4 and {f.chan3_raw for f in frames} == {1100}   # 0.2 s of them


def ardupilot_answers(rc_min=1000.0):
    """Return the PARAM_VALUEs of an ArduCopter whose RCn_MIN is ``rc_min`` (SITL's 1000)."""
    answers = {'MOT_THST_HOVER': 0.39, 'ANGLE_MAX': 3000.0, 'ATC_ANGLE_BOOST': 1.0,
               'ACRO_RP_RATE': 360.0, 'ACRO_RP_EXPO': 0.3, 'ACRO_BAL_PITCH': 1.0,
               'ACRO_TRAINER': 2.0, 'ACRO_THR_MID': 0.0}
    for n in (1, 2, 3):
        answers.update({f'RC{n}_MIN': rc_min, f'RC{n}_TRIM': 1500.0, f'RC{n}_MAX': 2000.0,
                        f'RC{n}_DZ': 30.0 if n == 3 else 20.0, f'RC{n}_REVERSED': 0.0})
    return answers


def test_arming_waits_for_the_autopilots_throttle_minimum():
    # An arm before RC3_MIN is read must not send the configured throttle_min (1100): a
    # vehicle whose minimum is 1000 refuses that arm ("throttle too high").
    bridge, link = make(autopilot_params='read', param_timeout=5.0)
    link.inbox = [(heartbeat(), None)]
    bridge.poll(0.0)
    ok, why = bridge.request_arm(True, 0.0)
    assert ok and 'waiting for the autopilot parameters' in why
    for i in range(1, 41):                  # 2 s: longer than ARM_SETTLE and one retry
        bridge.tick(0.05 * i)
    assert link.of('RC_CHANNELS_OVERRIDE') == []
    assert all(m.command != 400 for m in link.of('COMMAND_LONG'))
    assert bridge.state == 'arming'
    link.inbox = [(param_value(k, v), None) for k, v in ardupilot_answers().items()]
    bridge.poll(2.05)
    for i in range(41, 61):                 # arm_timeout counts from the parameters
        bridge.tick(0.05 * i)
    arms = [m for m in link.of('COMMAND_LONG') if m.command == 400]
    assert arms, 'no ARM after the parameters arrived'
    first_arm = link.sent.index(arms[0])
    frames = [m for m in link.sent[:first_arm] if m.get_type() == 'RC_CHANNELS_OVERRIDE']
    assert len(frames) >= 4 and {f.chan3_raw for f in frames} == {1000}


def test_arming_is_refused_with_the_reason_when_the_parameters_never_came():
    bridge, link = make(autopilot_params='read', param_timeout=1.0)
    link.inbox = [(heartbeat(), None)]
    bridge.poll(0.0)
    assert bridge.request_arm(True, 0.0)[0]
    for i in range(1, 30):
        link.inbox = [(heartbeat(), None)]
        bridge.poll(0.05 * i)
        bridge.tick(0.05 * i)
    assert bridge.state == 'idle' and 'MOT_THST_HOVER' in bridge.arm_error
    assert link.of('RC_CHANNELS_OVERRIDE') == []
    assert all(m.command != 400 for m in link.of('COMMAND_LONG'))
    ok, why = bridge.request_arm(True, 1.5)
    assert not ok and 'did not send' in why


def test_arming_is_refused_while_enabled_and_enable_needs_arming():
    bridge, link = flying()
    ok, why = bridge.request_arm(True, 1.0)
    assert not ok and 'disable first' in why
    other, link2 = make()
    link2.inbox = [(heartbeat(), None)] + telemetry(0.0)
    other.poll(0.0)
    other.set_command(0.0, G, 0.0)
    ok, why = other.request_enable(True, 0.0)
    assert not ok and 'not armed' in why


def test_numpy_commands_become_python_floats():
    import numpy as np
    bridge, link = flying()
    assert bridge.set_command(1.05, np.float32(G), np.float32(0.1))
    assert all(type(v) is float for v in bridge.command)
    assert not bridge.set_command(1.05, 'fast', 0.0) and not bridge.set_command(1.05, None, 0)


def test_non_finite_commands_are_dropped():
    bridge, link = flying(failsafe_action='release')
    assert not bridge.set_command(1.01, math.nan, 0.0)
    assert not bridge.set_command(1.01, G, math.inf)
    assert bridge.rejected_commands == 2
    run(bridge, link, 1.05, 1.3)
    assert bridge.state == 'releasing'      # the NaN did not refresh the command


def test_px4_profile_sends_manual_control():
    bridge, link = flying(profile='px4', failsafe_action='release', hover_estimation=False,
                          hover_throttle=0.5, throttle_curve='px4', pitch_mapping='direct',
                          mode=(7 << 16))
    bridge.hover.airborne = True
    bridge.set_command(1.0, G, 0.25)
    assert bridge.tick(1.0).kind == 'manual'
    mc = link.of('MANUAL_CONTROL')[-1]
    assert (mc.target, mc.x, mc.z, mc.r) == (1, 250, 500, 0)
    assert link.of('RC_CHANNELS_OVERRIDE') == []


def test_heartbeat_at_two_hertz_and_stream_requests():
    bridge, link = make(attitude_rate_hz=50.0, position_rate_hz=25.0)
    link.inbox = [(heartbeat(), None)]
    bridge.poll(0.0)
    for i in range(61):
        bridge.tick(0.05 * i)
    # t = 0, 0.5, ..., 3: a single lost one no longer makes FS_GCS_TIMEOUT's 2 s gap
    assert len(link.of('HEARTBEAT')) == 7
    reqs = [(m.param1, m.param2) for m in link.of('COMMAND_LONG') if m.command == 511]
    assert (30.0, 20000.0) in reqs and (32.0, 40000.0) in reqs and (245.0, 500000.0) in reqs


def test_parameters_are_validated_with_reasons():
    config, adapter, _ = configs_from_params({'failsafe_action': 'release'})
    assert config.failsafe_action == 'release' and adapter.mapping.hover_throttle == 0.35
    with pytest.raises(ParamError, match='integer'):
        configs_from_params({'command_timeout': 1})
    with pytest.raises(ParamError, match='not one of'):
        configs_from_params({'failsafe_action': 'hover'})
    with pytest.raises(ParamError, match='trim'):
        configs_from_params({'pitch_trim': 2000})
    with pytest.raises(ParamError, match='ANGLE_MAX'):
        configs_from_params({'pitch_limit': 0.6, 'angle_max': 0.5})
    assert release_frame((3, 12))[2] == 0 and release_frame((3, 12))[11] == 65534


def test_signing_key_from_file_or_environment(tmp_path):
    hex_key = bytes(range(32)).hex()
    path = tmp_path / 'key'
    path.write_text(hex_key + '\n')
    assert load_signing_key(str(path)) == bytes(range(32))
    assert len(load_signing_key(env='K', environ={'K': 'a passphrase'})) == 32
    assert load_signing_key() is None
    with pytest.raises(LinkError, match='not set'):
        load_signing_key(env='K', environ={})
    with pytest.raises(LinkError, match='cannot read'):
        load_signing_key(str(tmp_path / 'missing'))


def distance(cm, system=1):
    return wire(mavlink.MAVLink_distance_sensor_message(
        0, 0, 10000, cm, mavlink.MAV_DISTANCE_SENSOR_LASER, 0,
        mavlink.MAV_SENSOR_ROTATION_PITCH_270, 0), system)


def test_a_range_sensor_is_asked_for_a_few_times_and_kept_while_it_answers():
    bridge, link = make()
    for i in range(400):                                    # 20 s, no sensor
        if i % 20 == 0:
            link.inbox = [(heartbeat(), None)]
            bridge.poll(0.05 * i)
        bridge.tick(0.05 * i)
    asked = [m for m in link.of('COMMAND_LONG') if m.command == 511 and m.param1 == 132.0]
    assert len(asked) == 3 and asked[0].param2 == 50000.0   # 20 Hz, then given up
    # with readings coming, asked no more while they come, again once they stop
    bridge, link = make()
    counts = []
    for i in range(200):
        if i % 20 == 0:
            link.inbox = [(heartbeat(), None)]
        if i < 100:
            link.inbox.append((distance(150), None))
        bridge.poll(0.05 * i)
        bridge.tick(0.05 * i)
        counts.append(len([m for m in link.of('COMMAND_LONG')
                           if m.command == 511 and m.param1 == 132.0]))
    assert counts[100] == 0 and counts[-1] == 3     # streaming: none; silent: three
    assert bridge.adapter.ground.readings == 100
    assert bridge.status(4.95)['ground_range'] == pytest.approx(1.5)   # on /diagnostics
    assert math.isnan(bridge.status(9.95)['ground_range'])
    bridge, link = make(ground_range=False)
    link.inbox = [(heartbeat(), None)]
    bridge.poll(0.0)
    for i in range(100):
        bridge.tick(0.05 * i)
    assert not [m for m in link.of('COMMAND_LONG') if m.command == 511 and m.param1 == 132.0]


@pytest.mark.parametrize('ground_range', [True, False])
def test_near_the_ground_the_range_not_the_ekfs_height_tells_the_hover_estimate(ground_range):
    # PX4 SIH back on the ground after a bounce: EKF2 reads 0.3 m up, the range 0
    bridge, link = make(ground_range=ground_range)
    t, hover = 0.0, bridge.adapter.hover

    def step(down, cm):
        nonlocal t
        link.inbox = telemetry(t, down=down) + [(distance(cm), None)]
        if t == 0.0:
            link.inbox.insert(0, (heartbeat(), ('127.0.0.1', 5760)))
        elif t >= 0.3 and round(t / 0.05) % 10 == 6:
            link.inbox.insert(0, (heartbeat(armed=True), None))
        bridge.poll(t)
        if bridge.enabled:
            bridge.set_command(t, G, 0.0)
        bridge.tick(t)
        t = round(t + 0.05, 6)

    step(0.0, 8)
    assert bridge.request_arm(True, 0.05)[0]
    while t < 1.0:
        step(0.0, 8)
    bridge.set_command(1.0, G, 0.0)
    assert bridge.request_enable(True, t)[0]
    assert bridge.adapter.ground.zero == pytest.approx(0.08)
    hover.airborne, t_air = True, t            # as after a lift-off, then back down
    hover._begin_filter(0.95 * hover.seed, 0.0)
    while t < t_air + 2.5:                     # reland_time: the search runs again
        step(-0.3, 8)
        if t < t_air + 1.0:
            assert hover.phase == 'air'
    if not ground_range:                       # by EKF2's height: in the air
        assert hover.frozen == '' and hover.phase == 'air' and hover.relandings == 0
    else:
        assert hover.phase == 'search' and hover.relandings == 1, bridge.failsafe


def test_a_position_that_leaves_its_velocity_behind_stops_the_bridge_and_refuses_enable():
    # PX4 SIH with its baro and compass lost: EKF2's position ran 5 m/s beyond its velocity
    bridge, link = flying()
    t = 1.0
    while t < 2.0:
        t = round(t + 0.05, 6)
        link.inbox = telemetry(t)
        bridge.poll(t)
        bridge.set_command(t, G, 0.0)
        bridge.tick(t)
    assert bridge.enabled and bridge.estimate.fault == ''
    down = 0.0
    while t < 2.5 and bridge.enabled:
        t, down = round(t + 0.05, 6), down - 0.25        # 5 m/s up, its velocity 0
        link.inbox = telemetry(t, down=down)
        bridge.poll(t)
        bridge.set_command(t, G, 0.0)
        bridge.tick(t)
    assert not bridge.enabled and t <= 2.3
    assert 'position estimate is not believed: the position moved -1.25 m down' \
        in bridge.failsafe
    ok, why = bridge.request_enable(True, t)
    assert not ok and 'not believed' in why
    assert bridge.status(t)['estimate_gap_max'] > 1.0          # on /diagnostics


def read_bridge(answers, **kw):
    """Return a bridge (preflight enforced) whose autopilot answered ``answers``, armed."""
    kw.setdefault('preflight', 'enforce')
    bridge, link = make(autopilot_params='read', param_timeout=2.0, **kw)
    link.inbox = [(heartbeat(armed=True), ('127.0.0.1', 5760))] + telemetry(0.0) \
        + [(param_value(n, v), None) for n, v in answers.items()]
    bridge.poll(0.0)
    for i in range(1, 11):
        t = 0.05 * i
        link.inbox = telemetry(t)
        bridge.poll(t)
        bridge.set_command(t, G, 0.0)
        bridge.tick(t)
    return bridge, link


def test_the_preflight_check_refuses_enable_on_copter_parm_and_says_why():
    bridge, link = read_bridge(dict(ARDUCOPTER_READ, **COPTER_PARM))
    assert bridge.params_ready and bridge.preflight is not None
    ok, why = bridge.request_enable(True, 0.5)
    assert not ok and not bridge.enabled
    for name in ('RC_OVERRIDE_TIME', 'FS_GCS_ENABLE', 'FS_OPTIONS'):
        assert f'preflight: {name}' in why
    assert 'preflight --apply' in why
    status = bridge.status(0.5)
    assert status['preflight'] == 'blocks enable: 3 blocking, 2 warnings (enforce)'
    assert status['preflight_FS_GCS_ENABLE'].startswith('block: FS_GCS_ENABLE 0')
    assert status['preflight_FS_GCS_TIMEOUT'].startswith('warn: ')


def test_the_preflight_check_passes_the_fixed_settings_and_warn_only_reports():
    bridge, _ = read_bridge(dict(ARDUCOPTER_READ, **dict(COPTER_PARM, **FIXES)))
    ok, why = bridge.request_enable(True, 0.5)
    assert ok, why
    assert bridge.status(0.5)['preflight'] == 'ok: 0 blocking, 0 warnings (enforce)'
    bridge, _ = read_bridge(dict(ARDUCOPTER_READ, **COPTER_PARM), preflight='warn')
    ok, why = bridge.request_enable(True, 0.5)
    assert ok, why
    assert bridge.status(0.5)['preflight'].startswith('would block: 3 blocking')


def test_the_gcs_system_id_not_the_bridges_refuses_enable():
    answers = dict(ARDUCOPTER_READ, **dict(COPTER_PARM, **FIXES))
    answers['MAV_GCS_SYSID'] = 1
    bridge, _ = read_bridge(answers)
    ok, why = bridge.request_enable(True, 0.5)
    assert not ok and 'preflight: MAV_GCS_SYSID 1 (wanted 255)' in why


def test_enable_waits_for_the_preflight_parameters_then_judges_what_never_came():
    bridge, link = read_bridge(dict(ARDUCOPTER_READ))      # only the bridge's own
    assert bridge.params_ready and bridge.preflight is None
    ok, why = bridge.request_enable(True, 0.5)
    assert not ok and 'preflight check has not run yet' in why
    # the check asks for its own parameters beside the bridge's
    asked = {m.param_id for m in link.of('PARAM_REQUEST_READ')}
    assert {'RC_OVERRIDE_TIME', 'FS_GCS_ENABLE', 'FLTMODE_CH', 'MAV_GCS_SYSID'} <= asked
    for i in range(11, 60):                                 # param_timeout 2 s
        t = 0.05 * i
        link.inbox = telemetry(t, armed=True)
        bridge.poll(t)
        bridge.set_command(t, G, 0.0)
        bridge.tick(t)
    assert bridge.preflight is not None and not bridge.param_error
    ok, why = bridge.request_enable(True, 3.0)
    assert not ok and 'RC_OVERRIDE_TIME' in why and 'not read' in why


def test_a_blocking_preflight_finding_refuses_arming_too():
    # SITL with MAV_GCS_SYSID 1: armed on ~/arm, though the overrides holding the throttle
    # at minimum were dropped (the autopilot takes no sticks from 255)
    answers = dict(ARDUCOPTER_READ, **dict(COPTER_PARM, **FIXES))
    answers['MAV_GCS_SYSID'] = 1
    bridge, link = make(autopilot_params='read', preflight='enforce')
    link.inbox = [(heartbeat(), ('127.0.0.1', 5760))] + telemetry(0.0) \
        + [(param_value(n, v), None) for n, v in answers.items()]
    bridge.poll(0.0)
    bridge.tick(0.0)
    ok, why = bridge.request_arm(True, 0.05)
    assert not ok and 'preflight: MAV_GCS_SYSID 1' in why and bridge.state == 'idle'
    # asked before the check has run: it waits for it, then gives up without a frame
    bridge, link = make(autopilot_params='read', preflight='enforce')
    link.inbox = [(heartbeat(), ('127.0.0.1', 5760))] + telemetry(0.0)
    bridge.poll(0.0)
    assert bridge.request_arm(True, 0.0)[0] and bridge.state == 'arming'
    link.inbox = [(param_value(n, v), None) for n, v in answers.items()]
    for i in range(1, 10):
        bridge.poll(0.05 * i)
        bridge.tick(0.05 * i)
    assert bridge.state == 'idle' and 'MAV_GCS_SYSID' in bridge.arm_error
    assert link.of('RC_CHANNELS_OVERRIDE') == []
    assert not [m for m in link.of('COMMAND_LONG') if m.command == 400]


def test_a_failsafe_action_changed_at_run_time_is_judged_by_the_check_again():
    bridge, _ = read_bridge(dict(ARDUCOPTER_READ, **dict(COPTER_PARM, **FIXES)))
    assert bridge.request_enable(True, 0.5)[0]
    bridge.request_enable(False, 0.5)
    bridge.reconfigure(dict(bridge.values, failsafe_action='release'))   # nobody on the radio
    ok, why = bridge.request_enable(True, 0.55)
    assert not ok and 'preflight: failsafe_action release (wanted land)' in why
    bridge.reconfigure(dict(bridge.values, failsafe_action='land'))
    assert bridge.status(0.55)['preflight'] == 'ok: 0 blocking, 0 warnings (enforce)'
