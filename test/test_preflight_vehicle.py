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
The preflight command against the MAVLink vehicle simulator, and what its verdicts mean.

First the command (``python -m pvtol_bridge.preflight``) over real UDP on loopback, the
simulator in real time beside it answering PARAM_REQUEST_READ and PARAM_SET with
copter.parm's values (or PX4 SITL's): it blocks on what crashed the vehicle in issue
28, ``--apply --yes`` fixes it and the next run passes; a GCS system id that is not the
bridge's blocks; an armed vehicle is never written to; no vehicle is exit 2; without
``--apply`` no PARAM_SET is ever sent.  Then the bridge killed in a hover (virtual
time): with copter.parm it falls as SITL did, with the check's fixes it lands, in
STABILIZE, ACRO and GUIDED_NOGPS, and the check's verdict on each set of settings
says which.
"""

import dataclasses
import json
import os
import re
import socket
import subprocess
import sys
import threading
import time

from pvtol_bridge import preflight, preflight_cmd
from pvtol_control.nodes.configfiles import find_config
from pvtol_sim.mavlink_runner import simulate_mavlink
from pvtol_sim.mavlink_vehicle import COPTER_PARM_FAILSAFES, make_vehicle, vehicle_params
from pvtol_sim.runner import Scenario
import pytest

os.environ.setdefault('MAVLINK20', '1')

from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402, I100

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, 'test'))
from vehicle_links import Inbox  # noqa: E402 (beside this file)


def free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def scenario():
    sc = Scenario.from_file(find_config('paper.yaml'))
    return dataclasses.replace(sc, setpoint=(0.0, 1.5),
                               sim=dataclasses.replace(sc.sim, pitch0=0.0))


class RealTimeVehicle:
    """The vehicle simulator in a thread, in real time, sending to ``udpin`` on ``port``."""

    def __init__(self, **overrides):
        self.port = free_port()
        values, _ = vehicle_params((), dict({'url': f'udpout:127.0.0.1:{self.port}',
                                             'heartbeat_rate_hz': 2.0}, **overrides))
        self.vehicle = make_vehicle(values, scenario().sim, now=0.0)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def _loop(self):
        start = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic() - start
            self.vehicle.poll(now)
            self.vehicle.step(now)
            time.sleep(0.0025)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join(2.0)
        self.vehicle.close()

    @property
    def url(self):
        return f'udpin:127.0.0.1:{self.port}'

    def preflight(self, *argv, answer='n'):
        """Run the command; return (exit status, printed lines, seconds taken)."""
        lines = []
        began = time.monotonic()
        status = preflight_cmd.main(['--url', self.url, *argv], out=lines.append,
                                    ask=lambda prompt: lines.append(prompt) or answer)
        return status, '\n'.join(lines), time.monotonic() - began


def rows(text, verdict):
    """Return the names of the (last) table's rows with ``verdict`` (BLOCK, WARN, OK)."""
    out = None
    for line in text.splitlines():
        if line.startswith('NAME '):
            value, column, out = line.index('VALUE'), line.index('VERDICT'), []
        elif out is not None and line[:1].strip() and line[column:column + 7].strip() == verdict:
            out.append(line[:value].strip())
    return out or []


def sets_of(vehicle):
    return [name for _, name, _ in vehicle.vehicle.param_sets]


# ---------------------------------------------------------------- the command


