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

r"""
The bridge against real ArduPilot firmware: ArduCopter SITL, flown as the README says.

Skipped, saying why, unless ``PVTOL_ARDUPILOT_SITL`` names an ``arducopter`` SITL binary
(../shared/rigs/build_sitl.sh builds one beside the repository, in about 10 minutes).
Its ``copter.parm`` is found beside the build (Tools/autotest/default_params) or named
by ``PVTOL_ARDUPILOT_SITL_PARM``; it is used as shipped (MOT_THST_HOVER stays 0.39), with
what the preflight check's ``--apply`` writes on it added as a second defaults file
(``PREFLIGHT_FIXES``): the bridge refuses enable on copter.parm as shipped (issue 28),
and a user runs ``python -m pvtol_bridge.preflight --apply`` first.  A fresh EEPROM per
flight makes the second file the same as an ``--apply`` before the flight;
test_sitl_preflight.py checks on SITL that ``--apply`` writes exactly these.

SITL binds its MAVLink ports on every interface, so each flight runs in a private
network namespace (``unshare -n``, then ``ip link set lo up``): SITL and the embedded
runner inside it, nothing outside can reach it.  A fresh working directory per flight
means a fresh EEPROM, so the defaults are the file's.  Each flight is the README's:

    python -m pvtol_sim --backend mavlink --mavlink-url tcp:127.0.0.1:5760 --arm \\
        --mavlink-params mavlink_ardupilot_sitl.yaml --flight-mode MODE \\
        --setpoint 0 1.5 --setpoint-step 65 1 1.5 --duration 95

and the figures of the real-autopilot acceptance are printed and asserted.  About
2.5 minutes a mode (SITL streams its position 40 s after boot; the flight is 95 s).
The attitude-target interface flies the same, armed in STABILIZE and switched to
GUIDED_NOGPS by the bridge, with copter.parm plus one line, GUID_OPTIONS 8 (and the
preflight's fixes for attitude targets); without that line enable is refused, saying
why.
"""

import json
import math
import os
from pathlib import Path
import subprocess
import sys

from pvtol_control.nodes.configfiles import find_config
from pvtol_sim.figures import BOUNDS, failures, flight_figures, GUST_BOUNDS
from pvtol_sim.figures import TURBULENCE_BOUNDS, WIND_BOUNDS, wind_figures
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import rigs  # noqa: E402 (beside this file)

BINARY = os.environ.get('PVTOL_ARDUPILOT_SITL', '')


def _parm():
    named = os.environ.get('PVTOL_ARDUPILOT_SITL_PARM')
    if named:
        return Path(named)
    binary = Path(BINARY).resolve()
    for parent in binary.parents:
        candidate = parent / 'Tools' / 'autotest' / 'default_params' / 'copter.parm'
        if candidate.is_file():
            return candidate
    return None


def _skip_reason():
    if not BINARY:
        return ('PVTOL_ARDUPILOT_SITL is not set: point it at an arducopter SITL binary '
                '(in an ArduPilot clone, ./waf configure --board sitl && ./waf copter '
                'builds build/sitl/bin/arducopter; see docs/sitl.md)')
    if not os.access(BINARY, os.X_OK):
        return f'PVTOL_ARDUPILOT_SITL={BINARY} is not an executable'
    if _parm() is None:
        return ('no copter.parm beside the SITL build: set PVTOL_ARDUPILOT_SITL_PARM to the '
                "ArduPilot tree's Tools/autotest/default_params/copter.parm")
    return rigs.namespace_refusal('SITL')


pytestmark = [pytest.mark.skipif(bool(_skip_reason()), reason=_skip_reason() or 'ok'),
              pytest.mark.timeout(480)]

STEP = (65.0, 1.0, 1.5)

