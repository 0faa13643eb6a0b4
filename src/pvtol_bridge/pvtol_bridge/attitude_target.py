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
The attitude-target interface: SET_ATTITUDE_TARGET (82) in place of RC override.

With ``command_interface: attitude_target`` the bridge sends the autopilot the setpoint
that the RC path encodes in sticks (``attitude.PitchAdapter.target``,
``attitude.hold_target``), so the attitude-loop inversion and the hover estimate are
the same, without stick curves, dead zones or 1 us PWM steps.  What the firmware does
with the message (ArduCopter 4.7 ``GCS_MAVLINK_Copter::handle_message_set_attitude_
target``, ``ModeGuided::set_angle`` and ``angle_control_run``):

- accepted only in GUIDED and GUIDED_NOGPS (custom mode 20; the bridge asks for it on
  enable);
- ``type_mask`` bit 6 (throttle ignore) set: the message is refused; bit 7 (attitude
  ignore) clear: the quaternion must be of unit length (1e-3) and becomes the attitude
  target (``input_quaternion``: the same input shaping, ATC_INPUT_TC, as STABILIZE's
  lean angles, so the ``angle`` calibration holds); bit 7 set: all three body rates
  must be given and are flown as in ACRO without the trainer (``input_rate_bf_...``,
  so the ``rate`` calibration holds with ``k_level`` 0);
