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

"""The autopilot's parameters: which are read, and what they set in the bridge."""

import math

from pvtol_bridge import autopilot
from pvtol_bridge.params import BRIDGE_PARAMS
from pvtol_control.nodes.paramspec import defaults, ParamError
import pytest

CONFIGURED = defaults(BRIDGE_PARAMS)
SITL = {'MOT_THST_HOVER': 0.38999998569488525, 'ANGLE_MAX': 3000.0, 'ATC_ANGLE_BOOST': 1.0,
        'ACRO_RP_RATE': 360.0, 'ACRO_RP_EXPO': 0.30000001192092896, 'ACRO_BAL_PITCH': 1.0,
        'ACRO_TRAINER': 2.0, 'ACRO_THR_MID': 0.0,
        'RC3_MIN': 1000.0, 'RC3_MAX': 2000.0, 'RC3_DZ': 30.0, 'RC3_REVERSED': 0.0,
        'RC2_MIN': 1000.0, 'RC2_TRIM': 1500.0, 'RC2_MAX': 2000.0, 'RC2_DZ': 20.0,
        'RC2_REVERSED': 0.0, 'RC1_MIN': 1000.0, 'RC1_TRIM': 1500.0, 'RC1_MAX': 2000.0,
        'RC1_DZ': 20.0, 'RC1_REVERSED': 0.0}


def test_the_names_follow_the_configured_channels():
    names = autopilot.wanted('ardupilot', CONFIGURED)
    assert set(names) == set(SITL)
    moved = dict(CONFIGURED, throttle_channel=4)
    assert 'RC4_MIN' in autopilot.wanted('ardupilot', moved)
    assert autopilot.wanted('px4', CONFIGURED) == autopilot.PX4_STICKS
    offboard = autopilot.wanted('px4', dict(CONFIGURED, command_interface='attitude_target'))
    assert 'COM_OF_LOSS_T' in offboard and 'MAV_FWDEXTSP' in offboard


def test_sitls_values_replace_the_configured_ones():
    merged, changes = autopilot.apply('ardupilot', BRIDGE_PARAMS, CONFIGURED, SITL)
    assert merged['hover_throttle'] == 0.39                     # float32 rounded
    assert merged['throttle_min'] == 1000 and merged['pitch_max'] == 2000
    assert merged['angle_max'] == pytest.approx(math.radians(30.0))
    assert merged['rate_max'] == pytest.approx(2 * math.pi)
    assert merged['rate_expo'] == 0.3 and merged['level_gain'] == 1.0
    assert ('throttle_min', 1100, 1000) in changes
    assert all(name != 'rate_expo' for name, _, _ in changes)   # 0.3 == 0.3: no change


def test_the_trainer_off_means_no_levelling():
    merged, _ = autopilot.apply('ardupilot', BRIDGE_PARAMS, CONFIGURED,
                                dict(SITL, ACRO_TRAINER=0.0))
    assert merged['level_gain'] == 0.0


def test_a_value_the_bridge_cannot_fly_with_is_refused_naming_its_source():
    with pytest.raises(ParamError, match='MOT_THST_HOVER'):
        autopilot.apply('ardupilot', BRIDGE_PARAMS, CONFIGURED, dict(SITL, MOT_THST_HOVER=0.99))
    merged, _ = autopilot.apply('ardupilot', BRIDGE_PARAMS, CONFIGURED,
                                dict(SITL, RC2_MIN=math.nan))
    assert merged['pitch_min'] == CONFIGURED['pitch_min']      # non-finite: ignored


def test_px4_parameters():
    merged, _ = autopilot.apply('px4', BRIDGE_PARAMS, dict(CONFIGURED, angle_boost=True),
                                {'MPC_THR_HOVER': 0.5, 'MPC_MAN_TILT_MAX': 35.0,
                                 'MC_ACRO_P_MAX': 100.0})
    assert merged['hover_throttle'] == 0.5
    assert merged['angle_max'] == pytest.approx(math.radians(35.0))
    assert merged['rate_max'] == pytest.approx(math.radians(100.0))
    # PX4 has no angle boost, no ACRO trainer; the bridge flies its linear ACRO only
    assert not merged['angle_boost'] and merged['level_gain'] == 0.0
    assert merged['rate_expo'] == 0.0


def test_px4_integers_arrive_bytewise():
    # PARAM_VALUE of PX4 SITL (2026-12-18): MPC_THR_CURVE 0, COM_RC_IN_MODE 1, NAV_RCL_ACT 2
    # as INT32 (6), their bytes in the float field; floats (9) as they are
    for value in (0, 1, 2, 4, -1, 100000):
        field = autopilot.encode('px4', value, 6)
        assert autopilot.decode('px4', field, 6) == value
    assert autopilot.decode('px4', autopilot.encode('px4', 1, 6), 6) == 1.0
    assert autopilot.encode('px4', 1, 6) == pytest.approx(1.4e-45, rel=0.01)   # not 1.0
    assert autopilot.decode('px4', 0.5, 9) == 0.5
    assert autopilot.decode('ardupilot', 8.0, 6) == 8.0      # ArduPilot: the value itself


def test_acro_thr_mid_only_when_set():
    assert autopilot.acro_hover(SITL) is None
    assert autopilot.acro_hover(dict(SITL, ACRO_THR_MID=0.45)) == 0.45
    for bad in (1.0, 0.01, 7.0):
        with pytest.raises(ValueError, match='ACRO_THR_MID'):
            autopilot.acro_hover(dict(SITL, ACRO_THR_MID=bad))