#: What ``python -m pvtol_bridge.preflight --apply`` writes on copter.parm as shipped,
#: by (command_interface, safety pilot): the one list of it (test_sitl_preflight.py
#: asserts each against the command on SITL, so it cannot drift).  Pilot absent, the
#: GCS failsafe lands the vehicle 2 s after the bridge stops, before the last sticks
#: expire (RC_OVERRIDE_TIME 3); a safety pilot gets the sticks back after 1 s.
PREFLIGHT_FIXES = {
    ('rc_override', 'absent'): {'FS_GCS_TIMEOUT': 2, 'FS_GCS_ENABLE': 5, 'FS_OPTIONS': 0,
                                'FS_THR_ENABLE': 3},
    ('attitude_target', 'absent'): {'FS_GCS_TIMEOUT': 2, 'FS_GCS_ENABLE': 5, 'FS_OPTIONS': 0,
                                    'FS_THR_ENABLE': 3, 'GUID_TIMEOUT': 1},
    ('rc_override', 'present'): {'RC_OVERRIDE_TIME': 1, 'FS_GCS_ENABLE': 5,
                                 'FS_GCS_TIMEOUT': 2},
}
FIXED = PREFLIGHT_FIXES['rc_override', 'absent']      #: what most flights fly with


def bridge_params(tmp_path, name='bridge.yaml', **changes):
    """Return mavlink_ardupilot_sitl.yaml with ``changes`` in its bridge section, as a file."""
    import yaml
    with open(find_config('mavlink_ardupilot_sitl.yaml')) as stream:
        doc = yaml.safe_load(stream)
    for key, section in doc.items():
        if key.endswith('pvtol_bridge'):
            section['ros__parameters'].update(changes)
    params = tmp_path / name
    params.write_text(yaml.safe_dump(doc))
    return params


def sitl_defaults(folder, parm=None, fixes=FIXED):
    """
    Return SITL's ``--defaults``: ``parm`` (copter.parm), then ``fixes`` as a second file.

    ``fixes`` {name: value} is written to preflight_fixes.parm in ``folder`` (later files
    win); None or empty: ``parm`` alone, as shipped.
    """
    files = [str(parm or _parm())]
    if fixes:
        extra = Path(folder) / 'preflight_fixes.parm'
        extra.write_text(''.join(f'{k} {v}\n' for k, v in fixes.items()))
        files.append(str(extra))
    return ','.join(files)


def _fly(mode, tmp_path, params=None, parm=None, beside=None, engage=False, z=1.5,
         duration=95, fixes=FIXED, config=None, extra=()):
    out = tmp_path / f'{mode}.csv'
    runner = [sys.executable, '-m', 'pvtol_sim', '--backend', 'mavlink',
              *(('--config', str(find_config(config))) if config else ()),
              '--mavlink-url', 'tcp:127.0.0.1:5760', '--engage' if engage else '--arm',
              '--mavlink-params', str(params or find_config('mavlink_ardupilot_sitl.yaml')),
              '--flight-mode', mode, '--setpoint', '0', str(z),
              '--duration', str(duration), '--csv', str(out), '--no-plot', *extra]
    if not engage:
        at = runner.index('--duration')
        runner[at:at] = ['--setpoint-step', *(str(v) for v in STEP)]
    done = _beside_sitl(runner, tmp_path, parm=parm, beside=beside, fixes=fixes)
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    return summary, rigs.read_rows(out)


