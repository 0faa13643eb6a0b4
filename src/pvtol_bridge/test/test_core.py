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
The bridge core against a fake link: watchdogs, arming, failsafes, frames, frames of reference.

Time is an argument, so none of these tests sleeps.
"""

import math
import os

from pvtol_bridge import core
from pvtol_bridge.core import Bridge, BridgeConfig, configs_from_params
from pvtol_bridge.link import LinkError, load_signing_key
from pvtol_bridge.rc_mapping import Channel, RcMapping
from pvtol_control.paramspec import ParamError
import pytest

os.environ.setdefault('MAVLINK20', '1')

from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402, I100

G = 9.80665


class FakeLink:
    """Records what the bridge sends; delivers what the test queues."""

    def __init__(self):
        self.sent = []
        self.inbox = []
        self.pinned = None

    def send(self, message):
        self.sent.append(message)

    def receive(self):
        out, self.inbox = self.inbox, []
        return out

    def pin(self, address):
        self.pinned = address

    def of(self, kind):
        return [m for m in self.sent if m.get_type() == kind]


def wire(message, system=1, component=1):
    """Pack ``message`` as sent by ``system`` and parse it back (so the header is real)."""
    tx = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    rx = mavlink.MAVLink(None)
    return rx.parse_buffer(message.pack(tx))[0]


def heartbeat(armed=False, mode=0, system=1):
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (128 if armed else 0)
    return wire(mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, base, mode, 4, 3),
        system)


def attitude(pitch=0.0, rate=0.0, yaw=0.0, system=1):
    return wire(mavlink.MAVLink_attitude_message(0, 0.0, pitch, yaw, 0.0, rate, 0.0), system)


def position(n, e, d, system=1):
    return wire(mavlink.MAVLink_local_position_ned_message(0, n, e, d, 0.0, 0.0, 0.0), system)


def make(**kw):
    mapping = kw.pop('mapping', RcMapping())
    link = FakeLink()
    return Bridge(BridgeConfig(**kw), mapping, link), link


def flying(**kw):
    """Return a bridge that has locked, armed and enabled at t = 1.0."""
    bridge, link = make(**kw)
    link.inbox = [(heartbeat(), ('127.0.0.1', 5760)), (attitude(), None)]
    bridge.poll(0.0)
    assert bridge.request_arm(True, 0.0)[0]
    for i in range(6):
        bridge.tick(0.05 * i)
    link.inbox = [(heartbeat(armed=True), None)]
    bridge.poll(0.3)
    bridge.tick(0.3)
    assert bridge.state == 'holding'
    bridge.set_command(1.0, G, 0.0)
    ok, why = bridge.request_enable(True, 1.0)
    assert ok, why
    link.sent.clear()
    return bridge, link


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


def test_telemetry_in_the_ros_plane_frame():
    bridge, link = make()
    link.inbox = [(heartbeat(), None), (attitude(pitch=0.1, rate=0.2, yaw=0.5), None),
                  (position(2.0 * math.cos(0.5), 2.0 * math.sin(0.5), -1.0), None)]
    imu, pose = bridge.poll(3.0)
    assert imu.pitch == pytest.approx(-0.1) and imu.pitch_rate == pytest.approx(-0.2)
    assert pose.x == pytest.approx(2.0) and pose.z == pytest.approx(1.0)
    assert pose.pitch == pytest.approx(-0.1) and pose.t == 3.0


def test_yaw_is_held_at_its_value_when_enabled():
    bridge, link = flying()
    link.inbox = [(attitude(yaw=1.0), None), (position(1.0, 0.0, 0.0), None)]
    _, pose = bridge.poll(1.01)
    assert pose.x == pytest.approx(1.0)    # yaw0 = 0 from before enable, not 1.0


def test_overrides_drive_two_channels_and_ignore_the_rest():
    bridge, link = flying()
    bridge.set_command(1.0, G, 0.5)
    sent = bridge.tick(1.0)
    assert sent.kind == 'override'
    frame = link.of('RC_CHANNELS_OVERRIDE')[-1]
    values = [getattr(frame, f'chan{i}_raw') for i in range(1, 19)]
    assert values[1] == 1290 and values[2] in (1515, 1516)
    assert values[0] == values[3] == 65535 and values[4:8] == [65535] * 4
    assert values[8:] == [0] * 10
    assert (frame.target_system, frame.target_component) == (1, 1)


def test_stale_commands_release_within_one_tick_of_the_timeout():
    bridge, link = flying(failsafe_action='release')
    t = 1.0
    while bridge.state == 'driving':
        t += 0.05
        link.inbox = [(heartbeat(armed=True), None)]
        bridge.poll(t)
        bridge.tick(t)
    assert 0.15 < t - 1.0 <= 0.15 + 0.05 + 1e-9
    assert 'stale' in bridge.failsafe and not bridge.enabled
    frame = link.of('RC_CHANNELS_OVERRIDE')[-1]
    assert (frame.chan2_raw, frame.chan3_raw, frame.chan1_raw) == (0, 0, 65535)


def test_a_failsafe_latches_until_a_new_enable():
    bridge, link = flying(failsafe_action='release')
    bridge.tick(1.3)
    assert bridge.state == 'releasing'
    bridge.set_command(1.35, G, 0.0)
    assert bridge.tick(1.35).kind == 'release'


def test_default_land_requests_land_holds_hover_then_releases():
    bridge, link = flying()
    assert bridge.config.failsafe_action == 'land'
    bridge.tick(1.3)
    cmd = link.of('COMMAND_LONG')[-1]
    assert (cmd.command, cmd.param1, cmd.param2) == (176, 1.0, 9.0)
    frame = link.of('RC_CHANNELS_OVERRIDE')[-1]
    assert frame.chan2_raw == 1500 and 1513 <= frame.chan3_raw <= 1517
    link.inbox = [(heartbeat(armed=True, mode=9), None)]
    bridge.poll(1.32)
    assert bridge.tick(1.35).kind == 'release'


def test_extension_channels_use_their_own_ignore_and_release_values():
    mapping = RcMapping(throttle=Channel(10, 1100, 1100, 1900, 30))
    bridge, link = flying(mapping=mapping, failsafe_action='release')
    bridge.tick(1.0)
    frame = link.of('RC_CHANNELS_OVERRIDE')[-1]
    assert 1500 < frame.chan10_raw < 1530 and frame.chan3_raw == 65535
    assert frame.chan11_raw == 0
    bridge.request_enable(False, 1.01)
    bridge.tick(1.05)
    frame = link.of('RC_CHANNELS_OVERRIDE')[-1]
    assert (frame.chan10_raw, frame.chan2_raw, frame.chan11_raw) == (65534, 0, 0)


def test_link_loss_is_a_failsafe():
    bridge, _ = flying(failsafe_action='release')
    t = 1.0
    while bridge.enabled:
        t += 0.05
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
    assert link.of('COMMAND_LONG') == [] or all(
        c.command != 400 for c in link.of('COMMAND_LONG'))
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


def test_arming_is_refused_while_enabled_and_enable_needs_arming():
    bridge, link = flying()
    ok, why = bridge.request_arm(True, 1.0)
    assert not ok and 'disable first' in why
    other, link2 = make()
    link2.inbox = [(heartbeat(), None)]
    other.poll(0.0)
    other.set_command(0.0, G, 0.0)
    ok, why = other.request_enable(True, 0.0)
    assert not ok and 'not armed' in why


def test_non_finite_commands_are_dropped():
    bridge, link = flying(failsafe_action='release')
    assert not bridge.set_command(1.01, math.nan, 0.0)
    assert not bridge.set_command(1.01, G, math.inf)
    assert bridge.rejected_commands == 2
    bridge.tick(1.3)
    assert bridge.state == 'releasing'      # the NaN did not refresh the command


def test_px4_profile_sends_manual_control():
    bridge, link = flying(profile='px4', failsafe_action='release')
    bridge.set_command(1.0, G, 0.25)
    assert bridge.tick(1.0).kind == 'manual'
    mc = link.of('MANUAL_CONTROL')[-1]
    assert (mc.target, mc.x, mc.y, mc.z, mc.r) == (1, 250, 0, 500, 0)
    assert link.of('RC_CHANNELS_OVERRIDE') == []


def test_heartbeat_at_one_hertz_and_stream_requests():
    bridge, link = make(attitude_rate_hz=50.0, position_rate_hz=25.0)
    link.inbox = [(heartbeat(), None)]
    bridge.poll(0.0)
    for i in range(61):
        bridge.tick(0.05 * i)
    assert len(link.of('HEARTBEAT')) == 4      # t = 0, 1, 2, 3
    reqs = [(m.param1, m.param2) for m in link.of('COMMAND_LONG') if m.command == 511]
    assert (30.0, 20000.0) in reqs and (32.0, 40000.0) in reqs


def test_parameters_are_validated_with_reasons():
    config, mapping, _ = configs_from_params({'failsafe_action': 'release'})
    assert config.failsafe_action == 'release' and mapping.hover_throttle == 0.35
    with pytest.raises(ParamError, match='integer'):
        configs_from_params({'command_timeout': 1})
    with pytest.raises(ParamError, match='not one of'):
        configs_from_params({'failsafe_action': 'hover'})
    with pytest.raises(ParamError, match='trim'):
        configs_from_params({'pitch_trim': 2000})
    assert core.release_frame((3, 12))[2] == 0 and core.release_frame((3, 12))[11] == 65534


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
