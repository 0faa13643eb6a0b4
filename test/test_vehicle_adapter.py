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
The bridge flies the vehicle simulator as it must fly ArduCopter SITL.

The vehicle simulator models the firmware (``pvtol_sim.ardupilot``) with constants
measured on SITL, not the bridge's mapping; so these closed loops can fail the way a
real autopilot makes a wrong bridge fail, and the first test checks that they do:
today's bridge of the real-autopilot issue (MOT_THST_HOVER trusted, u2 on the pitch
stick) climbs and limit-cycles here as it did on SITL.  The others fly the acceptance
of that issue (from the ground to (0, 1.5 m), 65 s, then +1 m in x) with the hover
parameter wrong by -15 % and +15 %, in STABILIZE and in ACRO, with the calibration the
command ``pvtol_bridge.calibrate`` wrote on SITL (config/mavlink_ardupilot_sitl.yaml).
"""

import dataclasses
import math

from pvtol_control.nodes.configfiles import find_config
from pvtol_control.nodes.paramspec import load_params_file
from pvtol_sim import ardupilot
from pvtol_sim.figures import failures, flight_figures
from pvtol_sim.mavlink_runner import simulate_mavlink
from pvtol_sim.runner import Scenario
import pytest

TRUE_HOVER = ardupilot.Airframe().hover_throttle
STEP = (65.0, 1.0, 1.5)


def scenario():
    sc = Scenario.from_file(find_config('paper.yaml'))
    return dataclasses.replace(sc, setpoint=(0.0, 1.5),
                               sim=dataclasses.replace(sc.sim, pitch0=0.0))


def sitl_calibration():
    values = load_params_file(find_config('mavlink_ardupilot_sitl.yaml'), 'pvtol_bridge')
    values.pop('url')
    return values


def fly(bridge_values, vehicle_values, duration=95.0, steps=(STEP,)):
    sc = scenario()
    rows, bridge, vehicle = simulate_mavlink(sc, duration, bridge_values, vehicle_values,
                                             realtime=False, setpoint_steps=steps)
    return flight_figures(rows, sc.setpoint, steps), rows, bridge, vehicle


def test_the_firmware_model_gives_what_sitl_gave():
    p = ardupilot.CopterParams()
    # hover at 1470 us through the throttle curve (mid stick 484, MOT_THST_HOVER 0.39)
    assert ardupilot.pilot_throttle(p.throttle, 1470, 0.39) == pytest.approx(0.3608, abs=1e-4)
    assert ardupilot.norm_input_dz(p.pitch, 1640) * 30.0 == pytest.approx(7.5)
    # a 3.75 degree STABILIZE step: 84 % at 0.3 s and 93 % at 0.4 s on SITL
    axis = ardupilot.Axis(p, ardupilot.Airframe())
    angle = rate = 0.0
    reached = {}
    for i in range(1, 401):
        axis.angle_input(math.radians(3.75), 0.0025)
        acc = axis.acceleration(angle, rate, 0.0025)
        rate += acc * 0.0025
        angle += rate * 0.0025
        reached[i] = math.degrees(angle) / 3.75
    # the firmware takes the override 20 ms after it is sent (rc_latency)
    assert 0.80 <= reached[112] <= 0.90 and 0.90 <= reached[152] <= 0.97
    assert max(reached.values()) < 1.02                     # no overshoot, as on SITL


def test_todays_bridge_fails_here_the_way_it_failed_on_sitl():
    # the user: RC 1000-2000 and MOT_THST_HOVER copied in, u2 on the pitch stick
    old = {'autopilot_params': 'configured', 'hover_throttle': 0.39,
           'hover_estimation': False, 'pitch_mapping': 'direct', 'out_of_plane_hold': False,
           'throttle_min': 1000, 'throttle_max': 2000, 'pitch_min': 1000, 'pitch_max': 2000,
           'roll_min': 1000, 'roll_max': 2000}
    figures, rows, _, _ = fly(old, {}, duration=65.0, steps=())
    assert figures['z_error'] > 10.0          # SITL: 43.6 m above the setpoint
    assert figures['pitch_pwm_std'] > 50.0    # SITL: bang-bang 1360 / 1640 us
    assert failures(figures)


@pytest.mark.parametrize('mode', ['stabilize', 'acro'])
@pytest.mark.parametrize('wrong', [-0.15, 0.15])
def test_the_bridge_flies_the_acceptance_with_the_hover_parameter_wrong(mode, wrong):
    values = sitl_calibration()
    values['hover_seed'] = 0.0                 # start from MOT_THST_HOVER, the wrong one
    hover_param = TRUE_HOVER * (1.0 + wrong)
    figures, rows, bridge, vehicle = fly(values, {'mode': mode,
                                                  'mot_thst_hover': hover_param})
    print(f'{mode} MOT_THST_HOVER {hover_param:.3f}:', {k: round(v, 4)
                                                        for k, v in figures.items()})
    assert not failures(figures), failures(figures)
    assert figures['hover_estimate'] == pytest.approx(TRUE_HOVER, rel=0.005)
    assert vehicle.rejected_overrides == 0


def attitude_target_values(mapping):
    values = sitl_calibration()
    values.update(hover_seed=0.0, command_interface='attitude_target', pitch_mapping=mapping)
    return values


#: The autopilot an attitude-target user sets up: GUID_OPTIONS 8, and, with no RC
#: receiver in the simulator, FS_OPTIONS 4 so the radio failsafe leaves GUIDED_NOGPS be.
GUIDED_SETUP = {'guid_options': 8, 'fs_options': 4}


@pytest.mark.parametrize('mapping', ['angle', 'rate'])
@pytest.mark.parametrize('wrong', [-0.15, 0.15])
def test_attitude_targets_fly_the_acceptance_in_guided_nogps(mapping, wrong):
    hover_param = TRUE_HOVER * (1.0 + wrong)
    figures, rows, bridge, vehicle = fly(attitude_target_values(mapping),
                                         dict(GUIDED_SETUP, mot_thst_hover=hover_param))
    print(f'attitude_target {mapping} MOT_THST_HOVER {hover_param:.3f}:',
          {k: round(v, 4) for k, v in figures.items()})
    assert not failures(figures), failures(figures)
    assert 'pitch_pwm_std' not in figures                # no PWM at all
    assert figures['hover_estimate'] == pytest.approx(TRUE_HOVER, rel=0.005)
    # every tick after the switch went to the firmware; none came from RC override
    assert vehicle.copter.attitude_targets >= 95 * 20 - 5
    assert vehicle.copter.refused_targets <= 3           # the ticks before GUIDED_NOGPS
    assert vehicle.accepted_overrides <= 20              # arming and the hand-back only


def test_attitude_targets_without_guid_options_bit_3_refuse_enable():
    from pvtol_sim.mavlink_runner import HandshakeError
    with pytest.raises(HandshakeError, match='GUID_OPTIONS is 0: bit 3'):
        fly(attitude_target_values('angle'), {'fs_options': 4}, duration=5.0, steps=())


def test_attitude_targets_without_a_receiver_or_fs_options_meet_the_radio_failsafe():
    # the firmware's rule, not the bridge's: RC_OVERRIDE_TIME after the sticks are handed
    # back there is no RC input, and RC_FS_TIMEOUT later the radio failsafe asks for LAND;
    # the bridge sees a mode it did not ask for and stops at once
    from pvtol_sim.mavlink_runner import HandshakeError
    with pytest.raises(HandshakeError, match='mode changed to LAND'):
        fly(attitude_target_values('angle'), {'guid_options': 8}, duration=20.0, steps=())


def test_the_simulators_guided_rules_are_the_firmwares():
    # handle_message_set_attitude_target: only in guided modes; the throttle-ignore bit,
    # rates given in part or a quaternion off unit length re-initialise (level, climb 0)
    copter = ardupilot.ArduCopter(ardupilot.CopterParams(guid_options=8))
    level, tilted = (1.0, 0.0, 0.0, 0.0), (0.9962, 0.0, 0.0872, 0.0)   # 10 deg nose up
    assert not copter.set_attitude_target(0b111, tilted, (0.0, 0.0, 0.0), 0.4)   # STABILIZE
    copter.set_mode(ardupilot.GUIDED_NOGPS)
    assert copter.set_attitude_target(0b111, tilted, (0.0, 0.0, 0.0), 0.4)
    assert copter.guided.angles[1] == pytest.approx(math.radians(10.0), abs=1e-3)
    assert copter.guided.use_thrust and copter.guided.thrust == 0.4
    for mask, q, thrust in ((0b1000111, tilted, 0.4), (0b011, tilted, 0.4),
                            (0b111, (1.0, 0.0, 0.1, 0.0), 0.4), (0b10000111, level, 0.4),
                            (0b111, tilted, math.nan)):
        assert not copter.set_attitude_target(mask, q, (0.0, 0.0, 0.0), thrust)
        assert copter.guided.angles == (0.0, 0.0) and not copter.guided.use_thrust
    assert copter.set_attitude_target(0b10000000, level, (0.0, 0.2, 0.0), 0.4)  # rates
    assert copter.guided.angles is None and copter.guided.rates == (0.0, 0.2)
    climb = ardupilot.ArduCopter()                    # GUID_OPTIONS 0: thrust is a climb rate
    climb.set_mode(ardupilot.GUIDED_NOGPS)
    assert climb.set_attitude_target(0b111, level, (0.0, 0.0, 0.0), 0.75)
    assert not climb.guided.use_thrust and climb.guided.climb == pytest.approx(1.25)