def _beside_sitl(command, folder, timeout=420, parm=None, expect_ok=True, beside=None,
                 fixes=FIXED):
    """
    Run ``command`` in a private network namespace with SITL started beside it.

    SITL's defaults: ``parm`` (copter.parm) and ``fixes`` (``sitl_defaults``).
    ``beside``: another command run there too (``sitl_pilot.py``), its output in
    beside.log in ``folder``.
    """
    sitl = [BINARY, '--model', 'quad', '--speedup', '1',
            '--defaults', sitl_defaults(folder, parm, fixes), '-I0']
    extra = ''
    if beside:
        extra = '{ ' + ' '.join(_quote(a) for a in beside) + ' > beside.log 2>&1 & } ; '
    script = ('ip link set lo up && cd "$1" && shift && '
              '{ "$@" > sitl.log 2>&1 & sitl=$!; } && sleep 2 && ' + extra +
              f'{" ".join(_quote(a) for a in command)}; status=$?; '
              'kill "$sitl" 2>/dev/null; wait "$sitl"; exit $status')
    done = subprocess.run(['unshare', '-n', 'sh', '-c', script, 'sh', str(folder), *sitl],
                          capture_output=True, text=True, timeout=timeout)
    if expect_ok:
        assert done.returncode == 0, (done.stdout[-2000:], done.stderr[-3000:])
    return done


def _quote(arg):
    return "'" + arg.replace("'", "'\\''") + "'"


def _report(title, figures):
    print(f'ArduCopter SITL, {title}:')
    for name, value in figures.items():
        bound = BOUNDS.get(name)
        print(f'  {name:16s} {value:9.4f}' + (f'  (bound {bound:g})' if bound else ''))


@pytest.mark.parametrize('mode', ['stabilize', 'acro'])
def test_arducopter_sitl_holds_the_setpoint_and_follows_a_step(mode, tmp_path):
    summary, rows = _fly(mode, tmp_path)
    figures = flight_figures(rows, (0.0, 1.5), (STEP,))
    assert summary['flight'] == pytest.approx(figures, nan_ok=True)
    _report(mode.upper(), figures)
    assert not failures(figures), failures(figures)
    assert all(math.isfinite(v) for v in rows['pitch_pwm'] if v == v)


