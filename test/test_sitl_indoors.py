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
Flying indoors on a tracker against real ArduPilot firmware: ArduCopter SITL, no GPS.

Skipped, saying why, as test_sitl.py is (``PVTOL_ARDUPILOT_SITL``).  SITL's GPS is
removed (``SIM_GPS1_ENABLE 0``, ``GPS1_TYPE 0``) and its EKF takes ExternalNav
(``VISO_TYPE 1``, ``EK3_SRC1_POSXY/VELXY/POSZ 6``: docs/indoors.md), beside the
preflight check's failsafe fixes; the bridge flies ``pose_source: tracker`` on a
motion-capture tracker that samples SITL's own truth (SIM_STATE on the bridge's link,
``mocap.Tracker``: 100 Hz, 15 ms, 2 mm) and forwards it to the EKF as ODOMETRY, with
the EKF origin set by SET_GPS_GLOBAL_ORIGIN (SITL's home).  Each flight is

    python -m pvtol_sim --backend mavlink --mavlink-url tcp:127.0.0.1:5760 --arm \
        --mavlink-params mavlink_ardupilot_sitl.yaml --pose-source tracker \
        --tracker-rate 100 --tracker-latency 0.015 --tracker-noise 0.002 \
        --flight-mode MODE --setpoint 0 1.5 --setpoint-step 65 1 1.5 --duration 95

and the rows the runner writes are SIM_STATE's truth in the tracker's plane, so the
figures (``figures.INDOOR_BOUNDS``) are judged in the truth, not the EKF's estimate.
"""

from pathlib import Path
import sys

from pvtol_sim.figures import failures, INDOOR_BOUNDS, wind_figures
from pvtol_sim.figures import WIND_BOUNDS
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import test_sitl as sitl  # noqa: E402 (beside this file; its skip reason is ours)

pytestmark = [pytest.mark.skipif(bool(sitl._skip_reason()),
                                 reason=sitl._skip_reason() or 'ok'),
              pytest.mark.timeout(480)]

#: No GPS, the EKF on ExternalNav (docs/indoors.md), with the failsafe fixes of each path.
INDOORS = {'SIM_GPS1_ENABLE': 0, 'GPS1_TYPE': 0, 'VISO_TYPE': 1, 'EK3_SRC1_POSXY': 6,
           'EK3_SRC1_VELXY': 6, 'EK3_SRC1_POSZ': 6}
SITL_HOME = {'ekf_origin_latitude': -35.363261, 'ekf_origin_longitude': 149.16523,
             'ekf_origin_altitude': 584.0}     #: SITL's default home (CMAC)
TRACKER = ('--pose-source', 'tracker', '--tracker-rate', '100', '--tracker-latency', '0.015',
           '--tracker-noise', '0.002')


def _report(title, figures, bounds=INDOOR_BOUNDS):
    print(f'ArduCopter SITL, {title}:')
    for name, value in figures.items():
        bound = bounds.get(name)
        print(f'  {name:16s} {value:9.4f}' + (f'  (bound {bound:g})' if bound else ''))


def _fly_indoors(mode, tmp_path, interface='rc_override', parm=None, extra=()):
    changes = dict(SITL_HOME)
    fixes = dict(sitl.FIXED, **INDOORS)
    base = parm
    if interface == 'attitude_target':
        changes.update(command_interface='attitude_target', pitch_mapping='angle')
        fixes = dict(sitl.PREFLIGHT_FIXES['attitude_target', 'absent'], **INDOORS)
        base = tmp_path / 'guided.parm'
        base.write_text((parm or sitl._parm()).read_text() + '\nGUID_OPTIONS 8\n')
    params = sitl.bridge_params(tmp_path, 'indoors.yaml', **changes)
    return sitl._fly(mode, tmp_path, params, base, fixes=fixes, extra=TRACKER + tuple(extra))


@pytest.mark.parametrize('mode, interface', [('stabilize', 'rc_override'),
                                             ('acro', 'rc_override'),
                                             ('stabilize', 'attitude_target')])
def test_arducopter_sitl_without_gps_flies_on_the_tracker(mode, interface, tmp_path):
    summary, rows = _fly_indoors(mode, tmp_path, interface)
    figures = wind_figures(rows, (0.0, 1.5), (sitl.STEP,))
    name = 'GUIDED_NOGPS (quaternion)' if interface == 'attitude_target' else mode.upper()
    _report(f'no GPS, on the tracker, {name} (SIM_STATE truth)', figures)
    assert not failures(figures, INDOOR_BOUNDS), failures(figures, INDOOR_BOUNDS)
    assert summary['tracker']['autopilot_positions'] > 1000     # the EKF took the pose
    assert summary['tracker']['refused'] == 0


def test_arducopter_sitl_without_gps_through_ros2_launch_on_a_vrpn_style_topic(tmp_path):
    """STABILIZE through ros2 launch: the bridge node on /vrpn_mocap/pvtol/pose."""
    import json
    scenario = sitl._ros_scenario(tmp_path, 1.5)
    out = tmp_path / 'ros.json'
    params = sitl.bridge_params(tmp_path, 'indoors.yaml', **SITL_HOME)
    flight = [sys.executable, str(Path(__file__).resolve().parent / 'sitl_ros_flight.py'),
              str(scenario), str(params), str(out), '--tracker']
    sitl._beside_sitl(flight, tmp_path, fixes=dict(sitl.FIXED, **INDOORS))
    result = json.loads(out.read_text())
    figures = result['figures']
    _report('no GPS, on the tracker, STABILIZE through ros2 launch (tracker pose)', figures)
    assert result['rows'] > 95 * 20 * 0.9
    assert not failures(figures, INDOOR_BOUNDS), failures(figures, INDOOR_BOUNDS)


def test_arducopter_sitl_without_gps_on_the_tracker_in_a_3_m_s_wind(tmp_path):
    wind = {'SIM_WIND_T': 1, 'SIM_WIND_SPD': 3, 'SIM_WIND_DIR': sitl.WIND_FROM['ahead']}
    summary, rows = _fly_indoors('stabilize', tmp_path, parm=sitl._parm_with(tmp_path, wind))
    figures = wind_figures(rows, (0.0, 1.5), (sitl.STEP,), wind=3.0)
    _report('no GPS, on the tracker, 3 m/s from ahead (SIM_STATE truth)', figures, WIND_BOUNDS)
    assert not failures(figures, WIND_BOUNDS), failures(figures, WIND_BOUNDS)


def test_arducopter_sitl_a_short_dropout_changes_nothing_and_a_lost_tracker_lands(tmp_path):
    # silent 0.2 s at 50 s: no failsafe; silent for good from 60 s: LAND within
    # tracker_timeout (0.3 s) + 0.1 s, the reason said, the vehicle on the ground
    summary, rows = _fly_indoors('stabilize', tmp_path, extra=(
        '--tracker-dropout', '50', '0.2', '--tracker-dropout', '60', '1000',
        '--watch-after-stop', '25'))
    t, x = rows['t'], rows['x']
    around = [abs(x[i]) for i, ti in enumerate(t) if 49.0 <= ti <= 55.0]
    print(f'excursion around the 0.2 s dropout: {max(around):.4f} m')
    assert max(around) <= 0.1
    stopped = summary['stopped']
    print('stopped:', stopped)
    assert 'tracker pose stale' in stopped['reason']
    assert 60.3 < stopped['t'] <= 60.3 + 0.1 + 0.05          # + one bridge tick
    assert summary['landed'], summary
    after = [(ti, z) for ti, z in zip(t, rows['z']) if ti >= stopped['t']]
    rate = max((a[1] - b[1]) / (b[0] - a[0]) for a, b in zip(after, after[1:]))
    print(f'after the failsafe (SIM_STATE): fastest descent {rate:.2f} m/s, '
          f'height at the end {after[-1][1]:.3f} m')
    assert after[-1][1] < 0.1 and rate < 1.5
