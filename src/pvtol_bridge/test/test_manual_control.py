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
The PX4 profile's command paths against a fake link: what PX4's source says it does.

MANUAL_CONTROL through STABILIZED's moving throttle curve (tracked from the thrust PX4
reports in ATTITUDE_TARGET) and ACRO's linear one; PX4's integer parameters, sent
bytewise; the sticks held while LAND is asked; the MANUAL_CONTROL kept alive beside
OFFBOARD's setpoints.  Time is an argument, nothing sleeps.
"""

import os
import pathlib
import struct
import sys

from pvtol_bridge import autopilot
from pvtol_bridge.core import Bridge, configs_from_params
from pvtol_bridge.manual_control import Px4Throttle
import pytest

os.environ.setdefault('MAVLINK20', '1')

from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402, I100


sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

from bridge_fakes import FakeLink, G, wire  # noqa: E402, I100, I202

STABILIZED, ACRO, OFFBOARD = 7 << 16, 5 << 16, 6 << 16
#: What PX4 SITL (main of 2026-03-02) answered, with its PARAM_VALUE types.
PX4_SITL = {'MPC_THR_HOVER': (0.5, 9), 'MPC_MAN_TILT_MAX': (35.0, 9), 'MPC_THR_CURVE': (0, 6),
            'MPC_MANTHR_MIN': (0.08, 9), 'MPC_THR_MAX': (1.0, 9), 'COM_SPOOLUP_TIME': (1.0, 9),
            'MC_ACRO_R_MAX': (100.0, 9), 'MC_ACRO_P_MAX': (100.0, 9),
            'MC_ACRO_Y_MAX': (100.0, 9), 'MC_ACRO_EXPO': (0.0, 9), 'MC_ACRO_SUPEXPO': (0.0, 9),
            'COM_RC_IN_MODE': (1, 6), 'COM_RC_LOSS_T': (0.5, 9), 'NAV_RCL_ACT': (2, 6),
            'COM_RCL_EXCEPT': (0, 6), 'COM_FAIL_ACT_T': (5.0, 9), 'COM_RC_STICK_OV': (30.0, 9),
            'COM_RC_OVERRIDE': (1, 6), 'COM_OF_LOSS_T': (1.0, 9), 'COM_OBL_RC_ACT': (0, 6),
            'MAV_FWDEXTSP': (1, 6)}


def px4_heartbeat(mode, armed=True):
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (128 if armed else 0)
    return wire(mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, base, mode, 4, 3))


def param(name, overrides=None):
    value, kind = (overrides or {}).get(name, PX4_SITL[name])
    field = struct.unpack('<f', struct.pack('<i', value))[0] if kind == 6 else value
    return wire(mavlink.MAVLink_param_value_message(name.encode(), field, kind, 900, 0))


def px4_bridge(mode=STABILIZED, overrides=None, **kw):
    """Return a PX4 bridge that read PX4 SITL's parameters, armed and enabled at t = 1."""
    kw.update(profile='px4', autopilot_params='read', hover_throttle=0.5)
    kw.setdefault('preflight', 'warn')     # PX4_SITL holds the bridge's own parameters only
    config, adapter, values = configs_from_params(kw)
    link = FakeLink()
    bridge = Bridge(config, adapter, link, values)

    def inbox(t, armed):
        ms = int(t * 1000)      # PX4's time_boot_ms: the bridge's clock, boot at 0
        return [(px4_heartbeat(mode, armed), None),
                (wire(mavlink.MAVLink_attitude_message(ms, 0, 0, 0, 0, 0, 0)), None),
                (wire(mavlink.MAVLink_local_position_ned_message(ms, 0, 0, 0, 0, 0, 0)), None)]
    link.inbox = inbox(0.0, False) + [(param(n, overrides), None)
                                      for n in autopilot.wanted('px4', values)]
    bridge.poll(0.0)
    bridge.tick(0.0)
    assert bridge.params_ready, bridge.param_error
    assert bridge.request_arm(True, 0.0)[0]
    t = 0.0
    while bridge.state != 'holding':
        t += 0.05
        link.inbox = inbox(t, t > 0.3)
        bridge.poll(t)
        bridge.tick(t)
        assert t < 1.0
    while t < 1.0:
        t += 0.05
        link.inbox = inbox(t, True)
        bridge.poll(t)
        bridge.tick(t)
    bridge.set_command(1.0, G, 0.0)
    ok, why = bridge.request_enable(True, 1.0)
    assert ok, why
    return bridge, link, inbox