def test_copter_parm_blocks_apply_fixes_it_and_the_next_run_passes():
    with RealTimeVehicle(**COPTER_PARM_FAILSAFES) as v:
        status, text, took = v.preflight()
        assert status == 1 and took < 10.0
        assert rows(text, 'BLOCK') == ['RC_OVERRIDE_TIME', 'FS_GCS_ENABLE',
                                       'FS_OPTIONS (bit 4)']
        assert re.search(r'^RC_OVERRIDE_TIME +3 +>= FS_GCS_TIMEOUT\+0.5 \(5.5\) +BLOCK', text,
                         re.M)
        assert re.search(r'^FS_GCS_ENABLE +0 \(off\) +5 \(Land\) +BLOCK', text, re.M)
        assert sets_of(v) == []                                   # never without --apply
        status, text, took = v.preflight('--apply', '--yes')
        assert status == 0 and took < 10.0
        for line in ('changed FS_GCS_TIMEOUT 5 -> 2', 'changed FS_GCS_ENABLE 0 -> 5',
                     'changed FS_OPTIONS 16 -> 0', 'changed FS_THR_ENABLE 1 -> 3'):
            assert line in text
        assert sorted(sets_of(v)) == ['FS_GCS_ENABLE', 'FS_GCS_TIMEOUT', 'FS_OPTIONS',
                                      'FS_THR_ENABLE']
        firmware = v.vehicle.firmware
        assert (firmware.store['FS_GCS_ENABLE'], firmware.store['FS_GCS_TIMEOUT'],
                firmware.copter.params.fs_options, firmware.store['FS_THR_ENABLE']) \
            == (5, 2.0, 0, 3)
        assert text.endswith('0 block, 0 warn, 16 ok: nothing blocks a flight')
        status, text, _ = v.preflight()
        assert status == 0 and rows(text, 'BLOCK') == [] and len(sets_of(v)) == 4


def test_a_gcs_system_id_not_the_bridges_blocks():
    with RealTimeVehicle(gcs_system_id=1) as v:     # the simulator's defaults: the fixes
        status, text, _ = v.preflight()
        assert status == 1 and rows(text, 'BLOCK') == ['MAV_GCS_SYSID']
        assert 'fix MAV_GCS_SYSID=255' in text
        status, text, _ = v.preflight('--apply', answer='no')      # declined
        assert status == 1 and 'nothing written' in text and sets_of(v) == []
        assert 'write these 1 parameters? [y/N] ' in text
        status, text, _ = v.preflight('--apply', answer='y')
        assert status == 0 and 'changed MAV_GCS_SYSID 1 -> 255' in text
        assert v.vehicle.firmware.rc.gcs_system_id == 255


def test_an_armed_vehicle_is_never_written_to():
    with RealTimeVehicle(rc_receiver=True, **COPTER_PARM_FAILSAFES) as v:
        assert v.vehicle.firmware.arm_command(True, False, 0.0) == mavlink.MAV_RESULT_ACCEPTED
        status, text, _ = v.preflight('--apply', '--yes')
        assert status == 1 and 'refused: the vehicle is armed' in text
        assert 'armed; pilot absent' in text
        assert re.search(r'^armed +yes +disarmed +WARN', text, re.M)
        assert sets_of(v) == [] and v.vehicle.firmware.store['FS_GCS_ENABLE'] == 0


def test_no_vehicle_is_exit_2_and_a_bad_params_file_too(tmp_path):
    lines = []
    began = time.monotonic()
    status = preflight_cmd.main(['--url', f'udpin:127.0.0.1:{free_port()}', '--timeout', '0.5'],
                                out=lines.append)
    assert status == 2 and 1.0 > time.monotonic() - began >= 0.5
    assert lines[-1] == 'could not check: no vehicle heartbeat within 0.5 s'
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**/pvtol_bridge:\n  ros__parameters:\n    source_system: 300\n')
    assert preflight_cmd.main(['--url', 'udpin:127.0.0.1:1', '--mavlink-params',
                               str(bad)]) == 2
    assert preflight_cmd.main(['--mavlink-params', str(tmp_path / 'none.yaml')]) == 2


def test_the_params_file_says_the_profile_and_the_vehicle_must_agree(tmp_path):
    path = tmp_path / 'px4.yaml'
    path.write_text('/**/pvtol_bridge:\n  ros__parameters:\n    profile: px4\n')
    with RealTimeVehicle() as v:                      # an ArduCopter
        status, text, _ = v.preflight('--mavlink-params', str(path), '--timeout', '3')
    assert status == 2 and 'says profile px4, the vehicle is ArduCopter' in text


