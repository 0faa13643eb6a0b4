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

"""Bridge core and MAVLink vehicle simulator over real UDP on loopback (127.0.0.1 only)."""

import dataclasses
import math
import os
import random
import socket
import threading
import time

from hypothesis import given, HealthCheck, settings, strategies as st
from pvtol_bridge.link import MavlinkLink
from pvtol_control.nodes.configfiles import find_config
from pvtol_sim.mavlink_runner import make_bridge, simulate_mavlink
from pvtol_sim.mavlink_vehicle import make_vehicle, vehicle_params
from pvtol_sim.runner import Scenario
import pytest

os.environ.setdefault('MAVLINK20', '1')

from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402, I100

G = 9.80665
KEY_ENV = 'PVTOL_TEST_MAVLINK_KEY'


def paper():
    return Scenario.from_file(find_config('paper.yaml'))


def from_the_ground():
    """Return the real-autopilot flight: on the ground, level, to (0, 1.5 m)."""
    sc = paper()
    return dataclasses.replace(sc, setpoint=(0.0, 1.5),
                               sim=dataclasses.replace(sc.sim, pitch0=0.0))


def free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def pair(vehicle_overrides=None, bridge_overrides=None, scenario=None):
    """Return a bridge (udpin, free port) and a vehicle (udpout to it), not yet talking."""
    bridge = make_bridge(dict({'url': 'udpin:127.0.0.1:0'}, **(bridge_overrides or {})))
    values, _ = vehicle_params((), dict(
        {'url': f'udpout:127.0.0.1:{bridge.link.local_port}'}, **(vehicle_overrides or {})))
    vehicle = make_vehicle(values, (scenario or from_the_ground()).sim)
    return bridge, vehicle


def run_until(bridge, vehicle, t, stop, done, command=True, realtime=False, u1=1.0):
    """Step both ends at 400 Hz from t until done(t) or stop; the bridge ticks at 20 Hz."""
    start = time.monotonic()
    i = 0
    t0 = t
    while t < stop and not done(t):
        i += 1
        t = t0 + i * 0.0025
        if realtime:
            time.sleep(max(0.0, start + i * 0.0025 - time.monotonic()))
        vehicle.poll(t)
        vehicle.step(t)
        bridge.poll(t)
        if i % 20 == 0:
            if command:
                bridge.set_command(t, G * u1, 0.0)
            bridge.tick(t)
    return t


def armed_and_enabled(bridge, vehicle, realtime=False):
    t = run_until(bridge, vehicle, 0.0, 5.0, lambda t: bridge.link_up(t)
                  and bridge.telemetry_fresh(t) and bridge.checked, realtime=realtime)
    assert bridge.request_arm(True, t)[0]
    t = run_until(bridge, vehicle, t, 10.0, lambda t: bridge.state == 'holding',
                  realtime=realtime)
    assert vehicle.armed
    bridge.set_command(t, G, 0.0)
    ok, why = bridge.request_enable(True, t)
    assert ok, why
    return t


def close(*things):
    for thing in things:
        getattr(thing, 'link', thing).close()


def test_closed_loop_through_mavlink_takes_off_and_holds_the_setpoint():
    sc = from_the_ground()
    rows, bridge, vehicle = simulate_mavlink(sc, 60.0, realtime=False)
    assert abs(rows['z'][-1] - 1.5) < 0.05 and max(rows['z']) < 2.0
    assert abs(rows['x'][-1]) < 0.3 and abs(math.degrees(rows['pitch'][-1])) < 0.5
    assert bridge.hover.phase == 'idle' and vehicle.mode == 9     # landing after the run
    assert vehicle.accepted_overrides == pytest.approx(60 * 20, abs=30)
    assert vehicle.rejected_overrides == 0
    assert vehicle.param_requests >= 20                            # its parameters were read


