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
Flying indoors on a tracker against real PX4 firmware: PX4 SIH without its GPS.

Skipped, saying why, as test_px4_sitl.py is (``PVTOL_PX4_SITL``).  SIH's GPS is removed
(``SENS_EN_GPSSIM 0``, ``EKF2_GPS_CTRL 0``) and EKF2 fuses external vision only
(``EKF2_EV_CTRL 15``, ``EKF2_HGT_REF 3``, ``EKF2_EV_DELAY 15``, the compass off,
``EKF2_MAG_TYPE 5``: docs/indoors.md); the
bridge flies ``pose_source: tracker`` on a motion-capture tracker that samples SIH's own
truth (HIL_STATE_QUATERNION on PX4's second link, ``--truth-url``) and forwards it to
EKF2 as ODOMETRY.  Each flight is

    python -m pvtol_sim --backend mavlink --mavlink-url udpin:127.0.0.1:14550 --arm \
        --mavlink-params mavlink_px4_sih.yaml --flight-mode MODE \
        --pose-source tracker --tracker-rate 100 --tracker-latency 0.015 \
        --tracker-noise 0.002 --truth-url udpin:127.0.0.1:14540 \
        --setpoint 0 1.5 --setpoint-step 65 1 1.5 --duration 95

(OFFBOARD: ``command_interface: attitude_target``), judged in SIH's truth
(``figures.PX4_INDOOR_BOUNDS``); EKF2's velocity against the truth is printed.
"""

import math
from pathlib import Path
import statistics
import sys

from pvtol_sim.figures import failures, PX4_INDOOR_BOUNDS, wind_figures
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import test_px4_sitl as px4  # noqa: E402 (beside this file; its skip reason is ours)

pytestmark = [pytest.mark.skipif(bool(px4._skip_reason()), reason=px4._skip_reason() or 'ok'),
              pytest.mark.timeout(480)]

#: No GPS, EKF2 on external vision (docs/indoors.md).
INDOORS = {'SENS_EN_GPSSIM': 0, 'EKF2_GPS_CTRL': 0, 'EKF2_EV_CTRL': 15, 'EKF2_HGT_REF': 3,
           'EKF2_EV_DELAY': 15, 'EKF2_MAG_TYPE': 5}
TRACKER = ['--pose-source', 'tracker', '--tracker-rate', '100', '--tracker-latency', '0.015',
           '--tracker-noise', '0.002', '--truth-url', 'udpin:127.0.0.1:14540']
FLIGHTS = {'stabilized': ('stabilize', {}), 'acro': ('acro', {}),
           'offboard_quaternion': ('stabilize', {'command_interface': 'attitude_target',
                                                 'pitch_mapping': 'angle'}),
           'offboard_rates': ('stabilize', {'command_interface': 'attitude_target',
                                            'pitch_mapping': 'rate'})}


def _fly_indoors(name, tmp_path, mode, extra=(), **changes):
    import json
    out = tmp_path / f'{name}.csv'
    params = dict(INDOORS, **(px4.OFFBOARD_FIXES if changes else {}))
    runner = [sys.executable, '-m', 'pvtol_sim', '--backend', 'mavlink',
              '--mavlink-url', 'udpin:127.0.0.1:14550', '--arm',
              '--mavlink-params', str(px4._params(tmp_path, **changes)), '--flight-mode', mode,
              '--setpoint', '0', '1.5', '--setpoint-step', *(str(v) for v in px4.STEP),
              '--duration', '95', '--csv', str(out), '--no-plot', *TRACKER, *extra]
    done, log = px4._beside_px4(runner, tmp_path, px4_params=params)
    assert done.returncode == 0, (done.stdout[-2000:], done.stderr[-3000:], log[-2000:])
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    return summary, px4.rigs.read_rows(out), log


def _velocity_error(rows, start=20.0):
    """Return (mean, rms) of EKF2's velocity along the plane less the truth's [m/s]."""
    d = [a - v for t, a, v in zip(rows['t'], rows['autopilot_vx'], rows['vx'])
         if t >= start and math.isfinite(a)]
    return statistics.fmean(d), math.sqrt(statistics.fmean(e * e for e in d))


@pytest.mark.parametrize('name', list(FLIGHTS))
def test_px4_sih_without_gps_flies_on_the_tracker(name, tmp_path):
    mode, changes = FLIGHTS[name]
    summary, rows, log = _fly_indoors(name, tmp_path, mode, **changes)
    figures = wind_figures(rows, (0.0, 1.5), (px4.STEP,))
    px4._report(f'no GPS, on the tracker, {name} (SIH truth)', figures)
    mean, rms = _velocity_error(rows)
    print(f'  EKF2 velocity along the plane - truth: mean {mean:+.3f}, rms {rms:.3f} m/s; '
          f"tracker: {summary['tracker']}")
    assert summary['tracker']['autopilot_positions'] > 1000     # EKF2 took the pose
    assert not failures(figures, PX4_INDOOR_BOUNDS), failures(figures, PX4_INDOOR_BOUNDS)


def test_px4_sih_on_the_tracker_climbs_fast_with_the_designed_gains(tmp_path):
    """
    Issue 27's PX4 climb, on the tracker: the designer's gains, STABILIZED, no GPS.

    config/designed_ardupilot_sitl.yaml (its room and climb are this flight's) with the
    PX4 calibration.  With SIH's GPS the climb took 30.8-30.9 s, EKF2's height up to 0.15 m
    off the truth (test_px4_sitl.py); on the tracker EKF2's height is the tracker's.
    Judged in SIH's truth (the rows): within 0.1 m of 1.5 m for good at most 15 s after
    the lift-off, the overshoot at most 0.15 m, and PX4's indoor bounds.
    """
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import sitl_truth
    summary, rows, log = _fly_indoors('designed', tmp_path, 'stabilize',
                                      ['--config', str(px4.find_config(
                                          'designed_ardupilot_sitl.yaml'))])
    figures = wind_figures(rows, (0.0, 1.5), (px4.STEP,))
    px4._report('no GPS, on the tracker, designed gains (SIH truth)', figures)
    truth = [(t, x, 0.0, z) for t, x, z in zip(rows['t'], rows['x'], rows['z'])]
    judged = sitl_truth.climb_and_step(rows, truth, 1.5, px4.STEP[:2])
    print('  issue 27:', {k: round(v, 3) for k, v in judged.items()})
    assert judged, 'no lift-off in the rows'
    assert judged['climb_time'] <= 15.0, judged
    assert judged['climb_overshoot'] <= 0.15, judged
    assert not failures(figures, PX4_INDOOR_BOUNDS), failures(figures, PX4_INDOOR_BOUNDS)
