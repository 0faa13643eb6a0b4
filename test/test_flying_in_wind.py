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
Flying in wind against the vehicle simulator: the acceptance of issue 16, in make test.

The simulator blows SITL's wind (``pvtol_sim.wind``, written from SITL_State.cpp and
SIM_Aircraft.cpp, with the SIM_WIND_* parameters and their meaning) through SITL's
drag (``pvtol_sim.airframe``: momentum drag on the air's velocity per body axis plus
the body's quadratic drag, from SIM_Frame.cpp), so the bridge meets a wind that pushes,
a vehicle that leans into it, and gusts and turbulence as SITL makes them.  Each flight
is the real-autopilot acceptance with the SITL calibration: from the ground to (0,
1.5 m), 65 s, then +1 m in x; the vehicle faces 353 degrees as SITL's quad does, the
wind blows constant with height (SIM_WIND_T 1) from ahead (353) or from the side (83).
test_sitl.py flies the same against ArduCopter SITL.
"""

import dataclasses
import math
from pathlib import Path
import sys

from pvtol_sim import ardupilot
from pvtol_sim.figures import failures, GUST_BOUNDS, TURBULENCE_BOUNDS, WIND_BOUNDS
from pvtol_sim.figures import wind_figures
from pvtol_sim.mavlink_runner import simulate_mavlink
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_vehicle_adapter import scenario, sitl_calibration, STEP  # noqa: E402, I100

HEADING = math.radians(353.0 - 360.0)      #: SITL's quad faces 353 degrees


def fly_in_wind(mode='stabilize', speed=3.0, direction=353.0, turbulence=0.0,
                interface='rc_override', gust=None, wind=None):
    values = sitl_calibration()
    vehicle = {'mode': mode, 'wind_speed': speed, 'wind_direction': direction,
               'wind_turbulence': turbulence, 'wind_type': 1, 'yaw': HEADING}
    if interface == 'attitude_target':
        values.update(command_interface='attitude_target', pitch_mapping='auto')
        vehicle.update(guid_options=8, fs_options=4)
    sc = scenario()
    steps = ((gust[0], 'SIM_WIND_SPD', gust[1]),) if gust else ()
    rows, bridge, sim = simulate_mavlink(sc, 95.0, values, vehicle, realtime=False,
                                         setpoint_steps=(STEP,), sim_param_steps=steps)
    figures = wind_figures(rows, sc.setpoint, (STEP,), wind=wind,
                           gust_time=gust[0] if gust else None)
    print(f'{mode} {interface} wind {speed:g} m/s from {direction:g}, turbulence '
          f'{turbulence:g}:', {k: round(v, 3) for k, v in figures.items()})
    return figures


@pytest.mark.parametrize('mode, interface, direction', [
    ('stabilize', 'rc_override', 353.0), ('stabilize', 'rc_override', 83.0),
    ('acro', 'rc_override', 353.0), ('stabilize', 'attitude_target', 83.0)])
def test_a_steady_3_m_s_wind_is_held_from_ahead_and_from_the_side(mode, interface, direction):
    figures = fly_in_wind(mode, 3.0, direction, interface=interface, wind=3.0)
    assert not failures(figures, WIND_BOUNDS), failures(figures, WIND_BOUNDS)


def test_turbulence_on_a_3_m_s_wind():
    figures = fly_in_wind(turbulence=1.0)
    assert not failures(figures, TURBULENCE_BOUNDS), failures(figures, TURBULENCE_BOUNDS)


def test_a_gust_from_still_air_to_4_m_s():
    figures = fly_in_wind(speed=0.0, gust=(30.0, 4.0))
    assert not failures(figures, GUST_BOUNDS), failures(figures, GUST_BOUNDS)
    assert figures['z_error'] < 0.1


def safety_pilot(loiter_at):
    """
    Return a safety pilot on the simulator's radio, as on SITL's.

    ALT_HOLD up to about 1.8 m, then STABILIZE at mid stick (MOT_THST_HOVER 0.39 is
    above the 0.361 that hovers, so it climbs) and the bridge is enabled there (the
    runner waits for the heartbeat to show STABILIZE); at ``loiter_at`` the switch to
    LOITER.
    """
    state = {'phase': 'arm'}

    def pilot(t, vehicle, now):
        firmware, sticks = vehicle.firmware, vehicle.firmware.rc.pilot
        z = vehicle.plant.ros_state()[2]
        phase = state['phase']
        if phase == 'arm':                # the GCS puts it in ALT_HOLD, the pilot arms
            sticks.update({3: 1000, 5: 1800})
            firmware.set_mode(ardupilot.ALT_HOLD, 'GCS')
            firmware.arm_command(True, False, now)
            state['phase'] = 'climb'
        elif phase == 'climb':
            sticks[3] = 1700                      # about 1 m/s up
            if z >= 1.5:
                sticks[3] = 1500                  # mid stick: hold
                state.update(phase='hold', since=t)
        elif phase == 'hold' and t - state['since'] > 3.0:
            firmware.set_mode(ardupilot.STABILIZE, 'RC')
            state['phase'] = 'stabilize'
        elif phase == 'stabilize' and t >= loiter_at:
            sticks[5] = 1700                      # the switch to LOITER
            state['phase'] = 'loiter'
    return pilot


def test_a_safety_pilot_hands_over_in_the_air_and_takes_back_with_the_mode_switch():
    loiter_at = 70.0
    values = sitl_calibration()
    sc = dataclasses.replace(scenario(), setpoint=(0.0, 2.0))
    rows, bridge, vehicle = simulate_mavlink(
        sc, 78.0, values, {'rc_receiver': True, 'yaw': HEADING}, realtime=False,
        engage=True, pilot=safety_pilot(loiter_at))
    t, z, driving = rows['t'], rows['z'], rows['driving']
    engaged = next(i for i, d in enumerate(driving) if d == 1.0)
    z0 = z[engaged]
    during = range(engaged, next(i for i, ti in enumerate(t) if ti >= loiter_at))
    print(f'engaged at t = {t[engaged]:.2f} s, z = {z0:.3f} m, climbing '
          f'{rows["vz"][engaged]:.2f} m/s; lowest {min(z[i] for i in during):.3f}, '
          f'highest {max(z[i] for i in during):.3f}')
    assert 1.8 < z0 < 2.2 and rows['vz'][engaged] > 0.15        # climbing, as the pilot left it
    assert min(z[i] for i in during) > z0 - 0.3                    # no sink
    assert max(z[i] for i in during) < 2.0 + 0.3                   # no balloon up
    hold = [i for i in during if t[i] >= loiter_at - 15.0]
    assert sum(abs(z[i] - 2.0) for i in hold) / len(hold) < 0.1
    assert max(abs(rows['x'][i]) for i in hold) < 0.3
    # the switch: LOITER at once, the sticks back within 1 s, no mode asked by the bridge
    back = next(i for i, ti in enumerate(t) if ti >= loiter_at + 1.0)
    assert rows['mode'][back] == ardupilot.LOITER and driving[back] == 0.0
    assert math.isnan(rows['throttle_pwm'][back])
    assert 'mode changed to LOITER' in bridge.failsafe
    asked = [c for c in vehicle.commands if c[1] == 176 and c[0] > t[engaged] - 1.0]
    assert not asked, asked
