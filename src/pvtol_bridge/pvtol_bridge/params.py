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

Five groups:

- ``RC_MAPPING_PARAMS``: the autopilot's RC setup and throttle curve (``rc_mapping``).
  Defaults are ArduCopter's firmware defaults (RCn_MIN 1100, TRIM 1500, MAX 1900, dead
  zones 30/20 us, MOT_THST_HOVER 0.35).  With ``autopilot_params: read`` (the default)
  the bridge reads these from the autopilot at connect and uses the autopilot's values,
  since the mapping must invert what the firmware really does.
- ``ATTITUDE_PARAMS``: the attitude-loop inversion (``attitude``): what the pitch stick
  means in the flight mode, and the calibrated lead of the autopilot's loop.
- ``HOVER_PARAMS``: the hover-thrust estimate (``hover``).
- ``CROSS_AXIS_PARAMS``: the out-of-plane hold (``crossaxis``), outside the paper.
- ``WIND_PARAMS``: the wind estimate (``wind``), outside the paper.
- ``TRACKER_PARAMS``: the pose source: the autopilot's estimate, or a motion-capture
  tracker's pose (``tracker``, ``room``, ``external_nav``; docs/indoors.md).

Safety-relevant defaults: ``failsafe_action`` is ``land``.  When overrides stop,
ArduPilot holds the last values for RC_OVERRIDE_TIME and then hands the channels back
to the RC receiver; a receiver with nobody on the sticks outputs throttle at minimum
and the vehicle falls.  Releasing is only safe with a safety pilot holding the
transmitter, so ``release`` must be chosen explicitly.  ``command_timeout`` 0.15 s (3
controller periods) puts the failsafe within 0.2 s of the last command at 20 Hz.
"""

import math

from pvtol_control.nodes.paramspec import ParamSpec

NODE_NAME = 'pvtol_bridge'

PROFILES = ('ardupilot', 'px4')
THROTTLE_CURVES = ('ardupilot', 'px4', 'linear')
PITCH_MAPPINGS = ('auto', 'angle', 'rate', 'direct')
FAILSAFE_ACTIONS = ('land', 'release')
AUTOPILOT_PARAMS = ('read', 'configured')
PREFLIGHT_MODES = ('enforce', 'warn')
SAFETY_PILOTS = ('absent', 'present')
COMMAND_INTERFACES = ('rc_override', 'attitude_target')
POSE_SOURCES = ('autopilot', 'tracker')
TRACKER_PLANES = ('enable', 'room')


def _centred(name, number, rcmap):
    return (
        ParamSpec(f'{name}_channel', number, f'RC channel of the {name} ({rcmap})', 1, 18,
                  read_only=True),
        ParamSpec(f'{name}_min', 1100, f'{name} PWM minimum (RCn_MIN) [us]', 800, 2200),
        ParamSpec(f'{name}_trim', 1500, f'{name} PWM at center (RCn_TRIM) [us]', 800, 2200),
        ParamSpec(f'{name}_max', 1900, f'{name} PWM maximum (RCn_MAX) [us]', 800, 2200),
        ParamSpec(f'{name}_dead_zone', 20, f'{name} dead zone around trim (RCn_DZ) [us]',
                  0, 400),
        ParamSpec(f'{name}_reversed', False, f'{name} channel reversed (RCn_REVERSED)'),
    )


RC_MAPPING_PARAMS = (
    ParamSpec('throttle_channel', 3, 'RC channel of the throttle (RCMAP_THROTTLE)', 1, 18,
              read_only=True),
    ParamSpec('throttle_min', 1100, 'throttle PWM at stick down (RCn_MIN) [us]', 800, 2200),
    ParamSpec('throttle_max', 1900, 'throttle PWM at stick up (RCn_MAX) [us]', 800, 2200),
    ParamSpec('throttle_dead_zone', 30, 'throttle dead zone above min (RCn_DZ) [us]', 0, 400),
    ParamSpec('throttle_reversed', False, 'throttle channel reversed (RCn_REVERSED)'),
) + _centred('pitch', 2, 'RCMAP_PITCH') + _centred('roll', 1, 'RCMAP_ROLL') + (
    ParamSpec('hover_throttle', 0.35,
              "the autopilot's hover parameter (MOT_THST_HOVER / MPC_THR_HOVER), 0..1: the "
              "throttle curve's mid stick, and the seed of the hover estimate", 0.05, 0.95),
    ParamSpec('throttle_curve', 'ardupilot', "the autopilot's stick-to-throttle curve",
              choices=THROTTLE_CURVES),
)

ATTITUDE_PARAMS = (
    ParamSpec('pitch_mapping', 'auto',
              'what the pitch stick means: angle (STABILIZE: a lean angle), rate (ACRO: a '
              'body rate), auto (angle in STABILIZE, rate in ACRO; refused in other modes) '
              "or direct (the paper's: stick = u2 / pitch_accel_max)", choices=PITCH_MAPPINGS),
    ParamSpec('angle_max', math.radians(30.0),
              'lean angle at full stick (ANGLE_MAX; PX4 MPC_MAN_TILT_MAX) [rad]',
              math.radians(5.0), math.radians(80.0)),
    ParamSpec('angle_lead1', 0.2, 'angle mapping: lead of the attitude loop, tau1 + tau2 '
              '(calibrated) [s]', 0.0, 2.0),
    ParamSpec('angle_lead2', 0.01, 'angle mapping: tau1 tau2 of the attitude loop '
              '(calibrated) [s^2]', 0.0, 1.0),
    ParamSpec('angle_boost', True,
              'the autopilot divides the throttle by cos(tilt) in angle mode (ATC_ANGLE_BOOST)'),
    ParamSpec('rate_max', math.radians(360.0),
              'rate mapping: body rate at full stick (ACRO_RP_RATE) [rad/s]', 0.05, 20.0),
    ParamSpec('rate_expo', 0.3, 'rate mapping: stick expo (ACRO_RP_EXPO)', -0.5, 0.94),
    ParamSpec('level_gain', 1.0, "rate mapping: the ACRO trainer's levelling "
              '(ACRO_BAL_PITCH; 0 with ACRO_TRAINER 0) [1/s]', 0.0, 10.0),
    ParamSpec('rate_lead', 0.05, 'rate mapping: lag of the attitude behind its target '
              '(calibrated) [s]', 0.0, 1.0),
    ParamSpec('hover_pitch', 0.0, "the autopilot's pitch while it hovers still, its thrust "
              'straight up (MAVLink sign, nose up positive; calibrated) [rad]',
              math.radians(-10.0), math.radians(10.0)),
    ParamSpec('hover_roll', 0.0, "the autopilot's roll while it hovers still, its thrust "
              'straight up (right wing down positive; calibrated) [rad]', math.radians(-10.0),
              math.radians(10.0)),
    ParamSpec('pitch_accel_max', 1.0, 'direct mapping: u2 at full stick [rad/s^2]', 0.01, 100.0),
    ParamSpec('pitch_limit', math.radians(15.0),
              'bound of the reference pitch the bridge steers to [rad]', math.radians(1.0),
              math.radians(45.0)),
    ParamSpec('pitch_sync_time', 2.0,
              'the reference pitch drifts to the measured one with this time constant; 0: '
              'never [s]', 0.0, 60.0),
    ParamSpec('pitch_rate_cutoff_hz', 0.0,
              "first-order low-pass of the autopilot's pitch rate the controller sees (its "
              "gyro noise would clip (65)'s outer saturation); 0: the rate as sent [Hz]",
              0.0, 25.0),
)

HOVER_PARAMS = (
    ParamSpec('hover_estimation', True,
              'estimate the hover throttle online (off: trust hover_throttle, as the paper '
              'assumes)'),
    ParamSpec('hover_seed', 0.0,
              'where the hover estimate starts (a calibrated hover throttle output); 0: the '
              "autopilot's hover parameter (hover_throttle)", 0.0, 0.95),
    ParamSpec('hover_range', 0.4,
              'the estimate stays within hover_throttle * (1 -+ this)', 0.05, 0.9),
    ParamSpec('hover_search_start', 0.75,
              'take-off search from the ground starts at this fraction of hover_throttle',
              0.3, 1.0),
    ParamSpec('hover_search_rate', 0.04,
              'and rises by this fraction of hover_throttle per second until lift-off [1/s]',
              0.005, 0.5),
    ParamSpec('hover_drift', 0.05,
              'random walk of the hover estimate, relative [1/sqrt(s)]', 0.0001, 1.0),
    ParamSpec('ground_range', True,
              "lift-off and the ground band by a downward range sensor's DISTANCE_SENSOR, "
              "where the autopilot streams one, not by its position (PX4 SIH's read "
              '0.16-0.38 m with the vehicle back on the ground)'),
    ParamSpec('thrust_delay', 0.05, 'from the throttle sent to the thrust [s]', 0.0, 0.5),
    ParamSpec('vertical_drag', 0.3, "the rotors' drag on the climb rate (a quad's: 0.3 or so; "
              'calibrated) [1/s]', 0.0, 5.0),
    ParamSpec('horizontal_drag', 0.3, 'the drag on the motion along the plane (calibrated) '
              '[1/s]', 0.0, 5.0),
    ParamSpec('drag_compensation', True,
              'present model (2), which has no drag: thrust for the climb drag, tilt for the '
              'drag along the plane (the controller sees the tilt model (2) needs)'),
)

CROSS_AXIS_PARAMS = (
    ParamSpec('out_of_plane_hold', True,
              'hold the axis across the flight plane with the roll channel (outside the '
              'paper); off leaves roll to the radio'),
    ParamSpec('out_of_plane_kp', 0.6, 'out-of-plane hold: position gain [1/s^2]', 0.01, 5.0),
    ParamSpec('out_of_plane_kd', 1.2, 'out-of-plane hold: velocity gain [1/s]', 0.01, 10.0),
    ParamSpec('out_of_plane_max_angle', math.radians(5.0),
              'out-of-plane hold: largest roll it asks [rad]', math.radians(0.5),
              math.radians(20.0)),
)

WIND_PARAMS = (
    ParamSpec('wind_estimation', True,
              'estimate the steady horizontal force along and across the plane (wind on '
              'the drag, trim) and cancel it with tilt, so the controller sees model (2) in '
              'still air (off: the paper, which has no wind)'),
    ParamSpec('wind_tilt_limit', 0.5,
              'the compensating tilt stays within this fraction of angle_max (ANGLE_MAX); '
              'beyond it /diagnostics warns that the wind is more than the bridge can hold',
              0.05, 0.9),
    ParamSpec('quadratic_drag', 0.0,
              "the body's drag on the square of the air's speed, to show the wind in m/s "
              "(SITL's quad: 0.0336, from its SIM_Frame; 0: linear drag only) [1/m]",
              0.0, 1.0),
    ParamSpec('velocity_window', 0.0,
              'the horizontal velocity is the slope of the position over this window, not '
              "the autopilot's (PX4 SIH's was off by 0.3 m/s, its position's slope over "
              "0.5 s by 0.07) [s]; 0: the autopilot's", 0.0, 2.0),
    ParamSpec('wind_drift', 2.0,
              'random walk of the estimated force: how fast it follows a gust '
              '[m/s^2/sqrt(s)]', 0.005, 2.0),
)

TRACKER_PARAMS = (
    ParamSpec('pose_source', 'autopilot',
              "autopilot: fly on the autopilot's own position (LOCAL_POSITION_NED); tracker: "
              'on a motion-capture pose (tracker_topic, room ENU), forwarded to the '
              "autopilot's EKF as ODOMETRY (docs/indoors.md)", read_only=True,
              choices=POSE_SOURCES),
    ParamSpec('tracker_topic', 'tracker/pose',
              'geometry_msgs/PoseStamped of the tracker in the room ENU frame (vrpn_mocap: '
              '/vrpn_mocap/<body>/pose); remappable', read_only=True),
    ParamSpec('tracker_timeout', 0.3,
              'no tracker pose taken within this while driving: failsafe_action (below it '
              'the vehicle flies on the last estimates) [s]', 0.02, 5.0),
    ParamSpec('tracker_velocity', 'autopilot',
              "autopilot: the bridge's estimates (hover, wind, the hold across the plane) use "
              "the velocity of the autopilot's EKF, which fuses the tracker's pose with its "
              "IMU (the slope of the tracker's position while the EKF has none); slope: the "
              "tracker's slope always", choices=('autopilot', 'slope')),
    ParamSpec('tracker_velocity_tolerance', 0.5,
              "tracker_velocity autopilot: the autopilot's velocity further than this from "
              "the tracker's slope is not taken (the slope is): PX4 streams its dead "
              'reckoning without a position, 6 m/s off on SIH [m/s]', 0.05, 5.0),
    ParamSpec('tracker_velocity_window', 0.5,
              "the velocity along the plane and up is the slope of the tracker's position "
              'over this window (the hover and wind estimates) [s]', 0.02, 2.0),
    ParamSpec('tracker_pitch_time', 2.0,
              "the autopilot's pitch is corrected by the tracker's below this time constant "
              "(the autopilot's error at low frequency; PX4 SIH's swung 0.5-1.4 deg over "
              '10-20 s) [s]', 0.05, 10.0, read_only=True),
    ParamSpec('tracker_cross_window', 0.2,
              'the same across the plane (the out-of-plane hold damps with it: 0.5 s lags '
              'too much) [s]', 0.02, 2.0),
    ParamSpec('tracker_forward_rate_hz', 50.0,
              "the tracker's pose goes to the autopilot at most this often (ODOMETRY) [Hz]",
              4.0, 250.0),
    ParamSpec('tracker_plane', 'enable',
              'enable: the flight plane through the pose at the first enable, along its '
              'heading; room: through tracker_origin_* along tracker_yaw', read_only=True,
              choices=TRACKER_PLANES),
    ParamSpec('tracker_origin_x', 0.0, "tracker_plane room: the plane's origin, room x "
              '(east) [m]', -1000.0, 1000.0, read_only=True),
    ParamSpec('tracker_origin_y', 0.0, "tracker_plane room: the plane's origin, room y "
              '(north) [m]', -1000.0, 1000.0, read_only=True),
    ParamSpec('tracker_origin_z', 0.0, 'the height of z = 0 in the room (both planes; the '
              "room's floor by default) [m]", -1000.0, 1000.0, read_only=True),
    ParamSpec('tracker_yaw', 0.0, "tracker_plane room: the plane's +x, counterclockwise from "
              "the room's x [rad]", -math.pi, math.pi, read_only=True),
    ParamSpec('ekf_origin_latitude', 0.0,
              'ardupilot: sent as the EKF origin (SET_GPS_GLOBAL_ORIGIN) until the autopilot '
              "has a position: without a GPS ArduPilot's EKF has none; the lab's place gives "
              'the compass its declination (PX4 is sent none) [deg]', -90.0, 90.0,
              read_only=True),
    ParamSpec('ekf_origin_longitude', 0.0, 'the EKF origin: longitude [deg]', -180.0, 180.0,
              read_only=True),
    ParamSpec('ekf_origin_altitude', 0.0, 'the EKF origin: altitude (AMSL) [m]', -500.0,
              9000.0, read_only=True),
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
    ParamSpec('command_interface', 'rc_override',
              'rc_override: RC_CHANNELS_OVERRIDE (px4: MANUAL_CONTROL) in STABILIZE/ACRO; '
              'attitude_target: SET_ATTITUDE_TARGET in GUIDED_NOGPS (ArduCopter, needs '
              'GUID_OPTIONS bit 3 = 8) or OFFBOARD (px4), the mode asked for on enable',
              read_only=True, choices=COMMAND_INTERFACES),
    ParamSpec('mode_timeout', 3.0, 'attitude_target: give up (failsafe_action) when the '
              'vehicle has not entered GUIDED_NOGPS / OFFBOARD this long after enable [s]',
              0.5, 30.0),
    ParamSpec('offboard_lead', 0.5, 'attitude_target, px4: stream setpoints this long '
              'before asking for OFFBOARD (PX4 refuses the switch without a stream) [s]',
              0.1, 5.0),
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
    ParamSpec('telemetry_timeout', 0.5,
              'ATTITUDE or LOCAL_POSITION_NED older than this while driving: failsafe_action '
              '[s]', 0.05, 5.0),
    ParamSpec('estimate_jump_limit', 1.0,
              "the autopilot's position moving this much beyond what its own velocity "
              'explains within 0.5 s is not believed: refused at enable, failsafe_action '
              'while driving (PX4 SIH with its baro and compass lost: 2.5 m, and the vehicle '
              'flew 86 m chasing it; healthy: up to 0.44 m) [m]; 0: not checked', 0.0, 100.0),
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
    ParamSpec('autopilot_params', 'read',
              'read: read the RC setup, hover, ANGLE_MAX and ACRO parameters from the '
              'autopilot at connect and use its values (enable waits for them); configured: '
              'use the values of the params file only', read_only=True,
              choices=AUTOPILOT_PARAMS),
    ParamSpec('param_timeout', 10.0, 'give up reading the autopilot parameters after this '
              'long: enable is refused, saying which are missing [s]', 1.0, 120.0),
    ParamSpec('preflight', 'enforce',
              'with autopilot_params read, the preflight check (pvtol_bridge.preflight) runs '
              'on the parameters read: enforce refuses arm and enable on a blocking finding, '
              'warn only reports; every finding is on /diagnostics (preflight_*) either way',
              read_only=True, choices=PREFLIGHT_MODES),
    ParamSpec('safety_pilot', 'absent',
              'absent: nobody holds the radio, so the autopilot must land by itself when the '
              'bridge stops; present: a safety pilot holds it (the preflight check judges '
              'the autopilot settings for that case)', read_only=True, choices=SAFETY_PILOTS),
    ParamSpec('signing_key_file', '',
              'MAVLink 2 signing key file (64 hex digits or a passphrase); empty: off',
              read_only=True),
    ParamSpec('signing_key_env', '',
              'name of an environment variable holding the signing key; empty: off',
              read_only=True),
) + (RC_MAPPING_PARAMS + ATTITUDE_PARAMS + HOVER_PARAMS + CROSS_AXIS_PARAMS + WIND_PARAMS
     + TRACKER_PARAMS)
