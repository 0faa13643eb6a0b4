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
The bridge's parameters: defaults, ranges and meaning, in one place.

``RC_MAPPING_PARAMS`` describe the autopilot's RC setup and the stick mappings of
``rc_mapping``; the bridge and the MAVLink vehicle simulator both read them (so the
simulated autopilot decodes what the bridge encodes).  Defaults are ArduCopter's
(RCn_MIN 1100, TRIM 1500, MAX 1900, dead zones 30/20 us, MOT_THST_HOVER 0.35).

Safety-relevant defaults: ``failsafe_action`` is ``land``.  When overrides stop,
ArduPilot holds the last values for RC_OVERRIDE_TIME and then hands the channels back
to the RC receiver; a receiver with nobody on the sticks outputs throttle at minimum
and the vehicle falls.  Releasing is only safe with a safety pilot holding the
transmitter, so ``release`` must be chosen explicitly.  ``command_timeout`` 0.15 s (3
controller periods) puts the failsafe within 0.2 s of the last command at 20 Hz.
"""

import math

from pvtol_control.paramspec import ParamSpec

NODE_NAME = 'pvtol_bridge'

PROFILES = ('ardupilot', 'px4')
THROTTLE_CURVES = ('ardupilot', 'px4', 'linear')
PITCH_MAPPINGS = ('direct', 'rate')
FAILSAFE_ACTIONS = ('land', 'release')

RC_MAPPING_PARAMS = (
    ParamSpec('throttle_channel', 3, 'RC channel of the throttle (RCMAP_THROTTLE)', 1, 18,
              read_only=True),
    ParamSpec('pitch_channel', 2, 'RC channel of the pitch (RCMAP_PITCH)', 1, 18,
              read_only=True),
    ParamSpec('throttle_min', 1100, 'throttle PWM at stick down (RC3_MIN) [us]', 800, 2200),
    ParamSpec('throttle_max', 1900, 'throttle PWM at stick up (RC3_MAX) [us]', 800, 2200),
    ParamSpec('throttle_dead_zone', 30, 'throttle dead zone above min (RC3_DZ) [us]', 0, 400),
    ParamSpec('throttle_reversed', False, 'throttle channel reversed (RC3_REVERSED)'),
    ParamSpec('pitch_min', 1100, 'pitch PWM minimum (RC2_MIN) [us]', 800, 2200),
    ParamSpec('pitch_trim', 1500, 'pitch PWM at center (RC2_TRIM) [us]', 800, 2200),
    ParamSpec('pitch_max', 1900, 'pitch PWM maximum (RC2_MAX) [us]', 800, 2200),
    ParamSpec('pitch_dead_zone', 20, 'pitch dead zone around trim (RC2_DZ) [us]', 0, 400),
    ParamSpec('pitch_reversed', False, 'pitch channel reversed (RC2_REVERSED)'),
    ParamSpec('hover_throttle', 0.35,
              'throttle output that hovers (MOT_THST_HOVER / MPC_THR_HOVER), 0..1', 0.05, 0.95),
    ParamSpec('throttle_curve', 'ardupilot', "the autopilot's stick-to-throttle curve",
              choices=THROTTLE_CURVES),
    ParamSpec('pitch_mapping', 'direct',
              "u2 to pitch stick: direct (the paper's: stick = u2 / pitch_accel_max) or rate "
              '(ACRO: stick = rate setpoint q + tau u2)', choices=PITCH_MAPPINGS),
    ParamSpec('pitch_accel_max', 1.0, 'direct mapping: u2 at full stick [rad/s^2]', 0.01, 100.0),
    ParamSpec('pitch_rate_max', math.radians(30.0),
              'rate mapping: pitch rate at full stick (ACRO_RP_RATE) [rad/s]', 0.01, 20.0),
    ParamSpec('pitch_rate_tau', 0.05, "rate mapping: time constant of the autopilot's rate "
              'loop [s]', 0.001, 1.0),
)

BRIDGE_PARAMS = (
    ParamSpec('url', 'udpin:127.0.0.1:14550',
              'pymavlink connection: udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT or a '
              'serial device path', read_only=True),
    ParamSpec('baud', 57600, 'serial baud rate (serial URLs only)', 1200, 4000000,
              read_only=True),
    ParamSpec('profile', 'ardupilot',
              'ardupilot: RC_CHANNELS_OVERRIDE; px4: MANUAL_CONTROL', read_only=True,
              choices=PROFILES),
    ParamSpec('source_system', 255, 'our MAVLink system id (must equal SYSID_MYGCS / '
              'MAV_GCS_SYSID)', 1, 255, read_only=True),
    ParamSpec('source_component', 190, 'our MAVLink component id (190: mission planner)',
              0, 255, read_only=True),
    ParamSpec('target_system', 0, 'vehicle system id; 0 locks on the first vehicle heartbeat',
              0, 255, read_only=True),
    ParamSpec('target_component', 1, 'vehicle component id (1: autopilot)', 0, 255,
              read_only=True),
    ParamSpec('rate_hz', 20.0, 'override stream rate: one timer, one frame a tick [Hz]',
              1.0, 100.0, read_only=True),
    ParamSpec('command_timeout', 0.15,
              'cmd_accel older than this is stale: failsafe_action [s]', 0.02, 5.0),
    ParamSpec('link_timeout', 2.5,
              'no vehicle heartbeat for this long is link loss: failsafe_action [s]', 0.5, 30.0),
    ParamSpec('failsafe_action', 'land',
              'on disable/stale/link loss/shutdown: land (request LAND mode, then release) or '
              'release (hand the channels back to the RC receiver; only with a pilot on the '
              'sticks)', choices=FAILSAFE_ACTIONS),
    ParamSpec('release_duration', 1.0, 'how long release values are repeated [s]', 0.0, 10.0),
    ParamSpec('arm_timeout', 5.0, 'give up an arm request not confirmed by a heartbeat [s]',
              0.5, 60.0),
    ParamSpec('attitude_rate_hz', 50.0, 'ATTITUDE rate requested (SET_MESSAGE_INTERVAL) [Hz]',
              1.0, 400.0),
    ParamSpec('position_rate_hz', 50.0,
              'LOCAL_POSITION_NED rate requested (SET_MESSAGE_INTERVAL) [Hz]', 1.0, 400.0),
    ParamSpec('signing_key_file', '',
              'MAVLink 2 signing key file (64 hex digits or a passphrase); empty: off',
              read_only=True),
    ParamSpec('signing_key_env', '',
              'name of an environment variable holding the signing key; empty: off',
              read_only=True),
) + RC_MAPPING_PARAMS