def test_px4_sitls_parameters_arrive_bytewise_and_are_read_as_integers():
    bridge, _, _ = px4_bridge()
    read = bridge.params_read
    assert read['MPC_THR_CURVE'] == 0 and read['COM_RC_IN_MODE'] == 1
    assert read['NAV_RCL_ACT'] == 2 and read['COM_RC_OVERRIDE'] == 1
    assert bridge.values_in_force['angle_max'] == pytest.approx(0.6109, abs=1e-4)   # 35 deg
    assert not bridge.values_in_force['angle_boost']


def test_stabilized_curve_and_its_inverse_are_pxs():
    # mc_att_control throttle_curve: (z 0, m), (500, h), (1000, MPC_THR_MAX)
    t = Px4Throttle({'MPC_THR_HOVER': 0.5, 'MPC_MANTHR_MIN': 0.08}, rate_mode=False,
                    on_ground=False)
    assert t.thrust(0) == pytest.approx(0.08) and t.thrust(500) == pytest.approx(0.5)
    assert t.thrust(250) == pytest.approx(0.29) and t.thrust(750) == pytest.approx(0.75)
    for thrust in (0.1, 0.3, 0.49, 0.5, 0.6, 0.9):
        assert t.thrust(t.stick(thrust)) == pytest.approx(thrust)
    assert t.stick(0.0) == 0.0 and t.stick(1.2) == 1000.0
    ground = Px4Throttle({}, rate_mode=False, on_ground=True)
    assert ground.thrust(375) == pytest.approx(0.375)        # m is 0 on the ground
    acro = Px4Throttle({}, rate_mode=True)
    assert acro.stick(0.49) == pytest.approx(490.0)           # ACRO: z / 1000, no curve


def test_h_is_solved_from_the_thrust_px4_reports():
    # PX4's hover-thrust estimate moved h from MPC_THR_HOVER 0.5 to 0.49 (SIH)
    t = Px4Throttle({'MPC_THR_HOVER': 0.5}, rate_mode=False, on_ground=False)
    truth = Px4Throttle({'MPC_THR_HOVER': 0.49}, rate_mode=False, on_ground=False)
    for z in (480.0, 505.0) * 20:
        t.observe(0.05, z, truth.thrust(z))
    assert t.hover == pytest.approx(0.49, abs=1e-4)
    assert t.stick(0.49) == pytest.approx(500.0, abs=0.5)
    fixed = Px4Throttle({'MPC_THR_HOVER': 0.5, 'MPC_THR_CURVE': 2}, rate_mode=False)
    fixed.observe(0.05, 480.0, 0.3)
    assert fixed.hover == 0.5 and fixed.observed == 0      # MPC_THR_CURVE 2: h is fixed


def test_the_sticks_are_pxs_signs_and_the_thrust_goes_through_its_curve():
    bridge, link, inbox = px4_bridge(hover_estimation=False, pitch_mapping='angle')
    bridge.hover.airborne = True
    bridge.set_command(1.05, G, 0.0)
    link.inbox = inbox(1.05, True)
    bridge.poll(1.05)
    sent = bridge.tick(1.05)
    assert sent.kind == 'manual'
    mc = link.of('MANUAL_CONTROL')[-1]
    # u1 = 1 at the hover parameter 0.5, on the ground m = 0: z 500 gives 0.5
    assert mc.target == 1 and mc.z == 500 and mc.r == 0
    assert link.of('RC_CHANNELS_OVERRIDE') == []
    streams = [c.param1 for c in link.of('COMMAND_LONG') if c.command == 511]
    assert mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET in streams


