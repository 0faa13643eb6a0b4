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
The one place where the paper's commands meet the autopilot's sticks and PWM.

Used both ways: the bridge encodes (u1, u2) into RC PWM (or PX4 MANUAL_CONTROL), and
the MAVLink vehicle simulator decodes the PWM back with the same formulas, as the
autopilot would.  Pure: numbers in, numbers out.

Sticks.  ``throttle`` is in [0, 1] (0 = stick down); ``pitch`` is in [-1, 1] with
ArduPilot's sign: positive is PWM above trim, i.e. *nose up*.  ROS pitch is nose-down
positive (pvtol_control.frames), so a positive ROS pitch command is a negative stick.

PWM (ArduPilot RC_Channel).  A throttle channel reads
``(pwm - (min + dz)) / (max - (min + dz))`` (0 at or below min + dz); a pitch channel
reads ``(pwm - (trim + dz)) / (max - (trim + dz))`` above trim + dz,
``(pwm - (trim - dz)) / (trim - dz - min)`` below trim - dz, and 0 in the dead zone;
reversal mirrors the reading.  The encoder compensates the dead band: any non-zero
stick is placed just outside it, so the mapping stays linear through the dead zone.
PWM is always rounded and clamped to the configured [min, max].

Throttle (u1 = thrust / weight).  The autopilot's thrust output is assumed linear in
the throttle it commands (ArduPilot linearizes thrust with MOT_THST_EXPO), with hover
at ``hover_throttle`` (MOT_THST_HOVER, MPC_THR_HOVER): thrust output = u1 * hover.
The stick reaches that output through the autopilot's throttle curve:

- ``ardupilot`` (Copter STABILIZE/ACRO, ``Mode::get_pilot_desired_throttle``):
  out = s (1 - e) + e s^3 with e = clamp(-(hover - 0.5) / 0.375, -0.5, 1), so mid
  stick gives hover;
- ``px4`` (STABILIZED): piecewise linear through (0, 0), (0.5, hover), (1, 1);
- ``linear``: out = s.

Pitch (u2 = pitch angular acceleration [rad/s^2], ROS sign).  ``pitch_mapping``:

