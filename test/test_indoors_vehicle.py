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
Flying indoors on a tracker against the vehicle simulator, in lockstep (issue 26).

The vehicle simulator without its GPS (``gps: false``) has a position only from the
ODOMETRY the bridge forwards (``vision``, written from each firmware's source: the
frames it takes, ArduPilot's need of an origin), and the tracker (``mocap.Tracker``:
100 Hz, 15 ms, 2 mm, as the acceptance) samples its airframe's truth.  The rows are
that truth, so the figures are the acceptance's, in the truth: ArduCopter's bounds
(``INDOOR_BOUNDS``) and PX4's (``PX4_INDOOR_BOUNDS``); then the dropouts: 0.2 s
changes nothing, for good lands within tracker_timeout + 0.1 s, saying why.
"""

import dataclasses
import math

from pvtol_control.nodes.configfiles import find_config
from pvtol_control.nodes.paramspec import load_params_file
from pvtol_sim.figures import failures, INDOOR_BOUNDS, PX4_INDOOR_BOUNDS, wind_figures
from pvtol_sim.mavlink_runner import simulate_mavlink
from pvtol_sim.runner import Scenario
import pytest

TRACKER = {'rate_hz': 100.0, 'latency': 0.015, 'noise': 0.002}
STEP = (65.0, 1.0, 1.5)
CONFIGS = {'ardupilot': 'mavlink_ardupilot_sitl.yaml', 'px4': 'mavlink_px4_sih.yaml'}


def scenario():
    sc = Scenario.from_file(find_config('paper.yaml'))
    return dataclasses.replace(sc, setpoint=(0.0, 1.5),
                               sim=dataclasses.replace(sc.sim, pitch0=0.0))


def fly(autopilot, mode='stabilize', duration=95.0, tracker=None, watch=0.0, vehicle=None,
        **bridge):
    config = find_config(CONFIGS[autopilot])
    values = load_params_file(config, 'pvtol_bridge')
    values.pop('url')
    values.update(pose_source='tracker', **bridge)
    vehicle = dict(vehicle or {}, gps=False)
    if autopilot == 'px4':
        vehicle['autopilot'] = 'px4'
    report = {}
    rows, b, v = simulate_mavlink(scenario(), duration, values, vehicle, realtime=False,
                                  paths=(config,), setpoint_steps=(STEP,), flight_mode=mode,
                                  tracker=dict(TRACKER, **(tracker or {})), watch=watch,
                                  report=report)
    return rows, b, v, report


@pytest.mark.parametrize('autopilot, mode, interface', [
    ('ardupilot', 'stabilize', 'rc_override'), ('ardupilot', 'acro', 'rc_override'),
    ('ardupilot', 'stabilize', 'attitude_target'), ('px4', 'stabilize', 'rc_override'),
    ('px4', 'stabilize', 'attitude_target')])
def test_without_gps_the_bridge_flies_on_the_tracker(autopilot, mode, interface):
    extra = {'command_interface': interface} if interface == 'attitude_target' else {}
    if interface == 'attitude_target' and autopilot == 'ardupilot':
        extra.update(pitch_mapping='angle', vehicle={'guid_options': 8, 'fs_options': 4})
    if interface == 'attitude_target' and autopilot == 'px4':
        extra['preflight'] = 'warn'      # the simulated PX4 boots with COM_OBL_RC_ACT 0
    rows, bridge, vehicle, report = fly(autopilot, mode, **extra)
    figures = wind_figures(rows, (0.0, 1.5), (STEP,))
    bounds = INDOOR_BOUNDS if autopilot == 'ardupilot' else PX4_INDOOR_BOUNDS
    print(autopilot, mode, interface, {k: round(v, 4) for k, v in figures.items()})
    assert not failures(figures, bounds), failures(figures, bounds)
    tracked = report['tracker']
    assert tracked['refused'] == 0 and tracked['received'] >= 95 * 100 - 5
    assert tracked['forwarded'] / tracked['received'] == pytest.approx(0.5, abs=0.01)  # 50 Hz
    # the autopilot's own estimate is the forwarded pose: it follows the truth
    (n, e, d), _ = vehicle.vision.estimate(vehicle.now)
    x, _, z, _, _, _ = vehicle.plant.ros_state()
    y = vehicle.cross_state()[0]
    c, s = math.cos(vehicle.config.yaw), math.sin(vehicle.config.yaw)
    assert math.dist((n, e, -d), (x * c - y * s, x * s + y * c, z)) < 0.05
    assert vehicle.vision.ignored == 0
    if autopilot == 'ardupilot':
        assert vehicle.vision.origin is not None and tracked['origin_sends'] >= 1


def test_px4s_gyro_noise_needs_the_pitch_rate_low_pass():
    """
    The gyro of PX4 SIH: 0.035 rad/s rms off the truth (``px4.SIH_AIRFRAME``'s ``rate_noise``).

    The AHRS integrates it (its pitch wanders 0.6 degrees).  Unfiltered, the rate clips
    (65)'s outer saturation (the paper's d = 0.03) and the hold misses PX4's 0.1 m (SIH on
    the tracker: 0.09-0.29 m); mavlink_px4_sih.yaml's pitch_rate_cutoff_hz 2 with the
    tracker's correction rate taken off the gyro holds it.
    """
    errors = {}
    for cutoff in (0.0, 2.0):
        rows, _, _, _ = fly('px4', duration=66.0, pitch_rate_cutoff_hz=cutoff)
        errors[cutoff] = wind_figures(rows, (0.0, 1.5), (STEP,))['x_error']
    print('PX4 on the tracker, mean |x - x_d| by pitch_rate_cutoff_hz:', errors)
    assert errors[0.0] > PX4_INDOOR_BOUNDS['x_error'] >= errors[2.0]
    assert errors[2.0] < 0.8 * errors[0.0]


def test_a_short_dropout_changes_nothing():
    rows, bridge, _, report = fly('ardupilot', duration=60.0,
                                  tracker={'dropouts': [(50.0, 0.2)]})
    around = [abs(x) for t, x in zip(rows['t'], rows['x']) if 49.0 <= t <= 55.0]
    assert max(around) <= 0.1 and report['stopped'] is None       # flown to the end
    assert report['tracker']['dropped'] == 20                         # 0.2 s at 100 Hz


@pytest.mark.parametrize('autopilot', ['ardupilot', 'px4'])
def test_a_lost_tracker_lands_within_tracker_timeout_saying_why(autopilot):
    rows, bridge, vehicle, report = fly(autopilot, duration=90.0, watch=25.0,
                                        tracker={'dropouts': [(50.0, 1000.0)]})
    stopped = report['stopped']
    # the last pose was taken before 50 s; one tick (50 ms) of the bridge on top
    assert 50.0 + 0.3 < stopped['t'] <= 50.0 + 0.3 + 0.1, stopped
    assert stopped['reason'].startswith('tracker pose stale (')
    assert 'tracker_timeout 0.3 s' in stopped['reason']
    assert report['landed'] and not vehicle.armed
    z = [z for t, z in zip(rows['t'], rows['z']) if t > stopped['t']]
    assert z[-1] < 0.05 and min(z) > -0.05          # on the ground, not through it