def test_px4_offboard_with_a_tracker_is_fixed_bytewise(tmp_path):
    path = tmp_path / 'px4_offboard.yaml'
    path.write_text('/**/pvtol_bridge:\n  ros__parameters:\n    profile: px4\n'
                    '    command_interface: attitude_target\n    pose_source: tracker\n'
                    '    angle_max: 0.6108652381980153\n')
    with RealTimeVehicle(autopilot='px4') as v:
        status, text, _ = v.preflight('--mavlink-params', str(path))
        assert status == 1
        assert rows(text, 'BLOCK') == ['COM_OBL_RC_ACT', 'EKF2_EV_CTRL', 'EKF2_HGT_REF']
        assert 'MPC_MAN_TILT_MAX' in rows(text, 'OK')         # 35 deg, as calibrated
        status, text, _ = v.preflight('--mavlink-params', str(path), '--apply', '--yes')
        assert status == 0
        p = v.vehicle.firmware.params
        assert (p.com_obl_rc_act, p.nav_rcl_act, p.ekf2_ev_ctrl, p.ekf2_hgt_ref,
                p.ekf2_gps_ctrl, p.ekf2_mag_type) == (4, 3, 11, 3, 0, 5)
        assert all(isinstance(x, int) for x in (p.com_obl_rc_act, p.ekf2_ev_ctrl))
        assert 'EKF2_EV_DELAY' in rows(text, 'WARN')         # the lag: the user's to measure
        assert 'changed COM_OBL_RC_ACT 0 -> 4' in text
        assert 'reboot the autopilot: EKF2_HGT_REF, EKF2_MAG_TYPE take effect at boot' in text


def test_json_on_stdout_and_python_m_runs_the_command_within_10_s():
    with RealTimeVehicle(heartbeat_rate_hz=1.0, **COPTER_PARM_FAILSAFES) as v:
        began = time.monotonic()       # (the environment as is: ROS's PYTHONPATH or the venv)
        done = subprocess.run([sys.executable, '-m', 'pvtol_bridge.preflight', '--url', v.url,
                               '--json'], capture_output=True, text=True, timeout=30,
                              cwd=ROOT)
        took = time.monotonic() - began
        assert done.returncode == 1, done.stderr
        assert took < 10.0
        doc = json.loads(done.stdout)
        assert doc['blocking'] is True and doc['profile'] == 'ardupilot'
        assert doc['fixes'] == {'FS_GCS_TIMEOUT': 2.0, 'FS_GCS_ENABLE': 5, 'FS_OPTIONS': 0,
                                'FS_THR_ENABLE': 3}
        assert {f['name'] for f in doc['findings'] if f['severity'] == 'block'} == {
            'RC_OVERRIDE_TIME', 'FS_GCS_ENABLE', 'FS_OPTIONS (bit 4)'}
        assert 'read 32 parameters' in done.stderr
        assert sets_of(v) == []


# --------------------------------------------------- the simulator's parameters


def from_gcs(message, system=255):
    tx = mavlink.MAVLink(None, srcSystem=system, srcComponent=190)
    return mavlink.MAVLink(None).parse_buffer(message.pack(tx))[0]


def bench(**overrides):
    link = Inbox()
    values, _ = vehicle_params((), overrides)
    return make_vehicle(values, scenario().sim, link), link


def param_set(vehicle, link, name, value, kind=mavlink.MAV_PARAM_TYPE_REAL32, target=1):
    link.inbox.append((from_gcs(mavlink.MAVLink_param_set_message(
        target, 1, name.encode(), value, kind)), None))
    vehicle.poll(0.0)