def test_stabilized_follows_the_hover_thrust_estimate_px4_shows():
    bridge, link, inbox = px4_bridge(hover_estimation=False, pitch_mapping='angle')
    bridge.hover.airborne = True
    truth = Px4Throttle({'MPC_THR_HOVER': 0.47}, rate_mode=False, on_ground=False)
    t, z = 1.0, 500
    while t < 8.0:
        t += 0.05
        sample = wire(mavlink.MAVLink_attitude_target_message(
            int(t * 1000), 0, (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, truth.thrust(z)))
        link.inbox = inbox(t, True) + [(sample, None),
                                       (wire(mavlink.MAVLink_extended_sys_state_message(
                                           0, mavlink.MAV_LANDED_STATE_IN_AIR)), None)]
        bridge.poll(t)
        bridge.set_command(t, G, 0.0)
        bridge.tick(t)
        z = link.of('MANUAL_CONTROL')[-1].z
    status = bridge.sticks.status()
    assert status['px4_throttle_hover'] == pytest.approx(0.47, abs=0.003)
    assert status['px4_throttle_minimum'] == pytest.approx(0.08)      # in the air
    # the thrust asked (u1 = 1 at the seed 0.5) is what PX4 flies: z above mid stick
    assert truth.thrust(z) == pytest.approx(0.5, abs=0.002)


def test_px4_refuses_what_it_would_not_fly():
    with pytest.raises(AssertionError, match='COM_RC_IN_MODE is 0'):
        px4_bridge(overrides={'COM_RC_IN_MODE': (0, 6)})
    with pytest.raises(AssertionError, match='MC_ACRO_EXPO 0.3'):
        px4_bridge(mode=ACRO, overrides={'MC_ACRO_EXPO': (0.3, 9)})


def test_while_land_is_asked_the_sticks_move_slower_than_pxs_override_threshold():
    bridge, link, inbox = px4_bridge(hover_estimation=False, pitch_mapping='direct')
    bridge.hover.airborne = True
    bridge.set_command(1.05, G, -0.5)      # a nose-up stick (direct: u2 / accel_max)
    link.inbox = inbox(1.05, True)
    bridge.poll(1.05)
    bridge.tick(1.05)
    last = link.of('MANUAL_CONTROL')[-1]
    assert last.x == -500 and last.z == 500          # PX4: x positive is nose down
    bridge.request_enable(False, 1.1)
    sticks = []
    for i in range(3, 20):
        t = 1.05 + 0.05 * i
        link.inbox = inbox(t, True)
        bridge.poll(t)
        bridge.tick(t)
        sticks.append(link.of('MANUAL_CONTROL')[-1])
    assert mavlink.MAV_CMD_NAV_LAND in [c.command for c in link.of('COMMAND_LONG')]
    steps = [abs(a.x - b.x) / 1000.0 / 0.05 for a, b in zip(sticks, sticks[1:])]
    assert max(steps) <= 0.1 + 1e-9          # COM_RC_STICK_OV: 0.3 of full scale a second
    assert {s.z for s in sticks} == {500}    # the throttle as last sent


def test_offboard_keeps_manual_control_alive_and_brings_it_to_mid_stick_slowly():
    bridge, link, inbox = px4_bridge(command_interface='attitude_target')
    t, mode = 1.0, STABILIZED
    seen = []
    while t < 9.0:
        t += 0.05
        if [c for c in link.of('COMMAND_LONG') if c.command == 176]:
            mode = OFFBOARD                      # PX4 switched on the first request
        link.inbox = [(px4_heartbeat(mode), None)] + inbox(t, True)[1:]
        bridge.poll(t)
        bridge.set_command(t, G, 0.0)
        bridge.tick(t)
        seen.append((t, mode, link.of('MANUAL_CONTROL')[-1].z))
    assert len(link.of('MANUAL_CONTROL')) >= len(link.of('SET_ATTITUDE_TARGET')) - 1
    assert all(z == 0 for _, m, z in seen if m == STABILIZED)   # on the ground: minimum
    zs = [z for _, _, z in seen]
    assert max(b - a for a, b in zip(zs, zs[1:])) <= 10         # 0.2 of the range a second
    assert zs[-1] == 500                                        # POSCTL's hold on a loss