- ``thrust`` is a climb rate (0.5 = hold) unless GUID_OPTIONS bit 3 (8, "SetAttitude-
  Target interprets Thrust As Thrust") is set; then it is the throttle output in
  [-1, 1] (negative = 0) through ``set_throttle_out(thrust, true, ...)``, with angle
  boost (ATC_ANGLE_BOOST) as in STABILIZE: the bridge refuses to enable without it;
- after GUID_TIMEOUT (default 3 s) without a message the vehicle levels and holds its
  climb rate at 0; a positive thrust on the ground spools the motors and takes off.

PX4 (OFFBOARD, main mode 6; ``mavlink_receiver.cpp`` ``handle_message_set_attitude_
target``, commander's offboard checks): accepted only with MAV_FWDEXTSP 1 and addressed
to its system and component (or 0); every message with an attitude or body rates
counts as the offboard stream, in any mode, and OFFBOARD is refused (the second
COMMAND_ACK, 1) until it runs; the setpoint is flown only in OFFBOARD.  ``type_mask``
7 flies the quaternion (mc_att_control, MC_*_P), 128 the body rates (mc_rate_control;
a rate left NaN is not controlled at all, so all three are sent).  ``thrust`` is the
normalized collective thrust along body z, straight to the motors' mixer: no curve,
no angle boost, no spool cap.  The stream stopping for COM_OF_LOSS_T (1 s) triggers
COM_OBL_RC_ACT (0: POSCTL, which needs the sticks).  And: once MANUAL_CONTROL has been
seen while armed (the bridge arms with it), losing it for COM_RC_LOSS_T (0.5 s) is a
failsafe in every mode with COM_RCL_EXCEPT 0, OFFBOARD included (Hold for 5 s, then
Return).  So with PX4 this path keeps MANUAL_CONTROL alive beside the setpoints: the
sticks centred, the throttle where it was (at minimum after arming) until OFFBOARD is
shown, then brought to mid stick at 0.2 of its range a second (below
COM_RC_STICK_OV's 0.3, so PX4 never takes it as a pilot's override), so that the
POSCTL of an offboard loss holds its height.  Stopping both (release) is PX4's
RC loss.

Frames: the quaternion rotates FRD body to NED (MAVLink), built from Euler angles in
the order yaw, pitch, roll as ArduPilot's ``Quaternion::from_euler``.

The command path (``AttitudeTargetPath``): enable hands the sticks back, asks for
GUIDED_NOGPS (PX4: streams ``offboard_lead`` first, then asks for OFFBOARD) every
0.5 s until the heartbeat shows it, and streams SET_ATTITUDE_TARGET each tick:
``angle`` (the default) an attitude quaternion through the ``angle`` model, ``rate``
body rates through the ``rate`` model without the trainer.  It is refused, with the
reason, unless GUID_OPTIONS (read from the autopilot) has bit 3 and the vehicle is in
a mode a pilot flies.  Not in the mode within ``mode_timeout``: the failsafe.  The
failsafe's LAND holds level at the hover estimate; release stops the stream and asks
for the mode of before enable (not after the pilot's own switch).  Pure but for the
``sender``'s link.
"""

import math
from typing import NamedTuple

from pvtol_bridge import modes
from pvtol_bridge.attitude import ANGLE
from pvtol_bridge.interface import CommandPath
from pvtol_bridge.manual_control import manual_control
from pvtol_bridge.room import euler_from_quaternion, quaternion_from_euler  # noqa: F401
from pvtol_bridge.sender import mavlink, Sent

RATES_IGNORE = 0b0000111      #: body roll, pitch and yaw rates ignored
THROTTLE_IGNORE = 0b1000000   #: bit 6
ATTITUDE_IGNORE = 0b10000000  #: bit 7
GUIDED_NOGPS = 20             #: ArduCopter custom mode
GUID_OPTIONS_THRUST = 8       #: GUID_OPTIONS bit 3: thrust is thrust, not a climb rate
KEEP_ALIVE_RATE = 0.2         #: PX4: the kept-alive throttle's motion [its range/s]
PX4_OFFBOARD_MAIN = 6         #: PX4 main mode OFFBOARD
PX4_OFFBOARD = PX4_OFFBOARD_MAIN << 16   #: its custom_mode in a heartbeat


class AttitudeTarget(NamedTuple):
    """The fields of one SET_ATTITUDE_TARGET (FRD/NED, rad, rad/s, thrust 0..1)."""

    type_mask: int
    q: tuple
    body_roll_rate: float
    body_pitch_rate: float
    body_yaw_rate: float
    thrust: float


def _thrust(thrust):
    if not math.isfinite(thrust):
        raise ValueError(f'non-finite thrust {thrust!r}')
    return min(max(thrust, 0.0), 1.0)


def angle_target(roll, pitch, yaw, thrust):
    """
    Return the AttitudeTarget of an attitude [rad] and a thrust (clamped to [0, 1]).

    Body rates are ignored.  Non-finite input raises ValueError: it never reaches the
    autopilot.
    """
    if not all(map(math.isfinite, (roll, pitch, yaw))):
        raise ValueError(f'non-finite attitude target {(roll, pitch, yaw)!r}')
    return AttitudeTarget(RATES_IGNORE, quaternion_from_euler(roll, pitch, yaw),
                          0.0, 0.0, 0.0, _thrust(thrust))


def rate_target(roll_rate, pitch_rate, yaw_rate, thrust):
    """Return the AttitudeTarget of body rates [rad/s] and a thrust; the attitude ignored."""
    if not all(map(math.isfinite, (roll_rate, pitch_rate, yaw_rate))):
        raise ValueError(f'non-finite rate target {(roll_rate, pitch_rate, yaw_rate)!r}')
    return AttitudeTarget(ATTITUDE_IGNORE, (1.0, 0.0, 0.0, 0.0), roll_rate, pitch_rate,
                          yaw_rate, _thrust(thrust))


def yaw_hold_rate(yaw, yaw0, time_constant=0.5):
    """Return the yaw rate [rad/s] that brings ``yaw`` back to ``yaw0`` (shortest way)."""
    error = math.remainder(yaw0 - yaw, 2.0 * math.pi)
    return error / time_constant


def guid_options_refusal(value):
    """Return why GUID_OPTIONS ``value`` cannot fly the thrust path ('' if it can)."""
    if value is None:
        return 'GUID_OPTIONS has not been read from the autopilot'
    if not math.isfinite(value) or int(value) & GUID_OPTIONS_THRUST == 0:
        return (f'GUID_OPTIONS is {value:g}: bit 3 (8, "SetAttitudeTarget interprets Thrust '
                'As Thrust") is off, so ArduCopter would read the thrust as a climb rate; '
                f'set GUID_OPTIONS to {int(value) | 8 if math.isfinite(value) else 8}')
    return ''


#: Modes enable may switch from to the attitude-target mode (a pilot's, or it already).
TARGET_FROM = {'ardupilot': (0, 1, 2, 4, GUIDED_NOGPS),
               'px4': tuple(m << 16 for m in (1, 2, 3, 5, 7)) + (PX4_OFFBOARD,)}


def target_mode(profile):
    """Return the custom mode SET_ATTITUDE_TARGET is flown in: GUIDED_NOGPS or OFFBOARD."""
    return PX4_OFFBOARD if profile == 'px4' else GUIDED_NOGPS


class AttitudeTargetPath(CommandPath):
    """SET_ATTITUDE_TARGET in GUIDED_NOGPS or OFFBOARD (see the module docstring)."""

    kind = 'target'

    def __init__(self, profile, sender, vehicle, rate_hz, mode_timeout, offboard_lead):
        super().__init__(profile, sender, vehicle, rate_hz)
        self.mode_timeout = mode_timeout
        self.offboard_lead = offboard_lead
        self._mode_asked = None        #: when the mode was last requested
        self._release_mode = None      #: the mode release asks for (the pilot's of before)
        self._keep_z = 0.0             #: PX4: the throttle of the kept-alive MANUAL_CONTROL

    def refusal(self, custom_mode, read):
        """Enable needs a pilot's mode to switch from and, on ArduCopter, GUID_OPTIONS bit 3."""
        if custom_mode not in TARGET_FROM[self.profile]:
            allowed = ', '.join(modes.mode_name(self.profile, m)
                                for m in TARGET_FROM[self.profile])
            return (f'flight mode {modes.mode_name(self.profile, custom_mode)}: '
                    'attitude_target switches to '
                    f'{modes.mode_name(self.profile, target_mode(self.profile))} only from '
                    f'{allowed}')
        if self.profile == 'ardupilot':
            return guid_options_refusal(read.get('GUID_OPTIONS'))
        fwd = read.get('MAV_FWDEXTSP')
        if fwd is not None and fwd == 0.0:
            return 'MAV_FWDEXTSP is 0: PX4 ignores SET_ATTITUDE_TARGET (set it to 1)'
        return ''

    def start(self, now, custom_mode, read):
        """Drive in GUIDED_NOGPS / OFFBOARD: a quaternion (``angle``) or body rates."""
        wanted = self.vehicle.config.pitch_mapping
        self.drive_mode = target_mode(self.profile)
        self._mode_asked = None
        self._release_mode = None
        # PX4: a manual-thrust mode's mid stick would fly; ALTCTL/POSCTL's holds height
        manual = modes.px4_main(custom_mode or 0) in (1, 5, 7)
        self._keep_z = 0.0 if manual else 500.0
        return ANGLE if wanted == 'auto' else wanted

    def enabled(self, custom_mode, hover):
        """Return 'enabled: SET_ATTITUDE_TARGET with ..., <mode> requested from ...'."""
        mapping = self.vehicle.mapping
        kind = 'an attitude quaternion' if mapping == ANGLE else 'body rates'
        return (f'enabled: SET_ATTITUDE_TARGET with {kind} ({mapping} model), '
                f'{modes.mode_name(self.profile, self.drive_mode)} requested from '
                f'{modes.mode_name(self.profile, custom_mode)}, {hover}')

    def ask_mode(self, now, waited, statustext):
        """Ask for the mode every 0.5 s (PX4: once the stream has run ``offboard_lead``)."""
        if waited > self.mode_timeout:
            return (f'{modes.mode_name(self.profile, self.drive_mode)} not entered within '
                    f'{self.mode_timeout:g} s of enable ({statustext or "no status text"})')
        if self.profile == 'px4' and waited < self.offboard_lead:
            return ''       # PX4 takes OFFBOARD only once the setpoint stream runs
        if self._mode_asked is None or now - self._mode_asked >= 0.5:
            self.sender.set_mode(self.drive_mode)
            self._mode_asked = now
        return ''

    def boost(self):
        """Whether the autopilot boosts a target's thrust (ArduCopter: ATC_ANGLE_BOOST)."""
        return self.profile == 'ardupilot' and self.vehicle.config.angle_boost

    def drive(self, now, u1, u2, reason, mode_shown=True):
        """
        Send the adapter's setpoints for u1, u2 as one SET_ATTITUDE_TARGET.

        ``angle``: the attitude (roll of the out-of-plane hold, pitch of the loop
        inversion, yaw held at enable) as a quaternion; ``rate``: the body rates that
        the rate model gives, roll and yaw steered back to their targets.
        """
        vehicle = self.vehicle
        roll, pitch, out = vehicle.setpoints(now, self.dt, u1, u2, self.boost())
        tel = vehicle.telemetry
        if vehicle.mapping == ANGLE:
            value = angle_target(roll, pitch, tel.yaw0, out)
        else:
            value = rate_target(roll, pitch, yaw_hold_rate(tel.attitude.yaw, tel.yaw0), out)
        if mode_shown and self._keep_z < 500.0:
            self._keep_z = min(500.0, self._keep_z + 1000.0 * KEEP_ALIVE_RATE * self.dt)
        return self.send(now, value, reason)

    def hold_level(self, now):
        """Send level at the hover estimate (the calibrated trim, the held heading)."""
        cfg = self.vehicle.config
        value = angle_target(cfg.hover_roll, cfg.hover_pitch, self.vehicle.telemetry.heading,
                             self.vehicle.hover_output(now))
        return self.send(now, value, 'landing: LAND requested, level at hover')

    def send(self, now, value, reason):
        """Send one SET_ATTITUDE_TARGET stamped with our time [ms]; return the Sent."""
        system, component = self.sender.target
        self.sender.send(mavlink.MAVLink_set_attitude_target_message(
            int(max(0.0, now) * 1000.0) & 0xFFFFFFFF, system, component,
            value.type_mask, value.q, value.body_roll_rate, value.body_pitch_rate,
            value.body_yaw_rate, value.thrust))
        if self.profile == 'px4':       # PX4's RC: lost, it fails safe in OFFBOARD too
            manual_control(self.sender, 0, 0, self._keep_z, 0)
        return Sent('target', (value.type_mask, *value.q, *value[2:]), reason)

    def begin_release(self, mode_back):
        """Release asks for ``mode_back`` (the pilot's mode of before enable) if given."""
        self._release_mode = mode_back if mode_back != self.drive_mode else None

    def release(self, custom_mode):
        """
        Stop the stream; ask for the mode of before until the heartbeat shows it.

        PX4: MANUAL_CONTROL stops too, so PX4's RC-loss rules follow (COM_RC_LOSS_T,
        then NAV_RCL_ACT after COM_FAIL_ACT_T of Hold); a STABILIZED asked for in the
        meantime is taken while the last sticks are younger than COM_RC_LOSS_T.
        """
        if self._release_mode is None or custom_mode == self._release_mode:
            self._release_mode = None
            return Sent('none', (), 'released (SET_ATTITUDE_TARGET stopped)')
        self.sender.set_mode(self._release_mode)
        return Sent('mode', (self._release_mode,), 'released: '
                    f'{modes.mode_name(self.profile, self._release_mode)} requested')