def test_overrides_from_system_255_at_20_hz_with_untouched_channels_at_ignore():
    rows, bridge, vehicle = simulate_mavlink(from_the_ground(), 2.0, realtime=True)
    log = [entry for entry in vehicle.override_log if entry[2][2] not in (0, 1000)]
    assert log and {sender for _, sender, _ in log} == {255}
    times = [t for t, _, _ in log]
    rate = (len(times) - 1) / (times[-1] - times[0])
    assert 18.0 <= rate <= 22.0, rate
    gaps = [b - a for a, b in zip(times, times[1:])]
    assert max(gaps) < 0.12
    for _, _, values in log:
        assert values[3:8] == (65535,) * 5 and values[8:] == (0,) * 10
        assert all(1000 <= v <= 2000 for v in values[:3])    # roll, pitch, throttle driven


@pytest.mark.parametrize('interface', ['rc_override', 'attitude_target'])
def test_commands_stop_failsafe_reaches_the_vehicle_within_250_ms(interface):
    if interface == 'attitude_target':
        bridge, vehicle = pair({'guid_options': 8, 'fs_options': 4},
                               {'command_interface': interface})
    else:
        bridge, vehicle = pair()
    try:
        t = enabled_at = armed_and_enabled(bridge, vehicle)
        t = run_until(bridge, vehicle, t, t + 30.0, lambda t: bridge.hover.airborne)
        t = run_until(bridge, vehicle, t, t + 3.0, lambda t: False)      # in the air
        t = run_until(bridge, vehicle, t, t + 0.5, lambda t: False, realtime=True)
        last_command = bridge.command[0]
        wall_last = time.monotonic()
        t = run_until(bridge, vehicle, t, t + 1.0, lambda t: vehicle.mode == 9,
                      command=False, realtime=True)
        latency = time.monotonic() - wall_last
        assert vehicle.mode == 9 and 'stale' in bridge.failsafe
        assert t - last_command <= 0.25 and latency <= 0.25, (t - last_command, latency)
        if interface == 'attitude_target':                # no stick moved after enable
            assert vehicle.copter.attitude_targets > 50
            log = [values[:3] for at, _, values in vehicle.override_log if at >= enabled_at]
            handed_back = log.index((0, 0, 0))           # at enable, with the last hold
            assert handed_back <= 1 and set(log[handed_back:]) == {(0, 0, 0)}
    finally:
        close(bridge, vehicle)


def test_arming_interlock_refuses_throttle_high():
    bridge, vehicle = pair()
    try:
        run_until(bridge, vehicle, 0.0, 2.0, lambda t: bridge.link_up(t))
        target = bridge.link.conn
        values = [65535] * 8 + [0] * 10
        values[2] = 1600
        target.mav.rc_channels_override_send(1, 1, *values)
        vehicle.poll(1.0)
        vehicle.step(1.05)          # the firmware reads the override rc_latency later
        target.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        vehicle.poll(1.05)
        assert not vehicle.armed and 'Arm: Throttle too high' in vehicle.statustexts
        values[2] = 1000
        target.mav.rc_channels_override_send(1, 1, *values)
        vehicle.poll(1.1)
        vehicle.step(1.15)
        target.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        vehicle.poll(1.15)
        assert vehicle.armed
        results = [r for _, c, r in vehicle.commands if c == 400]
        assert results[0] == mavlink.MAV_RESULT_DENIED
        assert results[-1] == mavlink.MAV_RESULT_ACCEPTED
    finally:
        close(bridge, vehicle)


def test_foreign_system_ids_are_ignored_both_ways():
    bridge, vehicle = pair()
    try:
        run_until(bridge, vehicle, 0.0, 2.0, lambda t: bridge.link_up(t))
        port = bridge.link.local_port
        intruder = MavlinkLink(f'udpout:127.0.0.1:{port}', 42, 1)
        intruder.send(mavlink.MAVLink_heartbeat_message(2, 3, 128, 9, 4, 3))
        intruder.send(mavlink.MAVLink_attitude_message(0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0))
        time.sleep(0.02)
        samples = bridge.poll(3.0)
        assert samples == [] and bridge.foreign_messages == 2 and not bridge.armed
        vehicle_port = free_port()
        values, _ = vehicle_params((), {'url': f'udpin:127.0.0.1:{vehicle_port}'})
        lone = make_vehicle(values, paper().sim)
        rogue = MavlinkLink(f'udpout:127.0.0.1:{vehicle_port}', 42, 190)
        rogue.send(mavlink.MAVLink_rc_channels_override_message(
            1, 1, 1500, 1500, 1500, 65535, 65535, 65535, 65535, 65535, *([0] * 10)))
        time.sleep(0.02)
        lone.poll(0.0)
        assert (lone.accepted_overrides, lone.rejected_overrides) == (0, 1)
        assert lone.rc(3, 1.0) is None
        close(intruder, lone, rogue)
    finally:
        close(bridge, vehicle)


