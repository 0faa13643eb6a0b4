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
The preflight check's rules (``pvtol_bridge.preflight``), each failing and passing.

The parameter sets are ArduCopter SITL's copter.parm as shipped (issue 28: it fell at
5.2 m/s when the bridge was killed) and what the check's fixes make of it (it landed at
0.49 m/s), PX4 SITL's start-up values, and one change at a time from those.
"""

import json
import math
from pathlib import Path
import re
import sys

from pvtol_bridge import preflight
from pvtol_bridge.preflight import BLOCK, check, Finding, OK, Options, WARN
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bridge_fakes import COPTER_PARM, FIXED, FIXES, PX4_BOOT  # noqa: E402, I100

PRESENT = Options(pilot='present')
TARGETS = Options(command_interface='attitude_target')
TRACKER = Options(pose_source='tracker')


def find(findings, name):
    """Return the one finding called ``name``."""
    found = [f for f in findings if f.name == name]
    assert len(found) == 1, (name, [f.name for f in findings])
    return found[0]


def verdict(params, name, options=Options(), profile='ardupilot', **state):
    """Return the finding ``name`` for ``params`` (a change of COPTER_PARM / PX4_BOOT)."""
    return find(check(profile, params, options, **state), name)


def changed(base=FIXED, **values):
    return dict(base, **values)


# ------------------------------------------------------------------ the whole sets


def test_copter_parm_blocks_on_the_three_settings_that_made_it_fall():
    findings = check('ardupilot', COPTER_PARM, Options())
    assert {f.name for f in preflight.blocking(findings)} == {
        'RC_OVERRIDE_TIME', 'FS_GCS_ENABLE', 'FS_OPTIONS (bit 4)'}
    assert {f.name for f in findings if f.severity == WARN} == {'FS_GCS_TIMEOUT',
                                                                'FS_THR_ENABLE'}
    assert preflight.fixes(findings) == FIXES
    assert preflight.exit_status(findings) == 1
    assert find(findings, 'RC_OVERRIDE_TIME').fix == {'FS_GCS_TIMEOUT': 2.0}


def test_the_fixed_set_passes_every_rule():
    findings = check('ardupilot', FIXED, Options())
    assert [f for f in findings if f.severity != OK] == []
    assert preflight.exit_status(findings) == 0 and preflight.fixes(findings) == {}
    assert len(findings) == 16


def test_px4_sitl_as_it_boots_flies_manual_control_and_blocks_offboard():
    findings = check('px4', PX4_BOOT, Options())
    assert preflight.exit_status(findings) == 0
    assert [(f.name, f.severity) for f in findings if f.severity != OK] == [('NAV_RCL_ACT', WARN)]
    findings = check('px4', PX4_BOOT, TARGETS)
    assert [f.name for f in preflight.blocking(findings)] == ['COM_OBL_RC_ACT']
    assert preflight.fixes(findings) == {'NAV_RCL_ACT': 3, 'COM_OBL_RC_ACT': 4}


def test_nothing_read_gives_each_rule_its_worst_verdict_saying_so():
    findings = check('ardupilot', {}, Options())
    assert all(f.value is None for f in findings)
    assert all('not read from the autopilot' in f.why or f.name == 'RC_OVERRIDE_TIME'
               for f in findings)
    severity = {f.name: f.severity for f in findings}
    for name in ('MAV_GCS_SYSID', 'RC_OVERRIDE_TIME', 'FS_GCS_ENABLE', 'FS_OPTIONS (bit 4)',
                 'FLTMODE_CH', 'RCMAP_PITCH', 'RC2 (pitch)', 'RC_OPTIONS'):
        assert severity[name] == BLOCK, name
    for name in ('FS_GCS_TIMEOUT', 'FS_THR_ENABLE', 'FLTMODE1..6', 'ANGLE_MAX'):
        assert severity[name] == WARN, name
    present = {f.name: f.severity for f in check('ardupilot', {}, PRESENT)}
    assert present['FS_GCS_ENABLE'] == WARN and present['FLTMODE1..6'] == BLOCK
    px4 = {f.name: f.severity for f in check('px4', {}, Options())}
    assert px4 == {'COM_RC_IN_MODE': BLOCK, 'COM_RC_LOSS_T': WARN, 'NAV_RCL_ACT': BLOCK,
                   'MPC_MAN_TILT_MAX': WARN}


# ---------------------------------------------------------------- names to read


def test_names_are_what_the_rules_read_with_the_bridges_rc_names():
    rc = preflight.names('ardupilot', Options())
    assert rc[:2] == ('MAV_GCS_SYSID', 'SYSID_MYGCS')
    assert 'RC_OVERRIDE_TIME' in rc and 'GUID_OPTIONS' not in rc
    assert {'RC1_TRIM', 'RC2_TRIM', 'RC3_MIN', 'RC3_MAX', 'RC3_DZ'} <= set(rc)
    assert 'RC3_TRIM' not in rc                      # the bridge's throttle has no trim
    assert set(rc) >= set(COPTER_PARM) - {'GUID_OPTIONS', 'GUID_TIMEOUT', 'VISO_TYPE',
                                          'EK3_SRC1_POSXY', 'EK3_SRC1_VELXY',
                                          'EK3_SRC1_POSZ', 'EK3_SRC1_YAW', 'GPS1_TYPE',
                                          'RC3_TRIM'}
    targets = preflight.names('ardupilot', TARGETS)
    assert 'RC_OVERRIDE_TIME' not in targets and {'GUID_OPTIONS', 'GUID_TIMEOUT'} <= set(targets)
    tracker = preflight.names('ardupilot', TRACKER)
    assert {'VISO_TYPE', 'EK3_SRC1_YAW', 'GPS1_TYPE', 'GPS_TYPE'} <= set(tracker)
    moved = preflight.names('ardupilot', Options(rc_channels=(4, 2, 7)))
    assert 'RC7_MAX' in moved and 'RC4_TRIM' in moved and 'RC3_MAX' not in moved
    assert preflight.names('px4', Options()) == ('COM_RC_IN_MODE', 'COM_RC_LOSS_T',
                                                 'NAV_RCL_ACT', 'MPC_MAN_TILT_MAX')
    assert set(preflight.names('px4', Options(command_interface='attitude_target',
                                              pose_source='tracker'))) == set(PX4_BOOT)
    with pytest.raises(ValueError):
        preflight.names('inav', Options())


def test_missing_counts_a_renamed_parameter_read_under_either_name():
    options = Options()
    assert preflight.missing('ardupilot', options, COPTER_PARM) == ()
    older = dict(COPTER_PARM)
    older['SYSID_MYGCS'] = older.pop('MAV_GCS_SYSID')
    assert preflight.missing('ardupilot', options, older) == ()
    gone = dict(COPTER_PARM)
    del gone['MAV_GCS_SYSID'], gone['FS_OPTIONS']
    assert preflight.missing('ardupilot', options, gone) == (
        'MAV_GCS_SYSID', 'SYSID_MYGCS', 'FS_OPTIONS')


# -------------------------------------------------------------- ArduCopter rules


def test_gcs_system_id_must_be_the_bridges():
    f = verdict(changed(MAV_GCS_SYSID=1), 'MAV_GCS_SYSID')
    assert (f.severity, f.fix, f.wanted) == (BLOCK, {'MAV_GCS_SYSID': 255}, '255')
    assert 'dropped' in f.why
    assert verdict(changed(MAV_GCS_SYSID=1), 'MAV_GCS_SYSID',
                   Options(source_system=1)).severity == OK
    older = dict(FIXED, SYSID_MYGCS=7)
    del older['MAV_GCS_SYSID']
    f = verdict(older, 'SYSID_MYGCS')
    assert (f.severity, f.value, f.fix) == (BLOCK, 7.0, {'SYSID_MYGCS': 255})


@pytest.mark.parametrize('override, gcs, severity, fix', [
    (3.0, 5.0, BLOCK, {'FS_GCS_TIMEOUT': 2.0}),           # copter.parm: fell at 5.2 m/s
    (1.0, 2.0, BLOCK, {'RC_OVERRIDE_TIME': 3.0}),         # the README's timings: fell
    (2.4, 2.0, BLOCK, {'RC_OVERRIDE_TIME': 3.0}),         # within the 3 Hz check's margin
    (2.5, 2.0, OK, {}),
    (3.0, 2.0, OK, {}),                                   # landed at 0.49 m/s
    (0.0, 2.0, BLOCK, {'RC_OVERRIDE_TIME': 3.0}),         # overrides disabled
    (-1.0, 2.0, BLOCK, {'RC_OVERRIDE_TIME': 3.0}),        # never times out
])
def test_override_time_without_a_pilot_outlasts_the_gcs_failsafe(override, gcs, severity, fix):
    f = verdict(changed(RC_OVERRIDE_TIME=override, FS_GCS_TIMEOUT=gcs), 'RC_OVERRIDE_TIME')
    assert (f.severity, f.fix) == (severity, fix)
    assert f.wanted == f'>= FS_GCS_TIMEOUT+0.5 ({gcs + 0.5:g})'


@pytest.mark.parametrize('override, severity, fix', [
    (3.0, BLOCK, {'RC_OVERRIDE_TIME': 1.0}), (1.5, BLOCK, {'RC_OVERRIDE_TIME': 1.0}),
    (1.0, OK, {}), (0.5, OK, {}), (0.3, WARN, {'RC_OVERRIDE_TIME': 1.0}),
    (0.0, BLOCK, {'RC_OVERRIDE_TIME': 1.0}), (-1.0, BLOCK, {'RC_OVERRIDE_TIME': 1.0})])
def test_override_time_with_a_pilot_is_short(override, severity, fix):
    f = verdict(changed(RC_OVERRIDE_TIME=override), 'RC_OVERRIDE_TIME', PRESENT)
    assert (f.severity, f.fix, f.wanted) == (severity, fix, '0.5..1')


def test_override_time_is_not_checked_with_attitude_targets_and_needs_the_gcs_timeout():
    assert 'RC_OVERRIDE_TIME' not in {f.name for f in check('ardupilot', FIXED, TARGETS)}
    unread = dict(FIXED)
    del unread['FS_GCS_TIMEOUT']
    f = verdict(unread, 'RC_OVERRIDE_TIME')
    assert f.severity == BLOCK and 'FS_GCS_TIMEOUT was not read' in f.why


@pytest.mark.parametrize('value, alone, present', [
    (0, BLOCK, WARN), (5, OK, OK), (1, WARN, WARN), (3, WARN, WARN), (4, WARN, WARN),
    (7, WARN, WARN), (9, WARN, WARN)])
def test_gcs_failsafe_must_land(value, alone, present):
    f = verdict(changed(FS_GCS_ENABLE=value), 'FS_GCS_ENABLE')
    assert f.severity == alone and f.fix == ({} if value == 5 else {'FS_GCS_ENABLE': 5})
    assert verdict(changed(FS_GCS_ENABLE=value), 'FS_GCS_ENABLE', PRESENT).severity == present
    assert f.value == value and isinstance(f.value, preflight.Reading)
    assert preflight.text(f).startswith(f'{f.severity}: FS_GCS_ENABLE {value} (')


@pytest.mark.parametrize('value, severity', [(5.0, WARN), (2.0, OK), (1.0, WARN), (120.0, WARN)])
def test_gcs_timeout_is_two_seconds(value, severity):
    f = verdict(changed(FS_GCS_TIMEOUT=value, RC_OVERRIDE_TIME=200.0), 'FS_GCS_TIMEOUT')
    assert f.severity == severity and f.fix == ({} if value == 2.0 else {'FS_GCS_TIMEOUT': 2.0})


@pytest.mark.parametrize('value, alone, fix', [(16, BLOCK, 0), (20, BLOCK, 4), (0, OK, None),
                                               (4, OK, None), (8, OK, None)])
def test_fs_options_bit_4_must_be_clear_without_a_pilot(value, alone, fix):
    f = verdict(changed(FS_OPTIONS=value), 'FS_OPTIONS (bit 4)')
    assert f.severity == alone and f.fix == ({} if fix is None else {'FS_OPTIONS': fix})
    assert verdict(changed(FS_OPTIONS=value), 'FS_OPTIONS (bit 4)', PRESENT).severity == OK


def test_fs_options_bit_2_is_explained_with_attitude_targets():
    set_ = verdict(changed(FS_OPTIONS=4, GUID_OPTIONS=8), 'FS_OPTIONS (bit 2)', TARGETS)
    clear = verdict(changed(GUID_OPTIONS=8), 'FS_OPTIONS (bit 2)', TARGETS)
    assert set_.severity == clear.severity == OK
    assert 'leaves GUIDED_NOGPS alone' in set_.why and 'lands GUIDED_NOGPS' in clear.why
    assert 'FS_OPTIONS (bit 2)' not in {f.name for f in check('ardupilot', FIXED, Options())}


@pytest.mark.parametrize('value, options_bits, options, severity, fix', [
    (1, 0, Options(), WARN, {'FS_THR_ENABLE': 3}),      # RTL would undo the LAND
    (1, 8, Options(), OK, {}),                          # bit 3: continue landing
    (3, 0, Options(), OK, {}), (0, 0, Options(), OK, {}),
    (0, 16, PRESENT, WARN, {'FS_THR_ENABLE': 3}), (1, 16, PRESENT, OK, {})])
def test_radio_failsafe(value, options_bits, options, severity, fix):
    f = verdict(changed(FS_THR_ENABLE=value, FS_OPTIONS=options_bits), 'FS_THR_ENABLE', options)
    assert (f.severity, f.fix) == (severity, fix)


def test_mode_switch_channel_is_not_the_bridges():
    f = verdict(changed(FLTMODE_CH=3), 'FLTMODE_CH')
    assert f.severity == BLOCK and 'overrides' in f.why and f.fix == {}
    assert verdict(changed(FLTMODE_CH=0), 'FLTMODE_CH').severity == WARN
    assert verdict(changed(FLTMODE_CH=0), 'FLTMODE_CH', PRESENT).fix == {'FLTMODE_CH': 5}
    assert verdict(changed(FLTMODE_CH=0), 'FLTMODE_CH', PRESENT).severity == BLOCK
    assert verdict(changed(FLTMODE_CH=8), 'FLTMODE_CH').severity == OK


@pytest.mark.parametrize('modes, alone, present, targets', [
    ((7, 9, 6, 3, 5, 0), OK, OK, OK),            # copter.parm: LOITER and STABILIZE
    ((0,) * 6, WARN, BLOCK, WARN),               # the firmware's default: no way out
    ((2, 5, 9, 9, 9, 9), WARN, WARN, OK),        # no STABILIZE or ACRO position
    ((1, 1, 1, 16, 16, 16), OK, OK, OK)])        # ACRO and POSHOLD
def test_mode_switch_has_a_way_out_and_a_way_back(modes, alone, present, targets):
    params = changed(**{f'FLTMODE{i}': m for i, m in enumerate(modes, start=1)})
    assert verdict(params, 'FLTMODE1..6').severity == alone
    assert verdict(params, 'FLTMODE1..6', PRESENT).severity == present
    assert verdict(params, 'FLTMODE1..6', TARGETS).severity == targets
    assert verdict(params, 'FLTMODE1..6').value == ' '.join(map(str, modes))


def test_rc_map_is_the_bridges_channels():
    f = verdict(changed(RCMAP_PITCH=4), 'RCMAP_PITCH')
    assert f.severity == BLOCK and f.value == 4.0 and f.wanted == '2'
    moved = Options(rc_channels=(1, 4, 3))
    assert verdict(changed(RCMAP_PITCH=4), 'RCMAP_PITCH', moved).severity == OK


@pytest.mark.parametrize('values, axis, severity', [
    ({'RC2_MIN': 1600.0}, 'RC2 (pitch)', BLOCK),           # trim outside [min, max]
    ({'RC2_DZ': 600.0}, 'RC2 (pitch)', BLOCK),             # dead zone reaches the ends
    ({'RC3_MAX': 900.0}, 'RC3 (throttle)', BLOCK),         # max below min
    ({'RC1_MIN': 1300.0, 'RC1_MAX': 1700.0}, 'RC1 (roll)', WARN),   # a 400 us span
    ({'RC2_TRIM': 1600.0}, 'RC2 (pitch)', WARN),           # 100 us off centre
    ({'RC2_TRIM': 1540.0}, 'RC2 (pitch)', OK),
    ({'RC3_MIN': 1100.0, 'RC3_MAX': 1900.0}, 'RC3 (throttle)', OK)])
def test_rc_calibration_is_what_the_bridge_can_encode(values, axis, severity):
    findings = check('ardupilot', changed(**values), Options())
    assert find(findings, axis).severity == severity
    others = [f for f in findings if f.name.startswith('RC') and '(' in f.name and f.name != axis]
    assert [f.severity for f in others] == [OK, OK]           # each axis its own verdict


def test_two_bad_channels_get_two_blocks():
    findings = check('ardupilot', changed(RC1_MIN=1600.0, RC3_MAX=900.0), Options())
    assert [f.name for f in preflight.blocking(findings)] == ['RC1 (roll)', 'RC3 (throttle)']
    unread = dict(FIXED)
    del unread['RC2_DZ']
    f = verdict(unread, 'RC2 (pitch)')
    assert f.severity == BLOCK and 'RC2_DZ' in f.why


def test_rc_options_must_take_overrides():
    f = verdict(changed(RC_OPTIONS=34), 'RC_OPTIONS')
    assert (f.severity, f.fix) == (BLOCK, {'RC_OPTIONS': 32})
    assert 'RC_OPTIONS' not in {f.name for f in check('ardupilot', FIXED, TARGETS)}


@pytest.mark.parametrize('calibrated, autopilot, severity, fix', [
    (None, 3000.0, OK, {}), (30.0, 3000.0, OK, {}), (30.4, 3000.0, OK, {}),
    (35.0, 3000.0, BLOCK, {'ANGLE_MAX': 3500.0}), (25.0, 3000.0, WARN, {})])
def test_angle_max_against_the_calibration(calibrated, autopilot, severity, fix):
    f = verdict(changed(ANGLE_MAX=autopilot), 'ANGLE_MAX', Options(angle_max_deg=calibrated))
    assert (f.severity, f.fix) == (severity, fix)
    px4 = verdict(dict(PX4_BOOT, MPC_MAN_TILT_MAX=autopilot / 100.0), 'MPC_MAN_TILT_MAX',
                  Options(angle_max_deg=calibrated), 'px4')
    assert px4.severity == severity
    assert px4.fix == {'MPC_MAN_TILT_MAX': v / 100.0 for v in fix.values()}


@pytest.mark.parametrize('value, severity, fix', [(0, BLOCK, 8), (1, BLOCK, 9), (8, OK, None),
                                                  (12, OK, None)])
def test_guid_options_thrust_is_thrust(value, severity, fix):
    f = verdict(changed(GUID_OPTIONS=value), 'GUID_OPTIONS', TARGETS)
    assert f.severity == severity and f.fix == ({} if fix is None else {'GUID_OPTIONS': fix})
    if severity == BLOCK:
        assert 'bit 3 (8' in f.why and 'climb rate' in f.why


@pytest.mark.parametrize('value, severity', [(3.0, WARN), (1.0, OK), (0.5, OK), (0.3, OK),
                                             (0.1, WARN)])
def test_guid_timeout(value, severity):
    f = verdict(changed(GUID_TIMEOUT=value, GUID_OPTIONS=8), 'GUID_TIMEOUT', TARGETS)
    assert f.severity == severity and f.fix == ({} if severity == OK else {'GUID_TIMEOUT': 1.0})


def test_external_nav_as_shipped_blocks_and_as_set_for_a_tracker_passes():
    findings = check('ardupilot', FIXED, TRACKER)
    verdicts = {f.name: f.severity for f in findings}
    assert [n for n in ('VISO_TYPE', 'EK3_SRC1_POSXY', 'EK3_SRC1_VELXY')
            if verdicts[n] == BLOCK] == ['VISO_TYPE', 'EK3_SRC1_POSXY', 'EK3_SRC1_VELXY']
    assert [verdicts[n] for n in ('EK3_SRC1_POSZ', 'EK3_SRC1_YAW', 'GPS1_TYPE', 'EKF origin')] \
        == [WARN] * 4
    assert {k: v for k, v in preflight.fixes(findings).items() if k[:3] in ('VIS', 'EK3', 'GPS')} \
        == {'VISO_TYPE': 1, 'EK3_SRC1_POSXY': 6, 'EK3_SRC1_VELXY': 6, 'EK3_SRC1_POSZ': 6,
            'EK3_SRC1_YAW': 6, 'GPS1_TYPE': 0}
    indoors = changed(VISO_TYPE=1, EK3_SRC1_POSXY=6, EK3_SRC1_VELXY=0, EK3_SRC1_POSZ=6,
                      EK3_SRC1_YAW=6, GPS1_TYPE=0)
    assert [f for f in check('ardupilot', indoors, TRACKER, origin_set=True)
            if f.severity != OK] == []
    assert verdict(indoors, 'EKF origin', TRACKER, origin_set=False).severity == BLOCK
    assert verdict(changed(indoors, EK3_SRC1_YAW=2), 'EK3_SRC1_YAW', TRACKER).severity == BLOCK
    older = dict(indoors, GPS_TYPE=1)
    del older['GPS1_TYPE']
    assert verdict(older, 'GPS_TYPE', TRACKER).fix == {'GPS_TYPE': 0}
    assert 'VISO_TYPE' not in {f.name for f in check('ardupilot', indoors, Options())}


def test_the_bridges_release_without_a_pilot_and_an_armed_vehicle():
    release = Options(failsafe_action='release')
    assert verdict(FIXED, 'failsafe_action', release).severity == BLOCK
    assert 'failsafe_action' not in {f.name for f in check(
        'ardupilot', FIXED, Options(pilot='present', failsafe_action='release'))}
    f = verdict(FIXED, 'armed', armed=True)
    assert f.severity == WARN and 'not written while armed' in f.why
    assert 'armed' not in {f.name for f in check('ardupilot', FIXED, Options())}


# --------------------------------------------------------------------- PX4 rules


@pytest.mark.parametrize('value, alone, present', [
    (1, OK, BLOCK), (6, OK, OK), (8, OK, OK), (0, BLOCK, BLOCK), (4, BLOCK, BLOCK),
    (2, WARN, WARN), (3, WARN, WARN), (5, WARN, WARN), (9, BLOCK, BLOCK)])
def test_px4_manual_control_must_count(value, alone, present):
    f = verdict(dict(PX4_BOOT, COM_RC_IN_MODE=value), 'COM_RC_IN_MODE', Options(), 'px4')
    assert f.severity == alone and f.fix == ({} if alone == OK else {'COM_RC_IN_MODE': 1})
    f = verdict(dict(PX4_BOOT, COM_RC_IN_MODE=value), 'COM_RC_IN_MODE', PRESENT, 'px4')
    assert f.severity == present and f.fix == ({} if present == OK else {'COM_RC_IN_MODE': 6})


@pytest.mark.parametrize('value, severity', [(0.5, OK), (1.0, OK), (0.2, OK), (2.0, WARN),
                                             (0.1, WARN)])
def test_px4_rc_loss_time(value, severity):
    f = verdict(dict(PX4_BOOT, COM_RC_LOSS_T=value), 'COM_RC_LOSS_T', Options(), 'px4')
    assert f.severity == severity and f.fix == ({} if severity == OK else {'COM_RC_LOSS_T': 0.5})


@pytest.mark.parametrize('value, alone, present', [(3, OK, OK), (2, WARN, WARN), (1, BLOCK, WARN),
                                                   (5, BLOCK, WARN), (6, BLOCK, WARN)])
def test_px4_rc_loss_action_lands(value, alone, present):
    f = verdict(dict(PX4_BOOT, NAV_RCL_ACT=value), 'NAV_RCL_ACT', Options(), 'px4')
    assert f.severity == alone and f.fix == ({} if value == 3 else {'NAV_RCL_ACT': 3})
    assert verdict(dict(PX4_BOOT, NAV_RCL_ACT=value), 'NAV_RCL_ACT', PRESENT,
                   'px4').severity == present


@pytest.mark.parametrize('value, alone, present', [
    (4, OK, OK), (0, BLOCK, OK), (1, BLOCK, OK), (2, BLOCK, OK), (3, WARN, WARN),
    (5, BLOCK, WARN), (6, BLOCK, BLOCK), (7, BLOCK, BLOCK)])
def test_px4_offboard_loss_lands(value, alone, present):
    params = dict(PX4_BOOT, COM_OBL_RC_ACT=value)
    f = verdict(params, 'COM_OBL_RC_ACT', TARGETS, 'px4')
    assert f.severity == alone and f.fix == ({} if alone == OK else {'COM_OBL_RC_ACT': 4})
    assert verdict(params, 'COM_OBL_RC_ACT', Options(pilot='present',
                                                     command_interface='attitude_target'),
                   'px4').severity == present


@pytest.mark.parametrize('value, severity', [(1.0, OK), (0.3, OK), (3.0, WARN), (0.1, WARN)])
def test_px4_offboard_loss_time(value, severity):
    f = verdict(dict(PX4_BOOT, COM_OF_LOSS_T=value), 'COM_OF_LOSS_T', TARGETS, 'px4')
    assert f.severity == severity and f.fix == ({} if severity == OK else {'COM_OF_LOSS_T': 1.0})


def test_px4_offboard_keeps_the_rc_loss_failsafe_without_a_pilot_and_takes_targets():
    f = verdict(dict(PX4_BOOT, COM_RCL_EXCEPT=6), 'COM_RCL_EXCEPT', TARGETS, 'px4')
    assert (f.severity, f.fix) == (WARN, {'COM_RCL_EXCEPT': 2})
    assert verdict(dict(PX4_BOOT, COM_RCL_EXCEPT=2), 'COM_RCL_EXCEPT', TARGETS,
                   'px4').severity == OK
    assert verdict(dict(PX4_BOOT, COM_RCL_EXCEPT=4), 'COM_RCL_EXCEPT', Options(
        pilot='present', command_interface='attitude_target'), 'px4').severity == OK
    f = verdict(dict(PX4_BOOT, MAV_FWDEXTSP=0), 'MAV_FWDEXTSP', TARGETS, 'px4')
    assert (f.severity, f.fix) == (BLOCK, {'MAV_FWDEXTSP': 1})


def test_px4_external_vision():
    px4_tracker = Options(pose_source='tracker')
    findings = check('px4', PX4_BOOT, px4_tracker)
    assert {f.name: f.severity for f in findings if f.name.startswith('EKF2')} == {
        'EKF2_EV_CTRL': BLOCK, 'EKF2_HGT_REF': BLOCK, 'EKF2_EV_DELAY': WARN,
        'EKF2_GPS_CTRL': WARN, 'EKF2_MAG_TYPE': WARN}
    assert find(findings, 'EKF2_EV_DELAY').fix == {}          # the user measures the lag
    assert verdict(dict(PX4_BOOT, EKF2_EV_CTRL=3), 'EKF2_EV_CTRL', px4_tracker,
                   'px4').fix == {'EKF2_EV_CTRL': 11}
    assert verdict(dict(PX4_BOOT, EKF2_EV_CTRL=3), 'EKF2_EV_CTRL', px4_tracker,
                   'px4').severity == WARN
    assert verdict(dict(PX4_BOOT, EKF2_HGT_REF=0), 'EKF2_HGT_REF', px4_tracker,
                   'px4').severity == WARN
    indoors = dict(PX4_BOOT, NAV_RCL_ACT=3, EKF2_EV_CTRL=15, EKF2_HGT_REF=3, EKF2_EV_DELAY=15.0,
                   EKF2_GPS_CTRL=0, EKF2_MAG_TYPE=5)
    assert [f for f in check('px4', indoors, px4_tracker) if f.severity != OK] == []


def test_px4_heading_indoors_from_the_tracker_or_the_compass_never_neither():
    px4_tracker = Options(pose_source='tracker')
    with_yaw = dict(PX4_BOOT, EKF2_EV_CTRL=15)
    f = verdict(with_yaw, 'EKF2_MAG_TYPE', px4_tracker, 'px4')     # both: the compass fights
    assert (f.severity, f.fix) == (WARN, {'EKF2_MAG_TYPE': 5})
    assert verdict(dict(with_yaw, EKF2_MAG_TYPE=5), 'EKF2_MAG_TYPE', px4_tracker,
                   'px4').severity == OK
    f = verdict(dict(PX4_BOOT, EKF2_EV_CTRL=3, EKF2_MAG_TYPE=5), 'EKF2_MAG_TYPE',
                px4_tracker, 'px4')
    assert f.severity == BLOCK and 'no heading' in f.why
    assert f.fix == {'EKF2_EV_CTRL': 11}            # the same fix as EKF2_EV_CTRL's own
    findings = check('px4', dict(PX4_BOOT, EKF2_EV_CTRL=3, EKF2_MAG_TYPE=5), px4_tracker)
    assert preflight.fixes(findings)['EKF2_EV_CTRL'] == 11     # they merge
    assert 'EKF2_MAG_TYPE' not in preflight.names('px4', Options())    # GPS: not read
    assert 'EKF2_MAG_TYPE' in preflight.REBOOT


# -------------------------------------------------------------- presentation


def test_fixes_merge_and_refuse_to_disagree():
    a = Finding('A', 1.0, '2', BLOCK, 'why', {'P': 2})
    b = Finding('B', 1.0, '2', WARN, 'why', {'P': 2, 'Q': 0})
    ok = Finding('C', 1.0, '1', OK, 'fine', {'R': 9})
    assert preflight.fixes([a, b, ok]) == {'P': 2, 'Q': 0}
    with pytest.raises(ValueError):
        preflight.fixes([a, Finding('D', 1.0, '3', WARN, 'why', {'P': 3})])
    assert preflight.blocking([a, b, ok]) == [a]
    assert preflight.exit_status([b, ok]) == 0 and preflight.exit_status([a]) == 1


def test_table_puts_blocks_first_in_fixed_columns_and_counts():
    text = preflight.table(check('ardupilot', COPTER_PARM, Options()))
    lines = text.splitlines()
    assert lines[0].split() == ['NAME', 'VALUE', 'WANTED', 'VERDICT', 'WHY', '/', 'FIX']
    assert lines[-1] == '3 block, 2 warn, 11 ok: a flight is blocked'
    assert all(len(line) <= 132 for line in lines)
    rows = [line for line in lines[2:-1] if not line.startswith(' ')]
    assert [row.split()[0] for row in rows[:3]] == [
        'RC_OVERRIDE_TIME', 'FS_GCS_ENABLE', 'FS_OPTIONS']
    verdict_col = lines[0].index('VERDICT')
    assert [row[verdict_col:verdict_col + 5] for row in rows[:5]] == ['BLOCK'] * 3 + ['WARN '] * 2
    assert 'fix FS_GCS_ENABLE=5:' in text and 'fix FS_OPTIONS=0:' in text
    assert re.search(r'^FS_GCS_ENABLE\s+0 \(off\)\s+5 \(Land\)\s+BLOCK', text, re.M)
    assert preflight.table(check('ardupilot', FIXED, Options())).endswith(
        '0 block, 0 warn, 16 ok: nothing blocks a flight')


def test_json_has_every_finding_and_the_fixes():
    doc = json.loads(preflight.to_json(check('ardupilot', COPTER_PARM, Options()),
                                       {'profile': 'ardupilot'}))
    assert doc['profile'] == 'ardupilot' and doc['blocking'] is True
    assert doc['counts'] == {'block': 3, 'warn': 2, 'ok': 11}
    assert doc['fixes'] == {'FS_GCS_TIMEOUT': 2.0, 'FS_GCS_ENABLE': 5, 'FS_OPTIONS': 0,
                            'FS_THR_ENABLE': 3}
    gcs = [f for f in doc['findings'] if f['name'] == 'FS_GCS_ENABLE'][0]
    assert gcs == {'name': 'FS_GCS_ENABLE', 'value': 0.0, 'shown': '0 (off)',
                   'wanted': '5 (Land)', 'severity': 'block', 'why': gcs['why'],
                   'fix': {'FS_GCS_ENABLE': 5}}
    missing = json.loads(preflight.to_json(check('px4', {}, Options())))
    assert missing['findings'][0]['value'] is None


def test_refusal_and_text_name_the_setting():
    findings = check('ardupilot', changed(MAV_GCS_SYSID=1), Options())
    assert preflight.refusal(findings).startswith('preflight: MAV_GCS_SYSID 1 (wanted 255): ')
    assert preflight.refusal(check('ardupilot', FIXED, Options())) == ''
    line = preflight.text(find(findings, 'MAV_GCS_SYSID'))
    assert line.startswith('block: MAV_GCS_SYSID 1 (wanted 255): ')
    assert line.endswith('; fix: MAV_GCS_SYSID=255')


def test_options_refuse_what_cannot_be_judged_and_come_from_the_bridges_values():
    for bad in ({'pilot': 'maybe'}, {'command_interface': 'joystick'},
                {'rc_channels': (1, 1, 3)}, {'angle_max_deg': -3.0},
                {'failsafe_action': 'hover'}, {'pose_source': 'gps'}):
        with pytest.raises(ValueError):
            Options(**bad)
    o = Options.from_values({'source_system': 200, 'command_interface': 'attitude_target',
                             'roll_channel': 4, 'pitch_channel': 2, 'throttle_channel': 1,
                             'failsafe_action': 'release', 'pose_source': 'tracker'},
                            pilot='present', angle_max=math.radians(35.0))
    assert (o.source_system, o.targets, o.rc_channels, o.failsafe_action, o.pose_source,
            o.alone) == (200, True, (4, 2, 1), 'release', 'tracker', False)
    assert o.angle_max_deg == pytest.approx(35.0)
    assert Options(command_interface='manual_control').targets is False


def test_the_policy_in_the_module_doc_names_every_rule():
    doc = preflight.__doc__
    findings = (check('ardupilot', FIXED, Options(command_interface='attitude_target',
                                                  pose_source='tracker',
                                                  failsafe_action='release'), armed=True)
                + check('ardupilot', FIXED, Options())
                + check('px4', PX4_BOOT, Options(command_interface='attitude_target',
                                                 pose_source='tracker')))
    for f in findings:
        name = re.sub(r' \(.*\)$', '', f.name)
        name = 'RCn_MIN/TRIM/MAX' if re.fullmatch(r'RC\d', name) else name
        name = 'RCMAP_*' if name.startswith('RCMAP_') else name
        assert name in doc, name