def _ros_scenario(tmp_path, z):
    """Skip without ROS; return the paper's scenario with the controller's setpoint at z."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from ros_env import UNAVAILABLE
    if UNAVAILABLE:
        pytest.skip(UNAVAILABLE)
    import yaml
    with open(find_config('paper.yaml')) as stream:
        doc = yaml.safe_load(stream)
    doc['/**/pvtol_controller']['ros__parameters']['setpoint_z'] = z
    scenario = tmp_path / 'scenario.yaml'
    scenario.write_text(yaml.safe_dump(doc))
    return scenario


def test_arducopter_sitl_through_ros2_launch(tmp_path):
    """The same flight (STABILIZE) through ros2 launch: the bridge node and the controller."""
    scenario = _ros_scenario(tmp_path, 1.5)
    out = tmp_path / 'ros.json'
    flight = [sys.executable, str(Path(__file__).resolve().parent / 'sitl_ros_flight.py'),
              str(scenario), str(find_config('mavlink_ardupilot_sitl.yaml')), str(out)]
    _beside_sitl(flight, tmp_path)
    result = json.loads(out.read_text())
    figures = result['figures']
    _report('STABILIZE through ros2 launch', figures)
    assert result['rows'] > 95 * 20 * 0.9            # ~mavlink_out at 20 Hz
    assert not failures(figures), failures(figures)


ATTITUDE_FIXES = PREFLIGHT_FIXES['attitude_target', 'absent']


def _attitude_target_setup(tmp_path, guid_options, mapping='auto'):
    """Return (bridge params file with command_interface attitude_target, SITL defaults)."""
    params = bridge_params(tmp_path, 'attitude_target.yaml',
                           command_interface='attitude_target', pitch_mapping=mapping)
    parm = tmp_path / 'copter.parm'          # copter.parm as it is, GUID_OPTIONS appended
    extra = '' if guid_options is None else f'\nGUID_OPTIONS {guid_options}\n'
    parm.write_text(_parm().read_text() + extra)
    return params, parm


@pytest.mark.parametrize('mapping', ['angle', 'rate'])
def test_arducopter_sitl_flies_attitude_targets_in_guided_nogps(mapping, tmp_path):
    """SET_ATTITUDE_TARGET in GUIDED_NOGPS with GUID_OPTIONS 8: the same acceptance."""
    params, parm = _attitude_target_setup(tmp_path, 8, mapping)
    summary, rows = _fly('stabilize', tmp_path, params, parm, fixes=ATTITUDE_FIXES)
    figures = flight_figures(rows, (0.0, 1.5), (STEP,))
    _report(f'attitude targets ({mapping}) in GUIDED_NOGPS', figures)
    assert not failures(figures), failures(figures)
    assert all(v != v for v in rows['pitch_pwm'][100:])      # no override after the enable


def test_arducopter_sitl_refuses_attitude_targets_without_guid_options_bit_3(tmp_path):
    params, parm = _attitude_target_setup(tmp_path, None)    # GUID_OPTIONS stays 0
    runner = [sys.executable, '-m', 'pvtol_sim', '--backend', 'mavlink',
              '--mavlink-url', 'tcp:127.0.0.1:5760', '--arm', '--mavlink-params', str(params),
              '--flight-mode', 'stabilize', '--setpoint', '0', '1.5', '--duration', '5',
              '--csv', str(tmp_path / 'refused.csv'), '--no-plot']
    done = _beside_sitl(runner, tmp_path, parm=parm, expect_ok=False, fixes=ATTITUDE_FIXES)
    print(done.stderr.strip().splitlines()[-1])
    assert done.returncode != 0
    assert 'GUID_OPTIONS is 0: bit 3' in done.stderr


# ------------------------------------------------------------ flying in wind (issue 16)

PILOT = str(Path(__file__).resolve().parent / 'sitl_pilot.py')


def _parm_with(tmp_path, lines, base=None):
    """Return copter.parm (or ``base``) with ``lines`` {name: value} appended."""
    parm = tmp_path / 'wind.parm'
    parm.write_text((base or _parm()).read_text() + '\n'
                    + ''.join(f'{k} {v}\n' for k, v in lines.items()))
    return parm


def _wind_report(title, tmp_path, figures):
    _report(title, figures)
    print('  beside:', (tmp_path / 'beside.log').read_text()[-600:]
          if (tmp_path / 'beside.log').exists() else '')


WIND_FROM = {'ahead': 353, 'side': 83}          #: SITL's quad faces 353 degrees


@pytest.mark.parametrize('mode, interface, side', [
    ('stabilize', 'rc_override', 'ahead'), ('stabilize', 'rc_override', 'side'),
    ('acro', 'rc_override', 'ahead'), ('stabilize', 'attitude_target', 'side')])
def test_arducopter_sitl_holds_the_setpoint_in_a_steady_3_m_s_wind(mode, interface, side,
                                                                   tmp_path):
    wind = {'SIM_WIND_T': 1, 'SIM_WIND_SPD': 3, 'SIM_WIND_DIR': WIND_FROM[side]}
    params = None
    base = None
    fixes = FIXED
    if interface == 'attitude_target':
        params, base = _attitude_target_setup(tmp_path, 8)
        fixes = ATTITUDE_FIXES
    summary, rows = _fly(mode, tmp_path, params, _parm_with(tmp_path, wind, base),
                         fixes=fixes)
    figures = wind_figures(rows, (0.0, 1.5), (STEP,), wind=3.0)
    _wind_report(f'3 m/s from {side}, {mode.upper()}, {interface}', tmp_path, figures)
    assert not failures(figures, WIND_BOUNDS), failures(figures, WIND_BOUNDS)


def test_arducopter_sitl_in_turbulence(tmp_path):
    wind = {'SIM_WIND_T': 1, 'SIM_WIND_SPD': 3, 'SIM_WIND_DIR': 353, 'SIM_WIND_TURB': 1}
    summary, rows = _fly('stabilize', tmp_path, parm=_parm_with(tmp_path, wind))
    figures = wind_figures(rows, (0.0, 1.5), (STEP,))
    _wind_report('3 m/s from ahead, turbulence 1', tmp_path, figures)
    assert not failures(figures, TURBULENCE_BOUNDS), failures(figures, TURBULENCE_BOUNDS)


def test_arducopter_sitl_after_a_gust_from_still_air_to_4_m_s(tmp_path):
    wind = {'SIM_WIND_T': 1, 'SIM_WIND_SPD': 0, 'SIM_WIND_DIR': 353}
    beside = [sys.executable, PILOT, 'gust', '30', 'SIM_WIND_SPD', '4']
    summary, rows = _fly('stabilize', tmp_path, parm=_parm_with(tmp_path, wind),
                         beside=beside)
    figures = wind_figures(rows, (0.0, 1.5), (STEP,), gust_time=30.0)
    _wind_report('gust 0 -> 4 m/s at 30 s', tmp_path, figures)
    assert not failures(figures, GUST_BOUNDS), failures(figures, GUST_BOUNDS)


def _climb_stopped_below(z0, vz0):
    """
    Return the height [m] the pilot's climb must stop below, engaged at ``z0`` climbing ``vz0``.

    The hover estimate's arrest (``arrest_gain``) lets a climb of v die out in about
    v / arrest_gain, 0.2 s of the loop's lag on top: engaged at 2.18 m climbing, the
    vehicle stopped at 2.49 m, above a flat setpoint + 0.3 m; at the setpoint, or a
    little above it, 0.1 m over it.
    """
    from pvtol_bridge.hover import HoverConfig
    stop = max(vz0, 0.0) * (1.0 / HoverConfig().arrest_gain + 0.2)
    return max(2.0, z0 + stop) + 0.1


PILOT_FIXES = PREFLIGHT_FIXES['rc_override', 'present']


def test_arducopter_sitl_a_safety_pilot_hands_over_in_the_air_and_takes_back(tmp_path):
    """
    The pilot (SITL's radio) flies up in ALT_HOLD, STABILIZE, the bridge engages.

    A safety pilot holds the radio, so the bridge says so (``safety_pilot: present``) and
    the autopilot has the check's fixes for that case (``--apply --pilot present``):
    RC_OVERRIDE_TIME 1, the pilot's sticks back 1 s after the bridge stops.  Not
    ``preflight: warn``: this is the flight a user makes with a pilot, and the pilot
    absent's fixes would be wrong for it (3 s of stale sticks the pilot cannot correct,
    and a GCS failsafe that lands under the pilot's hands).
    """
    beside = [sys.executable, PILOT, 'pilot', '60']
    params = bridge_params(tmp_path, safety_pilot='present')
    summary, rows = _fly('stabilize', tmp_path, params, beside=beside, engage=True, z=2.0,
                         duration=150, fixes=PILOT_FIXES)
    log = (tmp_path / 'beside.log').read_text()
    print(log[-800:])
    t, z, driving, mode = rows['t'], rows['z'], rows['driving'], rows['mode']
    engaged = next(i for i, d in enumerate(driving) if d == 1.0)
    released = next(i for i in range(engaged, len(t)) if driving[i] == 0.0)
    during = range(engaged, released)
    z0 = z[engaged]
    print(f'engaged at {z0:.3f} m climbing {rows["vz"][engaged]:.2f} m/s; lowest '
          f'{min(z[i] for i in during):.3f}, highest {max(z[i] for i in during):.3f}')
    # no sink: never 0.3 m below where it was engaged, or below the setpoint if it was
    # engaged above it (the pilot's climb does not stop at 2.0 m: 2.32 m once); the
    # climb the pilot left stopped as the arrest stops it (``_climb_stopped_below``)
    assert min(z[i] for i in during) > min(z0, 2.0) - 0.3
    assert max(z[i] for i in during) < _climb_stopped_below(z0, rows['vz'][engaged])
    hold = [i for i in during if t[i] >= t[released] - 15.0]
    assert sum(abs(z[i] - 2.0) for i in hold) / len(hold) < 0.1
    back = next(i for i in range(released, len(t)) if t[i] >= t[released] + 1.0)
    assert mode[back] == 5 and math.isnan(rows['throttle_pwm'][back])   # LOITER, released
    assert 'mode 1 s later 5' in log


def test_arducopter_sitl_the_airborne_start_through_ros2_launch_with_enable_only(tmp_path):
    """The same safety pilot; the bridge node and the controller through ros2 launch."""
    scenario = _ros_scenario(tmp_path, 2.0)
    out = tmp_path / 'ros.json'
    params = bridge_params(tmp_path, safety_pilot='present')     # as the test above
    flight = [sys.executable, str(Path(__file__).resolve().parent / 'sitl_ros_flight.py'),
              str(scenario), str(params), str(out), '--engage']
    _beside_sitl(flight, tmp_path, beside=[sys.executable, PILOT, 'pilot', '60'],
                 fixes=PILOT_FIXES)
    result = json.loads(out.read_text())
    print('through ros2 launch:', result)
    print((tmp_path / 'beside.log').read_text()[-600:])
    assert result['lowest'] > min(result['engaged_z'], 2.0) - 0.3      # no sink (as above)
    assert result['highest'] < _climb_stopped_below(result['engaged_z'], result['engaged_vz'])
    assert result['z_error'] < 0.1
    assert result['failsafe'].startswith('mode changed to LOITER')
    assert result['modes_asked'] == 0 and result['mode'] == 'LOITER'


# ------------------------------------------------------ the designed gains (issue 27)

DESIGNED = 'designed_ardupilot_sitl.yaml'
WIND_AHEAD = {'SIM_WIND_T': 1, 'SIM_WIND_SPD': 3, 'SIM_WIND_DIR': WIND_FROM['ahead']}


@pytest.mark.parametrize('mode, wind', [('stabilize', 0), ('acro', 0), ('stabilize', 3),
                                        ('acro', 3)])
def test_arducopter_sitl_designed_gains_climb_and_step_fast(mode, wind, tmp_path):
    """
    The designer's gains for this vehicle (config/designed_ardupilot_sitl.yaml), flown.

    The same flight as above with ``--config designed_ardupilot_sitl.yaml`` beside the
    calibration, judged in SITL's truth (SIM_STATE, ``sitl_truth.py``): the climb within
    0.1 m of 1.5 m in 12 s after the lift-off, the +1 m step within 0.1 m in 10 s, at most
    0.15 m past either; and issue 8's figures (issue 16's in 3 m/s of wind) as before.
    """
    import sitl_truth
    truth = tmp_path / 'truth.jsonl'
    beside = [sys.executable, str(Path(__file__).resolve().parent / 'sitl_truth.py'),
              str(truth), '170']
    parm = _parm_with(tmp_path, WIND_AHEAD) if wind else None
    summary, rows = _fly(mode, tmp_path, parm=parm, beside=beside, config=DESIGNED)
    judged = sitl_truth.climb_and_step(rows, sitl_truth.load(truth), 1.5, STEP[:2])
    if wind:
        figures, bounds = wind_figures(rows, (0.0, 1.5), (STEP,), wind=3.0), WIND_BOUNDS
    else:
        figures, bounds = flight_figures(rows, (0.0, 1.5), (STEP,)), BOUNDS
    _report(f'designed gains, {mode.upper()}' + (f', {wind} m/s from ahead' if wind else ''),
            figures)
    print('  in the truth:', {k: round(v, 3) for k, v in judged.items()})
    assert judged, 'no lift-off in the truth or the rows'
    assert not failures(judged, sitl_truth.BOUNDS), failures(judged, sitl_truth.BOUNDS)
    assert not failures(figures, bounds), failures(figures, bounds)