def _message_id(data):
    """Return the MAVLink message id of a datagram (v2 or v1), or -1."""
    if len(data) >= 10 and data[0] == 0xFD:
        return int.from_bytes(data[7:10], 'little')
    if len(data) >= 6 and data[0] == 0xFE:
        return data[5]
    return -1


class LossyRelay(threading.Thread):
    """
    A UDP relay on loopback that drops ``loss`` of the datagrams and delays the rest.

    Each message kind draws its drops from a generator of its own (seeded), so which
    heartbeats are lost does not depend on how much other traffic went before them.
    """

    def __init__(self, target_port, loss=0.2, jitter=0.03, seed=1):
        super().__init__(daemon=True)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(('127.0.0.1', 0))
        self.sock.settimeout(0.002)
        self.port = self.sock.getsockname()[1]
        self.target = ('127.0.0.1', target_port)
        self.loss, self.jitter = loss, jitter
        self.seed = seed
        self.rngs = {}
        self.rng = random.Random(seed)
        self.other = None
        self.running = True
        self.queue = []
        self.dropped = self.passed = 0

    def run(self):
        while self.running:
            try:
                data, addr = self.sock.recvfrom(65535)
                if addr != self.target:
                    self.other = addr
                dest = self.other if addr == self.target else self.target
                if dest is not None:
                    kind = _message_id(data)
                    rng = self.rngs.setdefault(kind, random.Random(self.seed * 100003 + kind))
                    if rng.random() < self.loss:
                        self.dropped += 1
                    else:
                        self.passed += 1
                        self.queue.append((time.monotonic() + self.rng.uniform(0, self.jitter),
                                           data, dest))
            except (socket.timeout, OSError):
                pass
            now = time.monotonic()
            due = [q for q in self.queue if q[0] <= now]
            self.queue = [q for q in self.queue if q[0] > now]
            for _, data, dest in due:
                self.sock.sendto(data, dest)

    def stop(self):
        self.running = False
        self.join(1.0)
        self.sock.close()


def test_lossy_relay_with_jitter_still_flies():
    bridge_port = free_port()
    relay = LossyRelay(bridge_port)
    relay.start()
    try:
        # a calibrated seed and a short search, so it is in the air within the 8 s; at 20 %
        # loss two heartbeats in a row (1 Hz) go missing in one run out of four, so the
        # link watchdog is given four of them (make stress measures it on its own)
        rows, bridge, vehicle = simulate_mavlink(
            from_the_ground(), 8.0,
            bridge_values={'url': f'udpin:127.0.0.1:{bridge_port}', 'hover_seed': 0.361,
                           'hover_search_start': 0.95, 'link_timeout': 4.5},
            vehicle_values={'url': f'udpout:127.0.0.1:{relay.port}'}, realtime=True)
    finally:
        relay.stop()
    assert relay.dropped > 0.1 * (relay.dropped + relay.passed)
    assert bridge.failsafe in (None, 'disabled by request', 'shutdown')
    assert rows['z'][-1] > 0.5 and max(rows['z']) < 2.0       # took off, no leap
    assert max(abs(math.degrees(p)) for p in rows['pitch']) < 2.0
    assert max(abs(x) for x in rows['x']) < 0.2