def test_the_simulator_answers_every_name_the_check_reads_with_copter_parms_values():
    vehicle, _ = bench(**COPTER_PARM_FAILSAFES)
    values = vehicle.firmware.param_values()
    options = [preflight.Options(command_interface=i, pose_source=s)
               for i in ('rc_override', 'attitude_target') for s in ('autopilot', 'tracker')]
    for o in options:
        assert set(preflight.missing('ardupilot', o, values)) <= {'SYSID_MYGCS', 'GPS_TYPE'}
    assert {n: values[n] for n in ('RC_OVERRIDE_TIME', 'FS_GCS_ENABLE', 'FS_GCS_TIMEOUT',
                                   'FS_OPTIONS', 'MAV_GCS_SYSID', 'FS_THR_ENABLE',
                                   'FLTMODE_CH', 'FLTMODE1', 'FLTMODE6', 'RC3_MIN')} == {
        'RC_OVERRIDE_TIME': 3.0, 'FS_GCS_ENABLE': 0.0, 'FS_GCS_TIMEOUT': 5.0,
        'FS_OPTIONS': 16.0, 'MAV_GCS_SYSID': 255.0, 'FS_THR_ENABLE': 1.0, 'FLTMODE_CH': 5.0,
        'FLTMODE1': 7.0, 'FLTMODE6': 0.0, 'RC3_MIN': 1000.0}
    px4, _ = bench(autopilot='px4')
    values = px4.firmware.param_values()
    for o in options:
        assert preflight.missing('px4', o, values) == ()
    assert (values['COM_RC_IN_MODE'], values['NAV_RCL_ACT'], values['COM_OBL_RC_ACT'],
            values['EKF2_HGT_REF'], values['EKF2_EV_CTRL']) == (1, 2, 0, 1, 0)


def test_param_set_changes_the_firmware_and_echoes_as_the_autopilots_do():
    vehicle, link = bench()
    param_set(vehicle, link, 'RC_OVERRIDE_TIME', 1.0)
    param_set(vehicle, link, 'ANGLE_MAX', 2500.0)
    param_set(vehicle, link, 'RC2_TRIM', 1520.0)
    param_set(vehicle, link, 'FLTMODE6', 1.0)
    param_set(vehicle, link, 'NO_SUCH_PARAM', 1.0)                 # ArduPilot: no answer
    param_set(vehicle, link, 'FS_GCS_ENABLE', float('nan'))       # ignored
    param_set(vehicle, link, 'SIM_WIND_SPD', 3.0)                 # the wind, as before
    assert link.values() == [('RC_OVERRIDE_TIME', 1.0, 9), ('ANGLE_MAX', 2500.0, 9),
                             ('RC2_TRIM', 1520.0, 9), ('FLTMODE6', 1.0, 9),
                             ('SIM_WIND_SPD', 3.0, 9)]
    firmware = vehicle.firmware
    assert firmware.rc.override_time == 1.0
    assert firmware.copter.params.angle_max_cd == 2500.0
    assert firmware.copter.pitch.params.angle_max_cd == 2500.0      # the axes fly it
    assert firmware.copter.params.pitch.trim == 1520 and firmware.rc.params.pitch.trim == 1520
    assert firmware.store['FLTMODE6'] == 1 and vehicle.body.wind.config.speed == 3.0
    assert len(vehicle.param_sets) == 7
    px4, link = bench(autopilot='px4')
    as_int = struct_int(4)
    param_set(px4, link, 'COM_OBL_RC_ACT', as_int, mavlink.MAV_PARAM_TYPE_INT32)
    param_set(px4, link, 'COM_OBL_RC_ACT', 4.0)                    # type mismatch: refused
    param_set(px4, link, 'NAV_RCL_ACT', struct_int(3), mavlink.MAV_PARAM_TYPE_INT32, target=0)
    param_set(px4, link, 'COM_OF_LOSS_T', 0.5)
    assert [(n, t) for n, _, t in link.values()] == [('COM_OBL_RC_ACT', 6),
                                                     ('COM_OF_LOSS_T', 9)]
    assert px4.firmware.params.com_obl_rc_act == 4 and px4.firmware.params.nav_rcl_act == 2
    assert px4.firmware.params.com_of_loss_t == 0.5


def struct_int(value):
    import struct
    return struct.unpack('<f', struct.pack('<i', value))[0]


# ------------------------------------------------- the bridge killed in a hover


class Killed(Exception):
    """The bridge's process is gone: nothing more from it."""