- ``direct``: the paper's mapping.  The stick is proportional to u2, full stick being
  ``pitch_accel_max``.  It assumes the vehicle turns pitch stick into pitch moment (the
  paper's Draganfly: radio into the motor mixer, on-board gyros damping).  No ArduCopter
  mode does exactly that: in STABILIZE the stick is a lean-angle setpoint
  (full stick = ANGLE_MAX), so there u2 becomes an angle command of
  -u2 / pitch_accel_max * ANGLE_MAX.
- ``rate``: for ACRO, where the stick is a body-rate setpoint (full stick =
  ``pitch_rate_max`` = ACRO_RP_RATE).  The bridge sends q_sp = q + tau u2 with the
  measured pitch rate q; a rate loop that behaves like q' = (q_sp - q) / tau then
  delivers q' = u2.  It assumes that first-order rate loop with time constant
  ``pitch_rate_tau``; calibrate tau (and lower ACRO_RP_RATE, so a PWM step is a small
  rate step).
"""

from dataclasses import dataclass
import math
from typing import NamedTuple

from pvtol_bridge.params import PITCH_MAPPINGS, RC_MAPPING_PARAMS, THROTTLE_CURVES
from pvtol_control.paramspec import defaults

#: Default values come from the parameter table, their one place (ArduCopter's).
_D = defaults(RC_MAPPING_PARAMS)


@dataclass(frozen=True)
class Channel:
    """One RC channel: 1-based number, PWM limits [us], dead zone [us], reversal."""

    number: int
    low: int = 1100
    trim: int = 1500
    high: int = 1900
    dead_zone: int = 0
    reverse: bool = False

    def check(self, name):
        """Raise ValueError with the reason if the limits are inconsistent."""
        if not 1 <= self.number <= 18:
            raise ValueError(f'{name}: channel {self.number} is not in 1..18')
        if not 800 <= self.low < self.high <= 2200:
            raise ValueError(f'{name}: need 800 <= low ({self.low}) < high ({self.high}) <= 2200')
        if not self.low <= self.trim <= self.high:
            raise ValueError(f'{name}: trim {self.trim} is outside [{self.low}, {self.high}]')
        if self.dead_zone < 0:
            raise ValueError(f'{name}: dead zone {self.dead_zone} is negative')


@dataclass(frozen=True)
class RcMapping:
    """Everything the encoder and decoder need (defaults: ArduCopter's)."""

    throttle: Channel = Channel(_D['throttle_channel'], _D['throttle_min'], _D['throttle_min'],
                                _D['throttle_max'], _D['throttle_dead_zone'],
                                _D['throttle_reversed'])
    pitch: Channel = Channel(_D['pitch_channel'], _D['pitch_min'], _D['pitch_trim'],
                             _D['pitch_max'], _D['pitch_dead_zone'], _D['pitch_reversed'])
    hover_throttle: float = _D['hover_throttle']
    throttle_curve: str = _D['throttle_curve']
    pitch_mapping: str = _D['pitch_mapping']
    pitch_accel_max: float = _D['pitch_accel_max']
    pitch_rate_max: float = _D['pitch_rate_max']
    pitch_rate_tau: float = _D['pitch_rate_tau']

    def __post_init__(self):
        """Refuse inconsistent settings with a reason (ValueError)."""
        self.throttle.check('throttle')
        self.pitch.check('pitch')
        if self.throttle.number == self.pitch.number:
            raise ValueError(f'throttle and pitch share channel {self.pitch.number}')
        t = self.throttle
        if t.low + t.dead_zone >= t.high:
            raise ValueError('throttle: the dead zone covers the whole range')
        p = self.pitch
        if p.trim - p.dead_zone <= p.low or p.trim + p.dead_zone >= p.high:
            raise ValueError('pitch: the dead zone reaches min or max')
        if self.throttle_curve not in THROTTLE_CURVES:
            raise ValueError(f'throttle_curve {self.throttle_curve!r} not in {THROTTLE_CURVES}')
        if self.pitch_mapping not in PITCH_MAPPINGS:
            raise ValueError(f'pitch_mapping {self.pitch_mapping!r} not in {PITCH_MAPPINGS}')
        for name in ('hover_throttle', 'pitch_accel_max', 'pitch_rate_max', 'pitch_rate_tau'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'{name} must be positive and finite, got {value!r}')
        if not self.hover_throttle < 1.0:
            raise ValueError(f'hover_throttle {self.hover_throttle} must be below 1')

    @classmethod
    def from_params(cls, p):
        """Build from a validated parameter dict (the names of ``params.RC_MAPPING_PARAMS``)."""
        return cls(
            Channel(p['throttle_channel'], p['throttle_min'], p['throttle_min'],
                    p['throttle_max'], p['throttle_dead_zone'], p['throttle_reversed']),
            Channel(p['pitch_channel'], p['pitch_min'], p['pitch_trim'], p['pitch_max'],
                    p['pitch_dead_zone'], p['pitch_reversed']),
            p['hover_throttle'], p['throttle_curve'], p['pitch_mapping'],
            p['pitch_accel_max'], p['pitch_rate_max'], p['pitch_rate_tau'])

    @property
    def min_throttle_pwm(self):
        """Return the PWM of the throttle stick at minimum (what arming needs)."""
        return self.throttle.high if self.throttle.reverse else self.throttle.low


class Sticks(NamedTuple):
    """Stick positions: throttle in [0, 1], pitch in [-1, 1] (positive = nose up)."""

    throttle: float
    pitch: float


def _clamp(value, low, high):
    return low if value < low else high if value > high else value


def _expo(hover):
    return _clamp(-(hover - 0.5) / 0.375, -0.5, 1.0)


def curve(mapping, stick):
    """Throttle output in [0, 1] for a throttle stick in [0, 1] (the autopilot's curve)."""
    s = _clamp(stick, 0.0, 1.0)
    hover = mapping.hover_throttle
    if mapping.throttle_curve == 'ardupilot':
        e = _expo(hover)
        return s * (1.0 - e) + e * s * s * s
    if mapping.throttle_curve == 'px4':
        return 2.0 * s * hover if s <= 0.5 else hover + (s - 0.5) * 2.0 * (1.0 - hover)
    return s


def inverse_curve(mapping, output):
    """Throttle stick in [0, 1] that gives throttle ``output`` (clamped to [0, 1])."""
    out = _clamp(output, 0.0, 1.0)
    if out <= 0.0 or out >= 1.0:
        return out
    hover = mapping.hover_throttle
    if mapping.throttle_curve == 'px4':
        return out / (2.0 * hover) if out <= hover else 0.5 + (out - hover) / (2.0 * (1.0 - hover))
    if mapping.throttle_curve == 'linear':
        return out
    low, high = 0.0, 1.0   # the cubic is increasing on [0, 1]: bisect
    for _ in range(50):
        mid = 0.5 * (low + high)
        if curve(mapping, mid) < out:
            low = mid
        else:
            high = mid
    return 0.5 * (low + high)


def encode(mapping, u1, u2, pitch_rate=0.0):
    """
    Sticks for the paper's u1 (thrust / weight) and u2 [rad/s^2, ROS sign].

    ``pitch_rate`` [rad/s, ROS sign] is the measured rate the ``rate`` mapping needs.
    Non-finite inputs raise ValueError: they must never reach an actuator.
    """
    if not (math.isfinite(u1) and math.isfinite(u2) and math.isfinite(pitch_rate)):
        raise ValueError(f'non-finite command: u1={u1!r} u2={u2!r} pitch_rate={pitch_rate!r}')
    throttle = inverse_curve(mapping, u1 * mapping.hover_throttle)
    if mapping.pitch_mapping == 'direct':
        pitch = -u2 / mapping.pitch_accel_max
    else:
        pitch = -(pitch_rate + mapping.pitch_rate_tau * u2) / mapping.pitch_rate_max
    return Sticks(throttle, _clamp(pitch, -1.0, 1.0))


def decode(mapping, sticks, pitch_rate=0.0):
    """Return the (u1, u2) a vehicle following ``mapping``'s assumptions makes of ``sticks``."""
    u1 = curve(mapping, sticks.throttle) / mapping.hover_throttle
    if mapping.pitch_mapping == 'direct':
        u2 = -sticks.pitch * mapping.pitch_accel_max
    else:
        u2 = (-sticks.pitch * mapping.pitch_rate_max - pitch_rate) / mapping.pitch_rate_tau
    return u1, u2


def _pwm(channel, value, exact):
    if exact:
        return float(_clamp(value, channel.low, channel.high))
    return int(_clamp(round(value), channel.low, channel.high))


def quantize(channel, pwm, residual):
    """
    Round ``pwm`` with error feedback: return (integer PWM, new residual).

    Autopilots read whole microseconds; near hover one microsecond of throttle is about
    1 % of thrust, more than the altitude law's corrections.  Carrying the rounding
    error to the next frame makes the average PWM equal the exact one.  The result is
    clamped to the channel's limits like every PWM.
    """
    target = pwm + residual
    out = int(_clamp(round(target), channel.low, channel.high))
    return out, _clamp(target - out, -1.0, 1.0)


def throttle_pwm(channel, stick, exact=False):
    """PWM for a throttle stick in [0, 1], dead band compensated, clamped (float if exact)."""
    s = _clamp(stick, 0.0, 1.0)
    low = channel.low + channel.dead_zone
    pwm = channel.low if s <= 0.0 else low + s * (channel.high - low)
    if channel.reverse:
        pwm = channel.high + channel.low - pwm
    return _pwm(channel, pwm, exact)


def throttle_stick(channel, pwm):
    """Return the throttle stick in [0, 1] the autopilot reads from ``pwm``."""
    r = _clamp(pwm, channel.low, channel.high)
    if channel.reverse:
        r = channel.high + channel.low - r
    low = channel.low + channel.dead_zone
    return max(0.0, (r - low) / (channel.high - low))


def pitch_pwm(channel, stick, exact=False):
    """PWM for a pitch stick in [-1, 1] (positive = above trim), compensated, clamped."""
    s = _clamp(stick, -1.0, 1.0)
    if channel.reverse:
        s = -s
    high = channel.trim + channel.dead_zone
    low = channel.trim - channel.dead_zone
    if s > 0.0:
        pwm = high + s * (channel.high - high)
    elif s < 0.0:
        pwm = low + s * (low - channel.low)
    else:
        pwm = channel.trim
    return _pwm(channel, pwm, exact)


def pitch_stick(channel, pwm):
    """Return the pitch stick in [-1, 1] the autopilot reads from ``pwm`` (0 in dead zone)."""
    r = _clamp(pwm, channel.low, channel.high)
    high = channel.trim + channel.dead_zone
    low = channel.trim - channel.dead_zone
    if r > high:
        s = (r - high) / (channel.high - high)
    elif r < low:
        s = (r - low) / (low - channel.low)
    else:
        s = 0.0
    return -s if channel.reverse else s


def to_pwm(mapping, sticks, exact=False):
    """(throttle PWM, pitch PWM) for ``sticks`` (floats, unrounded, if ``exact``)."""
    return (throttle_pwm(mapping.throttle, sticks.throttle, exact),
            pitch_pwm(mapping.pitch, sticks.pitch, exact))


def from_pwm(mapping, throttle, pitch):
    """Return the sticks the autopilot reads from (throttle PWM, pitch PWM)."""
    return Sticks(throttle_stick(mapping.throttle, throttle), pitch_stick(mapping.pitch, pitch))


def to_manual_control(sticks):
    """PX4 MANUAL_CONTROL (x, z): x in [-1000, 1000] positive nose down, z in [0, 1000]."""
    return (int(round(_clamp(-sticks.pitch, -1.0, 1.0) * 1000.0)),
            int(round(_clamp(sticks.throttle, 0.0, 1.0) * 1000.0)))


def from_manual_control(x, z):
    """Return the sticks of a MANUAL_CONTROL (x, z)."""
    return Sticks(_clamp(z / 1000.0, 0.0, 1.0), _clamp(-x / 1000.0, -1.0, 1.0))