def test_with_signing_unsigned_frames_change_nothing(monkeypatch):
    monkeypatch.setenv(KEY_ENV, 'correct horse battery staple')
    sc = from_the_ground()
    rows, bridge, vehicle = simulate_mavlink(sc, 25.0, bridge_values={'signing_key_env': KEY_ENV},
                                             realtime=False)
    assert vehicle.link.signing and bridge.link.signing
    assert rows['z'][-1] > 0.5 and vehicle.accepted_overrides >= 25 * 20 - 5
    port = free_port()
    values, _ = vehicle_params((), {'url': f'udpin:127.0.0.1:{port}', 'signing_key_env': KEY_ENV})
    signed = make_vehicle(values, sc.sim)
    unsigned = MavlinkLink(f'udpout:127.0.0.1:{port}', 255, 190)
    try:
        low = [65535] * 8 + [0] * 10
        low[2] = 1100
        unsigned.send(mavlink.MAVLink_rc_channels_override_message(1, 1, *low))
        unsigned.send(mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
        unsigned.send(mavlink.MAVLink_command_long_message(1, 1, 176, 0, 1, 9, 0, 0, 0, 0, 0))
        time.sleep(0.02)
        signed.poll(0.0)
        assert signed.accepted_overrides == 0 and signed.commands == []
        assert not signed.armed and signed.mode == 0 and signed.link.bad_frames == 3
    finally:
        close(signed, unsigned)


def _frames():
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    msgs = [mavlink.MAVLink_rc_channels_override_message(
                1, 1, 1500, 1500, 1500, 65535, 65535, 65535, 65535, 65535, *([0] * 10)),
            mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0),
            mavlink.MAVLink_heartbeat_message(2, 3, 128, 0, 4, 3),
            mavlink.MAVLink_attitude_message(0, 0.0, 0.1, 0.0, 0.0, 0.1, 0.0)]
    return [m.pack(mav) for m in msgs]


FRAMES = _frames()


@pytest.fixture(scope='module')
def fuzz_pair():
    bridge, vehicle = pair()
    vehicle_port = free_port()
    values, _ = vehicle_params((), {'url': f'udpin:127.0.0.1:{vehicle_port}'})
    target = make_vehicle(values, paper().sim)
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    run_until(bridge, vehicle, 0.0, 2.0, lambda t: bridge.link_up(t))
    yield bridge, target, sender, vehicle_port
    sender.close()
    close(bridge, vehicle, target)


@settings(max_examples=150, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.one_of(st.binary(max_size=300),
                 st.tuples(st.sampled_from(FRAMES), st.integers(0, 60), st.binary(max_size=4))
                 .map(lambda f: f[0][:f[1]] + f[2]),
                 st.tuples(st.sampled_from(FRAMES), st.integers(0, 59), st.integers(0, 255))
                 .map(lambda f: f[0][:f[1]] + bytes([f[2]]) + f[0][f[1] + 1:])))
def test_random_and_truncated_frames_crash_nothing(fuzz_pair, data):
    bridge, target, sender, vehicle_port = fuzz_pair
    sender.sendto(data, ('127.0.0.1', vehicle_port))
    sender.sendto(data, ('127.0.0.1', bridge.link.local_port))
    time.sleep(0.001)
    target.poll(1.0)
    target.step(1.0)
    for sample in bridge.poll(1.0):
        assert all(v == v and abs(v) != float('inf') for v in sample)
    assert bridge.tick(1.0).kind in ('none', 'override', 'release')


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(width=32, allow_nan=True, allow_infinity=True),
                min_size=6, max_size=6))
def test_non_finite_telemetry_never_becomes_a_sample(values):
    from pvtol_bridge.core import Bridge, configs_from_params

    class Quiet:

        def send(self, message):
            pass

        def receive(self):
            return []

    config, adapter, merged = configs_from_params({})
    core = Bridge(config, adapter, Quiet(), merged)
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    rx = mavlink.MAVLink(None)

    def wire(m):
        return rx.parse_buffer(m.pack(mav))[0]

    core.handle(wire(mavlink.MAVLink_heartbeat_message(2, 3, 0, 0, 4, 3)), None, 0.0)
    a, b, c, d, e, f = values
    for msg in (mavlink.MAVLink_attitude_message(0, a, b, c, d, e, f),
                mavlink.MAVLink_attitude_message(0, 0.0, 0.1, 0.0, 0.0, 0.1, 0.0),
                mavlink.MAVLink_local_position_ned_message(0, a, b, c, d, e, f)):
        sample = core.handle(wire(msg), None, 1.0)
        if sample is not None:
            assert all(v == v and abs(v) != float('inf') for v in sample)