def kill_in_hover(vehicle_values, bridge_values=None, mode='STABILIZE', kill_at=35.0,
                  after=12.0):
    """
    Fly to (0, 1.5 m), kill the bridge at ``kill_at`` s, run the vehicle ``after`` s alone.

    Returns (vehicle, height at the kill, touch-down speed [m/s] or None, the events
    after the kill as (seconds after it, kind, detail)).  The vehicle's radio is one
    nobody holds (its throttle at minimum).
    """
    box = {}

    def pilot(t, vehicle, now):
        box['vehicle'], box['now'] = vehicle, now
        if t >= kill_at:
            raise Killed()
    # the bridge flies what its preflight check would refuse, to show what happens then
    bridge_values = dict({'preflight': 'warn'}, **(bridge_values or {}))
    with pytest.raises(Killed):
        simulate_mavlink(scenario(), kill_at + 5.0, bridge_values=bridge_values,
                         vehicle_values=dict({'rc_receiver': True}, **vehicle_values),
                         realtime=False, flight_mode=mode, pilot=pilot)
    vehicle, t0 = box['vehicle'], box['now']
    height = vehicle.plant.ros_state()[2]
    touch, last_vz, t = None, 0.0, t0
    h = 1.0 / vehicle.config.loop_rate_hz
    before = len(vehicle.events)
    while t < t0 + after:
        t += h
        vehicle.step(t)
        z, vz = vehicle.plant.ros_state()[2:4]
        if touch is None and vehicle.body.on_ground():
            touch = -last_vz
        last_vz = vz
    events = [(e[0] - t0, e[1], e[2]) for e in list(vehicle.events)[before:]
              if e[1] in ('mode', 'gcs_failsafe', 'override_expired')]
    return vehicle, height, touch, events


def verdict_of(vehicle, options=preflight.Options()):
    return preflight.exit_status(preflight.check('ardupilot', vehicle.firmware.param_values(),
                                                 options))


LANDS = {'fs_gcs_enable': 5, 'fs_gcs_timeout': 2.0, 'fs_options': 0}


def test_killed_with_copter_parm_it_falls_when_the_overrides_expire():
    vehicle, height, touch, events = kill_in_hover(COPTER_PARM_FAILSAFES)
    assert height > 1.2
    assert events[0][1] == 'override_expired' and 2.9 < events[0][0] < 3.1
    assert touch > 4.0 and vehicle.mode == 0 and vehicle.armed   # SITL: 5.2 m/s from 1.45 m
    assert verdict_of(vehicle) == 1


@pytest.mark.parametrize('mode', ['STABILIZE', 'ACRO'])
def test_killed_with_the_checks_fixes_it_lands(mode):
    vehicle, height, touch, events = kill_in_hover(LANDS, mode=mode)
    assert height > 1.2
    (t_fs, kind, _), (t_mode, _, detail) = events[:2]
    assert kind == 'gcs_failsafe' and 2.0 < t_fs < 2.0 + 0.34           # the 3 Hz check
    assert detail == 'LAND (GCS Failsafe)' and t_mode == pytest.approx(t_fs)
    assert touch < 1.0 and vehicle.mode == 9 and not vehicle.armed
    assert 'override_expired' not in [e[1] for e in events]            # cleared, not expired
    assert verdict_of(vehicle) == 0


def test_killed_with_fs_options_16_the_gcs_failsafe_continues_pilot_control_and_it_falls():
    vehicle, height, touch, events = kill_in_hover(dict(LANDS, fs_options=16))
    assert [e[1] for e in events] == ['gcs_failsafe']
    assert 'GCS Failsafe - Continuing Pilot Control' in vehicle.statustexts
    assert touch > 4.0 and vehicle.mode == 0
    assert verdict_of(vehicle) == 1


def test_killed_in_guided_nogps_the_gcs_failsafe_lands_whatever_fs_options():
    vehicle, height, touch, events = kill_in_hover(
        dict(LANDS, fs_options=16, guid_options=8, fs_thr_enable=3),
        {'command_interface': 'attitude_target'})
    assert height > 1.2
    kinds = [e[1] for e in events]
    assert kinds[:2] == ['gcs_failsafe', 'mode'] and events[1][2] == 'LAND (GCS Failsafe)'
    assert 1.0 < events[0][0] < 2.0 + 0.34     # its last GCS heartbeat up to 1 s before
    assert touch < 1.0 and not vehicle.armed
