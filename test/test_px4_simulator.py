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
The vehicle simulator's PX4 (``autopilot: px4``), and the bridge flying it as PX4 SIH.

The simulator is written from PX4's source (``pvtol_sim.px4``) with SIH's airframe and
constants measured on PX4 SITL with SIH, never from the bridge's code; the first tests
hold it to what PX4 SITL did (two acks per mode switch, STABILIZED refused in flight
without the sticks, integers bytewise, the loss rules).  Then the issue's acceptance
(from the ground to (0, 1.5 m), 65 s, then +1 m in x) with the calibration the
command ``pvtol_bridge.calibrate`` wrote on PX4 SIH (config/mavlink_px4_sih.yaml), in
STABILIZED and ACRO (MANUAL_CONTROL) and OFFBOARD (an attitude quaternion, body
rates), with MPC_THR_HOVER 15 % below and above SIH's hover (0.490); then the two
failsafes: commands stopped (AUTO.LAND within 0.5 s) and the pilot's POSCTL from a
second link (the bridge stops at once and asks for no mode).
"""

import dataclasses
import math
import os
import pathlib
import struct
import sys

from pvtol_bridge.core import Bridge, configs_from_params
from pvtol_bridge.link import MavlinkLink
from pvtol_control.nodes.configfiles import find_config
from pvtol_control.nodes.paramspec import load_params_file
from pvtol_sim import px4
from pvtol_sim.figures import failures, flight_figures
from pvtol_sim.mavlink_runner import simulate_mavlink
from pvtol_sim.mavlink_vehicle import make_vehicle, vehicle_params
from pvtol_sim.runner import Scenario
import pytest

os.environ.setdefault('MAVLINK20', '1')

from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402, I100

SIH_HOVER = px4.SIH_AIRFRAME['hover_throttle']
STEP = (65.0, 1.0, 1.5)
G = 9.80665


sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import test_mavlink_loopback as _loopback  # noqa: E402 (beside this file)
from vehicle_links import Inbox  # noqa: E402 (beside this file)


def scenario():
    sc = Scenario.from_file(find_config('paper.yaml'))
    return dataclasses.replace(sc, setpoint=(0.0, 1.5),
                               sim=dataclasses.replace(sc.sim, pitch0=0.0))


def sih_calibration(**changes):
    values = load_params_file(find_config('mavlink_px4_sih.yaml'), 'pvtol_bridge')
    values.pop('url')
    values['hover_seed'] = 0.0             # start from MPC_THR_HOVER, the wrong one
    values.update(changes)
    return values


def from_gcs(message, system=255):
    tx = mavlink.MAVLink(None, srcSystem=system, srcComponent=190)
    return mavlink.MAVLink(None).parse_buffer(message.pack(tx))[0]


class Bench:
    """The simulated PX4 alone, stepped at 20 Hz with what the test sends it."""

    def __init__(self, **overrides):
        values, _ = vehicle_params((), dict({'autopilot': 'px4'}, **overrides))
        self.link = Inbox()
        self.vehicle = make_vehicle(values, scenario().sim, self.link)
        self.t = 0.0
        self.sticks = None           #: (x, y, z, r) streamed while set

    def send(self, message):
        self.link.inbox.append((from_gcs(message), None))

    def command(self, command, *params):
        p = list(params) + [0.0] * (7 - len(params))
        self.send(mavlink.MAVLink_command_long_message(1, 1, command, 0, *p))

    def run(self, seconds):
        for _ in range(int(round(seconds / 0.05))):
            self.t += 0.05
            if self.sticks is not None:
                self.send(mavlink.MAVLink_manual_control_message(1, *self.sticks, 0))
            self.vehicle.poll(self.t)
            self.vehicle.step(self.t)

    def acks(self, command):
        return [a.result for a in self.link.of('COMMAND_ACK') if a.command == command]

    @property
    def mode(self):
        return self.vehicle.mode


def armed_in_stabilized(spool=3.5, climb=None, **overrides):
    """Return a Bench armed in STABILIZED with the sticks low, spooled ``spool`` s.

    ``climb``: then ``climb`` s at 0.7 of the throttle stick (in the air).
    """
    bench = Bench(mode='stabilize', **overrides)
    bench.sticks = (0, 0, 0, 0)
    bench.run(0.5)
    bench.command(400, 1)
    bench.run(spool)
    if climb is not None:
        bench.sticks = (0, 0, 700, 0)
        bench.run(climb)
    return bench


def test_mode_switches_are_acknowledged_twice_and_judged_by_the_heartbeat():
    bench = armed_in_stabilized(spool=0.5)                  # sticks low
    assert bench.vehicle.armed
    bench.sticks = None                                # no sticks: ACRO cannot run
    bench.run(0.6)
    bench.command(176, 1, 5, 0)
    bench.run(0.1)
    assert bench.acks(176) == [0, mavlink.MAV_RESULT_TEMPORARILY_REJECTED]
    assert bench.mode != px4.ACRO
    heartbeat = bench.link.of('HEARTBEAT')[-1]
    assert heartbeat.autopilot == mavlink.MAV_AUTOPILOT_PX4


def test_arming_in_stabilized_needs_the_sticks_and_the_throttle_low():
    bench = Bench(mode='stabilize')
    bench.command(400, 1)
    bench.run(0.1)
    assert not bench.vehicle.armed                     # no MANUAL_CONTROL at all
    bench.sticks = (0, 0, 500, 0)
    bench.run(0.2)
    bench.command(400, 1)
    bench.run(0.1)
    assert not bench.vehicle.armed and 'high throttle' in bench.vehicle.statustexts[-1]
    bench.sticks = (0, 0, 0, 0)
    bench.run(0.2)
    bench.command(400, 1)
    bench.run(0.1)
    assert bench.vehicle.armed


def test_integers_are_sent_bytewise_as_px4_does():
    bench = Bench()
    for name in ('MPC_THR_CURVE', 'COM_RC_IN_MODE', 'MPC_THR_HOVER'):
        bench.send(mavlink.MAVLink_param_request_read_message(1, 1, name.encode(), -1))
    bench.run(0.05)
    got = {p.param_id: p for p in bench.link.of('PARAM_VALUE')}
    assert got['MPC_THR_HOVER'].param_type == 9 and got['MPC_THR_HOVER'].param_value == 0.5
    rc_in = got['COM_RC_IN_MODE']
    assert rc_in.param_type == 6 and rc_in.param_value != 1.0      # 1.4e-45, not 1.0
    assert struct.unpack('<i', struct.pack('<f', rc_in.param_value))[0] == 1


def test_the_stabilized_curve_moves_to_the_hover_thrust_estimate_above_one_metre():
    bench = armed_in_stabilized(mpc_thr_hover=0.42)         # spooled up
    copter = bench.vehicle.copter
    bench.sticks = (0, 0, 500, 0)
    bench.run(0.2)
    assert copter.output == pytest.approx(0.42, abs=0.01)         # mid stick: h
    bench.sticks = (0, 0, 700, 0)
    while bench.vehicle.plant.ros_state()[2] < 1.0:
        bench.run(0.05)
    bench.sticks = (0, 0, 500, 0)
    bench.run(12.0)
    assert copter.centre.value == pytest.approx(SIH_HOVER, abs=0.01)   # its estimate
    assert copter.minimum.value == pytest.approx(0.08)                 # in the air


def test_rc_loss_holds_five_seconds_then_returns_and_land_only_warns():
    bench = armed_in_stabilized(climb=3.0)                  # in the air
    bench.sticks = None
    bench.run(0.45)
    assert bench.mode == px4.STABILIZED                # COM_RC_LOSS_T 0.5 s
    bench.run(0.15)
    assert bench.mode == px4.LOITER
    assert 'Failsafe activated: entering Hold for 5 seconds' in bench.vehicle.statustexts
    bench.run(4.8)
    assert bench.mode == px4.LOITER
    bench.run(0.3)
    assert bench.mode == px4.RTL                       # NAV_RCL_ACT 2


def test_offboard_needs_its_stream_and_falls_back_to_posctl_with_the_sticks():
    bench = armed_in_stabilized(spool=0.5)
    bench.command(176, 1, 6, 0)
    bench.run(0.1)
    assert bench.acks(176)[-1] == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    setpoint = mavlink.MAVLink_set_attitude_target_message(
        0, 1, 1, 0b111, (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, 0.0)
    for _ in range(6):
        bench.send(setpoint)
        bench.run(0.05)
    bench.command(176, 1, 6, 0)
    bench.run(0.1)
    assert bench.acks(176)[-2:] == [0, 0] and bench.mode == px4.OFFBOARD
    wrong = mavlink.MAVLink_set_attitude_target_message(
        0, 1, 2, 0b111, (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, 0.3)   # component 2
    bench.send(wrong)
    bench.run(0.9)
    assert bench.mode == px4.OFFBOARD                  # COM_OF_LOSS_T 1 s
    bench.run(0.2)
    assert bench.mode == px4.POSCTL                    # COM_OBL_RC_ACT 0, sticks alive


def test_moving_sticks_in_auto_land_are_the_pilot_taking_over():
    bench = armed_in_stabilized(climb=3.0)
    bench.command(21)                                  # NAV_LAND
    bench.run(0.5)
    assert bench.mode == px4.LAND
    bench.sticks = (0, 0, 695, 0)                      # 0.01 of the range in a tick
    bench.run(0.5)
    assert bench.mode == px4.LAND
    bench.sticks = (0, 300, 695, 0)                    # 0.3 at once: the pilot
    bench.run(0.2)
    assert bench.mode == px4.POSCTL


def fly(bridge_values, vehicle_values, duration=95.0, steps=(STEP,), flight_mode='stabilize'):
    sc = scenario()
    rows, bridge, vehicle = simulate_mavlink(sc, duration, bridge_values, vehicle_values,
                                             realtime=False, setpoint_steps=steps,
                                             flight_mode=flight_mode)
    return flight_figures(rows, sc.setpoint, steps), rows, bridge, vehicle


@pytest.mark.parametrize('mode', ['stabilize', 'acro'])
@pytest.mark.parametrize('wrong', [-0.15, 0.15])
def test_manual_control_flies_the_acceptance_with_mpc_thr_hover_wrong(mode, wrong):
    hover_param = SIH_HOVER * (1.0 + wrong)
    figures, rows, bridge, vehicle = fly(sih_calibration(),
                                         {'autopilot': 'px4', 'mpc_thr_hover': hover_param},
                                         flight_mode=mode)
    print(f'px4 {mode} MPC_THR_HOVER {hover_param:.3f}:',
          {k: round(v, 4) for k, v in figures.items()})
    assert not failures(figures), failures(figures)
    assert figures['hover_estimate'] == pytest.approx(SIH_HOVER, rel=0.01)
    assert vehicle.failsafe == ''                      # no PX4 failsafe in the flight
    assert vehicle.accepted_overrides == 0             # MANUAL_CONTROL only
    # SIH's range sensor, asked at 20 Hz: the ground band and lift-off went by it
    ground = bridge.adapter.ground
    assert ground.zero == pytest.approx(0.0, abs=0.01) and ground.readings > 0.9 * 20 * 95
    assert 'Failsafe activated: entering Hold for 5 seconds' not in vehicle.statustexts


def test_px4s_velocity_error_pushes_it_across_without_the_velocity_window():
    # SIH's EKF2 velocity off by 0.25 m/s over 3.5 s (measured): fed to the out-of-plane
    # hold and the wind estimate it moved the vehicle metres (SITL: 1.5-2.0 m across)
    figures, rows, bridge, vehicle = fly(sih_calibration(velocity_window=0.0),
                                         {'autopilot': 'px4'})
    print('px4 STABILIZED without velocity_window:',
          {k: round(v, 4) for k, v in figures.items()})
    assert figures['drift_y'] > 1.0 and figures['step_error'] > 0.2


@pytest.mark.parametrize('mapping', ['angle', 'rate'])
@pytest.mark.parametrize('wrong', [-0.15, 0.15])
def test_offboard_flies_the_acceptance_with_mpc_thr_hover_wrong(mapping, wrong):
    hover_param = SIH_HOVER * (1.0 + wrong)
    # PX4 as it boots: its COM_OBL_RC_ACT 0 (Position) blocks OFFBOARD in the preflight
    # check (test_preflight_vehicle); here the bridge's own flight, the finding reported
    values = sih_calibration(command_interface='attitude_target', pitch_mapping=mapping,
                             preflight='warn')
    figures, rows, bridge, vehicle = fly(values, {'autopilot': 'px4',
                                                  'mpc_thr_hover': hover_param})
    print(f'px4 OFFBOARD {mapping} MPC_THR_HOVER {hover_param:.3f}:',
          {k: round(v, 4) for k, v in figures.items()})
    assert not failures(figures), failures(figures)
    assert figures['hover_estimate'] == pytest.approx(SIH_HOVER, rel=0.01)
    assert vehicle.failsafe == ''
    denied = [c for c in vehicle.commands if c[1] == 176 and c[2] != 0]
    assert denied == []                 # the stream ran before OFFBOARD was asked for
    assert vehicle.copter.attitude_targets >= 95 * 20 - 30
    assert vehicle.mode == px4.LAND     # the run ends with the failsafe: AUTO.LAND


@pytest.mark.parametrize('interface', ['rc_override', 'attitude_target'])
def test_commands_stop_and_px4_is_in_auto_land_within_half_a_second(interface):
    bridge, vehicle = _loopback.pair({'autopilot': 'px4'}, dict(    # (preflight: as above)
        sih_calibration(command_interface=interface, preflight='warn'), url='udpin:127.0.0.1:0'))
    try:
        t = _loopback.armed_and_enabled(bridge, vehicle)
        t = _loopback.run_until(bridge, vehicle, t, t + 30.0,
                                lambda t: bridge.hover.airborne and not bridge.hover.arresting)
        t = _loopback.run_until(bridge, vehicle, t, t + 3.0, lambda t: False)
        last_command = bridge.command[0]
        t = _loopback.run_until(bridge, vehicle, t, t + 1.0, lambda t: vehicle.mode == px4.LAND,
                                command=False)
        assert vehicle.mode == px4.LAND and 'stale' in bridge.failsafe
        assert t - last_command <= 0.5
        t = _loopback.run_until(bridge, vehicle, t, t + 30.0, lambda t: not vehicle.armed,
                                command=False)
        assert not vehicle.armed and vehicle.plant.ros_state()[2] < 0.05   # landed
        assert vehicle.failsafe in ('', 'rc')          # RC loss in AUTO.LAND: a warning
        assert vehicle.mode == px4.LAND
    finally:
        _loopback.close(bridge, vehicle)


def test_the_pilots_posctl_from_a_second_link_ends_the_bridges_control_at_once():
    bridge, vehicle = _loopback.pair({'autopilot': 'px4'}, dict(
        sih_calibration(), url='udpin:127.0.0.1:0'))
    pilot = None
    try:
        t = _loopback.armed_and_enabled(bridge, vehicle)
        # the vehicle's udpout socket has its port once it has sent (not before pair returns)
        pilot = MavlinkLink(f'udpout:127.0.0.1:{vehicle.link.local_port}', 254, 190)
        t = _loopback.run_until(bridge, vehicle, t, t + 30.0,
                                lambda t: bridge.hover.airborne and not bridge.hover.arresting)
        t = _loopback.run_until(bridge, vehicle, t, t + 2.0, lambda t: False)
        # the pilot's ground station (system 254) asks for POSCTL; the sticks run: taken
        pilot.send(mavlink.MAVLink_command_long_message(1, 1, 176, 0, 1, 3, 0, 0, 0, 0, 0))
        t = _loopback.run_until(bridge, vehicle, t, t + 0.5, lambda t: vehicle.mode == px4.POSCTL)
        assert vehicle.mode == px4.POSCTL
        asked = len([c for c in vehicle.commands if c[1] == 176])
        t = _loopback.run_until(bridge, vehicle, t, t + 1.5,
                                lambda t: bridge.custom_mode == px4.POSCTL)   # its heartbeat
        assert not bridge.enabled and 'POSCTL' in bridge.failsafe
        sent = bridge.tick(t + 0.05)                   # the next period sends nothing
        assert sent.kind == 'none'
        t = _loopback.run_until(bridge, vehicle, t, t + 3.0, lambda t: False)
        assert len([c for c in vehicle.commands if c[1] == 176]) == asked   # no mode asked
    finally:
        if pilot is not None:
            pilot.close()
        _loopback.close(bridge, vehicle)


def test_the_bridge_core_reads_the_simulators_parameters_as_px4s():
    values, _ = vehicle_params((), {'autopilot': 'px4'})
    config, adapter, merged = configs_from_params(dict(sih_calibration(), url='udpin:x:1'))
    assert config.profile == 'px4'
    assert math.isclose(merged['angle_max'], math.radians(35.0), rel_tol=1e-6)
    assert Bridge is not None and values['hover_throttle'] == SIH_HOVER


@pytest.mark.parametrize('profile, custom_mode', [('ardupilot', 0), ('px4', 7 << 16)])
def test_the_airborne_start_knows_stabilize_by_each_autopilots_mode_number(profile,
                                                                           custom_mode):
    from types import SimpleNamespace
    from pvtol_sim.mavlink_runner import _flying, IN_AIR
    bridge = SimpleNamespace(armed=True, landed_state=IN_AIR, custom_mode=custom_mode,
                             config=SimpleNamespace(profile=profile))
    assert _flying(bridge, 'STABILIZE')                 # PX4 calls it STABILIZED
    assert not _flying(bridge, 'ACRO')
    bridge.landed_state = IN_AIR - 1                    # on the ground: not yet
    assert not _flying(bridge, 'STABILIZE')


def test_the_ahrs_pitch_wanders_as_px4_sihs_ekf2_did():
    # EKF2's pitch against SIH's truth: 0.46-0.82 degrees std, correlated over 8-11 s
    import random
    from pvtol_sim.airframe import Body
    from pvtol_sim.mavlink_vehicle import VehicleConfig
    from pvtol_sim.plant import SimConfig
    config = VehicleConfig(ahrs_pitch_bias_deg=-1.5, ahrs_pitch_wander_deg=0.6,
                           ahrs_wander_tc=10.0)
    body, h = Body(config, SimConfig(pitch0=0.0), random.Random(3)), 0.05
    errors = []
    for _ in range(40000):                             # 2000 s, 200 correlation times
        body._wander_step(h)
        errors.append(math.degrees(body.ahrs_attitude()[1]) + 1.5)
    mean = sum(errors) / len(errors)
    std = math.sqrt(sum((e - mean) ** 2 for e in errors) / len(errors))
    lag = int(10.0 / h)
    corr = sum((a - mean) * (b - mean) for a, b in zip(errors, errors[lag:])) / (
        (len(errors) - lag) * std * std)
    assert abs(mean) < 0.2 and std == pytest.approx(0.6, rel=0.2)
    assert corr == pytest.approx(math.exp(-1.0), abs=0.15)
    still = Body(VehicleConfig(ahrs_pitch_bias_deg=-1.5), SimConfig(pitch0=0.0),
                 random.Random(3))
    still._wander_step(h)
    assert math.degrees(still.ahrs_attitude()[1]) == pytest.approx(-1.5)   # SITL: no wander