def test_config_files_validate():
    from pvtol_bridge.core import configs_from_params
    from pvtol_bridge.params import BRIDGE_PARAMS
    from pvtol_control.nodes.paramspec import load_params_file
    for name, profile in (('mavlink_ardupilot.yaml', 'ardupilot'), ('mavlink_px4.yaml', 'px4'),
                          ('mavlink_ardupilot_sitl.yaml', 'ardupilot')):
        values = load_params_file(find_config(name), 'pvtol_bridge', BRIDGE_PARAMS)
        assert configs_from_params(values)[0].profile == profile
    sitl = load_params_file(find_config('mavlink_ardupilot_sitl.yaml'), 'pvtol_bridge')
    for calibrated in ('angle_lead1', 'angle_lead2', 'rate_lead', 'hover_pitch', 'hover_roll',
                       'hover_seed', 'vertical_drag'):
        assert calibrated in sitl, calibrated
    values, sim = vehicle_params((find_config('mavlink_ardupilot.yaml'),))
    assert values['gcs_system_id'] == 255 and values['mot_thst_hover'] == 0.39


def test_command_line_mavlink_backend_prints_the_summary(tmp_path, capsys):
    from pvtol_sim.__main__ import main
    rc = main(['--backend', 'mavlink', '--duration', '1.0', '--no-plot',
               '--csv', str(tmp_path / 'm.csv')])
    assert rc == 0
    out = capsys.readouterr().out
    assert '"final_z"' in out and '"flight"' in out
    header = (tmp_path / 'm.csv').read_text().splitlines()[0]
    assert header.startswith('t,x,z') and header.endswith(
        'throttle_pwm,pitch_pwm,roll_pwm,hover,attitude_pitch,wind_along,wind_across,driving,'
        'mode,autopilot_vx,truth_pitch')


def test_a_flight_the_bridge_stops_keeps_its_rows_until_then(tmp_path, monkeypatch, capsys):
    from pvtol_bridge.flight import FlightStopped
    from pvtol_sim import __main__ as cli
    from pvtol_sim import ardupilot

    def pilot(t, vehicle, now):          # the pilot's LOITER at 8 s ends the bridge's control
        if t >= 8.0:
            vehicle.firmware.set_mode(ardupilot.LOITER, 'RC')

    with pytest.raises(FlightStopped, match='stopped driving at t = ') as stopped:
        simulate_mavlink(from_the_ground(), 30.0, realtime=False, pilot=pilot)
    at = float(str(stopped.value).split('t = ')[1].split(' s')[0])   # the next heartbeat
    rows = stopped.value.rows
    assert 8.0 <= at <= 9.1 and rows['t'][-1] == pytest.approx(at)
    assert max(rows['z']) > 0.3 and len(rows['t']) > 150            # 20 rows a second
    # the command line writes them to its csv and says where, then fails
    import pvtol_sim.mavlink_runner as runner
    monkeypatch.setattr(runner, 'simulate_mavlink',
                        lambda *a, **k: simulate_mavlink(*a, **{**k, 'realtime': False,
                                                                'pilot': pilot}))
    out = tmp_path / 'stopped.csv'
    assert cli.main(['--backend', 'mavlink', '--duration', '30', '--no-plot', '--setpoint',
                     '0', '1.5', '--csv', str(out)]) == 2
    err = capsys.readouterr().err
    assert f'stopped driving at t = {at:.2f} s' in err
    assert f'the flight until then: {out}' in err
    lines = out.read_text().splitlines()
    assert lines[0].startswith('t,x,z') and len(lines) == len(rows['t']) + 1
    assert float(lines[-1].split(',')[0]) == pytest.approx(at)
